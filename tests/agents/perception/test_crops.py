"""Grasp-aligned crops: turned with the scene, centred on the rectangle, height relative to the
env's grasp height."""

import numpy as np
import pytest

from agents.perception.crops import (
    CROP_SIZE,
    CROP_SPAN,
    HEIGHT_CLIP,
    HEIGHT_SCALE_M,
    channels,
    grasp_crops,
)
from grasp_env.geometry.grasp_pose import surface_height

FOCAL = 525.0
ROWS, COLS = 240, 320


def intrinsics(rows=ROWS, cols=COLS):
    return np.array([[FOCAL, 0, (cols - 1) / 2], [0, FOCAL, (rows - 1) / 2], [0, 0, 1.0]])


def scene(seed=0):
    """An asymmetric scene: a table, an L-shaped block, a ramp, random colours, holes."""
    rng = np.random.default_rng(seed)
    depth = np.full((ROWS, COLS), 0.8, np.float32)
    depth[100:140, 140:200] = 0.76
    depth[100:180, 140:155] = 0.75
    depth[60:90, 200:260] -= np.linspace(0, 0.05, 60, dtype=np.float32)[None, :]
    depth += rng.normal(0, 0.001, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.03] = 0.0
    rgb = rng.integers(0, 256, (ROWS, COLS, 3), dtype=np.uint8)
    return rgb, depth


def test_a_scene_turned_by_90_degrees_gives_the_same_crop():
    rgb, depth = scene()
    # np.rot90 turns the image counter-clockwise: pixel (x, y) goes to (y, W - 1 - x), the
    # closing direction (cos a, -sin a) to (-sin a, -cos a), i.e. the angle grows by pi / 2.
    rect = np.array([[171.3, 121.7, -0.3, 50.0, 28.0], [205.2, 80.6, -1.2, 36.0, 28.0]])
    turned = rect.copy()
    turned[:, 0], turned[:, 1], turned[:, 2] = rect[:, 1], COLS - 1 - rect[:, 0], rect[:, 2] + \
        np.pi / 2
    a = grasp_crops(rgb, depth, intrinsics(), rect)
    b = grasp_crops(np.rot90(rgb), np.rot90(depth), intrinsics(COLS, ROWS), turned)
    for first, second in zip(a, b, strict=True):
        np.testing.assert_allclose(first, second, atol=2e-4)
    assert np.ptp(a[0][:, 0]) > 1  # the crops see the block's edge, not a flat table


def smooth_scene(turn: float, centre=(160.0, 120.0)):
    """A smooth elongated bump and a colour ramp, turned by ``turn`` (radians, as the
    rectangles' angles: counter-clockwise as seen in the image) about ``centre``."""
    ys, xs = np.mgrid[0:ROWS, 0:COLS].astype(np.float64)
    dx, dy = xs - centre[0], ys - centre[1]
    # Back into the unturned scene's frame (the image y axis points down).
    c, s = np.cos(turn), np.sin(turn)
    u = c * dx - s * dy
    v = s * dx + c * dy
    bump = np.exp(-0.5 * ((u - 10) / 18.0) ** 2 - 0.5 * (v / 7.0) ** 2)
    depth = (0.8 - 0.04 * bump - 0.0002 * u).astype(np.float32)
    rgb = np.stack([np.clip(128 + 2 * u, 0, 255), np.clip(128 + 2 * v, 0, 255),
                    np.clip(60 + 150 * bump, 0, 255)], axis=-1).astype(np.uint8)
    return rgb, depth


@pytest.mark.parametrize("turn", [0.5, -1.1, 2.0])
def test_a_turned_scene_gives_the_turned_crop(turn):
    centre = np.array([160.0, 120.0])
    rect = np.array([[172.0, 118.0, 0.2, 50.0, 28.0]])
    rgb, depth = smooth_scene(0.0)
    turned_rgb, turned_depth = smooth_scene(turn)
    c, s = np.cos(turn), np.sin(turn)
    offset = rect[0, :2] - centre
    # Counter-clockwise as seen in the image (y down): (x, y) -> (c x + s y, -s x + c y).
    moved = centre + np.array([c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1]])
    turned = np.array([[*moved, rect[0, 2] + turn, 50.0, 28.0]])
    a, a_scalars, a_surface = grasp_crops(rgb, depth, intrinsics(), rect)
    b, b_scalars, b_surface = grasp_crops(turned_rgb, turned_depth, intrinsics(), turned)
    height, colour = slice(0, 1), slice(2, 5)
    assert np.abs(a[:, height] - b[:, height]).max() < 0.1  # 2 mm
    assert np.abs(a[:, colour] - b[:, colour]).max() < 0.03
    assert abs(a_surface[0] - b_surface[0]) < 0.002
    np.testing.assert_allclose(a_scalars, b_scalars, rtol=3e-3)
    # ... and not merely because every crop looks alike: unturned, the crop differs.
    c_crop, _, _ = grasp_crops(turned_rgb, turned_depth, intrinsics(), rect)
    assert np.abs(a[:, height] - c_crop[:, height]).max() > 0.5


