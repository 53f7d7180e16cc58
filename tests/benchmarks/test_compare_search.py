"""benchmarks.compare_search end to end (--quick), resume, plug-ins and bad arguments."""

import json

import numpy as np
import pytest

from benchmarks import compare_search, results, single_object

RUN_KEYS = {"scene", "object", "agent", "seed", "seconds", "evaluations", "score", "success",
            "lift_height", "rectangle", "failure", "cornell_correct", "digest", "agent_seconds",
            "error"}
SUMMARY_KEYS = {"seconds_median", "seconds_iqr", "evaluations_median", "score_mean",
                "score_sd", "success_rate", "n", "successes", "executed", "agent_failures"}
PLUGIN = "tests.agents.search.custom_agent:CentreAgent"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    argv = ["--quick", "--out", str(out), "--agents", "global", "pyramid-3", "pyramid:layers=2",
            PLUGIN]
    assert compare_search.main(argv) == 0
    return out, argv


@pytest.mark.slow
def test_results_json_follows_the_schema(quick_run):
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"schema_version", "config", "invocations", "runs", "summary"}
    assert results["schema_version"] == 3
    config = results["config"]
    assert config["seeds"] == [0, 1] and "mujoco" in config["versions"]
    assert config["protocol_version"] == "1"
    assert config["robot"] == "gantry" and config["hand"]["max_opening"] == 0.1
    assert "--quick" in results["invocations"][0]["command"]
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_rerun_resumes_without_duplicates(quick_run):
    out, argv = quick_run
    before = json.loads((out / "results.json").read_text())["runs"]
    assert compare_search.main(argv) == 0
    after = json.loads((out / "results.json").read_text())["runs"]
    assert after == before


@pytest.mark.parametrize("field, value, message", [
    ("fingerprint", {"code": "0" * 64, "objects": {}, "agents": {}}, "other code or assets"),
    ("depth_noise", "none", "--depth-noise"),
    ("randomize", "full", "--randomize"),
    ("evaluator", {"main": "small", "cascade": "small", "files": {}}, "--evaluator"),
])
@pytest.mark.slow
def test_results_of_other_code_or_settings_are_not_resumed(quick_run, tmp_path, capsys, field,
                                                            value, message):
    out, argv = quick_run
    results = json.loads((out / "results.json").read_text())
    assert len(results["config"]["fingerprint"]["code"]) == 64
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


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--objects", "no_such_object"], "no_such_object"),
        (["--agents", "no_such_agent"], "no_such_agent"),
        (["--agents", "nowhere.module:Nothing"], "nowhere"),
        (["--agents", "pyramid:layers=0"], "layers"),
        (["--evaluator", "no_such_size"], "no_such_size: neither a shipped evaluator"),
    ],
)
def test_bad_arguments_exit_nonzero_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert compare_search.main(["--quick", "--out", str(out), *argv]) != 0
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0"], "names no seed"),
    (["--seeds", "100000000000"], "at most 100,000"),
    (["--seeds", "5..5"], "names no seed"),
    (["--seeds", "-3"], "a count N or a range A..B"),
    (["--seeds", "4294967295..4294967300"], "seeds go up to 4294967295"),
    (["--out", ""], "--out must name a directory"),
    (["--robot", "no_such_robot"], "--robot must be one of"),
])
def test_bad_seeds_and_out_are_one_line_before_any_work(tmp_path, capsys, monkeypatch, argv,
                                                        message):
    monkeypatch.chdir(tmp_path)  # an empty --out would write here
    with pytest.raises(SystemExit) as exit_info:
        compare_search.main([*CHEAP, "--agents", "random", "--out", "o", *argv])
    assert exit_info.value.code == 2
    _one_line_error(capsys, message)
    assert list(tmp_path.iterdir()) == []


def test_seeds_take_a_range(tmp_path):
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--agents", "random:seed=1", "--seeds", "7..9",
                                "--out", str(out)]) == 0
    payload = _results(out)
    assert sorted(r["seed"] for r in payload["runs"]) == [7, 8]
    assert payload["config"]["seeds"] == [7, 9]
    assert "seeds (7-8)" in (out / "report.md").read_text()


@pytest.mark.slow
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
        single_object.run_scene(env, {"recorder": agent}, "cosmetic", seed, False, tmp_path,
                                False)
    env.close()
    expected = [single_object.episode_seed("cosmetic", s) for s in (0, 1, 0)]
    assert agent.seeds == expected and expected[0] != expected[1]
    assert single_object.episode_seed("comb", 0) != expected[0]


