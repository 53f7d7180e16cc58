import numpy as np
import pytest

from agents.search import RandomAgent

from .synthetic import observation

SIZES = ((50, 30), (70, 30), (90, 30))


def _rectangles(agent, obs, count=20):
    return np.array([agent.act(obs) for _ in range(count)])


def test_same_seed_same_rectangles_other_seed_others():
    obs = observation()
    a = _rectangles(RandomAgent(sizes=SIZES, seed=7), obs)
    b = _rectangles(RandomAgent(sizes=SIZES, seed=7), obs)
    c = _rectangles(RandomAgent(sizes=SIZES, seed=8), obs)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_rectangles_lie_in_the_search_area():
    obs = observation(box=(260, 200, 330, 250))
    rects = _rectangles(RandomAgent(sizes=SIZES, seed=0, area=(100, 120, 180, 160)), obs, 200)
    assert rects[:, 0].min() >= 100 and rects[:, 0].max() <= 180
    assert rects[:, 1].min() >= 120 and rects[:, 1].max() <= 160
    assert rects[:, 2].min() >= -np.pi / 2 and rects[:, 2].max() < np.pi / 2
    assert {tuple(r) for r in rects[:, 3:5]} == {tuple(map(float, s)) for s in SIZES}


def test_auto_area_and_result_fields():
    obs = observation(box=(260, 200, 330, 250))
    result = RandomAgent(sizes=SIZES, seed=np.random.default_rng(1)).search(obs)
    assert 250 <= result.rectangle[0] <= 340 and 190 <= result.rectangle[1] <= 260
    assert result.evaluations == 0 and np.isnan(result.score)


@pytest.mark.parametrize("seed", [-1, 1.5, "0", None])
def test_bad_seed_raises(seed):
    with pytest.raises(ValueError, match="seed"):
        RandomAgent(sizes=SIZES, seed=seed)


def test_reset_gives_each_episode_its_own_reproducible_draws():
    obs = observation()
    agent = RandomAgent(sizes=SIZES, seed=7)
    episodes = {}
    for episode in (0, 1, 0):
        agent.reset(seed=episode)
        episodes.setdefault(episode, []).append(_rectangles(agent, obs, 5))
    np.testing.assert_array_equal(*episodes[0])  # the same episode seed, the same draws
    assert not np.allclose(episodes[0][0], episodes[1][0])
    other = RandomAgent(sizes=SIZES, seed=8)
    other.reset(seed=0)
    assert not np.allclose(_rectangles(other, obs, 5), episodes[0][0])  # mixed with seed=8
    before = agent.rng.bit_generator.state
    agent.reset(seed=None)
    assert agent.rng.bit_generator.state == before


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_bad_episode_seed_raises(seed):
    with pytest.raises(ValueError, match="episode seed"):
        RandomAgent(sizes=SIZES, seed=0).reset(seed=seed)
