"""Agents grasp with the hand they are given: the env's, through every runner."""

import numpy as np
import pytest

import agents
from agents.search.registry import hand_agent
from agents.search.space import DEFAULT_SIZES, frame_scale, hand_sizes
from grasp_env.env import PyramidGraspEnv
from grasp_env.geometry.camera import PinholeCamera
from grasp_env.geometry.grasp_pose import rectangle_to_pose
from grasp_env.hand import HandGeometry
from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects import PAPER_OBJECTS
from grasp_env.robots import available_robots, make_robot

SHIPPED = ("global", "cascade", "pyramid-2", "pyramid-3", "dense", "random")
SMALL = HandGeometry(max_opening=0.06, pad_thickness=0.01, pad_length=0.03, pad_height=0.03,
                     palm_height=0.08, palm_half_size=(0.05, 0.02, 0.01))


def test_make_gives_the_agent_its_hand_and_its_clearance_checks_that_hand():
    agent = agents.make("pyramid-3", hand=SMALL.as_dict())
    assert agent.hand == SMALL and agent.clearance.geometry() == SMALL
    agent.set_hand(None)
    assert agent.hand is None and agent.clearance.geometry() == reference_hand()
    assert agents.make("dense", hand=SMALL).clearance.geometry() == SMALL
    with pytest.raises(ValueError, match="a hand must be"):
        agents.make("global", hand={"max_opening": 0.1})


def test_the_same_hand_again_keeps_what_the_agent_made_for_it():
    """Runners hand the hand over after every reset: the same one rebuilds nothing."""
    agent = agents.make("pyramid-3", hand=SMALL)
    clearance = agent.clearance
    agent.set_hand(SMALL.as_dict())
    assert agent.clearance is clearance
    agent.set_hand(None)
    assert agent.clearance is not clearance and agent.clearance.geometry() == reference_hand()


def test_the_papers_sizes_follow_the_hand_and_the_frames_scale():
    agent = agents.make("global")
    assert agent.space_for(525.0, 0.8).sizes == DEFAULT_SIZES  # the paper's, exactly
    assert agent.space_for(525.0, 0.805).sizes == DEFAULT_SIZES  # the camera's jitter
    # 64 px is 10.2 cm at 0.84 m, wider than the hand opens: clipped, whatever came before
    far = agent.space_for(525.0, 0.84).sizes
    assert far[:-1] == DEFAULT_SIZES[:-1] and far[-1][1] == DEFAULT_SIZES[-1][1]
    assert far[-1][0] == pytest.approx(reference_hand().max_opening * 525.0 / 0.84)
    assert agent.space_for(525.0, 0.8).sizes == DEFAULT_SIZES  # and back
    assert frame_scale(262.5, 0.8) == 0.5 and frame_scale(1050.0, 0.8) == 2.0
    half = agent.space_for(262.5, 0.8)
    np.testing.assert_allclose(half.sizes, np.array(DEFAULT_SIZES) / 2)
    assert half.step == 2 and agent.space_for(1050.0, 0.8).step == 8  # 6 mm on the table
    agent.set_hand(SMALL)
    widths = np.array(agent.space_for(525.0, 0.8).sizes)[:, 0]
    assert widths.max() <= SMALL.max_opening * 525.0 / 0.8  # none too wide at the table
    np.testing.assert_allclose(widths, np.array(DEFAULT_SIZES)[:, 0] * 0.6)
    # Given sizes are pixels, whatever the hand.
    given = agents.make("global", sizes=((40.0, 20.0),))
    given.set_hand(SMALL)
    assert given.space_for(262.5, 0.8).sizes == ((40.0, 20.0),)
    # Clipping folds the widths a hand cannot open into its widest.
    clipped = hand_sizes(DEFAULT_SIZES, reference_hand(), reference_hand(), 2.0, 100.0)
    assert [w for w, _ in clipped] == [72.0, 100.0]


@pytest.mark.slow
@pytest.mark.parametrize("robot", available_robots())
def test_no_shipped_agent_searches_a_rectangle_too_wide_for_the_robots_hand(robot):
    built = {spec: agents.make(spec) for spec in SHIPPED}
    for obj in PAPER_OBJECTS:
        env = PyramidGraspEnv(object=obj, robot=robot)
        obs, info = env.reset(seed=3)
        hand = HandGeometry.from_dict(info["hand"])
        assert hand == env.unwrapped.hand == make_robot(robot).hand
        for spec, agent in built.items():
            hand_agent(agent, info["hand"])
            agent.reset(seed=0)
            result = agent.search(obs)
            if not result.found:
                continue
            pose = rectangle_to_pose(result.rectangle, obs["depth"], obs["intrinsics"],
                                     info["camera_pose"], hand)
            assert not hand.too_wide(pose.opening), (robot, obj, spec, pose.opening)
        env.close()


def _frame_env(obj: str, scale: float) -> PyramidGraspEnv:
    """``obj``'s env rendering a Kinect of ``scale`` times its resolution (and focal)."""
    env = PyramidGraspEnv(object=obj, camera_jitter=False)
    base = env.camera
    env.camera = PinholeCamera(int(base.width * scale), int(base.height * scale),
                               base.focal_px * scale)
    env.intrinsics = env.camera.intrinsics().astype(np.float32)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("obj, same_spot", [("cosmetic", True), ("comb", False)])
def test_a_frame_at_half_and_twice_the_resolution_finds_a_grasp_that_lifts(obj, same_spot):
    """At 0.5x and 2x (consistent intrinsics) pyramid-3 finds a grasp and it lifts; on a
    compact object it is the same spot, within a step of the coarser frame's grid each way
    (a comb scores alike along its length: another spot on it, which lifts too)."""
    poses = {}
    for scale in (1.0, 0.5, 2.0):
        env = _frame_env(obj, scale)
        obs, info = env.reset(seed=0)
        assert obs["depth"].shape == (int(480 * scale), int(640 * scale))
        result = agents.make("pyramid-3", hand=info["hand"]).search(obs)
        assert result.found, scale
        poses[scale] = rectangle_to_pose(result.rectangle, obs["depth"], obs["intrinsics"],
                                         info["camera_pose"])
        _, _, _, _, step = env.step(result.rectangle)
        assert step["success"], (scale, step["failure"])
        env.close()
    for scale in (0.5, 2.0):
        step_m = 4 * 0.8 / 525.0 / min(scale, 1.0)  # the coarser frame's centre step
        moved = np.linalg.norm(poses[scale].position[:2] - poses[1.0].position[:2])
        assert moved <= np.sqrt(2) * step_m or not same_spot, (scale, moved)


def test_the_env_publishes_its_robot_and_hand_at_reset_and_step():
    env = PyramidGraspEnv(object="comb")
    _, reset_info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(env.unwrapped.reference_rectangles()[0])
    env.close()
    for info in (reset_info, step_info):
        assert info["robot"] == "gantry"
        assert info["hand"] == env.unwrapped.hand.as_dict() == make_robot("gantry").hand.as_dict()
        assert all(isinstance(v, float) for k, v in info["hand"].items() if k != "palm_half_size")


@pytest.mark.slow
def test_a_narrower_hand_gets_references_where_the_catalogues_are_too_wide():
    from grasp_env.objects import load_object
    from grasp_env.objects.grasp_hints import hand_grasps, max_hint_opening

    orange, hand = load_object("ycb:017_orange"), make_robot("panda").hand
    assert not [g for g in orange.grasps if g.opening < max_hint_opening(hand)]
    grasps = hand_grasps(orange, hand)
    assert grasps and all(g.opening < max_hint_opening(hand) for g in grasps)
