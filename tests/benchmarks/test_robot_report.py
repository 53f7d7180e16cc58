"""benchmarks.robot_report: the gantry and the Panda on the same scenes, end to end (a
--quick slice); the failure counts and McNemar pairs from the records; bad options first."""

import json
from collections import Counter

import pytest

from benchmarks import robot_report
from benchmarks.results import load


@pytest.fixture(scope="module")
def robot_report_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("robots")
    argv = ["--quick", "--unseen-seeds", "0", "--paper-agents", "pyramid-3",
            "--pile-agents", "pyramid-3", "--speed-repeats", "1", "--out", str(out)]
    assert robot_report.main(argv) == 0
    return out


@pytest.mark.slow
def test_both_robots_ran_the_same_scenes_and_the_report_puts_them_side_by_side(robot_report_out):
    paper = {robot: load(robot_report_out / robot / "paper" / "results.json") for robot in
             ("gantry", "panda")}
    assert {p["config"]["robot"] for p in paper.values()} == {"gantry", "panda"}
    keys = [sorted((r["object"], r["seed"]) for r in p["runs"]) for p in paper.values()]
    assert keys[0] == keys[1] and len(keys[0]) == 2  # --quick: two objects, one seed
    text = (robot_report_out / "report.md").read_text()
    assert "| part | agent | gantry success | panda success | panda - gantry |" in text
    assert "A --quick smoke slice" in text and "## Failures by reason" in text
    # What the arm adds, and what a hand-aware search never answers, counted even at zero.
    assert "| `unreachable` | `too_wide` |" in text and "| `arm_collision` |" in text
    assert "## Clutter rounds" in text and "| pile | pyramid-3 | panda | 1 |" in text
    assert "| reset (settle + RGB-D) |" in text and "panda / gantry" in text
    assert (robot_report_out / "robots.png").stat().st_size > 10_000


@pytest.mark.slow
def test_failures_and_pairs_are_counted_from_the_records(robot_report_out):
    board = json.loads((robot_report_out / "robots.json").read_text())
    for part, robot_folder in (("paper", "paper"), ("pile", "pile")):
        entry = board["parts"][part]
        for robot in ("gantry", "panda"):
            runs = load(robot_report_out / robot / robot_folder / "results.json")["runs"]
            attempts = [a for r in runs for a in r.get("attempts", [r])]
            expected = Counter(a["failure"] for a in attempts if a["failure"] is not None)
            assert entry["failures"][robot]["pyramid-3"] == dict(expected)
        test = entry["versus"]["panda"]["pyramid-3"]
        assert test["pairs"] == (2 if part == "paper" else 1)
        assert 0 <= test["p_value"] <= 1


@pytest.mark.parametrize("argv, message", [
    (["--robots", "panda", "panda"], "names a robot twice"),
    (["--robots", "scara"], "--robot must be one of"),
    (["--paper-seeds", "-1"], "--paper-seeds must be >= 0"),
    (["--paper-seeds", "0", "--unseen-seeds", "0", "--pile-rounds", "0"], "nothing to report"),
])
def test_bad_options_are_refused_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stopped:
        robot_report.main([*argv, "--out", str(out), "--doc", str(tmp_path / "doc")])
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "doc").exists()
