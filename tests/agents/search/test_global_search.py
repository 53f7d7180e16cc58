import numpy as np
import pytest

from agents.search import GlobalSearch

from .synthetic import BumpEvaluator, grid_rectangles, observation

AREA = (200, 150, 360, 270)
SIZES = ((50, 30), (70, 30), (90, 30))
# The analytic evaluators below test the search itself: the finger-clearance check (tested in
# test_clearance.py) is off, so that every grid candidate is scored.
GRID = {"sizes": SIZES, "clearance": False}


def test_finds_the_exact_maximum_on_the_grid():
    target = [200 + 4 * 17, 150 + 4 * 9, np.deg2rad(45), 70, 30]
    bump = BumpEvaluator(target)
    result = GlobalSearch(**GRID, evaluator=bump, area=AREA, step=4).search(observation())
    np.testing.assert_allclose(result.rectangle, target, atol=1e-5)
    assert result.rectangle.dtype == np.float32 and result.rectangle.shape == (5,)
    assert result.score == pytest.approx(20.0)


def test_evaluations_equal_the_grid_and_one_evaluator_call():
    bump = BumpEvaluator([250, 200, 0.0, 50, 30])
    result = GlobalSearch(**GRID, evaluator=bump, area=AREA, step=6, alpha=20.0).search(
        observation()
    )
    expected = len(grid_rectangles(AREA, 6, 20.0, SIZES))
    assert expected == len(range(200, 361, 6)) * len(range(150, 271, 6)) * 9 * 3
    assert result.evaluations == expected
    assert len(bump.calls) == 1 and bump.calls[0][0] == 0
    assert [t.name for t in result.trace] == ["global"]
    assert result.trace[0].candidates == expected
    assert result.seconds > 0


def test_auto_area_search_finds_the_object():
    obs = observation(box=(260, 200, 330, 250))
    target = [296, 224, 0.0, 70, 30]
    result = GlobalSearch(**GRID, evaluator=BumpEvaluator(target)).search(obs)
    assert np.hypot(*(result.rectangle[:2] - target[:2])) <= 4


def test_act_returns_the_rectangle():
    agent = GlobalSearch(**GRID, evaluator=BumpEvaluator([250, 200, 0.0, 50, 30]), area=AREA)
    action = agent.act(observation())
    assert action.shape == (5,) and action.dtype == np.float32


def test_bad_observation_raises():
    agent = GlobalSearch(**GRID, evaluator=BumpEvaluator([250, 200, 0.0, 50, 30]), area=AREA)
    with pytest.raises(ValueError, match="lacks"):
        agent.search({"rgb": np.zeros((480, 640, 3), np.uint8)})
    obs = observation()
    obs["depth"] = obs["depth"][:100]
    with pytest.raises(ValueError, match="depth"):
        agent.search(obs)


def test_area_outside_image_raises():
    agent = GlobalSearch(
        **GRID, evaluator=BumpEvaluator([250, 200, 0.0, 50, 30]), area=(600, 0, 700, 50)
    )
    with pytest.raises(ValueError, match="exceeds"):
        agent.search(observation())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"alpha": 0}, "alpha"),
        ({"alpha": -5}, "alpha"),
        ({"step": 0}, "step"),
        ({"step": 200, "area": AREA}, "larger than"),
        ({"area": (5, 5, 1, 1)}, "area"),
    ],
)
def test_bad_configuration_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GlobalSearch(**GRID, evaluator=BumpEvaluator([0, 0, 0, 50, 30]), **kwargs)
