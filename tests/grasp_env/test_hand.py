"""The grasp rule's one home: the numba kernel held to the numpy reference, and every user
of the rule (the env's pose, the clearance, the crops) reading the same surface."""

import warnings

import numpy as np
import pytest

from agents.perception.crops import grasp_crops
from agents.search.clearance import FingerClearance
from grasp_env import hand_kernel
from grasp_env.geometry import camera
from grasp_env.geometry.grasp_pose import NoDepthError, surface_height
from grasp_env.hand import SURFACE_PERCENTILE, HandGeometry, strip_percentile, strip_surface

HAND = HandGeometry(max_opening=0.085, pad_thickness=0.01, pad_length=0.02, pad_height=0.04,
                    palm_height=0.06, palm_half_size=(0.06, 0.02, 0.01))
K = camera.intrinsics_matrix(525.0, 525.0, 159.5, 119.5)
SHAPE = (240, 320)


def random_scene(rng, tilt_degrees):
    """A ray-cast depth image of a table (z = 0.75) with a few boxes' tops on it, seen from
    ~0.8 m by a camera tilted ``tilt_degrees`` off straight down, with speckle and holes;
    returns the depth, the camera pose and the heights above the table."""
    tilt = np.deg2rad(tilt_degrees)
    heading = rng.uniform(0, 2 * np.pi)
    eye = np.array([0.8 * np.sin(tilt) * np.cos(heading), 0.8 * np.sin(tilt) * np.sin(heading),
                    0.75 + 0.8 * np.cos(tilt)])
    pose = camera.look_at(eye, [0.0, 0.0, 0.75], up=(np.cos(heading + 1), np.sin(heading + 1), 0))
    u, v = np.meshgrid(np.arange(SHAPE[1]), np.arange(SHAPE[0]))
    rays = camera.deproject(np.stack([u.ravel(), v.ravel()], 1), np.ones(u.size), K)
    world_rays = rays @ pose[:3, :3].T
    boxes = [(*rng.uniform(-0.1, 0.1, 2), *rng.uniform(0.02, 0.06, 2), rng.uniform(0.005, 0.1))
             for _ in range(4)]
    best = (0.75 - eye[2]) / world_rays[:, 2]  # the table
    for x, y, hx, hy, h in boxes:
        t = (0.75 + h - eye[2]) / world_rays[:, 2]
        hit = eye[:2] + t[:, None] * world_rays[:, :2]
        on_top = (np.abs(hit[:, 0] - x) <= hx) & (np.abs(hit[:, 1] - y) <= hy)
        best = np.where(on_top & (t < best), t, best)
    depth = (best * rays[:, 2]).reshape(SHAPE)  # planar depth: z along the optical axis
    depth = depth + rng.normal(0, 0.0015, SHAPE)
    depth[rng.random(SHAPE) < 0.05] = 0.0
    depth[:40, :60] = 0.0  # a hole bigger than a strip
    depth = depth.astype(np.float32)
    valid = depth > 0
    points = camera.to_world(camera.deproject(np.stack([u[valid], v[valid]], 1),
                                              depth[valid].astype(np.float64), K), pose)
    heights = np.full(SHAPE, np.nan, np.float32)
    heights[valid] = points[:, 2] - 0.75
    return depth, pose, heights


def random_rectangles(rng, n):
    return np.column_stack([
        rng.integers(0, SHAPE[1], n) + rng.choice([0.0, 0.5, 0.25], n),
        rng.integers(0, SHAPE[0], n) + rng.choice([0.0, 0.5], n),
        rng.choice([0.0, np.pi / 2, -np.pi / 2, np.pi / 4], n) * (rng.random(n) < 0.5)
        + rng.uniform(-np.pi / 2, np.pi / 2, n) * (rng.random(n) >= 0.5),
        rng.choice([10.0, 36.0, 50.0, 64.0], n) + rng.uniform(0, 5, n) * (rng.random(n) < 0.3),
        rng.choice([8.0, 28.0], n)])


def with_blind_rectangles(rects):
    """``rects`` with two whose strips read nothing: in the hole, and off the image."""
    rects[:2] = [[20.0, 15.0, 0.2, 10.0, 8.0], [-60.0, -50.0, 0.0, 36.0, 28.0]]
    return rects


@pytest.mark.parametrize("seed, tilt", [(0, 0.0), (1, 12.0), (2, 30.0), (3, 45.0)])
def test_the_kernel_reads_the_references_surface_on_random_scenes(seed, tilt):
    rng = np.random.default_rng(seed)
    depth, pose, heights = random_scene(rng, tilt)
    rects = with_blind_rectangles(random_rectangles(rng, 300))
    kernel = hand_kernel.strip_surfaces(heights, rects, 0, 0, -np.inf, hand_kernel.QUANTILE)
    reference = np.array([strip_surface(heights, r) for r in rects])
    np.testing.assert_allclose(kernel, reference, rtol=0, atol=1e-12, equal_nan=True)
    assert np.isfinite(reference).sum() > 200 and np.isnan(reference[:2]).all()
    # The env's own pose reads the same surface (on world points deprojected in float64).
    for r, ours in zip(rects, kernel, strict=True):
        try:
            env = surface_height(r, depth, K, pose) - 0.75
        except NoDepthError:
            env = np.nan
        np.testing.assert_allclose(ours, env, atol=2e-6, equal_nan=True)
    # So does the clearance check, with the table plane in camera coordinates.
    normal = pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    plane = np.append(normal, -normal @ (pose[:3, :3].T @ (np.array([0, 0, 0.75]) - pose[:3, 3])))
    view = FingerClearance(HAND).view(depth, K, plane)
    np.testing.assert_allclose(view.surface_heights(rects), kernel, atol=2e-6, equal_nan=True)


