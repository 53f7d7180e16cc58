"""grasp_env.robots.gantry: the default robot's hand, home and motion on a real scene."""

import mujoco
import numpy as np
import pytest

from grasp_env.geometry.grasp_pose import GraspPose
from grasp_env.objects import load_object
from grasp_env.robots import make_robot
from grasp_env.scene import build_scene
from grasp_env.tasks.base import Failure


def test_the_scene_holds_the_gantry_under_its_prefix_and_its_home_keyframe():
    robot = make_robot("gantry")
    scene = build_scene([load_object("comb")], robot=robot)
    model = scene.model
    assert scene.robot == "gantry"
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "gantry/hand") >= 0
    assert set(scene.actuators) == {"x", "y", "z", "yaw", "grip"}
    qpos, ctrl = robot.home()
    np.testing.assert_allclose(model.key_qpos[scene.home_key][:6], list(qpos.values()))
    np.testing.assert_allclose(model.key_ctrl[scene.home_key], list(ctrl.values()))


def test_the_motion_refuses_poses_beyond_the_gantrys_travel():
    scene = build_scene([load_object("comb")], robot=make_robot("gantry"))
    motion = make_robot("gantry").motion(scene)
    near = GraspPose(np.array([0.1, 0.1, 0.76]), 0.0, 0.03)
    far = GraspPose(np.array([0.45, 0.0, 0.76]), 0.0, 0.03)
    assert motion.refusal(near) is None and motion.refusal(far) == Failure.OUT_OF_REACH
    assert motion.timestep == pytest.approx(scene.model.opt.timestep)


def test_a_grasp_on_bare_table_closes_on_nothing_and_counts_its_steps():
    scene = build_scene([load_object("comb")], robot=make_robot("gantry"))
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key)
    data.qpos[scene.objects[0].qpos] = [0.0, 0.0, scene.table_z + 0.003, 1, 0, 0, 0]
    mujoco.mj_forward(scene.model, data)
    motion = make_robot("gantry").motion(scene)
    pose = GraspPose(np.array([0.2, -0.1, scene.table_z]), 0.3, 0.03)
    result = motion.run(data, pose, np.array([scene.table_z]))
    assert not result.grasped and not result.blocked and result.sim_steps > 500
    assert motion.retreat(data) > 0
    np.testing.assert_allclose(scene.tcp_position(data)[1], 0.45, atol=0.02)  # home again
