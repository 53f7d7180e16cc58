"""Tests of the Kinect v1 depth-noise model on synthetic, exactly known depth images."""

import dataclasses

import numpy as np
import pytest

from grasp_env.geometry.camera import intrinsics_matrix
from grasp_env.sensors.kinect import KinectNoise, axial_sigma

HEIGHT, WIDTH = 480, 640
FX = 525.0
K = intrinsics_matrix(FX, FX, 319.5, 239.5)
DEFAULT = KinectNoise()
# Every effect off except the range limits; tests switch on the one they study.
NOTHING = KinectNoise(
    lateral_sigma_px=0.0,
    projector_shadows=False,
    disparity_step_px=0.0,
    axial_a=0.0,
    axial_b=0.0,
    dropout_base_prob=0.0,
    grazing_dropouts=False,
)


def only(**effects) -> KinectNoise:
    return dataclasses.replace(NOTHING, **effects)


def plane(z: float, shape=(HEIGHT, WIDTH)) -> np.ndarray:
    return np.full(shape, z, dtype=np.float32)


def quantisation_step(z: float, model: KinectNoise = DEFAULT) -> float:
    """Depth step of one disparity level at depth z: dz = z^2 * step / (f b)."""
    return z * z * model.disparity_step_px / (FX * model.baseline_m)


def test_axial_sigma_is_the_nguyen_formula():
    z = np.array([0.4, 1.0, 2.0])
    expected = 0.0012 + 0.0019 * (z - 0.4) ** 2
    np.testing.assert_allclose(axial_sigma(z), expected)
    np.testing.assert_allclose(DEFAULT.sigma_z(z), expected)
    assert axial_sigma(z).shape == z.shape


@pytest.mark.parametrize("z_true", [1.0, 1.5])
def test_flat_plane_noise_matches_axial_model_without_quantisation(z_true):
    model = dataclasses.replace(DEFAULT, disparity_step_px=0.0)
    noisy = model.apply(plane(z_true), K, np.random.default_rng(0))
    error = noisy[noisy > 0] - z_true
    sigma = float(axial_sigma(z_true))
    assert abs(error.std() / sigma - 1.0) < 0.2
    assert abs(error.mean()) < 0.1 * sigma


@pytest.mark.parametrize("z_true", [1.0, 1.5])
def test_flat_plane_noise_with_quantisation_adds_the_rounding_variance(z_true):
    """Full model: std^2 = sigma_z^2 + q^2 / 12 (Sheppard), q the depth step of 1/8 px."""
    noisy = DEFAULT.apply(plane(z_true), K, np.random.default_rng(1))
    error = noisy[noisy > 0] - z_true
    sigma = float(axial_sigma(z_true))
    expected = np.hypot(sigma, quantisation_step(z_true) / np.sqrt(12.0))
    assert abs(error.std() / expected - 1.0) < 0.2
    assert error.std() > 1.05 * sigma  # quantisation is really on top of the axial noise


def test_quantised_depths_sit_on_disparity_levels():
    model = only(disparity_step_px=1 / 8)
    z_true = np.tile(np.linspace(0.5, 2.5, WIDTH, dtype=np.float32), (HEIGHT, 1))
    noisy = model.apply(z_true, K, np.random.default_rng(0))
    assert np.all(noisy > 0)
    levels = FX * model.baseline_m / (noisy.astype(np.float64) * model.disparity_step_px)
    np.testing.assert_allclose(levels, np.rint(levels), atol=1e-3)
    assert len(np.unique(np.rint(levels))) > 200
    # The reading is the nearest level: its disparity is within half a step of the truth.
    true_disparity = FX * model.baseline_m / z_true.astype(np.float64)
    disparity = levels * model.disparity_step_px
    assert np.all(np.abs(disparity - true_disparity) <= 0.5 * model.disparity_step_px + 1e-4)
    assert np.abs(noisy - z_true).max() > 0.4 * quantisation_step(2.5)  # rounding happened


def box_on_table(z_table=1.0, z_top=0.9, half_size=0.05):
    """Ray-cast depth of a box (top at z_top) standing on a fronto-parallel table.

    The box straddles the optical axis, so the camera sees none of its side walls.
    Returns the depth and the first and last image column of the box top.
    """
    x = (np.arange(WIDTH) - 319.5) / FX
    y = (np.arange(HEIGHT) - 239.5) / FX
    on_top = (np.abs(x * z_top) <= half_size)[None, :] & (np.abs(y * z_top) <= half_size)[:, None]
    depth = np.where(on_top, z_top, z_table).astype(np.float32)
    columns = np.flatnonzero(on_top.any(axis=0))
    rows = np.flatnonzero(on_top.any(axis=1))
    return depth, columns[0], columns[-1], rows