def test_a_rectangle_already_executed_on_the_scene_shares_its_outcome(monkeypatch):
    from agents.search import SearchAgent, SearchResult
    from grasp_env.env import PyramidGraspEnv

    class Fixed(SearchAgent):
        def __init__(self, rectangle):
            self.rectangle = np.array(rectangle, np.float32)

        def search(self, obs):
            return SearchResult(self.rectangle.copy(), 0.0, 1, 0.0)

    env = PyramidGraspEnv(object="cosmetic")
    env.reset(seed=0)
    good = env.reference_rectangles()[0]
    other = good + np.array([14, -9, 0.4, 0, 0], np.float32)
    executed = []
    execute = PyramidGraspEnv.execute_rectangle

    def counting(self, rectangle):
        executed.append(np.asarray(rectangle).copy())
        return execute(self, rectangle)

    monkeypatch.setattr(PyramidGraspEnv, "execute_rectangle", counting)
    agents = {"a": Fixed(good), "b": Fixed(other), "a again": Fixed(good)}
    runs, _, _ = single_object.run_scene(env, agents, "cosmetic", 0, True, None, False)
    assert len(executed) == 2  # "a again" answered what "a" executed
    outcome = [{k: r[k] for k in ("success", "lift_height", "failure")} for r in runs]
    assert outcome[0] == outcome[2] and outcome[0]["success"]
    # Sharing is exact: the grasp run again after another one's gives the same outcome.
    again = execute(env, good)
    assert {"success": again["success"], "lift_height": again["lift_height"],
            "failure": again["failure"]} == outcome[0]
    env.close()


# -- Hardening: runs are neither mixed nor lost, bad options fail before the work -------------

NOTHING = "tests.benchmarks.nothing_agent:NothingAgent"
CHEAP = ["--no-execute", "--objects", "cosmetic"]


def _results(out):
    return json.loads((out / "results.json").read_text())


def _one_line_error(capsys, *fragments):
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for fragment in fragments:
        assert fragment in err, err


@pytest.mark.slow
def test_a_resume_with_other_agents_or_seeds_reports_only_those(tmp_path):
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--agents", "global", "--seeds", "2",
                                "--out", str(out)]) == 0
    # Global over two seeds is on file; this command asks for one seed of global and random.
    assert compare_search.main([*CHEAP, "--agents", "global", "random:seed=1", "--seeds", "1",
                                "--out", str(out)]) == 0
    results = _results(out)
    assert len(results["runs"]) == 3  # the file keeps every run
    summary = results["summary"]
    assert set(summary) == {"global", "random:seed=1"}
    assert summary["global"]["cosmetic"]["n"] == summary["random:seed=1"]["cosmetic"]["n"] == 1
    report = (out / "report.md").read_text()
    assert "random:seed=1 vs global" in report and "the 1 of these 1 scenes" in report
    # A later command without global: global leaves the summary and the report.
    assert compare_search.main([*CHEAP, "--agents", "random:seed=1", "--seeds", "1",
                                "--out", str(out)]) == 0
    results = _results(out)
    assert len(results["runs"]) == 3 and set(results["summary"]) == {"random:seed=1"}
    assert results["config"]["agents"] == ["random:seed=1"]
    report = (out / "report.md").read_text()
    assert "no `global` agent" in report and "| global" not in report


@pytest.mark.slow
def test_a_second_run_on_the_same_out_fails_at_once_and_loses_nothing(tmp_path, capsys):
    from grasp_env.util.files import exclusive_lock

    out = tmp_path / "out"
    argv = [*CHEAP, "--agents", "random:seed=1", "--out", str(out)]
    assert compare_search.main([*argv, "--seeds", "1"]) == 0
    before = (out / "results.json").read_bytes()
    capsys.readouterr()
    with exclusive_lock(out / ".lock"):  # as a first run holds it while it works
        assert compare_search.main([*argv, "--seeds", "2"]) == 2
        _one_line_error(capsys, str(out), "in use")
        assert (out / "results.json").read_bytes() == before
    # The lock file stays, as a killed run leaves it, and blocks nothing once released.
    assert (out / ".lock").exists()
    assert compare_search.main([*argv, "--seeds", "2"]) == 0
    assert len(_results(out)["runs"]) == 2


@pytest.mark.parametrize("where", ["file", "under_file"])
def test_a_bad_out_is_one_line_before_any_work(tmp_path, capsys, where):
    blocker = tmp_path / "results.txt"
    blocker.write_text("not a folder")
    out = blocker if where == "file" else blocker / "sub" / "dir"
    with pytest.raises(SystemExit) as exit_info:
        compare_search.main([*CHEAP, "--agents", "random", "--out", str(out)])
    assert exit_info.value.code == 2
    _one_line_error(capsys, "--out", str(blocker))
    assert blocker.read_text() == "not a folder"


@pytest.mark.parametrize("agents", [["global", "global"],
                                    ["pyramid:layers=2,window=3", "pyramid:window=3,layers=2"]])
def test_the_same_agent_twice_is_refused(tmp_path, capsys, agents):
    with pytest.raises(SystemExit) as exit_info:
        compare_search.main([*CHEAP, "--agents", *agents, "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2
    _one_line_error(capsys, "twice", agents[0])
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, message", [
    (["--agents", "pyramid-99"], "layers"),
    (["--agents", "pyramid:no_such_option=1"], "no_such_option"),
])
def test_agents_that_cannot_be_built_are_one_line_before_any_scene(tmp_path, capsys, argv,
                                                                     message):
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--out", str(out), *argv]) == 2
    _one_line_error(capsys, message)
    assert not out.exists()


