"""benchmarks.search_speed: one small real run, and the goal verdicts it prints."""


import pytest

from benchmarks import search_speed


def test_small_run_prints_rows_ratios_and_goals(capsys):
    rows = search_speed.main(["--objects", "cosmetic", "--agents", "global", "pyramid-3",
                              "--seeds", "1", "--repeats", "2"])
    out = capsys.readouterr().out
    assert set(rows) == {("cosmetic", "global"), ("cosmetic", "pyramid-3")}
    pyramid, base = rows["cosmetic", "pyramid-3"], rows["cosmetic", "global"]
    assert 0 < pyramid["evaluations"] < base["evaluations"]
    for r in (pyramid, base):
        # The network is part of scoring, scoring part of the search.
        assert 0 < r["evaluator_share"] < r["scoring_share"] <= 1
        # One seed: the fastest of two runs is at most their median.
        assert 0 < r["seconds"] <= r["seconds_all_runs"]
    assert "| cosmetic | pyramid-3 |" in out and "Goals for pyramid-3" in out
    assert out.count("MET") == 4  # every goal gets a verdict


def test_goal_verdicts(capsys):
    search_speed.print_goals(fast=11.0, fewer=12.0, seconds=0.05, share=0.5)
    out = capsys.readouterr().out
    assert "12.0x, MET" in out and "11.0x, MET" in out and "50 ms, MET" in out
    assert "50%, MET" in out
    search_speed.print_goals(fast=9.0, fewer=9.0, seconds=0.06, share=0.4)
    out = capsys.readouterr().out
    assert out.count("NOT MET") == 4 and "60 ms, NOT MET" in out


def test_bad_counts_are_refused(capsys):
    for flag in ("--seeds", "--repeats"):
        with pytest.raises(SystemExit) as stop:
            search_speed.main([flag, "0"])
        assert stop.value.code == 2
        assert f"{flag} must be >= 1" in capsys.readouterr().err


def test_a_malformed_evaluator_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        search_speed.main(["--evaluator", "main=small,first=paper"])
    assert stop.value.code == 2
    assert "--evaluator 'main=small,first=paper': bad part 'first=paper'" in capsys.readouterr().err


def test_without_the_clearance_check_every_candidate_is_scored(capsys):
    argv = ["--objects", "cosmetic", "--agents", "global", "--seeds", "1", "--repeats", "1"]
    checked = search_speed.main(argv)["cosmetic", "global"]
    paper = search_speed.main([*argv, "--no-clearance"])["cosmetic", "global"]
    assert "clearance check off" in capsys.readouterr().out
    assert checked["evaluations"] < paper["evaluations"]