def test_projector_shadow_falls_on_the_side_away_from_the_projector():
    """The projector sits at camera +x, so the box hides the table strip at its -x side.

    The ray from the projector (b, 0, 0) past the box's left top edge (X_l, z_top) meets
    the table at X_s = b + (X_l - b) z_table / z_top; the camera sees the table from
    X_l z_table / z_top outwards, so the hole spans f b (1/z_top - 1/z_table) pixels
    (4.4 px here) left of the box and there is none on its right.
    """
    z_table, z_top, half = 1.0, 0.9, 0.05
    depth, first, last, rows = box_on_table(z_table, z_top, half)
    model = only(projector_shadows=True)
    holes = model.apply(depth, K, np.random.default_rng(0)) == 0

    b = model.baseline_m
    shadow_start = 319.5 + FX * (b + (-half - b) * z_table / z_top)
    shadow_end = 319.5 + FX * (-half * z_table / z_top)
    predicted_width = FX * b * (1 / z_top - 1 / z_table)
    assert shadow_end - shadow_start == pytest.approx(predicted_width)

    left_band = holes[rows][:, :first]
    widths = left_band.sum(axis=1)
    assert np.all(np.abs(widths - predicted_width) <= 1.0)
    assert np.all(left_band[:, first - int(predicted_width) : first])  # next to the box
    hole_columns = np.flatnonzero(left_band.any(axis=0))
    assert hole_columns.min() >= np.floor(shadow_start) and hole_columns.max() <= shadow_end
    assert not holes[rows][:, last + 1 :].any()  # the lit side
    assert not np.delete(holes, rows, axis=0).any()  # rows without the box


def test_projector_shadow_survives_the_full_noise_model():
    depth, first, last, rows = box_on_table()
    holes = DEFAULT.apply(depth, K, np.random.default_rng(3)) == 0
    inner_rows = rows[3:-3]  # away from the box's jittered corners
    shadow_side = holes[inner_rows][:, first - 4 : first - 1].mean()
    lit_side = holes[inner_rows][:, last + 2 : last + 5].mean()
    assert shadow_side > 0.9
    assert lit_side < 0.05


def tilted_plane(tilt_deg: float):
    """Plane through (0, 0, 1) m turned by tilt_deg about the camera x axis.

    Normal n = (0, sin a, -cos a), so z = cos a / (cos a - y sin a) along the ray
    (x, y, 1), and the angle to the ray has cos = |n . r| / |r|. Depths outside
    0.5-2.5 m are left missing. Returns depth and the per-pixel cos(angle).
    """
    a = np.radians(tilt_deg)
    x = ((np.arange(WIDTH) - 319.5) / FX)[None, :]
    y = ((np.arange(HEIGHT) - 239.5) / FX)[:, None]
    denominator = np.cos(a) - y * np.sin(a)
    with np.errstate(divide="ignore"):
        z = np.where(denominator > 0, np.cos(a) / denominator, 0.0) * np.ones_like(x)
    z[(z < 0.5) | (z > 2.5)] = 0.0
    cos_incidence = np.abs(denominator) / np.sqrt(x * x + y * y + 1.0)
    return z.astype(np.float32), cos_incidence * np.ones_like(x)


def test_dropouts_grow_on_a_steeply_tilted_plane():
    rng = np.random.default_rng(5)
    rows = slice(200, 280)  # well inside the in-range part of the tilted plane
    fronto, fronto_cos = tilted_plane(0.0)
    steep, steep_cos = tilted_plane(75.0)
    assert np.all(steep[rows] > 0)
    fronto_missing = (DEFAULT.apply(fronto, K, rng)[rows] == 0).mean()
    steep_missing = (DEFAULT.apply(steep, K, rng)[rows] == 0).mean()
    expected_steep = DEFAULT.dropout_probability(steep_cos[rows]).mean()
    expected_fronto = DEFAULT.dropout_probability(fronto_cos[rows]).mean()
    assert expected_steep > 0.5  # the test plane really is past the onset angle
    assert steep_missing == pytest.approx(expected_steep, abs=0.03)
    assert fronto_missing == pytest.approx(expected_fronto, abs=0.003)
    assert steep_missing > 20 * fronto_missing


def test_dropout_probability_ramp():
    angles = np.radians([0.0, 60.0, 72.5, 85.0, 89.0])
    p = DEFAULT.dropout_probability(np.cos(angles))
    assert p[0] == pytest.approx(DEFAULT.dropout_base_prob)
    assert p[1] == pytest.approx(DEFAULT.dropout_base_prob)
    assert p[1] < p[2] < p[3]
    assert p[3] == pytest.approx(1.0) and p[4] == pytest.approx(1.0)


