"""robot="panda": mount, hand, inverse kinematics, reach, refusals, arm collisions, the
Kinect's view and the envs, all on real MuJoCo."""

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import shapely
import shapely.affinity
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import grasp_env  # noqa: F401 - registers the envs
from grasp_env.geometry.grasp_pose import GraspPose
from grasp_env.objects import list_objects, load_object
from grasp_env.objects.grasp_hints import footprint_of, hand_grasps, seen_surface_heights
from grasp_env.paths import asset_path
from grasp_env.robots import make_robot
from grasp_env.robots.panda import (
    ARM_JOINTS,
    BASE_SETBACK,
    IK_ANGLE_TOLERANCE,
    IK_POSITION_TOLERANCE,
    VELOCITY_LIMITS,
    PandaKinematics,
    PandaMotion,
    plan_grasp,
    table_edge,
    top_down_rotation,
)
from grasp_env.scene import build_scene
from grasp_env.sensors.rendering import CAMERA_JITTER
from grasp_env.tasks.base import Failure, judge
from grasp_env.tasks.clutter import PACKED_HALF

SCENE_XML = str(asset_path("scene.xml"))


@pytest.fixture(scope="module")
def robot():
    return make_robot("panda")


@pytest.fixture(scope="module")
def kinematics(robot):
    return PandaKinematics(robot.mjcf)


@pytest.fixture(scope="module")
def scene(robot):
    return build_scene([load_object("flashlight")], robot=robot)


