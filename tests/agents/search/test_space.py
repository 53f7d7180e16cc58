import numpy as np
import pytest

from agents.search.area import SearchArea
from agents.search.space import Grid, SearchSpace

from .synthetic import grid_rectangles


def test_full_grid_matches_independent_enumeration():
    space = SearchSpace(step=5, alpha=30.0, sizes=((50, 30), (80, 20)))
    area = SearchArea(100, 50, 162, 91)
    grid = Grid(space, area)
    got = grid.rectangles(grid.full())
    expected = grid_rectangles(area.bounds, 5, 30.0, ((50, 30), (80, 20)))
    assert len(got) == len(expected) == 13 * 9 * 6 * 2
    np.testing.assert_allclose(np.unique(got, axis=0), np.unique(expected, axis=0))


def test_angles_cover_half_turn_wrapped():
    angles = SearchSpace(alpha=15.0).angles
    assert len(angles) == 12
    assert np.all(angles >= -np.pi / 2) and np.all(angles < np.pi / 2)
    np.testing.assert_allclose(np.sort(angles), np.deg2rad(np.arange(-90, 90, 15)))


@pytest.mark.parametrize("width, stride", [(101, 4), (49, 4), (61, 2), (16, 4), (161, 8)])
def test_strided_grids_are_nested_and_cover_the_fine_grid(width, stride):
    grid = Grid(SearchSpace(step=4), SearchArea(0, 0, max(width - 1, 15), 60),
                coarsest_stride=1)
    coarse = grid.full(stride=stride)
    fine = grid.full(stride=1)
    assert set(map(tuple, coarse)) <= set(map(tuple, fine))
    xs = np.unique(coarse[:, 0])
    assert np.all(np.diff(xs) == stride)
    # Every fine column lies within stride / 2 of a coarse one, with as few as that takes.
    gaps = np.abs(np.arange(grid.nx)[:, None] - xs[None, :]).min(axis=1)
    assert gaps.max() <= stride / 2
    assert len(xs) == max(1, int(np.ceil((grid.nx - 1) / stride)))


def test_window_wraps_angles_and_clips_to_area():
    grid = Grid(SearchSpace(step=4), SearchArea(0, 0, 40, 40))
    idx = grid.window(np.array([[0, 5, 0, 1]]), stride=2, radius=1, angle_window=1,
                      size_window=0)
    assert set(np.unique(idx[:, 0])) == {0, 2}  # -2 is outside the area
    assert set(np.unique(idx[:, 1])) == {3, 5, 7}
    assert set(np.unique(idx[:, 2])) == {11, 0, 1}
    assert set(np.unique(idx[:, 3])) == {1}
    every = grid.window(np.array([[4, 4, 3, 1]]), 1, 0, None, None)
    assert len(every) == 12 * 3


@pytest.mark.parametrize(
    "kwargs",
    [{"step": 0}, {"step": 2.5}, {"alpha": 0.0}, {"alpha": -15.0}, {"alpha": float("nan")},
     {"sizes": ()}, {"sizes": ((50, -1),)}, {"alpha": 1e-6}, {"alpha": 200.0},
     {"alpha": None}, {"step": None}, {"sizes": None}, {"sizes": ((50, 30),) * 65}],
)
def test_bad_space_raises(kwargs):
    with pytest.raises(ValueError):
        SearchSpace(**kwargs)


def test_step_larger_than_area_raises():
    with pytest.raises(ValueError, match="larger than"):
        Grid(SearchSpace(step=8), SearchArea(0, 0, 40, 5))
    with pytest.raises(ValueError, match="larger than"):
        Grid(SearchSpace(step=4), SearchArea(0, 0, 40, 40), coarsest_stride=16)
