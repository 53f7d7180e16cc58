"""The finger-clearance check: on synthetic tables with known boxes, and against real physics."""

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers the envs)
from agents.search import make
from agents.search.area import find_search_area
from agents.search.clearance import FingerClearance
from agents.search.space import Grid, SearchSpace
from grasp_env.geometry.grasp_pose import NoDepthError, surface_height
from grasp_env.gripper import OPENING_MARGIN, gripper_geometry

from .synthetic import KINECT, table_depth

FX = float(KINECT[0, 0])
# From 0.8 m one pixel is 1.52 mm on the table.
PX = 0.8 / FX


def scene(*boxes, shape=(480, 640)):
    """Depth of a flat table 0.8 m away with boxes ``(x0, y0, x1, y1, height m)`` on it."""
    depth = table_depth(tilt=(0.0, 0.0), shape=shape)
    for x0, y0, x1, y1, height in boxes:
        depth[y0 : y1 + 1, x0 : x1 + 1] = 0.8 - height
    return depth


def clear(depth, *rectangles, rule=None):
    plane = find_search_area(depth, KINECT).plane
    return (rule or FingerClearance()).view(depth, KINECT, plane)(np.array(rectangles))


# A 4 cm wide (26 px), 3 cm tall box at the image centre, long along y.
BOX = (307, 200, 332, 280, 0.03)
CX, CY = float(KINECT[0, 2]), float(KINECT[1, 2])


def column(distance, height=0.0):
    """Image column of a point ``distance`` metres right of the optical axis, ``height`` up."""
    return CX + distance * FX / (0.8 - height)


def inner_face(width_px, surface=0.0):
    """Distance (m) from the grasp centre to an open pad's inner face, for a rectangle
    ``width_px`` wide grasping at ``surface`` (the opening rule of the grasp script)."""
    return float(gripper_geometry().half_opening(width_px * (0.8 - surface) / FX))


def test_a_grasp_across_a_lone_box_is_clear_and_one_inside_its_top_is_blocked():
    depth = scene(BOX)
    across = [320, 240, 0.0, 50, 28]  # 7.6 cm opening around a 4 cm box: pads on the table
    inside = [320, 240, 0.0, 16, 28]  # narrower than the top: the pads come down on it
    along = [320, 240, np.pi / 2, 50, 28]  # closing along the 12 cm length: pads on the box
    assert clear(depth, across, inside, along).tolist() == [True, False, False]


def test_a_neighbour_under_a_pad_blocks_and_moving_it_away_clears():
    rect = [320, 240, 0.0, 50, 28]
    pad_reach = (0.5 * (50 * PX + 0.01) + 0.005) / PX  # pixels from the centre to a pad centre
    right = int(320 + pad_reach)
    near = (right - 3, 200, right + 30, 280, 0.02)  # a 2 cm box where the right pad lands
    far = (right + 15, 200, right + 45, 280, 0.02)
    assert not clear(scene(BOX, near), rect)[0]
    assert clear(scene(BOX, far), rect)[0]


def test_the_palm_hits_a_tall_neighbour_the_pads_miss():
    low = (307, 230, 332, 250, 0.01)  # 1 cm tall: the pads go to the floor, the palm to ~9 cm
    rect = [320, 240, 0.0, 50, 28]
    beside = (300, 262, 340, 300, 0.15)  # 15 cm tall, 2 cm off the rectangle, under the palm
    away = (300, 300, 340, 340, 0.15)  # 9 cm off: outside the palm's 3 cm half width
    assert not clear(scene(low, beside), rect)[0]
    assert clear(scene(low, away), rect)[0]


def test_one_speckle_does_not_veto_but_two_do():
    rect = [320, 240, 0.0, 50, 28]
    pad_reach = (0.5 * (50 * PX + 0.01) + 0.005) / PX
    u = int(round(320 + pad_reach))
    depth = scene(BOX)
    depth[240, u] = 0.7  # a 10 cm spike in the right pad's footprint
    assert clear(depth, rect)[0]
    depth[240 - 13 : 240 + 14, u - 3 : u + 4] = np.where(
        np.arange(27)[:, None] % 2 == 0, 0.7, depth[240 - 13 : 240 + 14, u - 3 : u + 4])
    assert not clear(depth, rect)[0]


