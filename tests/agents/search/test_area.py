import numpy as np
import pytest

from agents.search.area import AreaConfig, SearchArea, find_search_area, fit_plane_ransac

from .synthetic import KINECT, observation, table_depth

BOX = (260, 200, 330, 250)


def test_area_is_box_plus_margin_on_noisy_tilted_table():
    obs = observation(box=BOX)
    config = AreaConfig(margin=8)
    area = find_search_area(obs["depth"], obs["intrinsics"], config)
    assert area.found
    x0, y0, x1, y1 = BOX
    # The box's edges plus the margin, within 2 px (opening and noise at the rim).
    assert abs(area.x0 - (x0 - 8)) <= 2 and abs(area.x1 - (x1 + 8)) <= 2
    assert abs(area.y0 - (y0 - 8)) <= 2 and abs(area.y1 - (y1 + 8)) <= 2
    inside = area.mask[y0 + 3 : y1 - 2, x0 + 3 : x1 - 2]
    assert inside.mean() > 0.95
    assert area.mask.sum() < 1.1 * (x1 - x0 + 1) * (y1 - y0 + 1)


def test_plane_fit_recovers_the_table():
    depth = table_depth(distance=0.8, tilt=(0.02, -0.01))
    v, u = np.mgrid[0:480:8, 0:640:8]
    z = depth[v, u].ravel().astype(np.float64)
    points = np.stack([(u.ravel() - 319.5) / 525 * z, (v.ravel() - 239.5) / 525 * z, z], 1)
    plane = fit_plane_ransac(points, 0.002, 32, np.random.default_rng(0))
    # z = 0.8 + 0.02 x - 0.01 y  <=>  0.02 x - 0.01 y - z + 0.8 = 0, normalised, d > 0.
    expected = np.array([0.02, -0.01, -1.0, 0.8])
    expected /= np.linalg.norm(expected[:3])
    np.testing.assert_allclose(plane, expected, atol=1e-6)


def test_same_depth_gives_same_area():
    obs = observation(box=BOX, seed=3)
    a = find_search_area(obs["depth"], obs["intrinsics"])
    b = find_search_area(obs["depth"], obs["intrinsics"])
    assert a.bounds == b.bounds and np.array_equal(a.mask, b.mask)


def test_empty_table_falls_back_to_the_valid_image():
    obs = observation(box=(0, 0, 0, 0), box_height=0.0, seed=1)
    depth = obs["depth"]
    depth[:, :40] = 0.0  # no readings on the left
    area = find_search_area(depth, obs["intrinsics"])
    assert not area.found
    assert area.bounds == (40, 0, 639, 479)


def test_no_depth_at_all_gives_the_whole_image():
    area = find_search_area(np.zeros((480, 640), np.float32), KINECT)
    assert not area.found and area.bounds == (0, 0, 639, 479)


def test_isolated_specks_are_not_objects():
    obs = observation(box=(0, 0, 0, 0), box_height=0.0, seed=2)
    obs["depth"][100, 100] -= 0.05
    obs["depth"][300:302, 500:502] -= 0.05
    area = find_search_area(obs["depth"], obs["intrinsics"])
    assert not area.found


def test_grown_to_keeps_area_centred_and_inside_image():
    area = SearchArea(630, 10, 635, 12)
    grown = area.grown_to(16, (480, 640))
    assert grown.width == 16 and grown.height == 16
    assert grown.x1 == 639 and grown.y0 >= 0


@pytest.mark.parametrize(
    "kwargs",
    [{"min_height": 0.0}, {"min_height": 0.4, "max_height": 0.3}, {"iterations": 0},
     {"stride": 0}, {"margin": -1}, {"inlier_distance": 0.0}],
)
def test_bad_area_config_raises(kwargs):
    with pytest.raises(ValueError):
        AreaConfig(**kwargs)


def test_bad_depth_shape_raises():
    with pytest.raises(ValueError, match="depth"):
        find_search_area(np.zeros(10), KINECT)


def test_raised_pixels_match_the_height_map():
    """The compiled pass marks exactly the valid pixels the height map puts in the band."""
    from agents.search.area import _raised_pixels, plane_terms

    rng = np.random.default_rng(3)
    depth = rng.uniform(0.6, 0.9, (60, 80)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = 0.0
    depth[rng.random(depth.shape) < 0.02] = np.nan  # also missing
    depth[0, :3] = [np.inf, -np.inf, -0.5]
    valid = np.isfinite(depth) & (depth > 0)
    intrinsics = np.array([[525.0, 0, 40], [0, 525.0, 30], [0, 0, 1]])
    plane = np.array([0.05, -0.6, -0.8, 0.64])
    plane[:3] /= np.linalg.norm(plane[:3])
    terms = plane_terms(intrinsics, plane, *depth.shape)
    with np.errstate(invalid="ignore"):
        height = (terms[0][None, :] + terms[1][:, None]) * depth + np.float32(plane[3])
    low, high = (np.float32(np.nanquantile(height[valid], q)) for q in (0.3, 0.7))
    raised, any_row, any_col = _raised_pixels(depth, *terms, np.float32(plane[3]), low, high)
    expected = valid & (height > low) & (height < high)
    assert 0 < expected.sum() < expected.size
    np.testing.assert_array_equal(raised.astype(bool), expected)
    np.testing.assert_array_equal(any_row, expected.any(axis=1))
    np.testing.assert_array_equal(any_col, expected.any(axis=0))