@pytest.mark.parametrize("origin", [(0, 0), (7, 3)])
def test_the_crops_read_the_rules_surface_in_depth(origin):
    rng = np.random.default_rng(5)
    depth, _, _ = random_scene(rng, 20.0)
    rects = with_blind_rectangles(random_rectangles(rng, 200))
    rects[:, 3:5] = np.maximum(rects[:, 3:5], 2.0)
    _, _, surface = grasp_crops(None, depth, K, rects, colour=False, origin=origin)
    reference = [strip_surface(depth, r, origin=origin, floor=0.0,
                               percentile=100 - SURFACE_PERCENTILE) for r in rects]
    np.testing.assert_allclose(surface, np.array(reference, np.float32), rtol=1e-7,
                               equal_nan=True)


def test_the_kernels_percentile_is_numpys():
    rng = np.random.default_rng(0)
    for count in (1, 2, 7, 11, 135):
        values = rng.choice([0.0, 0.01, 0.02, 0.05], size=count) + rng.normal(0, 1e-3, count)
        for data in (values, np.round(values, 2)):  # ties too
            for quantile in (hand_kernel.QUANTILE, hand_kernel.DEPTH_QUANTILE):
                got = hand_kernel.percentile(np.array(data), count, quantile)
                assert got == pytest.approx(np.percentile(data, 100 * quantile), abs=1e-15)
        mask = rng.random((3, count)) < 0.6
        mask[:, 0] = True
        rows = np.tile(values, (3, 1))
        assert strip_percentile(rows, mask) == pytest.approx(
            [np.percentile(values[m], SURFACE_PERCENTILE) for m in mask])


def test_the_kernels_footprint_height_and_refusal_are_the_hands():
    rng = np.random.default_rng(1)
    for opening, surface in zip(rng.uniform(0, 0.12, 200), rng.uniform(-0.01, 0.2, 200),
                                strict=True):
        assert hand_kernel.pad_reach(opening, HAND.opening_margin, HAND.max_opening,
                                     HAND.pad_thickness) == HAND.pad_reach(opening)
        assert hand_kernel.grasp_height(surface, HAND.grasp_depth, HAND.pad_floor) \
            == HAND.grasp_height(surface)
        assert hand_kernel.too_wide(opening, HAND.max_opening) == HAND.too_wide(opening)
    pads = HAND.finger_footprints((0.1, 0.2), (0.0, 1.0), 0.05)["pads"]
    np.testing.assert_allclose([p[0] for p in pads], [[0.1, 0.165], [0.1, 0.235]])


def test_a_hand_round_trips_through_plain_numbers_and_bad_ones_are_named():
    assert HandGeometry.from_dict(HAND.as_dict()) == HAND
    assert all(isinstance(v, float | list) for v in HAND.as_dict().values())
    with pytest.raises(ValueError, match="a hand must be"):
        HandGeometry.from_dict({"max_opening": 0.1})
    with pytest.raises(ValueError, match="max_opening"):
        HandGeometry.from_dict({**HAND.as_dict(), "max_opening": -1.0})


def test_the_catalogues_reference_hand_is_the_default_robots():
    from grasp_env.hand_mjcf import reference_hand
    from grasp_env.robots import DEFAULT_ROBOT, make_robot

    assert reference_hand() == make_robot(DEFAULT_ROBOT).hand
    assert make_robot(DEFAULT_ROBOT).mjcf.parent.name == DEFAULT_ROBOT  # assets/robots/gantry


def test_an_empty_strip_reads_no_surface_in_the_reference_and_the_kernel():
    values = np.array([[0.01, 0.02, 0.03], [0.01, 0.02, 0.03]])
    mask = np.array([[True, False, True], [False, False, False]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no inf - inf on the way
        got = strip_percentile(values, mask)
        assert got[0] == pytest.approx(np.percentile([0.01, 0.03], SURFACE_PERCENTILE))
        assert np.isnan(got[1])
        assert np.isnan(strip_percentile(np.empty(0)))
    assert np.isnan(hand_kernel.percentile(np.array([0.05, 0.07]), 0, hand_kernel.QUANTILE))
    # A rectangle wholly off the image: both rules read NaN.
    image = np.full((8, 8), 0.02)
    rectangle = np.array([[100.0, 100.0, 0.0, 4.0, 2.0]])
    assert np.isnan(strip_surface(image, rectangle[0]))
    assert np.isnan(hand_kernel.strip_surfaces(image, rectangle, 0, 0, -np.inf,
                                               hand_kernel.QUANTILE)[0])
