
import numpy as np
import pytest

from agents.search.pyramid_image import build_pyramid, crop_layer, pyr_down_depth

from .synthetic import KINECT, observation


def _blob(shape, u, v, sigma=4.0):
    rows, cols = shape
    y, x = np.mgrid[0:rows, 0:cols]
    return np.exp(-((x - u) ** 2 + (y - v) ** 2) / (2 * sigma**2)).astype(np.float32)


def _centroid(image):
    y, x = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    return (image * x).sum() / image.sum(), (image * y).sum() / image.sum()


@pytest.mark.parametrize("levels", [2, 3])
def test_layer_coordinates_follow_pyrdown_sampling(levels):
    # A blob at layer-0 pixel (u, v) lands at (u, v) / 2^j in layer j.
    u, v = 61.3, 47.8
    blob = _blob((120, 160), u, v)
    layer = crop_layer(np.zeros((120, 160, 3), np.uint8), blob, KINECT, (0, 0, 159, 119))
    top = build_pyramid(layer, levels)[-1]
    cu, cv = _centroid(top.depth)
    factor = 2 ** (levels - 1)
    assert abs(cu - u / factor) < 0.02 and abs(cv - v / factor) < 0.02


def test_layer_intrinsics_project_points_where_the_pixels_are():
    obs = observation()
    base = crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (100, 80, 420, 330))
    point = np.array([0.03, -0.02, 0.78])  # camera frame, metres
    full_pixel = KINECT[:2, :2] @ (point[:2] / point[2]) + KINECT[:2, 2]
    for layer in build_pyramid(base, 3):
        k = layer.intrinsics
        pixel = k[:2, :2] @ (point[:2] / point[2]) + k[:2, 2]
        expected = (full_pixel - np.array(layer.offset)) / 2**layer.level
        np.testing.assert_allclose(pixel, expected, atol=1e-9)


def test_to_image_and_from_image_are_inverse():
    obs = observation()
    base = crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (100, 80, 420, 330))
    layer = build_pyramid(base, 3)[2]
    rects = np.array([[10.0, 12.0, 0.3, 12.5, 7.5], [3.0, 40.0, -1.2, 20.0, 8.0]])
    full = layer.to_image(rects)
    np.testing.assert_allclose(full[0], [10 * 4 + 100, 12 * 4 + 80, 0.3, 50.0, 30.0])
    np.testing.assert_allclose(layer.from_image(full), rects)


def test_depth_holes_do_not_pull_depth_towards_zero():
    rng = np.random.default_rng(0)
    depth = np.full((64, 80), 0.8, np.float32)
    depth[rng.random(depth.shape) < 0.3] = 0.0
    down = pyr_down_depth(depth)
    assert down.shape == (32, 40)
    valid = down > 0
    assert valid.mean() > 0.95
    np.testing.assert_allclose(down[valid], 0.8, rtol=1e-5)


def test_large_hole_stays_a_hole():
    depth = np.full((64, 64), 0.8, np.float32)
    depth[16:48, 16:48] = 0.0
    assert np.all(pyr_down_depth(depth)[12:20, 12:20] == 0.0)


def test_too_many_levels_raise():
    obs = observation()
    base = crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (0, 0, 15, 15))
    with pytest.raises(ValueError, match="pyramid"):
        build_pyramid(base, 5)
    with pytest.raises(ValueError, match="levels"):
        build_pyramid(base, 0)


def test_channels_are_computed_once_per_layer():
    obs = observation()
    layer = crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (100, 80, 420, 330))
    channels = layer.channels
    assert channels.shape == (*layer.depth.shape, 7) and channels.dtype == np.float32
    assert layer.channels is channels