def test_missing_depth_is_no_obstacle_but_no_depth_under_the_rectangle_is_no_grasp():
    rect = [320, 240, 0.0, 50, 28]
    depth = scene(BOX)
    depth[:, 345:] = 0.0  # a shadow over the right pad
    assert clear(depth, rect)[0]
    depth[200:280, 290:350] = 0.0
    assert not clear(depth, rect)[0]


def test_tilted_tables_and_rotated_grasps_give_the_same_answer():
    flat = scene(BOX)
    tilted = table_depth(tilt=(0.05, -0.03))
    tilted[BOX[1] : BOX[3] + 1, BOX[0] : BOX[2] + 1] -= BOX[4]
    for angle in (0.0, np.deg2rad(15.0), -np.deg2rad(15.0)):
        rects = [[320, 240, angle, 50, 28], [320, 240, angle, 12, 28]]
        assert clear(flat, *rects).tolist() == clear(tilted, *rects).tolist() == [True, False]


@pytest.mark.parametrize("height", [0.03, 0.06, 0.10])
@pytest.mark.parametrize("offset", [0, 150])
def test_a_rectangle_as_wide_as_a_tall_box_is_clear_anywhere_in_the_image(height, offset):
    """The pads come down 5 mm (half the opening margin) beside the box: clear at the image
    centre and off it, where the slanted view hides the far pad behind the box's top."""
    x0, y0 = 307 + offset, 200 + offset // 2
    depth = scene((x0, y0, x0 + 25, y0 + 60, height))
    assert clear(depth, [x0 + 12.5, y0 + 30, 0.0, 26, 28])[0]


def test_only_the_pad_of_the_rotated_grasp_that_lands_on_a_block_is_blocked():
    low = (310, 230, 330, 250, 0.01)
    reach = (inner_face(40) + 0.5 * gripper_geometry().pad_thickness) * FX / 0.8  # px
    angle = np.deg2rad(30.0)
    u, v = CX + reach * np.cos(angle), CY - reach * np.sin(angle)  # +30 degrees' right pad
    block = (int(u) - 4, int(v) - 4, int(u) + 4, int(v) + 4, 0.02)
    depth = scene(low, block)
    assert clear(depth, [CX, CY, -angle, 40, 28], [CX, CY, angle, 40, 28]).tolist() == [
        True, False]


def test_a_neighbour_is_hit_inside_the_pads_thickness_and_missed_beyond_it():
    low = (310, 230, 330, 250, 0.01)
    face = inner_face(40, 0.01)
    thickness = gripper_geometry().pad_thickness

    def neighbour_at(distance):  # a 2 cm tall block from ``distance`` out, 3 cm wide
        return (int(np.ceil(column(distance, 0.02))), 200, int(column(distance + 0.03, 0.02)),
                280, 0.02)

    rect = [CX, CY, 0.0, 40, 28]
    assert not clear(scene(low, neighbour_at(face + 0.7 * thickness)), rect)[0]
    assert clear(scene(low, neighbour_at(face + thickness + 0.004)), rect)[0]


def test_the_opening_margin_keeps_the_pads_off_a_wall_just_beside_the_rectangle():
    low = (310, 230, 330, 250, 0.01)
    half_width = 0.5 * 40 * (0.8 - 0.01) / FX
    face = inner_face(40, 0.01)
    assert face - half_width == pytest.approx(OPENING_MARGIN / 2)
    # A 2 cm tall, one-pixel wall inside the margin, more than a top-view cell (2 mm) before
    # the pads begin: clear; without the margin the pads would come down on it.
    first = int(np.ceil(column(half_width + 0.0005, 0.02)))
    wall = (first, 200, first, 280, 0.02)
    assert (first - CX) * (0.8 - 0.02) / FX < face - 0.002
    assert clear(scene(low, wall), [CX, CY, 0.0, 40, 28])[0]
    no_margin = type(gripper_geometry())(**{**gripper_geometry().__dict__,
                                            "max_opening": 2 * half_width + 1e-6})
    assert not clear(scene(low, wall), [CX, CY, 0.0, 40, 28],
                     rule=FingerClearance(no_margin))[0]


