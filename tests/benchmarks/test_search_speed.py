"""benchmarks.search_speed: one small real run, and the goal verdicts it prints."""

import pytest

from benchmarks import search_speed


@pytest.mark.slow
def test_small_run_prints_rows_ratios_and_goals(capsys):
    rows = search_speed.main(["--objects", "cosmetic", "--agents", "global", "pyramid-3",
                              "--seeds", "3..4", "--repeats", "2"])  # one seed, seed 3
    out = capsys.readouterr().out
    assert set(rows) == {("cosmetic", "global"), ("cosmetic", "pyramid-3")}
    pyramid, base = rows["cosmetic", "pyramid-3"], rows["cosmetic", "global"]
    assert 0 < pyramid["evaluations"] < base["evaluations"]
    for r in (pyramid, base):
        # The network is part of scoring, scoring part of the search.
        assert 0 < r["evaluator_share"] < r["scoring_share"] <= 1
        # One seed: the fastest of two runs is at most their median.
        assert 0 < r["seconds"] <= r["seconds_all_runs"]
        # The CPU seconds of the process's threads while it searched: the search's work.
        assert r["cpu_seconds"] > 0
    assert pyramid["cpu_seconds"] < base["cpu_seconds"]
    assert "median x less CPU" in out
    assert "| cosmetic | pyramid-3 |" in out and "Goals for pyramid-3" in out
    assert out.count("MET") == 4  # every goal gets a verdict


def test_goal_verdicts(capsys):
    search_speed.print_goals(fast=11.0, fewer=12.0, seconds=0.012, share=0.6)
    out = capsys.readouterr().out
    assert "12.0x, MET" in out and "11.0x, MET" in out and "12.0 ms, MET" in out
    assert "60%, MET" in out
    search_speed.print_goals(fast=9.0, fewer=9.0, seconds=0.016, share=0.59)
    out = capsys.readouterr().out
    assert out.count("NOT MET") == 4 and "16.0 ms, NOT MET" in out
    # Without the clearance check the speed-up goal is 12x.
    search_speed.print_goals(fast=11.0, fewer=12.0, seconds=0.01, share=0.7, clearance=False)
    out = capsys.readouterr().out
    assert ">= 12x faster than global search (without the clearance check): 11.0x, NOT MET" in out


@pytest.mark.slow
def test_breakdown_stages_add_up_to_the_search(capsys):
    rows = search_speed.main(["--objects", "cosmetic", "--agents", "global", "pyramid-3",
                              "--seeds", "1", "--repeats", "1", "--breakdown"])
    out = capsys.readouterr().out
    assert "Where the time goes" in out and "| pyramid-3 |" in out
    assert "first search (s)" in out
    for agent in ("global", "pyramid-3"):
        row = rows["cosmetic", agent]
        stages = row["stages"]
        assert set(stages) == set(search_speed.STAGES)
        # Every stage a grid search runs took time; bookkeeping is the rest of the search.
        for stage in ("area fit", "pyramid images", "channel maps", "top view", "candidates",
                      "clearance", "features", "network"):
            assert stages[stage] > 0, stage
        assert sum(stages.values()) == pytest.approx(row["seconds"], rel=1e-6)
        # The hook's network stage (the searching thread waiting for the scoring threads)
        # holds the evaluator clock's time (timed on those threads) and lies inside the
        # scoring clock's.
        network, scoring = (row[share] * row["seconds"] for share in ("evaluator_share",
                                                                        "scoring_share"))
        assert network <= stages["network"] * (1 + 1e-6) <= scoring
        assert row["first_search"] > 0 and row["second_search"] > 0


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0"], "--seeds 0 names no seed"), (["--seeds", "2..x"], "a count N or a range"),
    (["--repeats", "0"], "--repeats must be >= 1")])
def test_bad_counts_are_refused(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        search_speed.main(argv)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err


def test_a_malformed_evaluator_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        search_speed.main(["--evaluator", "main=small,first=paper"])
    assert stop.value.code == 2
    assert "--evaluator 'main=small,first=paper': bad part 'first=paper'" in capsys.readouterr().err


@pytest.mark.slow
def test_without_the_clearance_check_every_candidate_is_scored(capsys):
    argv = ["--objects", "cosmetic", "--agents", "global", "--seeds", "1", "--repeats", "1"]
    checked = search_speed.main(argv)["cosmetic", "global"]
    paper = search_speed.main([*argv, "--no-clearance"])["cosmetic", "global"]
    assert "clearance check off" in capsys.readouterr().out
    assert checked["evaluations"] < paper["evaluations"]


@pytest.mark.slow
def test_an_evaluator_of_rectangles_has_its_share_timed():
    """The CNN scores rectangles (crops and network), not features: its calls count too."""
    row = search_speed.run(["cosmetic"], ["pyramid-3"], 1, 1, evaluator="cnn")[
        "cosmetic", "pyramid-3"]
    assert 0 < row["evaluator_share"] <= row["scoring_share"] <= 1


def test_each_agent_is_compared_with_the_global_search_on_its_evaluators():
    agents = ["global", "pyramid-3", "global:evaluator=cnn", "pyramid-3:evaluator=cnn",
              "cascade:evaluator=small"]
    assert search_speed.baseline("pyramid-3", agents) == "global"
    assert search_speed.baseline("pyramid-3:evaluator=cnn", agents) == "global:evaluator=cnn"
    assert search_speed.baseline("global:evaluator=cnn", agents) == "global:evaluator=cnn"
    assert search_speed.baseline("cascade:evaluator=small", agents) is None


def test_cnn_goal_verdicts(capsys):
    search_speed.print_cnn_goals("pyramid-3:evaluator=cnn", fast=10.5, seconds=0.03)
    out = capsys.readouterr().out
    assert "Goals for pyramid-3:evaluator=cnn" in out and out.count(", MET") == 2
    search_speed.print_cnn_goals("pyramid-3:evaluator=cnn", fast=9.9, seconds=0.031)
    assert capsys.readouterr().out.count("NOT MET") == 2


@pytest.mark.slow
def test_agents_whose_spec_names_the_cnn_are_timed_against_global_search_on_it(capsys):
    rows = search_speed.main(["--objects", "cosmetic", "--agents", "global:evaluator=cnn",
                              "pyramid-3:evaluator=cnn", "--seeds", "1", "--repeats", "1",
                              "--breakdown"])
    out = capsys.readouterr().out
    assert "Goals for pyramid-3:evaluator=cnn (2 cores, the CNN evaluator)" in out
    assert "Goals for pyramid-3 (2 cores, paper-size" not in out
    for agent in ("global:evaluator=cnn", "pyramid-3:evaluator=cnn"):
        row = rows["cosmetic", agent]
        # The CNN's crops and network are timed: both clocks and both hook stages.
        assert 0 < row["evaluator_share"] <= row["scoring_share"] <= 1
        assert row["stages"]["features"] > 0 and row["stages"]["network"] > 0
    line = next(x for x in out.splitlines() if x.startswith("| cosmetic | pyramid-3:evaluator"))
    assert "nan" not in line  # its ratios are against global:evaluator=cnn