def test_lateral_shift_moves_pixels_without_blending_edges():
    """Nearest-neighbour shift of sigma 0.5 px: P(shift >= 1 px) = P(n >= 1) = 0.159."""
    near, far = 1.0, 1.2
    depth = np.full((4000, 40), near, dtype=np.float32)
    depth[:, 20:] = far
    model = only(lateral_sigma_px=0.5)
    noisy = model.apply(depth, K, np.random.default_rng(0))
    assert set(np.unique(noisy)) == {np.float32(near), np.float32(far)}
    assert (noisy[:, 19] == far).mean() == pytest.approx(0.1587, abs=0.02)
    assert (noisy[:, 20] == near).mean() == pytest.approx(0.1587, abs=0.02)
    assert (noisy[:, 18] == far).mean() < 0.01  # two-pixel shifts are rare (P = 0.0013)
    # The shift runs along rows too.
    noisy_t = model.apply(np.ascontiguousarray(depth.T), K, np.random.default_rng(1))
    assert (noisy_t[19, :] == far).mean() == pytest.approx(0.1587, abs=0.02)


def test_missing_input_stays_missing():
    depth = plane(1.0)
    depth[50:90, 50:90] = 0.0
    depth[50:90, 200:240] = np.nan
    depth[50:90, 350:390] = np.inf
    depth[50:90, 500:540] = 1.0e4  # MuJoCo's empty pixels read about zfar * extent
    noisy = DEFAULT.apply(depth, K, np.random.default_rng(0))
    assert np.all(np.isfinite(noisy))
    for first in (50, 200, 350, 500):
        assert not noisy[54:86, first + 4 : first + 36].any()
    assert (noisy[200:, :] > 0).mean() > 0.98


def test_out_of_range_reads_zero():
    rng = np.random.default_rng(0)
    assert not DEFAULT.apply(plane(0.3), K, rng).any()  # closer than near mode's 0.4 m
    assert not DEFAULT.apply(plane(3.5), K, rng).any()
    readings = DEFAULT.apply(plane(2.0), K, rng)
    assert (readings > 0).mean() > 0.98


def test_output_is_a_new_float32_image_and_input_is_untouched():
    depth, *_ = box_on_table()
    depth = depth.astype(np.float64)
    depth[0, 0] = np.nan
    before = depth.copy()
    noisy = DEFAULT.apply(depth, K, np.random.default_rng(0))
    assert noisy.dtype == np.float32 and noisy.shape == depth.shape
    np.testing.assert_array_equal(depth, before)
    again = DEFAULT.apply(depth, K, np.random.default_rng(1))
    assert not np.shares_memory(noisy, again)


def test_same_seed_same_output_different_seed_different_output():
    depth, *_ = box_on_table()
    first = DEFAULT.apply(depth, K, np.random.default_rng(42))
    second = DEFAULT.apply(depth, K, np.random.default_rng(42))
    other = DEFAULT.apply(depth, K, np.random.default_rng(43))
    np.testing.assert_array_equal(first, second)
    assert (first != other).mean() > 0.3


@pytest.mark.parametrize(
    ("depth", "intrinsics", "rng", "argument"),
    [
        (np.ones((4, 4, 1), np.float32), K, np.random.default_rng(), "depth"),
        (np.ones((0, 4), np.float32), K, np.random.default_rng(), "depth"),
        (np.ones((4, 4), np.int32), K, np.random.default_rng(), "depth"),
        (-np.ones((4, 4), np.float32), K, np.random.default_rng(), "depth"),
        ([[1.0, 1.0]], K, np.random.default_rng(), "depth"),
        (np.ones((4, 4), np.float32), K[:2], np.random.default_rng(), "intrinsics"),
        (np.ones((4, 4), np.float32), K * np.nan, np.random.default_rng(), "intrinsics"),
        (np.ones((4, 4), np.float32), K * [[0], [1], [1]], np.random.default_rng(), "intrinsics"),
        (np.ones((4, 4), np.float32), K, np.random.RandomState(0), "rng"),
        (np.ones((4, 4), np.float32), K, 0, "rng"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(depth, intrinsics, rng, argument):
    with pytest.raises(ValueError, match=argument):
        DEFAULT.apply(depth, intrinsics, rng)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("lateral_sigma_px", -0.1),
        ("axial_b", float("nan")),
        ("baseline_m", 0.0),
        ("dropout_base_prob", 1.5),
        ("dropout_full_angle_deg", 50.0),
        ("max_range_m", 0.3),
    ],
)
def test_bad_configuration_raises_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        KinectNoise(**{field: value})