@pytest.mark.slow
def test_the_pads_height_follows_the_strips_high_percentile_not_its_median():
    """A strip a third on a 6 cm wall grasps at the wall's top: the pads stop 2.5 cm up,
    above a 2 cm neighbour under one of them (at the median, the floor, they would hit it)."""
    wall = (int(CX) + 6, 200, int(CX) + 20, 280, 0.06)
    neighbour = (int(CX) - 45, 200, int(CX) - 30, 280, 0.02)
    rect = [CX, CY, 0.0, 60, 28]
    view = FingerClearance().view(scene(wall, neighbour), KINECT,
                                  find_search_area(scene(wall, neighbour), KINECT).plane)
    assert view.surface_heights([rect])[0] == pytest.approx(0.06, abs=1e-3)
    assert view([rect])[0]
    taller = neighbour[:4] + (0.03,)  # above the pads' bottom (2.5 cm) and the tolerance
    assert not clear(scene(wall, taller), rect)[0]


def surfaces_match_the_envs(depth, rects) -> np.ndarray:
    """The check's surface heights of ``rects`` on ``depth`` (a flat table 0.8 m below a
    camera looking straight down), asserted equal to the env's; returns them."""
    pose = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.8], [0, 0, 0, 1]])
    ours = FingerClearance().view(depth, KINECT, np.array([0.0, 0.0, -1.0, 0.8])
                                  ).surface_heights(rects)
    for rect, height in zip(rects, ours, strict=True):
        try:
            env = surface_height(rect, depth, KINECT.astype(np.float64), pose)
        except NoDepthError:
            env = np.nan
        np.testing.assert_allclose(height, env, atol=2e-6, equal_nan=True)
    return ours


def test_the_surface_height_is_the_envs():
    rng = np.random.default_rng(4)
    depth = scene((250, 180, 300, 260, 0.05), (330, 200, 400, 230, 0.012), (300, 280, 340, 300,
                                                                            0.09))
    depth += rng.normal(0, 0.0015, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.05] = 0.0
    depth[150:170, 380:420] = 0.0  # a hole bigger than a strip
    rects = np.column_stack([
        rng.integers(220, 440, 400) + rng.choice([0.0, 0.5], 400),
        rng.integers(140, 320, 400) + rng.choice([0.0, 0.5], 400),
        rng.uniform(-np.pi / 2, np.pi / 2, 400), rng.choice([36.0, 50.0, 64.0], 400),
        np.full(400, 28.0)])
    rects[:3] = [[400, 160, 0.0, 20, 10], [400.5, 160.5, 0.3, 16, 8], [250, 180, 0.0, 50, 28]]
    ours = surfaces_match_the_envs(depth, rects)
    assert np.isnan(ours[:2]).all() and np.isfinite(ours[2:]).all()


@pytest.mark.slow
def test_grid_rectangles_on_pixel_ties_read_the_envs_pixels():
    """Integer centres, widths of 50 px at 0 and +-90 degrees put strip samples on exact .5
    ties, near the image edge too: they must round as the env rounds them."""
    rng = np.random.default_rng(5)
    depth = (0.7 + 0.1 * rng.random((480, 640))).astype(np.float32)  # every pixel differs
    grid = np.stack(np.meshgrid(np.arange(2, 640, 13.0), np.arange(2, 480, 11.0)), -1)
    centres = grid.reshape(-1, 2)
    rects = np.concatenate([np.column_stack([centres + shift, np.full(len(centres), angle),
                                             np.full(len(centres), 50.0),
                                             np.full(len(centres), 28.0)])
                            for angle in (0.0, np.pi / 2, -np.pi / 2, np.deg2rad(45.0))
                            for shift in (0.0, 0.5)])
    surfaces_match_the_envs(depth, rects)


def test_a_rectangle_wider_than_the_jaws_open_is_no_grasp():
    depth = scene((300, 200, 340, 280, 0.01))
    assert 70 * 0.79 / FX > gripper_geometry().max_opening
    assert clear(depth, [CX, CY, 0.0, 60, 28]).tolist() == [True]
    assert clear(depth, [CX, CY, 0.0, 70, 28]).tolist() == [False]


def test_a_low_neighbour_blocks_only_above_the_pads_bottom_and_the_tolerance():
    """A pad at the floor has its bottom 2 mm up: a 5 mm neighbour under it is within the
    4 mm tolerance, a 1 cm one is not, and without a tolerance the 5 mm one blocks too."""
    low = (310, 230, 330, 250, 0.01)
    face = inner_face(40, 0.01)

    def neighbour(height):
        return (int(np.ceil(column(face + 0.002, height))), 200,
                int(column(face + 0.03, height)), 280, height)

    rect = [CX, CY, 0.0, 40, 28]
    assert clear(scene(low, neighbour(0.005)), rect)[0]
    assert not clear(scene(low, neighbour(0.010)), rect)[0]
    assert not clear(scene(low, neighbour(0.005)), rect, rule=FingerClearance(tolerance=0.0))[0]


