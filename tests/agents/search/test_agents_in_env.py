"""Every agent on real PyramidGrasp-v0 observations, through a plain Gymnasium loop."""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers the env)
from agents.evaluators.sae import EVALUATOR_SIZES, GraspEvaluator
from agents.learning.sae_training import StackedSparseAutoencoder
from agents.search import SearchResult, make
from grasp_env.env import FAILURE_REASONS

pytestmark = pytest.mark.slow  # every test here takes seconds: the slow tier (-m slow)


def untrained_evaluator(stage: str, seed: int) -> GraspEvaluator:
    """A real (randomly initialised) evaluator: these tests check plumbing, not skill."""
    import torch

    model = StackedSparseAutoencoder(
        4032, EVALUATOR_SIZES["small"][stage], generator=torch.Generator().manual_seed(seed)
    )
    return GraspEvaluator(model)


@pytest.fixture(scope="module")
def env():
    env = gym.make("PyramidGrasp-v0", object="flashlight")
    yield env
    env.close()


def agent_kwargs(name: str) -> dict:
    if name == "random":
        return {"seed": 0}
    kwargs = {"evaluator": untrained_evaluator("main", 0)}
    if name == "cascade":
        kwargs["coarse_evaluator"] = untrained_evaluator("cascade", 1)
    return kwargs


@pytest.mark.parametrize("name", ["global", "cascade", "pyramid-2", "pyramid-3", "random"])
def test_agent_returns_an_action_the_env_executes(env, name):
    agent = make(name, **agent_kwargs(name))
    obs, _ = env.reset(seed=0)
    result = agent.search(obs)
    assert isinstance(result, SearchResult)
    assert result.rectangle.shape == (5,) and result.rectangle.dtype == np.float32
    assert env.action_space.contains(result.rectangle)
    assert result.seconds > 0
    if name != "random":
        assert result.evaluations == sum(t.candidates for t in result.trace) > 0
        assert np.isfinite(result.score)
    _, reward, terminated, truncated, info = env.step(result.rectangle)
    assert terminated and not truncated and reward in (0.0, 1.0)


def test_pyramid_evaluates_far_fewer_candidates_than_global(env):
    obs, _ = env.reset(seed=1)
    evaluator = untrained_evaluator("main", 0)
    full = make("global", evaluator=evaluator).search(obs)
    pyramid = make("pyramid", layers=3, evaluator=evaluator).search(obs)
    assert pyramid.evaluations * 5 < full.evaluations
    assert [t.name for t in pyramid.trace][-1] != [t.name for t in pyramid.trace][0]


@pytest.mark.parametrize(
    "spec, kwargs",
    [("random", {"seed": 3}), ("tests.agents.search.custom_agent:CentreAgent", {})],
)
def test_plain_gymnasium_loop(spec, kwargs):
    env = gym.make("PyramidGrasp-v0", object="cosmetic", depth_noise="none")
    agent = make(spec, **kwargs)
    rewards = []
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        assert terminated and info["failure"] in {None, *FAILURE_REASONS}
        rewards.append(reward)
    env.close()
    if spec.endswith("CentreAgent"):
        assert sum(rewards) >= 1  # the centroid of an upright bottle is a fine grasp


class RecordingEvaluator:
    """An evaluator that keeps every (rectangle in full-image pixels, score) it made."""

    def __init__(self, evaluator):
        self.inner, self.scores = evaluator, {}

    def score_rectangles(self, observation, rectangles):
        scores = self.inner.score_rectangles(observation, rectangles)
        layer = observation["layer"]
        if layer.level == 0:
            for r, s in zip(layer.to_image(rectangles), scores, strict=True):
                self.scores[tuple(np.round(r, 6))] = float(s)
        return scores


def test_a_rectangle_scores_alike_in_the_pyramid_window_and_in_global_search(env):
    # The pyramid's bottom layer scores a crop around its window, global search the whole
    # area: the features (and so the scores) must not depend on the crop.
    evaluator = untrained_evaluator("main", 0)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        full, window = RecordingEvaluator(evaluator), RecordingEvaluator(evaluator)
        make("global", evaluator=full, clearance=False).search(obs)
        make("pyramid-3", evaluator=window, clearance=False).search(obs)
        assert len(window.scores) == 27
        for rectangle, score in window.scores.items():
            assert score == pytest.approx(full.scores[rectangle], abs=1e-3), rectangle
