"""benchmarks.runner: a resume never mixes runs of other inputs, and a damaged results.json is
refused by name before any scene is computed (each probe failed on the unversioned files)."""

import json

import numpy as np
import pytest

from benchmarks import compare_search, runner

PLUGIN = "tests.agents.search.custom_agent:CentreAgent"
AGENT = """import time

import numpy as np

from agents import SearchAgent, SearchResult

WIDTH = {width}


class Fixed(SearchAgent):
    def search(self, obs):
        return SearchResult(np.array([320, 240, 0, WIDTH, 28], np.float32), 1.0, 1, 0.001)
"""


def _cheap(out, *objects, agents=(PLUGIN,)):
    return ["--no-execute", "--depth-noise", "none", "--seeds", "1", "--objects", *objects,
            "--agents", *agents, "--out", str(out)]


def _error(capsys, *fragments):
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err


@pytest.fixture
def mesh(tmp_path):
    import trimesh

    path = tmp_path / "meshes" / "cup.obj"
    path.parent.mkdir()
    trimesh.creation.box((0.05, 0.07, 0.04)).export(path)
    return path


def test_a_mesh_replaced_at_the_same_path_is_not_resumed(tmp_path, mesh, capsys):
    import trimesh

    out = tmp_path / "out"
    assert runner_main(_cheap(out, str(mesh))) == 0
    before = (out / "results.json").read_bytes()
    trimesh.creation.box((0.03, 0.03, 0.08)).export(mesh)  # another object, the same path
    capsys.readouterr()
    assert runner_main(_cheap(out, str(mesh))) == 2
    _error(capsys, str(mesh), "made from other files")
    assert (out / "results.json").read_bytes() == before


def test_a_texture_changed_under_a_mesh_is_not_resumed(tmp_path, capsys):
    import cv2

    folder = tmp_path / "meshes"
    folder.mkdir()
    vertices = [(x, y, z) for z in (0, 0.04) for y in (0, 0.05) for x in (0, 0.05)]
    faces = [(1, 3, 2), (2, 3, 4), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5), (3, 7, 8),
             (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6)]
    lines = ["mtllib box.mtl", *(f"v {x} {y} {z}" for x, y, z in vertices),
             *(f"vt {x / 0.05} {y / 0.05}" for x, y, _ in vertices), "usemtl skin",
             *(f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces)]
    (folder / "box.obj").write_text("\n".join(lines) + "\n")
    (folder / "box.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd skin.png\n")
    cv2.imwrite(str(folder / "skin.png"), np.full((8, 8, 3), 200, np.uint8))
    out = tmp_path / "out"
    assert runner_main(_cheap(out, str(folder / "box.obj"))) == 0
    cv2.imwrite(str(folder / "skin.png"), np.full((8, 8, 3), 20, np.uint8))
    capsys.readouterr()
    assert runner_main(_cheap(out, str(folder / "box.obj"))) == 2
    _error(capsys, "box.obj", "made from other files")


def test_a_plugin_agent_edited_between_runs_is_not_resumed(tmp_path, capsys):
    plugin = tmp_path / "plug" / "fixed_agent.py"
    plugin.parent.mkdir()
    plugin.write_text(AGENT.format(width=50))
    spec = f"{plugin}:Fixed"
    out = tmp_path / "out"
    assert runner_main(_cheap(out, "cosmetic", agents=(spec,))) == 0
    before = json.loads((out / "results.json").read_text())["config"]["fingerprint"]["agents"]
    assert list(before) == [spec]
    plugin.write_text(AGENT.format(width=60))
    capsys.readouterr()
    assert runner_main(_cheap(out, "cosmetic", agents=(spec,))) == 2
    _error(capsys, "the agent", "fixed_agent.py:Fixed", "fixed_agent.py changed")


@pytest.fixture
def recorded(tmp_path):
    out = tmp_path / "out"
    argv = [*_cheap(out, "cosmetic"), "--seeds", "2"]
    assert runner_main(argv) == 0
    return out, argv