def ray_cast(boxes, shape=(480, 640)):
    """Depth of a flat table 0.8 m away with boxes ``(x0, x1, y0, y1, height)`` (table metres,
    camera axes) seen as a pinhole sees them: tops and the sides that face the camera."""
    rows, cols = shape
    u, v = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    rx, ry = (u - CX) / FX, (v - CY) / FX
    depth = np.full(shape, 0.8)
    for x0, x1, y0, y1, height in boxes:
        top = 0.8 - height
        hits = [np.where((rx * top >= x0) & (rx * top <= x1) & (ry * top >= y0)
                         & (ry * top <= y1), top, np.inf)]
        for wall, ray, other, lo, hi in ((x0, rx, ry, y0, y1), (x1, rx, ry, y0, y1),
                                         (y0, ry, rx, x0, x1), (y1, ry, rx, x0, x1)):
            with np.errstate(divide="ignore", invalid="ignore"):
                z = wall / ray
            ok = (z >= top) & (z <= 0.8) & (other * z >= lo) & (other * z <= hi)
            hits.append(np.where(ok, z, np.inf))
        depth = np.minimum(depth, np.min(hits, axis=0))
    return depth.astype(np.float32)


def test_a_tall_neighbour_off_the_optical_axis_is_seen_from_a_search_areas_bounds():
    """0.2 m off-axis, the top of a 30 cm neighbour under a pad shows up far outside the
    rectangle's pixels: a view that reads only around the search area must still see it."""
    g = gripper_geometry()
    x = 0.2
    low = (x - 0.015, x + 0.015, -0.04, 0.04, 0.01)
    face = float(g.half_opening(0.06))
    tall = (x + face + 0.002, x + face + 0.06, -0.04, 0.04, 0.30)
    depth = ray_cast([low, tall])
    plane = np.array([0.0, 0.0, -1.0, 0.8])
    u = CX + x * FX / 0.79
    rect = [u, CY, 0.0, 0.06 * FX / 0.79, 28.0]
    rule = FingerClearance()
    bounds = (int(u) - 30, int(CY) - 30, int(u) + 30, int(CY) + 30)
    assert not rule.view(depth, KINECT, plane)([rect])[0]
    assert not rule.view(depth, KINECT, plane, bounds)([rect])[0]
    assert rule.view(ray_cast([low]), KINECT, plane, bounds)([rect])[0]


def test_a_bigger_gripper_is_blocked_where_the_simulated_one_is_not():
    g = gripper_geometry()
    wide_palm = type(g)(**{**g.__dict__, "palm_half_size": (0.07, 0.12, 0.012)})
    low = (307, 230, 332, 250, 0.01)
    depth = scene(low, (300, 300, 340, 340, 0.15))
    rect = [320, 240, 0.0, 50, 28]
    assert clear(depth, rect)[0]
    assert not clear(depth, rect, rule=FingerClearance(wide_palm))[0]


@pytest.mark.parametrize("kwargs", [{"tolerance": -0.001}, {"tolerance": float("nan")},
                                    {"min_hits": 0}, {"min_hits": 1.5}, {"min_hits": True}])
def test_bad_rules_are_refused(kwargs):
    with pytest.raises(ValueError, match="clearance"):
        FingerClearance(**kwargs)


def test_agents_refuse_a_clearance_that_is_not_one():
    with pytest.raises(ValueError, match="clearance must be"):
        make("global", clearance="yes")


def test_a_gripper_that_fits_nowhere_finds_nothing():
    g = gripper_geometry()
    huge = type(g)(**{**g.__dict__, "palm_half_size": (0.5, 0.5, 0.012), "palm_height": 0.0})
    obs = {"rgb": np.zeros((480, 640, 3), np.uint8), "depth": scene(BOX), "intrinsics": KINECT}
    agent = make("pyramid-3", clearance=FingerClearance(huge))
    result = agent.search(obs)
    assert not result.found and np.all(np.isnan(result.rectangle))
    assert make("pyramid-3").search(obs).found


