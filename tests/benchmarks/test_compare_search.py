"""benchmarks.compare_search end to end (--quick), resume, plug-ins and bad arguments."""

import json

import pytest

from benchmarks import compare_search

RUN_KEYS = {"object", "agent", "seed", "seconds", "evaluations", "score", "success",
            "lift_height", "rectangle", "failure"}
SUMMARY_KEYS = {"seconds_median", "evaluations_median", "score_mean", "success_rate", "n"}
PLUGIN = "tests.agents.search.custom_agent:CentreAgent"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    argv = ["--quick", "--out", str(out), "--agents", "global", "pyramid-3", "pyramid:layers=2",
            PLUGIN]
    assert compare_search.main(argv) == 0
    return out, argv


def test_results_json_follows_the_schema(quick_run):
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"config", "runs", "summary"}
    config = results["config"]
    assert config["seeds"] == [0] and "mujoco" in config["versions"]
    runs = results["runs"]
    assert len(runs) == 2 * 4  # two objects x four agents x one seed
    for run in runs:
        assert set(run) == RUN_KEYS
        assert len(run["rectangle"]) == 5
        assert isinstance(run["success"], bool)
        assert run["seconds"] > 0
    for per_object in results["summary"].values():
        for stats in per_object.values():
            assert set(stats) == SUMMARY_KEYS
    assert PLUGIN in results["summary"]
    # The same scene for every agent: one image, one seed.
    assert len({(r["object"], r["seed"]) for r in runs}) == 2


def test_report_and_figures(quick_run):
    out, _ = quick_run
    report = (out / "report.md").read_text()
    for heading in ("Search time", "Speed-up", "Evaluations", "Score", "Lift success",
                    "2-layer vs 3-layer"):
        assert heading in report
    assert "paper" in report
    # Every table row has as many cells as its header (a shifted column mislabels figures).
    tables = [block.splitlines() for block in report.split("\n\n") if block.startswith("|")]
    assert tables
    for table in tables:
        widths = {line.count("|") for line in table}
        assert len(widths) == 1, table
    speedup = next(t for t in tables if "vs global" in t[0])
    assert "global vs global" not in speedup[0] and "pyramid-3 vs global" in speedup[0]
    for png in ("search_time.png", "score.png", "rectangles_flashlight.png",
                "rectangles_cosmetic.png"):
        assert (out / png).stat().st_size > 1000


def test_rerun_resumes_without_duplicates(quick_run):
    out, argv = quick_run
    before = json.loads((out / "results.json").read_text())["runs"]
    assert compare_search.main(argv) == 0
    after = json.loads((out / "results.json").read_text())["runs"]
    assert after == before


@pytest.mark.parametrize("field, value, message", [
    ("fingerprint", "0" * 64, "other code or assets"),
    ("depth_noise", "none", "depth_noise"),
])
def test_results_of_other_code_or_settings_are_not_resumed(quick_run, tmp_path, capsys, field,
                                                            value, message):
    out, argv = quick_run
    results = json.loads((out / "results.json").read_text())
    assert len(results["config"]["fingerprint"]) == 64
    results["config"][field] = value
    stale = tmp_path / "stale"
    stale.mkdir()
    (stale / "results.json").write_text(json.dumps(results))
    before = (stale / "results.json").read_bytes()
    argv = [*argv[:argv.index("--out")], "--out", str(stale), *argv[argv.index("--out") + 2:]]
    assert compare_search.main(argv) == 2
    assert message in capsys.readouterr().err
    assert (stale / "results.json").read_bytes() == before
    assert sorted(p.name for p in stale.iterdir()) == ["results.json"]


def test_code_fingerprint_follows_the_files(tmp_path, monkeypatch):
    assert compare_search.code_fingerprint() == compare_search.code_fingerprint()
    import agents
    import grasp_env
    import grasp_env.paths

    copy = tmp_path / "tree"
    for name in ("agents", "grasp_env", "assets"):
        (copy / name).mkdir(parents=True)
        (copy / name / "a.txt").write_text(name)
    monkeypatch.setattr(agents, "__file__", str(copy / "agents" / "__init__.py"))
    monkeypatch.setattr(grasp_env, "__file__", str(copy / "grasp_env" / "__init__.py"))
    monkeypatch.setattr(grasp_env.paths, "assets_dir", lambda: copy / "assets")
    before = compare_search.code_fingerprint()
    (copy / "assets" / "a.txt").write_text("changed weights")
    assert compare_search.code_fingerprint() != before


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--objects", "no_such_object"], "no_such_object"),
        (["--agents", "no_such_agent"], "no_such_agent"),
        (["--agents", "nowhere.module:Nothing"], "nowhere"),
        (["--agents", "pyramid:layers=0"], "layers"),
    ],
)
def test_bad_arguments_exit_nonzero_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert compare_search.main(["--quick", "--out", str(out), *argv]) != 0
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_zero_seeds_is_refused(tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        compare_search.main(["--seeds", "0", "--out", str(tmp_path / "o")])
    assert exit_info.value.code != 0
    assert not (tmp_path / "o").exists()


def test_agent_spec_parsing():
    parse = compare_search.parse_agent_spec
    assert parse("pyramid:layers=2,window=3") == ("pyramid", {"layers": 2, "window": 3})
    assert parse("my.module:MyAgent") == ("my.module:MyAgent", {})
    assert parse("my.module:MyAgent:alpha=7.5") == ("my.module:MyAgent", {"alpha": 7.5})
    with pytest.raises(ValueError, match="key=value"):
        parse("pyramid:layers=")


def test_a_resumed_run_equals_a_fresh_one_even_for_a_stateful_agent(tmp_path):
    # Agents are rebuilt per scene, so a random agent's draws do not depend on which scenes
    # this process (or an earlier, interrupted run) searched before.
    common = ["--no-execute", "--agents", "random:seed=5", "pyramid-3", "--seeds", "2"]
    fresh, resumed = tmp_path / "fresh", tmp_path / "resumed"
    both = ["--objects", "flashlight", "cosmetic"]
    assert compare_search.main([*common, *both, "--out", str(fresh)]) == 0
    assert compare_search.main([*common, "--objects", "cosmetic", "--out", str(resumed)]) == 0
    assert compare_search.main([*common, *both, "--out", str(resumed)]) == 0

    def rectangles(out):
        runs = json.loads((out / "results.json").read_text())["runs"]
        return {(r["object"], r["seed"], r["agent"]): r["rectangle"] for r in runs}

    assert len(rectangles(fresh)) == 8
    assert rectangles(resumed) == rectangles(fresh)


def test_agents_are_reset_with_each_scenes_own_seed(tmp_path):
    import numpy as np

    from agents.search import SearchAgent, SearchResult
    from grasp_env.env import PyramidGraspEnv

    class Recorder(SearchAgent):
        def __init__(self):
            self.seeds = []

        def reset(self, seed=None):
            self.seeds.append(seed)

        def search(self, obs):
            return SearchResult(np.array([320, 240, 0, 50, 28], np.float32), 0.0, 0, 0.0)

    env = PyramidGraspEnv(object="cosmetic")
    agent = Recorder()
    for seed in (0, 1, 0):
        compare_search.run_scene(env, {"recorder": agent}, "cosmetic", seed, False, tmp_path,
                                 False)
    env.close()
    expected = [compare_search.episode_seed("cosmetic", s) for s in (0, 1, 0)]
    assert agent.seeds == expected and expected[0] != expected[1]
    assert compare_search.episode_seed("comb", 0) != expected[0]
