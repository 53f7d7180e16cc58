"""agents.perception: channel map, patch geometry, normalisation, input checks."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from agents.perception.channels import channel_map
from agents.perception.patches import extract_patches, normalize_patches, patch_features, warm_up
from agents.perception.sampling import antialias_sigma
from agents.perception.spec import DEPTH_CHANNEL, FEATURE_CHANNELS, FEATURE_DIM, PATCH_SIZE
from grasp_env.geometry.rectangles import closing_direction
from tests.agents.perception.channel_maps import smooth_channels

cv2.setNumThreads(1)

REFERENCE = Path(__file__).parent / "fixtures" / "features_reference.npz"

KINECT = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def rect(cx, cy, angle, width, height):
    return np.array([[cx, cy, angle, width, height]], dtype=np.float64)


def test_api_constants():
    assert FEATURE_CHANNELS == ("Y", "U", "V", "depth", "normal_x", "normal_y", "normal_z")
    assert PATCH_SIZE == 24 and FEATURE_DIM == 4032


@pytest.mark.parametrize("width, height", [(24.0, 24.0), (48.0, 36.0)])
def test_axis_aligned_patch_is_resize_of_blurred_crop(width, height):
    # Centre on the patch grid: (cx + 0.5) * 24 / w and (cy + 0.5) * 24 / h are integers.
    cx, cy = 99.5, 104.5
    channels = smooth_channels(np.random.default_rng(0))
    sigma = antialias_sigma(width, height)
    source = channels if sigma == 0 else cv2.GaussianBlur(
        channels, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    x0, y0 = int(cx - width / 2 + 0.5), int(cy - height / 2 + 0.5)
    crop = source[y0:y0 + int(height), x0:x0 + int(width)]
    # INTER_LINEAR samples crop pixel (i + 0.5) * w / 24 - 0.5: the patch's sampling points.
    expected = cv2.resize(crop, (PATCH_SIZE, PATCH_SIZE), interpolation=cv2.INTER_LINEAR)
    patch = extract_patches(channels, rect(cx, cy, 0.0, width, height))[0]
    np.testing.assert_allclose(patch, expected.transpose(2, 0, 1), atol=1e-4)


def test_antialias_sigma_matches_box_variance():
    assert antialias_sigma(24, 20) == 0.0
    assert antialias_sigma(48, 20) == pytest.approx(np.sqrt(3 / 12))


def test_rot90_of_map_and_rectangle_gives_the_same_patch():
    channels = smooth_channels(np.random.default_rng(1))
    width = channels.shape[1]
    cx, cy = 99.5, 79.5  # on the 48-px rectangle's grid before and after the rotation
    original = extract_patches(channels, rect(cx, cy, 0.0, 48, 48))[0]
    rotated_map = np.ascontiguousarray(np.rot90(channels))  # content turns CCW by 90 degrees
    # (x, y) -> (y, W - 1 - x); the closing angle becomes pi/2, wrapped to -pi/2 (the same
    # rectangle turned by pi), so the patch comes out turned by 180 degrees.
    rotated = extract_patches(rotated_map, rect(cy, width - 1 - cx, np.pi / 2, 48, 48))[0]
    np.testing.assert_allclose(rotated[:, ::-1, ::-1], original, atol=1e-5)


def test_arbitrary_rotation_of_map_and_rectangle_gives_nearly_the_same_patch():
    channels = smooth_channels(np.random.default_rng(2), height=200, width=240, sigma=4.0)
    turn = np.deg2rad(30.0)
    angle = np.deg2rad(20.0)
    centre = np.array([120.0, 100.0])
    # Rotate image edge coordinates (pixel + 0.5) about the image corner, CCW as seen (y down),
    # then shift by a whole number of patch pixels so both patch grids stay aligned.
    rotation = np.array([[np.cos(turn), np.sin(turn)], [-np.sin(turn), np.cos(turn)]])
    d_new = closing_direction(angle + turn)
    n_new = np.array([-d_new[1], d_new[0]])
    shift = np.array([120.0, 100.0]) - rotation @ (centre + 0.5)
    shift = np.rint(shift @ d_new) * d_new + np.rint(shift @ n_new) * n_new
    matrix = np.hstack([rotation, (rotation @ [0.5, 0.5] + shift - 0.5)[:, None]])
    rotated_map = cv2.warpAffine(channels, matrix, (240, 200), flags=cv2.INTER_LINEAR)
    new_centre = rotation @ (centre + 0.5) + shift - 0.5

    original = extract_patches(channels, rect(*centre, angle, 24, 24))[0]
    rotated = extract_patches(rotated_map, rect(*new_centre, angle + turn, 24, 24))[0]
    wrong = extract_patches(rotated_map, rect(*new_centre, angle, 24, 24))[0]
    error = np.abs(rotated - original)[:3].max()
    assert error < 0.05  # double bilinear interpolation of a unit-std field smoothed over 4 px
    assert np.abs(wrong - original)[:3].max() > 10 * error


def test_closing_direction_runs_along_patch_x():
    height, width = 160, 200
    centre = np.array([100.0, 80.0])
    for angle in np.deg2rad([0.0, 30.0, -60.0, 89.0]):
        d = closing_direction(angle)
        n = np.array([-d[1], d[0]])
        yy, xx = np.mgrid[0:height, 0:width]
        offset = np.stack([xx - centre[0], yy - centre[1]], axis=-1)
        line = np.exp(-0.5 * (offset @ n / 3.0) ** 2)  # a smooth band along the closing axis
        channels = np.zeros((height, width, 7), dtype=np.float32)
        channels[..., 0] = line
        channels[..., DEPTH_CHANNEL] = 1.0
        y = extract_patches(channels, rect(*centre, angle, 48, 24))[0, 0]
        row_profile = y.mean(axis=1)
        assert row_profile[11:13].min() > 0.8 and row_profile[:4].max() < 0.05
        assert np.ptp(y[11:13], axis=1).max() < 0.02  # constant along patch x


def test_angle_and_angle_plus_pi_are_one_rectangle():
    channels = smooth_channels(np.random.default_rng(3))
    rects = np.vstack([rect(100, 80, 0.4, 40, 20), rect(100, 80, 0.4 + np.pi, 40, 20)])
    patches = extract_patches(channels, rects)
    np.testing.assert_allclose(patches[0], patches[1], atol=1e-6)


def test_patch_does_not_depend_on_the_rest_of_the_batch():
    rng = np.random.default_rng(4)
    channels = smooth_channels(rng)
    alone = extract_patches(channels, rect(90.3, 70.8, 0.5, 40, 20))[0]
    others = np.column_stack([rng.uniform(0, 200, 50), rng.uniform(0, 160, 50),
                              np.full(50, 0.5), np.full(50, 40.0), np.full(50, 20.0)])
    batch = np.vstack([others[:25], rect(90.3, 70.8, 0.5, 40, 20), others[25:]])
    np.testing.assert_allclose(extract_patches(channels, batch)[25], alone, atol=1e-4)


@pytest.mark.parametrize("fast", [False, True])
def test_a_crop_with_its_origin_gives_the_whole_maps_patches(fast):
    # The grids are anchored to the image through origin, so the crop's rounding of the
    # centres to grid nodes is the whole map's; without origin the patches shift.
    rng = np.random.default_rng(5)
    channels = smooth_channels(rng, 160, 200, sigma=1.5)
    rects = np.column_stack([rng.uniform(80, 120, 40), rng.uniform(60, 100, 40),
                             rng.choice([-1.1, 0.0, 0.4], 40), np.full(40, 48.0),
                             rng.choice([20.0, 30.0], 40)])
    whole = patch_features(channels, rects, fast=fast)
    x0, y0 = 37, 22  # the crop holds every patch and its blur's context
    crop = np.ascontiguousarray(channels[y0:150, x0:190])
    shifted = rects - [x0, y0, 0, 0, 0]
    np.testing.assert_allclose(patch_features(crop, shifted, fast=fast, origin=(x0, y0)),
                               whole, atol=1e-4)
    assert np.abs(patch_features(crop, shifted, fast=fast) - whole).max() > 0.1


@pytest.mark.parametrize("origin", [(1.0,), (np.nan, 0.0), "ab"])
def test_bad_origin_raises(origin):
    with pytest.raises(ValueError, match="origin"):
        patch_features(smooth_channels(np.random.default_rng(0), 40, 40),
                       rect(20, 20, 0.0, 10, 8), origin=origin)


def test_missing_depth_gives_no_nan_and_reads_zero():
    rng = np.random.default_rng(7)
    rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    depth = np.full((120, 160), 0.9)
    depth[40:100, 50:120] = 0.0  # a large hole
    depth[rng.random(depth.shape) < 0.1] = np.nan
    depth[:, :5] = np.inf
    channels = channel_map(rgb, depth, KINECT)
    assert np.all(np.isfinite(channels))
    rects = np.vstack([rect(85, 70, 0.3, 30, 20), rect(30, 20, -1.0, 40, 30),
                       rect(60, 40, 0.0, 40, 20)])
    patches = extract_patches(channels, rects)
    features = patch_features(channels, rects)
    assert np.all(np.isfinite(patches)) and np.all(np.isfinite(features))
    assert np.all(patches[0, DEPTH_CHANNEL:] == 0.0)  # inside the hole: no depth, no normals
    depth_features = features.reshape(-1, 7, PATCH_SIZE, PATCH_SIZE)[:, DEPTH_CHANNEL]
    assert np.all(depth_features[0] == 0.0)
    # Where depth exists it is the true 0.9 m, not dragged towards the missing zeros.
    valid = patches[1, DEPTH_CHANNEL] > 0
    assert valid.mean() > 0.8
    np.testing.assert_allclose(patches[1, DEPTH_CHANNEL][valid], 0.9, rtol=1e-5)


def test_rectangle_partly_or_wholly_outside_the_image():
    channels = smooth_channels(np.random.default_rng(8))
    channels[..., 0] += 5.0  # Y strictly positive inside the image
    rects = np.vstack([rect(0.0, 0.0, 0.0, 48, 48), rect(-500.0, 30.0, 0.7, 40, 20)])
    patches = extract_patches(channels, rects)
    assert np.all(np.isfinite(patches))
    inside, outside = patches[0, :, 12:, 12:], patches[0, :, :11, :11]
    assert np.all(inside[0] > 1.0) and np.all(inside[DEPTH_CHANNEL] > 0.5)
    assert np.all(outside == 0.0)
    assert np.all(patches[1] == 0.0)
    assert np.all(np.isfinite(patch_features(channels, rects)))


@pytest.mark.slow
def test_patch_features_is_normalize_of_extract_for_mixed_groups():
    rng = np.random.default_rng(9)
    channels = smooth_channels(rng)
    n = 300
    rects = np.column_stack([
        rng.uniform(-10, 210, n), rng.uniform(-10, 170, n),
        rng.choice([-0.5, 0.0, 0.5, 1.2], n),
        rng.choice([30.0, 60.0], n), rng.choice([20.0, 30.0], n)])
    expected = normalize_patches(extract_patches(channels, rects))
    features = patch_features(channels, rects)
    assert features.shape == (n, FEATURE_DIM) and features.dtype == np.float32
    np.testing.assert_allclose(features, expected, atol=1e-5)
    sorted_rects = rects[np.lexsort(rects[:, 2:5].T)]  # grouped input takes the in-place path
    np.testing.assert_allclose(patch_features(channels, sorted_rects),
                               normalize_patches(extract_patches(channels, sorted_rects)),
                               atol=1e-5)


def test_patch_features_writes_into_out_buffer():
    channels = smooth_channels(np.random.default_rng(12))
    rects = np.vstack([rect(60, 50, 0.2, 40, 20), rect(120, 90, -0.7, 60, 30)])
    buffer = np.full((2, FEATURE_DIM), np.nan, dtype=np.float32)
    result = patch_features(channels, rects, out=buffer)
    assert result is buffer
    np.testing.assert_allclose(buffer, patch_features(channels, rects), atol=0)
    with pytest.raises(ValueError, match="out"):
        patch_features(channels, rects, out=np.zeros((3, FEATURE_DIM), np.float32))


def test_normalize_patches_scheme():
    rng = np.random.default_rng(10)
    patches = rng.uniform(0.1, 0.9, (5, 7, PATCH_SIZE, PATCH_SIZE)).astype(np.float32)
    patches[:, DEPTH_CHANNEL] = rng.uniform(0.8, 1.0, (5, PATCH_SIZE, PATCH_SIZE))
    patches[0, DEPTH_CHANNEL, :4] = 0.0  # missing rows
    patches[1, 0] = 0.3  # flat intensity
    out = normalize_patches(patches).reshape(5, 7, PATCH_SIZE, PATCH_SIZE)
    y = out[:, 0].reshape(5, -1)
    np.testing.assert_allclose(y.mean(axis=1), 0.0, atol=1e-5)
    np.testing.assert_allclose(y[[0, 2, 3, 4]].std(axis=1), 1.0, rtol=1e-4)
    assert np.abs(out[1, 0]).max() < 1e-5  # the std floor keeps flat patches at 0, not NaN
    np.testing.assert_allclose(out[:, 1:3], (patches[:, 1:3] - 128 / 255) * 4.0, atol=1e-5)
    depth = out[0, DEPTH_CHANNEL]
    assert np.all(depth[:4] == 0.0)
    np.testing.assert_allclose(depth[4:].mean(), 0.0, atol=1e-4)
    raw = patches[0, DEPTH_CHANNEL, 4:]
    np.testing.assert_allclose(depth[4:], (raw - raw.mean()) / 0.02, atol=1e-3)
    np.testing.assert_array_equal(out[:, 4:7], patches[:, 4:7])


def test_empty_batch():
    channels = smooth_channels(np.random.default_rng(11), 40, 50)
    empty = np.zeros((0, 5))
    assert extract_patches(channels, empty).shape == (0, 7, PATCH_SIZE, PATCH_SIZE)
    assert patch_features(channels, empty).shape == (0, FEATURE_DIM)


@pytest.mark.parametrize("channels, rectangles, name", [
    (np.zeros((40, 50, 6), np.float32), rect(10, 10, 0, 20, 10), "channels"),
    (np.zeros((40, 50, 7), np.int32), rect(10, 10, 0, 20, 10), "channels"),
    (np.zeros((40, 50, 7), np.float32), np.zeros((3, 4)), "rectangles"),
    (np.zeros((40, 50, 7), np.float32), np.zeros(5), "rectangles"),
    (np.zeros((40, 50, 7), np.float32), rect(np.nan, 10, 0, 20, 10), "rectangles"),
    (np.zeros((40, 50, 7), np.float32), rect(10, 10, np.inf, 20, 10), "rectangles"),
    (np.zeros((40, 50, 7), np.float32), rect(10, 10, 0, 0, 10), "rectangles"),
])
def test_patch_functions_reject_bad_input(channels, rectangles, name):
    with pytest.raises(ValueError, match=name):
        extract_patches(channels, rectangles)
    with pytest.raises(ValueError, match=name):
        patch_features(channels, rectangles)


def test_normalize_patches_rejects_bad_input():
    with pytest.raises(ValueError, match="patches"):
        normalize_patches(np.zeros((2, 7, 24, 23), np.float32))
    bad = np.zeros((2, 7, 24, 24), np.float32)
    bad[0, 0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="patches"):
        normalize_patches(bad)


def test_outputs_match_the_stored_reference():
    # Generated with the implementation of commit a7e7bbe (before the speed-up), which the
    # stored training features were made with: a 60x80 channel map from random RGB and a
    # depth surface with scattered and large holes, 37 rectangles in groups and singletons,
    # upsampled to strongly shrunk, partly or wholly outside the map.
    reference = np.load(REFERENCE)
    channels, rects = reference["channels"], reference["rectangles"]
    features = patch_features(channels, rects)
    np.testing.assert_allclose(features, reference["features"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(extract_patches(channels, rects[:8]), reference["patches"],
                               rtol=1e-5, atol=1e-6)
    # Order and batch independence: shuffled and split batches give the same rows.
    order = np.random.default_rng(0).permutation(len(rects))
    np.testing.assert_allclose(patch_features(channels, rects[order]), features[order],
                               rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(patch_features(channels, rects[5:9]), features[5:9],
                               rtol=1e-5, atol=1e-5)


def test_fast_path_agrees_with_the_reference_to_float32_rounding():
    reference = np.load(REFERENCE)
    channels, rects = reference["channels"], reference["rectangles"]
    fast = patch_features(channels, rects, fast=True)
    # Coordinates rounded differently (~1e-5 px) scaled by the x20 (Y) and x50 (depth) gains.
    np.testing.assert_allclose(fast, reference["features"], rtol=1e-5, atol=5e-4)


def test_warm_up_leaves_results_unchanged():
    channels = smooth_channels(np.random.default_rng(14))
    rects = np.vstack([rect(60, 50, 0.2, 40, 20), rect(120, 90, -0.7, 60, 30)])
    before = patch_features(channels, rects, fast=True)
    warm_up()
    np.testing.assert_array_equal(patch_features(channels, rects, fast=True), before)