def test_a_fixed_area_finds_the_table_for_the_check():
    depth = scene(BOX)
    obs = {"rgb": np.zeros((480, 640, 3), np.uint8), "depth": depth, "intrinsics": KINECT}
    agent = make("global", area=(280, 200, 360, 280))
    grid = agent.prepare(obs)[0]
    rects = grid.rectangles(grid.full())
    assert 0 < len(rects) < len(Grid(SearchSpace(), grid.area).full())
    assert clear(depth, *rects).all()


@pytest.mark.slow
def test_blocked_grasps_collide_in_the_simulator_and_clear_ones_do_not():
    """The prediction against MuJoCo: grasps on a pile's objects, half the check passes and
    half it blocks, each executed from the same settled pile."""
    env = gym.make("PyramidGraspClutter-v0", layout="pile", n_objects=5, objects="paper")
    obs, _ = env.reset(seed=3)
    area = find_search_area(obs["depth"], obs["intrinsics"])
    grid = Grid(SearchSpace(), area)
    rects = grid.rectangles(grid.full())
    # Rectangles centred on an object (the area mask), so that the grasp goes for one.
    on_object = area.mask[rects[:, 1].astype(int), rects[:, 0].astype(int)]
    rects = rects[on_object]
    ok = FingerClearance().view(obs["depth"], obs["intrinsics"], area.plane)(rects)
    rng = np.random.default_rng(0)
    outcomes = {}
    for passed in (True, False):
        outcomes[passed] = []
        for i in rng.choice(np.flatnonzero(ok == passed), 12, replace=False):
            env.reset(seed=3)
            _, _, _, _, info = env.step(rects[i].astype(np.float32))
            outcomes[passed].append(info["failure"] or "success")
    env.close()
    # Not every blocked grasp stalls: a pad on a light object's edge may push it aside.
    assert outcomes[False].count("collision") >= 6, outcomes
    assert outcomes[True].count("collision") <= 1, outcomes
    assert outcomes[True].count("success") >= 8, outcomes


def test_the_check_follows_the_robots_hand():
    """A toy robot with 6 cm pads (grasp_env.robots.template) is blocked by a neighbour that
    the gantry's 4 cm pads pass beside; the rule reads the hand by name, not array slots."""
    from grasp_env.robots import base, make_robot, register_robot
    from grasp_env.robots.template import TemplateRobot

    registry = dict(base._REGISTRY)
    register_robot("toy_clearance", lambda: TemplateRobot("toy_clearance", 0.06, 0.05))
    try:
        toy = FingerClearance.for_robot("toy_clearance")
        assert toy.geometry() == make_robot("toy_clearance").hand
        assert toy.parameters().pad_length == pytest.approx(0.06)
        assert toy.sample_counts().pad_across > FingerClearance().sample_counts().pad_across
    finally:
        base._REGISTRY.clear()
        base._REGISTRY.update(registry)
        make_robot.cache_clear()
    low = (310, 230, 330, 250, 0.01)
    pad_centre = inner_face(40, 0.01) + 0.5 * gripper_geometry().pad_thickness
    # A 2 cm tall block over the right pad's column, from 2.4 to 4 cm across the closing
    # axis: beyond the gantry's pad (2 cm) and under the toy's (3 cm).
    y0, y1 = (int(CY + d * FX / (0.8 - 0.02)) for d in (0.024, 0.04))
    x0, x1 = int(column(pad_centre - 0.004, 0.02)), int(column(pad_centre + 0.004, 0.02))
    depth = scene(low, (x0, y0, x1, y1, 0.02))
    rect = [CX, CY, 0.0, 40, 28]
    assert clear(depth, rect)[0]
    assert not clear(depth, rect, rule=toy)[0]


def test_a_split_check_answers_as_one_part(monkeypatch):
    """A large batch is checked in interleaved parts on the scoring workers, a small one on
    the calling thread: the same answers."""
    from agents.search import clearance as module

    rng = np.random.default_rng(5)
    depth = scene(BOX, (345, 200, 352, 280, 0.06))
    rectangles = np.column_stack([rng.uniform(280, 370, 900), rng.uniform(190, 290, 900),
                                  rng.uniform(0, np.pi, 900), rng.uniform(20, 80, 900),
                                  np.full(900, 28.0)])
    split = clear(depth, *rectangles)
    monkeypatch.setattr(module, "PARALLEL_MIN_RECTANGLES", 10**9)
    whole = clear(depth, *rectangles)
    assert split.any() and not split.all()
    np.testing.assert_array_equal(split, whole)
