import numpy as np
import pytest

from agents.search import CascadeSearch

from .synthetic import BumpEvaluator, grid_rectangles, observation

AREA = (200, 150, 300, 230)
SIZES = ((50, 30), (70, 30), (90, 30))
# The analytic evaluators below test the search itself: the finger-clearance check (tested in
# test_clearance.py) is off, so that every grid candidate is scored.
GRID = {"sizes": SIZES, "clearance": False}


def test_main_model_decides_among_the_coarse_top_k():
    # The small model prefers another spot; the main model's best must come from its top K.
    coarse = BumpEvaluator([240, 190, 0.0, 70, 30], centre_sigma=15.0)
    main = BumpEvaluator([252, 182, np.deg2rad(30), 50, 30])
    result = CascadeSearch(
        **GRID, top_k=50, evaluator=main, coarse_evaluator=coarse, area=AREA, step=4
    ).search(observation())

    every = grid_rectangles(AREA, 4, 15.0, SIZES)
    coarse_scores = coarse.full_resolution_score(every)
    top = every[np.argsort(-coarse_scores, kind="stable")[:50]]
    expected = top[np.argmax(main.full_resolution_score(top))]
    np.testing.assert_allclose(result.rectangle, expected, atol=1e-5)
    assert result.evaluations == len(every) + 50
    assert [t.candidates for t in result.trace] == [len(every), 50]
    assert [t.name for t in result.trace] == ["cascade-coarse", "cascade-main"]
    assert len(coarse.calls) == 1 and len(main.calls) == 1


def test_top_k_larger_than_the_grid_rescores_everything():
    main = BumpEvaluator([252, 182, 0.0, 50, 30])
    agent = CascadeSearch(
        **GRID,
        top_k=10**6,
        evaluator=main,
        coarse_evaluator=BumpEvaluator([0, 0, 0, 1, 1]),
        area=AREA,
        step=10,
        alpha=45.0,
    )
    result = agent.search(observation())
    n = len(grid_rectangles(AREA, 10, 45.0, SIZES))
    assert result.evaluations == 2 * n
    np.testing.assert_allclose(result.rectangle, [250, 180, 0.0, 50, 30], atol=1e-5)


@pytest.mark.parametrize("top_k", [0, -3, 2.5, True])
def test_bad_top_k_raises(top_k):
    with pytest.raises(ValueError, match="top_k"):
        CascadeSearch(
            **GRID,
            top_k=top_k,
            evaluator=BumpEvaluator([0, 0, 0, 1, 1]),
            coarse_evaluator=BumpEvaluator([0, 0, 0, 1, 1]),
        )


@pytest.mark.parametrize("top_k", [None, 0, 2.5, "10", True])
def test_bad_top_k_is_a_value_error(top_k):
    with pytest.raises(ValueError, match="top_k"):
        CascadeSearch(top_k=top_k)