def _more_seeds(argv):
    return [*argv[:-2], "--seeds", "3"]


@pytest.mark.parametrize("damage, message", [
    (lambda runs: runs.append(dict(runs[0])), ("run 2 (tests.agents.search.custom_agent:"
                                               "CentreAgent on cosmetic, seed 0) repeats run 0",)),
    (lambda runs: runs[1].update(seconds=5.0), ("run 1", "edited")),
    (lambda runs: runs[1].pop("rectangle"), ("run 1", "lacks rectangle")),
    (lambda runs: runs[0].update(evaluations="3"), ("run 0", "evaluations")),
])
def test_a_damaged_results_file_is_refused_by_name_before_any_scene(recorded, capsys,
                                                                    monkeypatch, damage,
                                                                    message):
    out, argv = recorded
    payload = json.loads((out / "results.json").read_text())
    damage(payload["runs"])
    (out / "results.json").write_text(json.dumps(payload))
    before = (out / "results.json").read_bytes()

    def no_scene(*args, **kwargs):
        raise AssertionError("a scene ran before the file was checked")

    monkeypatch.setattr(runner, "run_tasks", no_scene)
    capsys.readouterr()
    assert runner_main(_more_seeds(argv)) == 2
    _error(capsys, str(out / "results.json"), *message)
    assert (out / "results.json").read_bytes() == before


def test_a_resume_under_other_package_versions_is_refused(recorded, capsys, monkeypatch):
    out, argv = recorded
    real = runner.package_versions()
    monkeypatch.setattr(runner, "package_versions", lambda: real | {"mujoco": "4.0.1"})
    capsys.readouterr()
    assert runner_main(argv) == 2
    _error(capsys, "other versions", "mujoco 4.2.0" if real["mujoco"] == "4.2.0" else "mujoco",
           "(now 4.0.1)")


def test_every_command_that_wrote_the_file_is_recorded(recorded):
    out, argv = recorded
    assert runner_main(_more_seeds(argv)) == 0
    invocations = json.loads((out / "results.json").read_text())["invocations"]
    assert len(invocations) == 2
    assert "--seeds 3" in invocations[1]["command"] and "compare_search" in (
        invocations[1]["command"])
    assert {"git_commit", "git_dirty", "started", "machine"} <= set(invocations[1])


def test_only_scenes_every_agent_has_run_are_reported():
    def run(agent, seed, obj="cosmetic"):
        return {"scene": "single", "object": obj, "agent": agent, "seed": seed}

    runs = [run("a", 0), run("b", 0), run("a", 1), run("a", 2), run("b", 2), run("c", 1),
            run("a", 0, "comb"), run("b", 0, "comb")]
    shown, scenes = runner.select_runs(runs, ["cosmetic"], ["a", "b"], range(2))
    assert scenes == 1 and shown == [run("a", 0), run("b", 0)]
    shown, scenes = runner.select_runs(runs, ["cosmetic", "comb"], ["a"], range(3))
    assert scenes == 4 and all(r["agent"] == "a" for r in shown)
    rounds = [{"scene": "pile", "agent": a, "seed": 0} for a in "ab"]
    assert runner.select_runs(rounds, ["pile"], ["a", "b"], range(1)) == (rounds, 1)


def runner_main(argv):
    return compare_search.main(argv)


@pytest.mark.slow
def test_the_comparison_does_not_import_scipy_stats():
    # scipy.stats is a second or more of the main job's start (agents.learning.metrics ranks
    # with it; the benchmarks import that module for the Wilson interval alone).
    import subprocess
    import sys

    code = ("import sys, benchmarks.compare_search, benchmarks.runner, benchmarks.single_object;"
            "print(sorted(m for m in sys.modules if m.startswith('scipy.stats')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True)
    assert done.stdout.strip() == "[]"