def _settled_data(scene, xy=(0.0, 0.0)):
    """The scene at home with the flashlight lying at ``xy``, at rest."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, scene.home_key)
    data.qpos[scene.objects[0].qpos] = [*xy, scene.table_z + 0.003, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=250)
    return data


def test_the_base_stands_beyond_the_tables_near_edge_read_from_the_scene(kinematics):
    edge, top = table_edge(SCENE_XML)
    np.testing.assert_allclose(kinematics.base, [edge[0], edge[1] - BASE_SETBACK, top],
                               atol=1e-9)
    model = mujoco.MjModel.from_xml_path(SCENE_XML)
    table = model.geom("table_top")
    assert edge[1] == pytest.approx(model.body_pos[table.bodyid[0]][1] - table.size[1])


def test_the_hand_is_the_pandas_read_from_its_mjcf(robot):
    hand = robot.hand
    assert hand.max_opening == pytest.approx(0.08)  # Franka's 8 cm stroke
    assert hand.pad_thickness == pytest.approx(0.01)
    assert hand.pad_length == pytest.approx(0.021)
    assert hand.pad_height == pytest.approx(0.018)
    # The palm (the hand's housing, about 20 x 6 cm) sits above the fingertips' pads.
    assert hand.palm_half_size[0] == pytest.approx(0.102, abs=2e-3)
    assert hand.palm_half_size[1] == pytest.approx(0.0316, abs=1e-3)
    assert hand.palm_height - hand.palm_half_size[2] > hand.pad_height / 2 + 0.02
    home_qpos, home_ctrl = robot.home()
    assert home_ctrl["grip"] == pytest.approx(hand.max_opening / 2)  # waits open


def test_inverse_kinematics_stays_within_the_joint_limits_and_says_when_it_reaches(
        kinematics):
    rng = np.random.default_rng(3)
    lower, upper = kinematics.lower, kinematics.upper
    reached_count = 0
    for _ in range(200):
        # Targets all over and beyond the arm's reach, any jaw direction.
        target = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.5),
                           kinematics.base[2] + rng.uniform(-0.05, 0.6)])
        yaw = rng.uniform(-np.pi, np.pi)
        q, reached = kinematics.solve(target, yaw)
        assert np.all(q >= lower) and np.all(q <= upper)
        position_error, angle_error = kinematics.residual(q, target, yaw)
        assert reached == (position_error <= IK_POSITION_TOLERANCE
                           and angle_error <= IK_ANGLE_TOLERANCE)
        reached_count += reached
    assert 40 < reached_count < 200  # some out of reach, many not
    # The wrist's range is what makes the jaws' two directions matter: both are tried.
    centre = kinematics.base + [0.0, 0.5, 0.05]
    for yaw in np.linspace(-np.pi, np.pi, 13):
        q, reached = kinematics.solve(centre, yaw)
        assert reached
        _, rotation = kinematics.forward(q)
        jaw = rotation[:2, 0]
        assert abs(abs(jaw @ [np.cos(yaw), np.sin(yaw)]) - 1) < 1e-4
        assert rotation[2, 2] > np.cos(IK_ANGLE_TOLERANCE)  # top-down


@pytest.mark.slow
def test_every_reference_grasp_of_every_catalogue_object_is_reachable_over_the_workspace(
        robot, kinematics):
    """10 seeded placements of each catalogue object over the packed-clutter area (the
    largest region objects are placed in: each footprint inside it, as the packed layout
    stands them), every grasp the Panda's hand can make of it: the approach, the grasp and
    the lift all within 1 mm and 1 degree, within the joint limits."""
    hand = robot.hand
    _, table_z = table_edge(SCENE_XML)
    rng = np.random.default_rng(23)
    area = shapely.box(-PACKED_HALF[0], -PACKED_HALF[1], PACKED_HALF[0], PACKED_HALF[1])
    planned, unreachable = 0, []
    for name in list_objects():
        model = load_object(name)
        grasps = hand_grasps(model, hand)
        surfaces = seen_surface_heights(model.hulls, grasps, hand)
        footprint = footprint_of(model.hulls)
        for _ in range(10):
            while True:
                xy = rng.uniform(-np.asarray(PACKED_HALF), PACKED_HALF)
                yaw = rng.uniform(-np.pi, np.pi)
                placed = shapely.affinity.translate(
                    shapely.affinity.rotate(footprint, yaw, origin=(0, 0), use_radians=True),
                    *xy)
                if area.contains(placed):
                    break
            rotation = top_down_rotation(yaw)
            for hint, surface in zip(grasps, surfaces, strict=True):
                centre = np.array([*xy, table_z]) + rotation @ [*hint.position[:2], surface]
                tcp = np.array([centre[0], centre[1],
                                float(hand.grasp_height(centre[2], table_z))])
                plan = plan_grasp(kinematics, tcp, hint.yaw + yaw)
                planned += 1
                if plan is None:
                    unreachable.append((name, tcp.round(3).tolist()))
                    continue
                q = plan["descent"][-1]
                assert np.all(q >= kinematics.lower) and np.all(q <= kinematics.upper)
                position_error, angle_error = kinematics.residual(q, tcp, hint.yaw + yaw)
                assert position_error <= IK_POSITION_TOLERANCE
                assert angle_error <= IK_ANGLE_TOLERANCE
    assert planned > 500
    assert not unreachable, unreachable[:10]


def test_a_pose_out_of_reach_is_unreachable_before_any_simulation():
    env = gym.make("PyramidGrasp-v0", object="flashlight", robot="panda", depth_noise="none")
    env.reset(seed=0)
    u = env.unwrapped
    before = u.episode.state.copy()
    # The far corner of the image, on the table 1 m from the arm's base.
    _, _, _, _, info = env.step(np.array([635.0, 5.0, 0.0, 30.0, 20.0], np.float32))
    assert info["failure"] == Failure.UNREACHABLE == "unreachable"
    assert info["timing"]["sim_steps"] == 0 and info["timing"]["motion_seconds"] == 0
    np.testing.assert_array_equal(u.episode.state, before)
    env.close()


def test_a_grasp_that_drives_the_hand_into_the_table_is_an_arm_collision(robot, scene):
    """Fingers just past the table's side edge, the TCP 6 cm below its top: the fingers
    pass beside the table, the hand's housing comes down on its edge."""
    motion = robot.motion(scene)
    assert isinstance(motion, PandaMotion)
    table = scene.model.geom("table_top")
    edge_x = scene.model.body_pos[table.bodyid[0]][0] + table.size[0]
    tcp = np.array([edge_x + 0.015, -0.15, scene.table_z - 0.06])
    pose = GraspPose(position=tcp.copy(), yaw=np.pi / 2, opening=0.03, tcp=tcp,
                     half_opening=0.02)
    assert motion.refusal(pose) is None  # reachable: the collision is found by simulating
    data = _settled_data(scene)
    result = motion.run(data, pose, np.array([scene.object_position(data)[2]]))
    assert result.arm_collision and not result.grasped
    assert judge(result).failure == Failure.ARM_COLLISION
    # The same grasp above the table is no collision (the flashlight lies elsewhere).
    tcp = np.array([edge_x - 0.2, -0.15, scene.table_z + 0.03])
    pose = GraspPose(position=tcp.copy(), yaw=np.pi / 2, opening=0.03, tcp=tcp,
                     half_opening=0.02)
    data = _settled_data(scene, xy=(-0.2, 0.1))
    result = motion.run(data, pose, np.array([scene.object_position(data)[2]]))
    assert not result.arm_collision and not result.blocked and not result.grasped


