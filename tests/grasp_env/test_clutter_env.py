"""PyramidGraspClutter-v0: clear-the-table episodes with real MuJoCo physics and rendering."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import grasp_env  # noqa: F401  (registers the envs)
from grasp_env.clutter_env import PyramidGraspClutterEnv
from grasp_env.env import FAILURE_REASONS
from grasp_env.objects import PAPER_OBJECTS, load_object
from grasp_env.robots import make_robot
from grasp_env.scene import build_scene, parking_spot
from grasp_env.tasks.clutter import WORKSPACE_HALF, ClutterTask

FAILURES = {None, *FAILURE_REASONS}
# A rectangle on bare table 27 cm right of the centre, beyond the packed area and the
# pile box but within reach: a grasp that closes on nothing.
MISS = np.array([500.0, 240.0, 0.0, 50.0, 28.0], np.float32)


def oracle_round(env, seed):
    """Play one round with the best reference rectangle each step; returns the last info."""
    env.reset(seed=seed)
    while True:
        rects, _ = env.unwrapped.reference_rectangles()
        action = rects[0] if len(rects) else MISS
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info


@pytest.fixture(scope="module")
def paper_pile():
    env = gym.make("PyramidGraspClutter-v0", layout="pile", objects="paper")
    yield env
    env.close()


@pytest.mark.slow
def test_reference_oracle_clears_paper_piles(paper_pile):
    infos = [oracle_round(paper_pile, seed) for seed in range(10)]
    declutter = np.mean([info["declutter_rate"] for info in infos])
    assert declutter >= 0.8, [(i["declutter_rate"], i["grasp_success_rate"]) for i in infos]
    for info in infos:
        assert 0.0 <= info["grasp_success_rate"] <= 1.0
        assert info["objects_remaining"] + info["objects_fallen"] <= 5


@pytest.mark.slow
def test_registered_and_passes_check_env():
    env = gym.make("PyramidGraspClutter-v0", layout="packed", n_objects=2,
                   objects=["comb", "cosmetic", "ycb:061_foam_brick"])
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.slow
def test_same_seed_same_round_and_different_seeds_differ(paper_pile):
    def play(seed):
        obs, info = paper_pile.reset(seed=seed)
        frames, infos = [obs], [info["objects"]]
        for _ in range(2):
            rects, _ = paper_pile.unwrapped.reference_rectangles()
            obs, reward, terminated, truncated, step_info = paper_pile.step(rects[0])
            frames.append(obs)
            infos.append((reward, terminated, truncated, step_info["grasped_object"],
                          step_info["failure"], step_info["objects_remaining"],
                          step_info["timing"]["sim_steps"]))
            if terminated or truncated:
                break
        return frames, infos

    frames_a, infos_a = play(3)
    frames_b, infos_b = play(3)
    assert infos_a == infos_b
    for a, b in zip(frames_a, frames_b, strict=True):
        np.testing.assert_array_equal(a["rgb"], b["rgb"])
        np.testing.assert_array_equal(a["depth"], b["depth"])
    other, _ = paper_pile.reset(seed=4)
    assert not np.array_equal(other["depth"], frames_a[0]["depth"])


@pytest.mark.slow
def test_a_lifted_object_leaves_and_the_next_frame_shows_the_rest(paper_pile):
    obs, info = paper_pile.reset(seed=0)
    assert len(info["objects"]) == 5 and set(info["objects"]) <= set(PAPER_OBJECTS)
    rects, owners = paper_pile.unwrapped.reference_rectangles()
    assert len(rects) == len(owners) > 0 and owners.max() < 5
    after, reward, terminated, truncated, step_info = paper_pile.step(rects[0])
    assert step_info["success"] and reward == 1.0
    assert step_info["grasped_object"] == info["objects"][owners[0]]
    assert step_info["objects_remaining"] == info["objects_remaining"] - 1
    assert not terminated and not truncated
    # The object is gone from the new frame: fewer pixels stand above the table.
    table = np.median(obs["depth"][obs["depth"] > 0])
    raised = [np.count_nonzero((o["depth"] > 0) & (o["depth"] < table - 0.01))
              for o in (obs, after)]
    assert raised[1] < raised[0]
    rects_after, owners_after = paper_pile.unwrapped.reference_rectangles()
    assert owners[0] not in set(owners_after.tolist())


def test_clear_table_terminates_with_the_rates():
    env = PyramidGraspClutterEnv(layout="packed", n_objects=1, objects=["flashlight"])
    env.reset(seed=0)
    rects, owners = env.reference_rectangles()
    _, reward, terminated, truncated, info = env.step(rects[0])
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info["objects_remaining"] == 0
    assert info["grasp_success_rate"] == 1.0 and info["declutter_rate"] == 1.0
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(rects[0])
    env.close()


@pytest.mark.slow
def test_consecutive_failures_and_attempt_limit_truncate():
    env = PyramidGraspClutterEnv(layout="packed", n_objects=2, objects="paper")
    env.reset(seed=1)
    _, _, terminated, truncated, info = env.step(MISS)
    assert (terminated, truncated) == (False, False) and info["failure"] == "missed"
    assert "declutter_rate" not in info
    _, _, terminated, truncated, info = env.step(MISS)
    assert (terminated, truncated) == (False, True)
    assert info["grasp_success_rate"] == 0.0 and info["declutter_rate"] == 0.0
    env.close()

    env = PyramidGraspClutterEnv(layout="packed", n_objects=2, objects="paper",
                                 max_attempts=1, max_consecutive_failures=3)
    env.reset(seed=1)
    _, _, terminated, truncated, info = env.step(MISS)
    assert (terminated, truncated) == (False, True) and info["attempts"] == 1
    assert info["failure"] in FAILURES
    env.close()


def test_fallen_objects_are_parked_and_the_rest_stay():
    task = ClutterTask(layout="packed", n_objects=2, objects=["comb", "cosmetic"])
    scene = build_scene([load_object(name) for name in task.bodies], robot=make_robot("gantry"))
    import mujoco

    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key)
    task.spawn(scene, data, np.random.default_rng(0), (0, 1))
    assert task.fallen(scene, data, [0, 1]) == []
    # Off the table's edge (outside the workspace) and below the table top: both fallen.
    data.qpos[scene.objects[0].qpos][:3] = [WORKSPACE_HALF[0] + 0.05, 0.0, scene.table_z]
    data.qpos[scene.objects[1].qpos][:3] = [0.0, 0.0, scene.table_z - 0.3]
    mujoco.mj_forward(scene.model, data)
    assert task.fallen(scene, data, [0, 1]) == [0, 1]
    scene.park(data, 0)
    mujoco.mj_step(scene.model, data, nstep=200)
    np.testing.assert_allclose(scene.object_position(data, 0), parking_spot(0), atol=1e-9)
    assert scene.is_parked(data, 0) and not scene.is_parked(data, 1)


@pytest.mark.slow
def test_reset_counts_every_object_on_the_table_or_fallen(paper_pile):
    for seed in range(3):
        obs, info = paper_pile.reset(seed=seed)
        assert info["objects_remaining"] + info["objects_fallen"] == 5


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"layout": "heap"}, "layout must be one of"),
        ({"n_objects": 0}, "n_objects must be a whole number"),
        ({"n_objects": 2.5}, "n_objects must be a whole number"),
        ({"max_attempts": 0}, "max_attempts must be"),
        ({"max_consecutive_failures": True}, "max_consecutive_failures must be"),
        ({"objects": "everything"}, "unknown object 'everything'"),
        ({"objects": []}, "at least one object"),
        ({"objects": ["flashlight", "no_such_thing"]}, "unknown object 'no_such_thing'"),
        ({"objects": ["/no/such/mesh.obj"]}, "not found"),
        ({"n_objects": 60}, "n_objects=60 do not fit a pile layout"),
        ({"n_objects": 40, "layout": "packed", "objects": "paper"},
         "n_objects=40 do not fit a packed layout"),
        ({"depth_noise": "sonar"}, "depth"),
    ],
)
@pytest.mark.slow
def test_bad_requests_fail_before_any_simulation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PyramidGraspClutterEnv(**kwargs)


def test_an_object_too_big_for_the_packed_area_is_named(tmp_path):
    import trimesh

    path = tmp_path / "plank.stl"
    trimesh.creation.box((0.5, 0.05, 0.03)).export(path)
    with pytest.raises(ValueError, match="plank.stl' does not fit the packed layout"):
        PyramidGraspClutterEnv(layout="packed", n_objects=1, objects=[str(path)])
    # The pile takes it (it just may not be liftable).
    env = PyramidGraspClutterEnv(layout="pile", n_objects=1, objects=[str(path)])
    _, info = env.reset(seed=0)
    assert info["objects_remaining"] + info["objects_fallen"] == 1
    env.close()


@pytest.mark.slow
def test_compiled_scenes_are_bounded_and_rebuilt_identically():
    from grasp_env.env import MAX_SCENES

    env = PyramidGraspClutterEnv(n_objects=2)
    first, _ = env.reset(seed=0)
    for seed in range(1, MAX_SCENES + 3):  # new object sets push seed 0's scene out
        env.reset(seed=seed)
    assert len(env._slots) <= MAX_SCENES
    again, _ = env.reset(seed=0)
    assert np.array_equal(first["depth"], again["depth"])
    assert np.array_equal(first["rgb"], again["rgb"])
    env.close()


@pytest.mark.parametrize("options, message", [
    ({"layout": "packed"}, r"PyramidGraspClutterEnv.reset: unknown option\(s\) 'layout'"),
    (3, "reset options must be a dict or None, got int 3"),
])
def test_reset_options_it_does_not_take_are_refused(options, message):
    env = gym.make("PyramidGraspClutter-v0", layout="pile", objects="paper")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)  # refused before any scene is built
    env.close()


def test_a_packed_request_no_draw_of_which_stands_apart_is_refused_when_made():
    # 10 of the paper's objects pass the area bound (the 10 smallest fill under half the
    # area) but no draw of them stands apart: the reset failed after 20 draws (~22 s).
    with pytest.raises(ValueError, match="n_objects=10 could not be stood apart in the packed "
                                         "layout's 0.44 x 0.34 m area in any of 4 draws"):
        PyramidGraspClutterEnv(layout="packed", n_objects=10, objects="paper")
