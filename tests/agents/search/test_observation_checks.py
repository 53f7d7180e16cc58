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


def speckled(depth, fraction, value):
    """``depth`` with a seeded ``fraction`` of its pixels set to ``value``."""
    out = depth.copy()
    out[np.random.default_rng(0).random(depth.shape) < fraction] = value
    return out


def moved(intrinsics, row, col, factor_or_value):
    """A copy with entry (row, col) scaled (diagonal) or replaced (principal point)."""
    out = np.array(intrinsics, dtype=np.float64)
    if row == col:
        out[row, col] *= factor_or_value
    else:
        out[row, col] = factor_or_value
    return out


@pytest.mark.parametrize("agent", AGENTS)
@pytest.mark.parametrize("change, message", [
    (lambda o: with_depth(o, (o["depth"] * 1000).astype(np.uint16)), "millimetres"),
    (lambda o: with_depth(o, o["depth"] * 1000), "millimetres"),
    (lambda o: with_depth(o, -o["depth"]), "negative"),
    (lambda o: {**o, "rgb": o["rgb"] / 255.0}, r"\[0, 1\].*astype\(np.uint8\)"),
    (lambda o: {**o, "intrinsics": np.zeros((3, 3))}, "fx, fy > 0"),
    (lambda o: {k: v for k, v in o.items() if k != "depth"}, "lacks"),
    (lambda o: with_depth(o, speckled(o["depth"], 0.01, 1e6)), "beyond 10 m"),
    (lambda o: with_depth(o, speckled(o["depth"], 0.4, -0.5)), "negative pixel"),
    (lambda o: with_depth(o, speckled(o["depth"], 0.001, -0.5)), "negative pixel"),
    (lambda o: with_depth(o, o["depth"] * 10), "not metres.*decimetres"),
    (lambda o: with_depth(o, o["depth"] / 100), "not metres"),
    (lambda o: {**o, "rgb": o["rgb"][::2, ::2], "depth": o["depth"][::2, ::2]},
     "do not fit the 240 x 320 frame"),
    (lambda o: {**o, "intrinsics": moved(o["intrinsics"], 0, 2, 2000.0)}, "principal point"),
    (lambda o: {**o, "intrinsics": o["intrinsics"].T}, "transposed"),
    (lambda o: {**o, "intrinsics": moved(moved(o["intrinsics"], 0, 0, 1000), 1, 1, 1000)},
     "field of view"),
    (lambda o: {**o, "intrinsics": moved(o["intrinsics"], 1, 1, 3)}, "fx / fy"),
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
        calls = 0

        def score_rectangles(self, observation, rectangles):
            Counting.calls += 1
            return np.zeros(len(rectangles), np.float32)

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
    empty = make("global").search({**env.unwrapped.episode.obs,
                                   "depth": np.zeros((480, 640), np.float32)})
    with pytest.raises(ValueError, match="finite"):
        env.step(empty.rectangle)
    env.close()
