"""The micro-benchmarks run and print their figures (tiny settings; no timing thresholds)."""

import re

import pytest

from benchmarks import env_speed, evaluator_speed, feature_speed, kinect_speed


def test_kinect_speed(capsys):
    kinect_speed.main(["--repeats", "2"])
    assert re.search(r"best \d+\.\d ms, median \d+\.\d ms", capsys.readouterr().out)


def test_evaluator_speed(capsys):
    evaluator_speed.main(["--candidates", "512", "--threads", "1"])
    out = capsys.readouterr().out
    assert "main" in out and "cascade" in out and "candidates/s" in out


@pytest.mark.parametrize("argv", [["--step", "80", "--angles", "2", "--repeats", "1"],
                                  ["--small", "--angles", "2", "--per-group", "3",
                                   "--repeats", "1"]])
def test_feature_speed(capsys, argv):
    feature_speed.main(argv)
    out = capsys.readouterr().out
    assert ("per group" in out) if "--small" in argv else ("candidates/s" in out)


def test_env_speed(capsys):
    figures = env_speed.main(["--object", "cosmetic", "--repeats", "1", "--clutter-repeats", "0"])
    assert figures["reset_ms"] > 0 and figures["step_ms"] > 0
    assert "| step (grasp execution) |" in capsys.readouterr().out
    assert "pile" not in figures


@pytest.mark.slow
def test_env_speed_in_clutter():
    figures = env_speed.measure_clutter("packed", repeats=1)
    assert figures["reset_ms"] > 0 and figures["attempts"] >= 1 and figures["step_ms"] > 0