def test_a_rectangle_turned_by_pi_gives_the_crop_turned_by_pi():
    rgb, depth = scene()
    rect = np.array([[171.3, 121.7, -0.3, 50.0, 28.0]])
    flipped = rect.copy()
    flipped[:, 2] += np.pi
    a, a_scalars, a_surface = grasp_crops(rgb, depth, intrinsics(), rect)
    b, b_scalars, b_surface = grasp_crops(rgb, depth, intrinsics(), flipped)
    np.testing.assert_allclose(b, a[..., ::-1, ::-1], atol=2e-4)
    np.testing.assert_allclose(b_surface, a_surface)


def test_the_crop_is_centred_and_spans_a_multiple_of_the_width():
    depth = np.full((ROWS, COLS), 0.8, np.float32)
    depth[118:123, 158:163] = 0.78  # a 5 px square at (160, 120)
    rgb = np.zeros((ROWS, COLS, 3), np.uint8)
    crops, scalars, _ = grasp_crops(rgb, depth, intrinsics(), [[160, 120, 0.7, 40, 28]])
    height = crops[0, 0]
    centre = (CROP_SIZE - 1) / 2
    ys, xs = np.nonzero(height > 0.5)
    assert abs(xs.mean() - centre) < 0.6 and abs(ys.mean() - centre) < 0.6
    # 5 px of a 1.5 x 40 px crop side: 5 / 60 of the crop.
    assert abs(len(xs) - (5 * CROP_SIZE / (CROP_SPAN * 40)) ** 2) < 6
    np.testing.assert_allclose(scalars[0], [40 * 0.8 / FOCAL, 28 * 0.8 / FOCAL], rtol=1e-5)


def test_height_is_relative_to_the_envs_grasp_height():
    rgb, depth = scene(seed=3)
    rects = np.array([[170.0, 120.0, 0.0, 50.0, 28.0], [147.0, 150.0, 1.3, 36.0, 28.0],
                      [230.0, 75.0, -0.4, 64.0, 28.0], [60.0, 200.0, 0.9, 50.0, 28.0]])
    crops, _, surface = grasp_crops(rgb, depth, intrinsics(), rects)
    # A camera 1 m above the table looking straight down: world height = 1 - depth.
    pose = np.diag([1.0, -1.0, -1.0, 1.0])
    pose[2, 3] = 1.0
    for rect, top in zip(rects, surface, strict=True):
        env_top = surface_height(rect, depth, intrinsics(), pose)
        assert 1.0 - top == pytest.approx(env_top, abs=1e-6)
    # The table under the block's crop reads 4 cm below the block's top, clipped as defined.
    table = crops[0, 0][crops[0, 1] > 0.99].min()
    assert table == pytest.approx(-0.04 / HEIGHT_SCALE_M, abs=0.3) and table >= -HEIGHT_CLIP


def test_no_reading_under_the_strip_is_nan_and_empty():
    rgb, depth = scene()
    depth[100:140, 150:190] = 0.0
    crops, scalars, surface = grasp_crops(rgb, depth, intrinsics(), [[170, 120, 0, 30, 20]])
    assert np.isnan(surface[0]) and not crops.any() and not scalars.any()


def test_outside_the_frame_reads_nothing_and_channels_follow_colour():
    rgb, depth = scene()
    crops, _, _ = grasp_crops(rgb, depth, intrinsics(), [[2, 2, 0, 50, 28]])
    assert crops.shape == (1, len(channels(True)), CROP_SIZE, CROP_SIZE)
    assert not crops[0, :, 0, 0].any()  # the top-left corner lies outside the frame
    plain, _, _ = grasp_crops(None, depth, intrinsics(), [[2, 2, 0, 50, 28]], colour=False)
    assert plain.shape[1] == 2
    np.testing.assert_array_equal(plain, crops[:, :2])