@pytest.mark.slow
def test_a_grasp_moves_the_joints_within_their_ranges_and_velocity_limits(robot, scene):
    """Every physics step of a whole grasp (approach from home, descent, close, lift,
    hold) and of the retreat: joint positions within range, speeds within Franka's."""
    model = scene.model
    joints = [model.joint(robot.part(name)) for name in ARM_JOINTS]
    dofs = [int(j.dofadr[0]) for j in joints]
    qadr = [int(j.qposadr[0]) for j in joints]
    lower, upper = np.array([j.range for j in joints]).T
    speeds, positions = [], []

    def record(data):
        speeds.append(np.abs(data.qvel[dofs]))
        positions.append(data.qpos[qadr].copy())

    motion = robot.motion(scene, frame_callback=record, frame_every=1)
    data = _settled_data(scene)
    tcp = scene.object_position(data)
    tcp[2] = scene.table_z + robot.hand.pad_floor
    pose = GraspPose(position=tcp.copy(), yaw=0.3, opening=0.03, tcp=tcp, half_opening=0.02)
    motion.run(data, pose, np.array([scene.object_position(data)[2]]))
    motion.retreat(data)
    speeds, positions = np.array(speeds), np.array(positions)
    assert len(speeds) > 300  # sampled at every ramp update (8 ms) and hold chunk
    assert np.all(speeds.max(axis=0) <= VELOCITY_LIMITS)
    assert speeds.max() > 0.3 * VELOCITY_LIMITS.min()  # it does move
    assert np.all(positions >= lower - 1e-3) and np.all(positions <= upper + 1e-3)


def test_the_arm_is_out_of_the_kinects_view_at_capture(robot, scene):
    """The home pose seen by the Kinect with its pose jittered three standard deviations
    each way: no pixel of the segmentation is the robot's."""
    model = scene.model
    data = _settled_data(scene)
    cam = scene.kinect_camera
    robot_bodies = {b for b in range(model.nbody) if model.body(b).name.startswith("panda/")}
    assert len(robot_bodies) > 9
    base_pos, base_quat = model.cam_pos[cam].copy(), model.cam_quat[cam].copy()
    pos_sigma, tilt_sigma, _ = CAMERA_JITTER
    renderer = mujoco.Renderer(model, 480, 640)
    renderer.enable_segmentation_rendering()
    seen_table = False
    try:
        for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            model.cam_pos[cam] = base_pos + 3 * pos_sigma * np.array([sy, -sx, 0.0])
            tilt = np.empty(4)
            mujoco.mju_axisAngle2Quat(tilt, np.array([sx, sy, 0.0]), 3 * tilt_sigma)
            quat = np.empty(4)
            mujoco.mju_mulQuat(quat, base_quat, tilt)
            model.cam_quat[cam] = quat
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            seg = renderer.render()
            geoms = seg[..., 0][seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM]
            bodies = set(model.geom_bodyid[np.unique(geoms)])
            assert not bodies & robot_bodies
            seen_table |= model.geom("table_top").bodyid[0] in bodies
    finally:
        model.cam_pos[cam], model.cam_quat[cam] = base_pos, base_quat
        renderer.close()
    assert seen_table


def test_the_panda_lifts_the_reference_grasp_and_reports_its_motion_time():
    env = gym.make("PyramidGrasp-v0", object="flashlight", robot="panda")
    _, info = env.reset(seed=1)
    assert info["robot"] == "panda"
    rectangles = env.unwrapped.reference_rectangles()
    assert len(rectangles) > 0
    _, reward, terminated, _, info = env.step(rectangles[0])
    assert info["success"] and reward == 1.0 and terminated
    assert info["timing"]["motion_seconds"] > 2.0  # the arm's moves take simulated time
    env.close()


def test_the_home_pose_names_every_joint_and_actuator_of_the_mjcf(robot):
    qpos, ctrl = robot.home()
    assert set(ARM_JOINTS) <= set(qpos) and set(ARM_JOINTS) <= set(ctrl)
    model = mujoco.MjModel.from_xml_path(str(robot.mjcf))
    for name, value in qpos.items():
        low, high = model.joint(name).range
        assert low <= value <= high


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["PyramidGrasp-v0", "PyramidGraspClutter-v0"])
def test_gymnasium_and_sb3_check_env_pass_with_the_panda(env_id):
    env = gym.make(env_id, robot="panda", depth_noise="none")
    check_env(env.unwrapped, skip_render_check=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its style advice (see tests/grasp_env/test_sb3_compat)
        sb3_check_env(env.unwrapped, warn=False)
    env.close()
