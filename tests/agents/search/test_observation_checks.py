"""Agents on garbage: wrong units are refused by name, an empty frame is 'nothing found'."""

import time

import numpy as np
import pytest

from agents import make
from agents.evaluators import Evaluator
from tests.agents.search.synthetic import observation, table_depth

AGENTS = ("global", "cascade", "pyramid-3", "random")


@pytest.fixture(scope="module")
def obs():
    return observation()


def with_depth(obs, depth):
    return {**obs, "depth": depth}


@pytest.mark.parametrize("agent", AGENTS)
@pytest.mark.parametrize("change, message", [
    (lambda o: with_depth(o, (o["depth"] * 1000).astype(np.uint16)), "millimetres"),
    (lambda o: with_depth(o, o["depth"] * 1000), "millimetres"),
    (lambda o: with_depth(o, -o["depth"]), "negative"),
    (lambda o: {**o, "rgb": o["rgb"] / 255.0}, r"\[0, 1\].*astype\(np.uint8\)"),
    (lambda o: {**o, "intrinsics": np.zeros((3, 3))}, "focal"),
    (lambda o: {k: v for k, v in o.items() if k != "depth"}, "lacks"),
])
def test_wrong_units_are_refused_naming_the_problem(obs, agent, change, message):
    with pytest.raises(ValueError, match=message):
        make(agent).search(change(obs))


@pytest.mark.parametrize("agent", AGENTS)
@pytest.mark.parametrize("depth", [
    lambda o: np.zeros_like(o["depth"]),                       # no reading at all
    lambda o: np.full_like(o["depth"], np.nan),                # nothing finite
    lambda o: table_depth(),                                   # an empty table
])
def test_nothing_above_the_table_is_found_quickly(obs, agent, depth):
    class Counting:
        input_dim = 4032
        calls = 0

        def score(self, features):
            Counting.calls += 1
            return np.zeros(len(features), np.float32)

    assert isinstance(Counting(), Evaluator)
    kwargs = {} if agent == "random" else {"evaluator": Counting()}
    if agent == "cascade":
        kwargs["coarse_evaluator"] = Counting()
    start = time.perf_counter()
    result = make(agent, **kwargs).search(with_depth(obs, depth(obs)))
    assert time.perf_counter() - start < 5  # only a bound against a hang, not a speed goal
    assert result.found is False and result.evaluations == 0 and Counting.calls == 0
    assert np.isnan(result.score) and np.all(np.isnan(result.rectangle))


def test_a_real_frame_is_found(obs):
    result = make("pyramid-3").search(obs)
    assert result.found and np.isfinite(result.score) and result.evaluations > 0


def test_nothing_found_cannot_be_executed():
    from grasp_env.env import PyramidGraspEnv

    env = PyramidGraspEnv(object="comb")
    env.reset(seed=0)
    empty = make("global").search({**env.unwrapped._episode["obs"],
                                   "depth": np.zeros((480, 640), np.float32)})
    with pytest.raises(ValueError, match="finite"):
        env.step(empty.rectangle)
    env.close()