@pytest.mark.parametrize("change, message", [
    (lambda a: {**a, "rectangles": [[1, 2, 3, np.nan, 4]]}, "finite"),
    (lambda a: {**a, "rectangles": [[1, 2, 3, 0, 4]]}, "positive"),
    (lambda a: {**a, "depth": a["depth"].astype(np.uint16)}, "depth"),
    (lambda a: {**a, "rgb": a["rgb"][:10]}, "rgb"),
    (lambda a: {**a, "intrinsics": np.zeros((3, 3))}, "intrinsics"),
])
def test_bad_input_is_refused_by_name(change, message):
    rgb, depth = scene()
    arguments = {"rgb": rgb, "depth": depth, "intrinsics": intrinsics(),
                 "rectangles": [[100, 100, 0, 50, 28]]}
    with pytest.raises(ValueError, match=message):
        grasp_crops(**change(arguments))


def test_a_part_of_the_frame_with_its_origin_gives_the_frames_crops():
    rgb, depth = scene(seed=1)
    # Integer centres at angle 0 put the strip's samples on .5 ties, which np.rint rounds to
    # even: only rounding in the whole frame's pixels agrees with the env.
    rects = np.array([[171.0, 121.0, 0.0, 50.0, 28.0], [150.0, 140.0, 0.0, 36.0, 28.0]])
    x0, y0 = 31, 17
    part = rects.copy()
    part[:, :2] -= (x0, y0)
    whole = grasp_crops(rgb, depth, intrinsics(), rects)
    cut = grasp_crops(rgb[y0:, x0:], depth[y0:, x0:], intrinsics(), part, origin=(x0, y0))
    for a, b in zip(whole, cut, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="origin"):
        grasp_crops(rgb, depth, intrinsics(), rects, origin=(0.5, 0))


def test_a_large_batch_is_cut_on_the_scoring_workers_into_the_same_crops(monkeypatch):
    """Parts of a batch run on the search's sleeping workers (not numba's spinning team), and
    a crop is the same however the batch is split."""
    from agents.perception import crops
    from grasp_env.util import threads

    rgb, depth = scene(3)
    rng = np.random.default_rng(3)
    count = 150
    rects = np.column_stack([rng.uniform(60, 260, count), rng.uniform(40, 200, count),
                             rng.uniform(-np.pi, np.pi, count), rng.uniform(20, 60, count),
                             rng.uniform(8, 20, count)])
    bounds = []
    split = threads.run_parts
    monkeypatch.setattr(threads, "run_parts", lambda call, b: (bounds.append(list(b)),
                                                               split(call, b))[1])
    with threads.calling_thread_only():  # one part after another: the reference
        whole = grasp_crops(rgb, depth, intrinsics(), rects)
    for workers in (2, 4):
        monkeypatch.setattr(threads, "SCORING_WORKERS", workers)
        bounds.clear()
        parts = grasp_crops(rgb, depth, intrinsics(), rects)
        assert len(bounds[0]) == workers + 1  # split into one part a worker
        for a, b in zip(whole, parts, strict=True):
            np.testing.assert_array_equal(a, b)
    bounds.clear()
    grasp_crops(rgb, depth, intrinsics(), rects[: crops.PARALLEL_MIN_CROPS - 1])
    assert bounds == [[0, crops.PARALLEL_MIN_CROPS - 1]]  # a small batch: one part


def test_a_crop_does_not_depend_on_its_batch():
    """A rectangle's crop is the same alone and beside one far away (which moves the part of
    the frame the batch prepares), bit for bit, so a search scores a candidate alike in any
    layer or agent. Search-like rectangles (integer centres, 15-degree angles) on flat faces
    without noise, where heights near 0 show the last bits of the sampling points (155 of 186
    differed when the points were computed in the prepared part's pixels)."""
    rows, cols = 480, 640
    k = intrinsics(rows, cols)
    depth = np.full((rows, cols), 0.8, np.float32)
    depth[180:300, 240:400] = 0.76
    rgb = np.random.default_rng(4).integers(0, 256, (rows, cols, 3), dtype=np.uint8)
    angles = np.deg2rad(np.arange(-90.0, 90.0, 15.0))
    rects = np.array([[x, y, a, 36.0, 28.0] for x in range(250, 390, 12)
                      for y in range(190, 290, 12) for a in angles])[::7]
    far = np.array([[40.0, 30.0, 0.0, 36.0, 28.0]])
    for rect in rects:
        alone = grasp_crops(rgb, depth, k, rect[None])
        beside = grasp_crops(rgb, depth, k, np.vstack([far, rect[None]]))
        for a, b in zip(alone, beside, strict=True):
            np.testing.assert_array_equal(a[0], b[1])
