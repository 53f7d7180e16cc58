"""benchmarks.cornell: the rectangle metric's verdict is recorded per run and held against
lifts in the report."""

import json

import numpy as np
import pytest

from benchmarks import compare_search, cornell
from grasp_env.env import PyramidGraspEnv


def run(agent, correct, lifted):
    return {"agent": agent, "rectangle": [1.0] * 5, "cornell_correct": correct,
            "success": lifted}


def test_precision_recall_and_lifts_called_wrong():
    runs = ([run("a", True, True)] * 3 + [run("a", True, False)] + [run("a", False, True)] * 2
            + [run("a", False, False)] * 4 + [run("a", None, None), run("b", True, True)])
    figures = cornell.agreement(runs, "a")
    assert figures["rectangles"] == 10
    assert figures["metric_correct"] == pytest.approx(0.4)
    assert figures["precision"] == pytest.approx(3 / 4)
    assert figures["recall"] == pytest.approx(3 / 5)
    assert figures["lifts_called_wrong"] == pytest.approx(2 / 5)
    assert figures["agreement"] == pytest.approx(7 / 10)
    rounds = [{"agent": "c", "attempts": [run("c", True, False), run("c", None, False)]}]
    assert cornell.agreement(rounds, "c")["rectangles"] == 1  # clutter: executed attempts
    assert cornell.agreement([], "a")["precision"] is None


def test_a_reference_rectangle_is_correct_and_a_far_one_is_not():
    env = PyramidGraspEnv(object="comb", depth_noise="none")
    env.reset(seed=0)
    reference = env.unwrapped.reference_rectangles()[0]
    assert cornell.cornell_correct(env, reference) is True
    far = reference + np.array([200, 150, 0, 0, 0], np.float32)
    assert cornell.cornell_correct(env, far) is False
    assert cornell.cornell_correct(env, None) is None
    env.close()


@pytest.mark.slow
def test_runs_record_the_verdict_and_the_report_holds_the_table(tmp_path, capsys):
    out = tmp_path / "run"
    assert compare_search.main(["--objects", "comb", "--seeds", "2", "--agents", "random:seed=3",
                                "--out", str(out)]) == 0
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert all(isinstance(r["cornell_correct"], bool) for r in runs)
    assert "## The Cornell rectangle metric against lift" in (out / "report.md").read_text()
    # An older file (no verdicts) is judged from its scenes again: the same verdicts.
    payload = json.loads((out / "results.json").read_text())
    again = cornell.backfill([{k: v for k, v in r.items() if k != "cornell_correct"}
                              for r in payload["runs"]], payload["config"]["depth_noise"],
                              payload["config"]["randomize"])
    assert [r["cornell_correct"] for r in again] == [r["cornell_correct"] for r in runs]
    capsys.readouterr()
    assert cornell.main([str(out)]) == 0
    assert "| random:seed=3 | 2 |" in capsys.readouterr().out
