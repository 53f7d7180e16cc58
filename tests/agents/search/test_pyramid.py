import numpy as np
import pytest

from agents.search import GlobalSearch, PyramidSearch, build_pyramid, crop_layer, gamma

from .synthetic import BumpEvaluator, observation

# The landscapes below were laid out for these sizes; pinned, so defaults may change.
SIZES = ((50, 30), (70, 30), (90, 30))
# The analytic evaluators below test the search itself: the finger-clearance check (tested in
# test_clearance.py) is off, so that every grid candidate is scored.
GRID = {"sizes": SIZES, "clearance": False}

AREA = (200, 150, 360, 270)  # 161 x 121 px: 41 x 31 centres at k = 4


@pytest.mark.parametrize("layers", [2, 3])
@pytest.mark.parametrize(
    "ix, iy, degrees, width", [(17, 9, 45, 70), (3, 28, 150, 90), (40, 0, 0, 50)]
)
def test_finds_the_global_maximum_on_a_smooth_landscape(layers, ix, iy, degrees, width):
    target = [200 + 4 * ix, 150 + 4 * iy, np.deg2rad(degrees), width, 30]
    obs = observation()
    pyramid = PyramidSearch(
        **GRID, layers=layers, evaluator=BumpEvaluator(target), area=AREA
    ).search(obs)
    exhaustive = GlobalSearch(**GRID, evaluator=BumpEvaluator(target), area=AREA).search(obs)
    np.testing.assert_allclose(exhaustive.rectangle, pyramid.rectangle, atol=1e-5)
    assert pyramid.score == pytest.approx(exhaustive.score)


def test_evaluations_equal_what_the_grids_imply():
    target = [200 + 4 * 17, 150 + 4 * 9, np.deg2rad(45), 70, 30]
    bump = BumpEvaluator(target)
    result = PyramidSearch(**GRID, layers=3, evaluator=bump, area=AREA).search(observation())
    # Top layer: centre step 4 px of layer 2 = 16 px over 161 x 121 px (41 x 31
    # fine centres); each coarse centre covers +-2 fine ones, so 40 / 4 = 10 columns
    # and ceil(30 / 4) = 8 rows cover them; 12 angles, 3 sizes.
    top = 10 * 8 * 12 * 3
    refine = 3 * 3 * 3 * 1  # +-1 step in x and y, +-1 angle, the best size
    assert [t.candidates for t in result.trace] == [top, refine, refine]
    assert result.evaluations == top + 2 * refine
    assert [t.name for t in result.trace] == ["layer2", "layer1", "layer0"]
    assert [level for level, _ in bump.calls] == [2, 1, 0]  # one batched call per layer


def test_rectangles_arrive_in_each_layers_pixels():
    target = [268, 186, 0.0, 70, 30]
    bump = BumpEvaluator(target)
    PyramidSearch(**GRID, layers=3, evaluator=bump, area=AREA).search(observation())
    for level, rects in bump.calls:
        widths = np.unique(rects[:, 3])
        assert set(widths) <= {w / 2**level for w in (50, 70, 90)}


def test_options_change_the_refinement_windows():
    target = [268, 186, 0.0, 70, 30]
    bump = BumpEvaluator(target)
    result = PyramidSearch(
        **GRID,
        layers=2,
        window=2,
        angle_window=None,
        size_window=None,
        top_m=1,
        evaluator=bump,
        area=AREA,
    ).search(observation())
    assert result.trace[1].candidates == 5 * 5 * 12 * 3
    many = PyramidSearch(
        **GRID,
        layers=2,
        window=0,
        angle_window=0,
        size_window=0,
        top_m=4,
        evaluator=BumpEvaluator(target),
        area=AREA,
    ).search(observation())
    assert many.trace[1].candidates == 4


def test_gamma_maps_a_layer_onto_the_next():
    obs = observation()
    base = crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (100, 80, 420, 330))
    fine, coarse = build_pyramid(base, 2)
    rect = np.array([20.0, 31.0, 0.4, 17.5, 7.5])
    np.testing.assert_allclose(gamma(rect), fine.from_image(coarse.to_image(rect)))


def test_one_layer_is_global_search():
    target = [200 + 4 * 17, 150 + 4 * 9, np.deg2rad(45), 70, 30]
    result = PyramidSearch(**GRID, layers=1, evaluator=BumpEvaluator(target), area=AREA).search(
        observation()
    )
    assert result.evaluations == 41 * 31 * 12 * 3
    np.testing.assert_allclose(result.rectangle, target, atol=1e-5)


def test_pyramid_evaluates_far_fewer_candidates_than_global():
    target = [268, 186, 0.0, 70, 30]
    obs = observation()
    pyramid = PyramidSearch(**GRID, layers=3, evaluator=BumpEvaluator(target),
                            area=AREA).search(obs)
    exhaustive = GlobalSearch(**GRID, evaluator=BumpEvaluator(target), area=AREA).search(obs)
    assert exhaustive.evaluations >= 10 * pyramid.evaluations


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"layers": 0}, "layers"),
        ({"layers": -2}, "layers"),
        ({"layers": 2.5}, "layers"),
        ({"alpha": 0}, "alpha"),
        ({"window": -1}, "window"),
        ({"angle_window": -1}, "angle"),
        ({"top_m": 0}, "top_m"),
        ({"layers": 4, "area": (0, 0, 20, 20)}, "larger than"),
    ],
)
def test_bad_configuration_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PyramidSearch(**GRID, evaluator=BumpEvaluator([0, 0, 0, 50, 30]), **kwargs)
