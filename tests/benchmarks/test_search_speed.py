"""benchmarks/search_speed.py: one small real run, and the goal verdicts it prints."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import search_speed  # noqa: E402


def test_small_run_prints_rows_ratios_and_goals(capsys):
    rows = search_speed.main(["--objects", "cosmetic", "--agents", "global", "pyramid-3",
                              "--seeds", "1"])
    out = capsys.readouterr().out
    assert set(rows) == {("cosmetic", "global"), ("cosmetic", "pyramid-3")}
    pyramid, base = rows["cosmetic", "pyramid-3"], rows["cosmetic", "global"]
    assert 0 < pyramid["evaluations"] < base["evaluations"]
    assert 0 < pyramid["evaluator_share"] <= 1
    assert "| cosmetic | pyramid-3 |" in out and "Goals for pyramid-3" in out
    assert out.count("MET") == 4  # every goal gets a verdict


def test_goal_verdicts(capsys):
    search_speed.print_goals(fast=9.0, fewer=12.0, seconds=0.05, share=0.4)
    out = capsys.readouterr().out
    assert "12.0x, MET" in out and "9.0x, MET" in out and "50 ms, MET" in out
    assert "40%, NOT MET" in out
