"""grasp_env.robots.template: a toy robot (the gantry with bigger jaws) registered at run time;
the pose, the opening check, the reference rectangles and a real grasp follow its hand."""

import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.geometry.grasp_pose import rectangle_to_pose
from grasp_env.robots import base, make_robot, register_robot
from grasp_env.robots.template import TemplateRobot
from grasp_env.sensors.kinect import KINECT_V1

TOY_PAD_LENGTH, TOY_TRAVEL = 0.06, 0.07  # the gantry's: 0.04 and 0.05


@pytest.fixture(scope="module")
def toy():
    registry = dict(base._REGISTRY)
    register_robot("toy", lambda: TemplateRobot("toy", TOY_PAD_LENGTH, TOY_TRAVEL))
    yield make_robot("toy")
    base._REGISTRY.clear()
    base._REGISTRY.update(registry)
    make_robot.cache_clear()


def test_the_toy_hand_is_read_from_its_own_mjcf(toy):
    hand, gantry = toy.hand, make_robot("gantry").hand
    assert hand.pad_length == pytest.approx(TOY_PAD_LENGTH)
    assert hand.max_opening == pytest.approx(2 * TOY_TRAVEL)
    assert (hand.pad_thickness, hand.pad_height) == (gantry.pad_thickness, gantry.pad_height)


def test_the_pose_follows_the_hand(toy):
    depth = np.full((480, 640), 0.8, np.float32)
    camera = np.eye(4)
    camera[:3, :3] = np.diag([1.0, -1.0, -1.0])  # straight down from 0.8 m
    camera[:3, 3] = [0.0, 0.0, 0.8]
    rect = [319.5, 239.5, 0.0, 80.0, 30.0]  # 12.2 cm wide at the table
    poses = {name: rectangle_to_pose(rect, depth, KINECT_V1.intrinsics(), camera,
                                     make_robot(name).hand, table_z=0.0)
             for name in ("gantry", "toy")}
    opening = poses["toy"].opening
    assert opening == pytest.approx(80 * 0.8 / 525)
    assert poses["gantry"].half_opening == pytest.approx(0.05)  # its jaws' limit
    assert poses["toy"].half_opening == pytest.approx((opening + 0.01) / 2)
    assert poses["toy"].tcp[2] == pytest.approx(toy.hand.pad_floor)


@pytest.fixture(scope="module")
def toy_env(toy):
    env = PyramidGraspEnv(object="ycb:004_sugar_box", robot="toy", depth_noise="none")
    yield env
    env.close()


def test_the_env_opens_as_wide_as_the_toy_jaws_and_draws_its_pads(toy_env):
    _, info = toy_env.reset(seed=0)
    assert info["robot"] == "toy" and toy_env.hand == make_robot("toy").hand
    # A rectangle 11-13 cm wide where it lands: too wide for the gantry's 10 cm jaws only.
    for width in range(60, 200, 5):
        wide = np.array([319.5, 239.5, 0.0, width, 30.0], np.float32)
        info = toy_env.execute_rectangle(wide)
        if 0.11 < info["grasp_pose"]["opening"] < 0.13:
            break
    assert info["failure"] != "too_wide"
    gantry = PyramidGraspEnv(object="ycb:004_sugar_box", depth_noise="none")
    gantry.reset(seed=0)
    assert gantry.execute_rectangle(wide)["failure"] == "too_wide"
    # Reference rectangles are as tall as the toy's pads: 6 cm, ~40 px from 0.8 m less
    # the object's height; the gantry's 4 cm.
    toy_heights = toy_env.reference_rectangles()[:, 4]
    gantry_heights = gantry.reference_rectangles()[:, 4]
    gantry.close()
    assert len(toy_heights) and len(gantry_heights)
    np.testing.assert_allclose(toy_heights / gantry_heights.mean(), 1.5, rtol=0.05)


def test_the_toy_robot_lifts_with_its_reference_grasp(toy_env):
    lifts = 0
    for seed in range(3):
        toy_env.reset(seed=seed)
        _, reward, _, _, info = toy_env.step(toy_env.reference_rectangles()[0])
        assert info["timing"]["motion_seconds"] > 2.0
        lifts += reward
    assert lifts >= 2
