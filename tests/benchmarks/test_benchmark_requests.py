"""Requests that used to give wrong answers with no complaint: options given with no value,
suites named twice, runs by the million, a calibrated threshold an evaluator lacks; and what
a run says before and while it works, and how its report names a plug-in."""

import json
import time

import pytest

from benchmarks import compare_search, leaderboard
from tests.benchmarks.test_compare_search import NOTHING


def _one_line(capsys, *fragments):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err


@pytest.mark.parametrize("main, argv, fragments", [
    (compare_search.main, ["--agents"], ["--agents", "names nothing"]),
    (compare_search.main, ["--objects"], ["--objects", "names nothing"]),
    (leaderboard.main, ["--agents"], ["--agents", "names nothing"]),
    (leaderboard.main, ["--suites", "paper", "paper"], ["--suites", "'paper' twice"]),
])
def test_options_that_name_nothing_or_twice_are_refused(tmp_path, capsys, main, argv,
                                                        fragments):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out", str(out)])
    assert exit_info.value.code == 2
    _one_line(capsys, *fragments)
    assert not out.exists()


def test_a_run_of_a_million_scenes_is_refused_at_once_counting_scenes_and_agents(tmp_path,
                                                                                capsys):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    with pytest.raises(SystemExit):
        compare_search.main(["--objects", "gen:0..100000", "--out", str(out)])
    assert time.perf_counter() - t0 < 30  # no object is built
    _one_line(capsys, "12,000,000 runs", "3,000,000 scenes", "4 agents", "--out")
    # Within the seed cap, yet 30 x 4,000 scenes x 4 agents: the runs are what counts.
    with pytest.raises(SystemExit):
        compare_search.main(["--objects", "gen:0..4000", "--seeds", "30", "--out", str(out)])
    _one_line(capsys, "480,000 runs")
    assert not out.exists()


def test_a_run_says_what_it_will_do_and_shows_objects_loading(tmp_path, capsys, monkeypatch):
    from benchmarks import runner

    monkeypatch.setattr(runner, "LOADING_BAR_DELAY_S", 0.0)  # shown at once, not after 2 s
    out = tmp_path / "out"
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "comb", "--seeds",
                                "1", "--agents", NOTHING, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "2 runs to do (2 scenes; 0 runs already in" in captured.out
    assert "loading objects" in captured.err


def test_a_calibrated_threshold_the_evaluator_lacks_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", "1",
                                "--agents", "pyramid-3:threshold=calibrated", "--evaluator",
                                "small", "--out", str(out)]) == 2
    _one_line(capsys, "calibrated", "pyramid-3:threshold=calibrated")
    assert not out.exists()


def test_reports_name_a_plugin_by_its_name(tmp_path):
    plugin = tmp_path / "my_agents.py"
    plugin.write_text("from tests.benchmarks.nothing_agent import NothingAgent\n\n\n"
                      "class Mine(NothingAgent):\n    name = 'mine'\n")
    spec = f"{plugin}:Mine"
    out = tmp_path / "out"
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", "1",
                                "--agents", "global", spec, "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "| object | global | mine |" in report
    assert f"`mine` is `{spec}`" in report
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert {r["agent"] for r in runs} == {"global", spec}  # results keep the spec


def test_an_unknown_object_is_named_by_its_flag(tmp_path, capsys):
    out = tmp_path / "out"
    assert compare_search.main(["--objects", "no_such_object", "--out", str(out)]) == 2
    _one_line(capsys, "--objects: unknown object 'no_such_object'")


def test_run_lock_files_are_neither_committed_nor_committable():
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    tracked = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True,
                             check=True).stdout.split()
    assert not [f for f in tracked if Path(f).name == ".lock"]
    ignored = subprocess.run(["git", "check-ignore", "--no-index", "-q",
                              "docs/leaderboard/unseen/plain/.lock"], cwd=root)
    assert ignored.returncode == 0
