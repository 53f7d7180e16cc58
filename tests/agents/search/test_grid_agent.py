"""Grid agents' "nothing graspable" threshold: off by default, a number or the calibrated one."""

import warnings

import numpy as np
import pytest

from agents import make
from agents.evaluators.cnn import CNNEvaluator, GraspCNN

from .synthetic import observation

AGENTS = ("global", "cascade", "pyramid-3")


class Constant:
    """An evaluator of rectangles scoring every candidate ``value`` (+ a tiny ramp)."""

    name = "constant"

    def __init__(self, value, threshold=None):
        self.value, self.threshold = value, threshold

    def score_rectangles(self, observation, rectangles):
        return self.value + 1e-3 * np.tanh(rectangles[:, 0] / 100.0).astype(np.float32)


def kwargs(agent, evaluator, **extra):
    out = {"evaluator": evaluator, "clearance": False, **extra}
    if agent == "cascade":
        out["coarse_evaluator"] = evaluator
    return out


@pytest.mark.parametrize("agent", AGENTS)
def test_a_frame_scoring_below_the_threshold_is_nothing_graspable(agent):
    obs = observation()
    low = Constant(-5.0, threshold=-1.0)
    default = make(agent, **kwargs(agent, low)).search(obs)
    assert default.found and default.score < -4  # off by default: the paper's search
    for threshold in (-1.0, "calibrated"):
        result = make(agent, **kwargs(agent, low, threshold=threshold)).search(obs)
        assert not result.found and np.all(np.isnan(result.rectangle))
        assert result.evaluations == default.evaluations and result.score == default.score
    above = make(agent, **kwargs(agent, low, threshold=-6.0)).search(obs)
    assert above.found and np.all(np.isfinite(above.rectangle))


def test_calibrated_needs_an_evaluator_with_a_threshold():
    agent = make("pyramid-3", evaluator=Constant(0.0), threshold="calibrated")
    with pytest.raises(ValueError, match="no calibrated threshold"):
        agent.search(observation())
    cnn = CNNEvaluator(GraspCNN(), summary={"threshold": {"score": 1e6}})
    assert not make("pyramid-3", evaluator=cnn, threshold="calibrated").search(
        observation()).found


@pytest.mark.parametrize("bad", ["high", float("nan"), float("inf"), True, [1.0]])
def test_a_bad_threshold_is_refused_when_the_agent_is_made(bad):
    with pytest.raises(ValueError, match="threshold"):
        make("pyramid-3", evaluator=Constant(0.0), threshold=bad)


class _Stop(Exception):
    pass


class _StopEvaluator:
    """An evaluator that stops the search at its first call."""

    def score_rectangles(self, observation, rectangles):
        raise _Stop(len(rectangles))


_STOP = _StopEvaluator()


@pytest.mark.parametrize("name", ["global", "cascade"])
def test_a_search_of_over_a_million_candidates_warns_before_it_starts(name):


    # 61 x 51 centres (k=1) x 360 angles (alpha=0.5) x 1 size = 1,119,960 candidates.
    kwargs = {"evaluator": _STOP, "coarse_evaluator": _STOP} if name == "cascade" else {
        "evaluator": _STOP}
    agent = make(name, step=1, alpha=0.5, sizes=((50, 30),), area=(200, 150, 260, 200),
                 clearance=False, **kwargs)
    with pytest.warns(UserWarning, match=r"1,119,960 candidates.*alpha=0.5.*takes minutes"):
        with pytest.raises(_Stop):  # the warning came before any scoring
            agent.search(observation())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per agent
        with pytest.raises(_Stop):
            agent.search(observation())


def test_the_default_searches_do_not_warn():


    for name in ("global", "cascade", "pyramid-3"):
        agent = make(name, evaluator=_STOP, **(
            {"coarse_evaluator": _STOP} if name == "cascade" else {}), clearance=False)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(_Stop):
                agent.search(observation())


def test_the_clearance_kernels_warm_once_per_rule_and_process(monkeypatch):
    # A benchmark builds its agents afresh for every scene: the kernels stay compiled.
    from agents.search import grid_agent
    from agents.search.clearance import FingerClearance

    rule = FingerClearance(tolerance=0.00417)  # a rule nothing else warms
    grid_agent._warm_clearance(rule)
    assert rule in grid_agent._WARMED_CLEARANCES

    def refuse(*_):
        raise AssertionError("warmed again")

    monkeypatch.setattr(FingerClearance, "view", refuse)
    grid_agent._warm_clearance(rule)  # nothing to do
    with pytest.raises(AssertionError, match="warmed again"):
        grid_agent._warm_clearance(FingerClearance(tolerance=0.00418))  # another rule is