def test_a_search_that_finds_nothing_is_a_failed_lift_not_executed(tmp_path, monkeypatch):
    from grasp_env.env import PyramidGraspEnv

    executed = []
    execute = PyramidGraspEnv.execute_rectangle

    def recording(self, rectangle):
        executed.append(np.asarray(rectangle))
        return execute(self, rectangle)

    monkeypatch.setattr(PyramidGraspEnv, "execute_rectangle", recording)
    out = tmp_path / "out"
    assert compare_search.main(["--objects", "cosmetic", "--seeds", "1", "--agents", NOTHING,
                                PLUGIN, "--out", str(out)]) == 0
    runs = {r["agent"]: r for r in _results(out)["runs"]}
    nothing = runs[NOTHING]
    assert nothing["failure"] == "nothing_found" and nothing["success"] is False
    assert nothing["lift_height"] is None and nothing["evaluations"] == 3
    assert nothing["rectangle"] is None and nothing["score"] is None
    assert len(executed) == 1 and np.isfinite(executed[0]).all()  # the other agent's only
    assert runs[PLUGIN]["success"] is not None
    assert _results(out)["summary"][NOTHING]["cosmetic"]["success_rate"] == 0.0
    lifts = (out / "report.md").read_text().split("## Lift success")[1]
    assert "| cosmetic | 0% [0%, 79%] |" in lifts  # Wilson interval of 0 in 1


@pytest.mark.slow
def test_videos_of_a_mesh_path_object_stay_under_out(tmp_path):
    import trimesh

    meshes = tmp_path / "x"
    meshes.mkdir()
    mesh = meshes / "cup.obj"
    trimesh.creation.box((0.05, 0.07, 0.04)).export(mesh)
    out = tmp_path / "out"
    assert compare_search.main(["--objects", str(mesh), "--seeds", "1", "--agents", PLUGIN,
                                "--depth-noise", "none", "--video", "--out", str(out)]) == 0
    assert [p.name for p in meshes.iterdir()] == ["cup.obj"]
    videos = list((out / "videos").iterdir())
    assert len(videos) == 1 and videos[0].stat().st_size > 0
    import imageio_ffmpeg  # the video extra: H.264, which browsers play (mp4v they do not)

    reader = imageio_ffmpeg.read_frames(str(videos[0]))
    meta = next(reader)
    assert meta["codec"] == "h264" and sum(1 for _ in reader) > 2  # the grasp's motion
    path = single_object.video_path(out, "/tmp/x/cup.obj", "pyramid:evaluator=/a/b.pt", 3)
    assert path.parent == out / "videos" and "/" not in path.name
    assert single_object.video_path(out, "ycb:003_cracker_box", "global", 0).name == (
        "ycb_003_cracker_box__global__0.mp4")


@pytest.mark.slow
def test_the_clutter_comparison_plays_rounds_and_resumes(tmp_path, capsys):
    out = tmp_path / "pile"
    argv = ["--scene", "packed", "--quick", "--n-objects", "2", "--out", str(out)]
    assert compare_search.main(argv) == 0
    payload = results.load(out / "results.json")  # the one schema, clutter too
    assert payload["config"]["scene"] == "packed" and payload["config"]["n_objects"] == 2
    rounds = payload["runs"]
    assert {r["agent"] for r in rounds} == {"global", "pyramid-3"}
    for r in rounds:
        assert "object" not in r and r["scene"] == "packed"
        assert r["n_objects"] == 2 and len(r["objects"]) == 2
        assert r["ended"] in ("cleared", "truncated", "nothing_found")
        assert r["successes"] == sum(a["success"] for a in r["attempts"])
        assert 0 < len(r["attempts"]) <= 4  # n_objects + 2
        assert r["declutter_rate"] == r["successes"] / 2
    # Every agent starts from the same scene.
    assert rounds[0]["objects"] == rounds[1]["objects"]
    summary = payload["summary"]["pyramid-3"]["packed"]
    low, high = summary["declutter_ci"]
    assert 0 <= low <= summary["declutter_rate"] <= high <= 1
    played = [r for r in rounds if r["agent"] == "pyramid-3"]
    failed = sum(a["executed"] and not a["success"] for r in played for a in r["attempts"])
    assert sum(summary["failures"].values()) <= failed  # the rare other reasons aside
    report = (out / "report.md").read_text()
    assert "failed attempts: collision/missed/slipped" in report
    assert "| pyramid-3 |" in report and (out / "clutter_packed.png").is_file()
    capsys.readouterr()
    assert compare_search.main(argv) == 0  # resumes: nothing new to play
    assert json.loads((out / "results.json").read_text())["runs"] == rounds
    # The same --out with another scene kind or size is refused.
    assert compare_search.main(["--scene", "pile", "--quick", "--n-objects", "2", "--out",
                                str(out)]) == 2
    assert "--scene 'packed'" in capsys.readouterr().err


def test_clutter_requests_that_cannot_be_met_are_refused(tmp_path, capsys):
    assert compare_search.main(["--scene", "pile", "--n-objects", "80", "--quick", "--out",
                                str(tmp_path / "x")]) == 2
    assert "do not fit" in capsys.readouterr().err and not (tmp_path / "x").exists()
