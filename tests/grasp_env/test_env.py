"""PyramidGrasp-v0 with real MuJoCo physics and rendering."""

import subprocess
import sys
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import grasp_env
from grasp_env.env import FAILURE_REASONS, PyramidGraspEnv
from grasp_env.sensors.kinect import KINECT_V1

FAILURES = {None, *FAILURE_REASONS}


@pytest.fixture(scope="module")
def flashlight():
    env = PyramidGraspEnv(object="flashlight", render_mode="rgb_array_list")
    yield env
    env.close()


@pytest.mark.slow
def test_registered_and_passes_gymnasium_check_env():
    env = gym.make("PyramidGrasp-v0", object="comb", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()
    # Every observation bound is finite (the intrinsics' too): no "infinity" warning.
    assert not [w for w in caught if "infinity" in str(w.message)]
    assert np.all(np.isfinite(env.observation_space["intrinsics"].high))


def test_observation_layout(flashlight):
    obs, info = flashlight.reset(seed=0)
    assert obs["rgb"].shape == (480, 640, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (480, 640) and obs["depth"].dtype == np.float32
    assert obs["intrinsics"].shape == (3, 3)
    assert obs["intrinsics"][0, 0] == pytest.approx(525.0)
    np.testing.assert_array_equal(obs["intrinsics"], KINECT_V1.intrinsics().astype(np.float32))
    valid = obs["depth"] > 0
    assert 0.5 < valid.mean() <= 1.0
    # The table is ~0.8 m below the camera, the object nearer.
    assert np.median(obs["depth"][valid]) == pytest.approx(0.8, abs=0.03)
    assert info["object"] == "flashlight"
    assert info["camera_pose"].shape == (4, 4)


@pytest.mark.slow
def test_same_seed_same_observation_and_outcome(flashlight):
    obs_a, _ = flashlight.reset(seed=7)
    rect = flashlight.reference_rectangles()[0]
    _, _, _, _, info_a = flashlight.step(rect)
    obs_b, _ = flashlight.reset(seed=7)
    _, _, _, _, info_b = flashlight.step(rect)
    assert np.array_equal(obs_a["rgb"], obs_b["rgb"])
    assert np.array_equal(obs_a["depth"], obs_b["depth"])
    for key in ("success", "grasped", "lift_height", "failure", "grasp_pose"):
        assert info_a[key] == info_b[key]
    obs_c, _ = flashlight.reset(seed=8)
    assert not np.array_equal(obs_a["depth"], obs_c["depth"])


@pytest.mark.slow
def test_step_info_and_video_frames(flashlight):
    flashlight.reset(seed=3)
    rect = flashlight.reference_rectangles()[0]
    _, reward, terminated, truncated, info = flashlight.step(rect)
    assert terminated and not truncated
    assert reward == (1.0 if info["success"] else 0.0)
    assert info["failure"] in FAILURES
    assert set(info["grasp_pose"]) == {"position", "yaw", "opening"}
    assert info["timing"]["sim_steps"] > 1000 and info["timing"]["execute_s"] > 0
    frames = flashlight.render()
    assert len(frames) > 20 and frames[0].shape == (480, 640, 3)


@pytest.mark.slow
def test_grasp_over_empty_table_misses(flashlight):
    obs, info = flashlight.reset(seed=1)
    ref = flashlight.reference_rectangles()[0]
    # 20 cm (130 px) from the object, towards the image centre's far side: bare table.
    away = np.array([319.5, 239.5]) - np.sign(ref[:2] - [319.5, 239.5]) * 130
    rect = np.array([away[0], away[1], 0.0, 60.0, 30.0], np.float32)
    _, reward, _, _, info = flashlight.step(rect)
    assert reward == 0.0 and info["failure"] == "missed" and not info["grasped"]


@pytest.mark.parametrize(
    "rect, failure",
    [
        ([5.0, 5.0, 0.0, 60.0, 30.0], "out_of_reach"),
        ([319.5, 239.5, 0.0, 400.0, 30.0], "too_wide"),
    ],
)
def test_refused_rectangles(flashlight, rect, failure):
    flashlight.reset(seed=2)
    _, reward, terminated, _, info = flashlight.step(np.array(rect, np.float32))
    assert reward == 0.0 and terminated and info["failure"] == failure


def test_no_depth_under_rectangle(flashlight):
    flashlight.reset(seed=2)
    flashlight.episode.obs["depth"][200:280, 280:360] = 0.0  # a sensor hole
    info = flashlight.execute_rectangle([319.5, 239.5, 0.0, 40.0, 30.0])
    assert info["failure"] == "no_depth"


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(4), "shape"),
        ([np.nan, 1, 0, 10, 10], "finite"),
        ([np.inf, 1, 0, 10, 10], "finite"),
        ([700.0, 100, 0, 10, 10], "outside"),
        ([100.0, -3, 0, 10, 10], "outside"),
        ([100.0, 100, 0, 0, 10], "width and height"),
        ([100.0, 100, 0, 10, -1], "width and height"),
        ([100.0, 100, 0, 0.5, 10], "width and height"),  # below the space's 1 px
        ([100.0, 100, 0, 10, 900], "width and height"),  # above its 480 px
        ("abcde", "action"),
        (["100", "100", "0", "10", "10"], "real numbers"),
        ([True, True, False, True, True], "real numbers"),
        (np.array([100, 100, 0, 10, 10], complex), "real numbers"),
    ],
)
@pytest.mark.slow
def test_malformed_action_raises_and_env_stays_usable(flashlight, action, message):
    flashlight.reset(seed=4)
    with pytest.raises(ValueError, match=message):
        flashlight.step(action)
    _, _, _, _, info = flashlight.step(flashlight.reference_rectangles()[0])
    assert info["failure"] in FAILURES


@pytest.mark.slow
def test_unstable_simulation_is_reported_and_reset_recovers(flashlight):
    flashlight.reset(seed=5)
    slot = flashlight._slot
    state = flashlight.episode.state
    # Corrupt the saved state with an absurd object velocity.
    nq = slot.scene.model.nq
    state[1 + nq + slot.scene.objects[0].qvel.start] = 1e12
    info = flashlight.execute_rectangle(flashlight.reference_rectangles()[0])
    assert info["failure"] == "sim_unstable" and not info["success"]
    flashlight.reset(seed=5)
    info = flashlight.execute_rectangle(flashlight.reference_rectangles()[0])
    assert info["failure"] != "sim_unstable"


@pytest.mark.slow
def test_angles_outside_the_range_are_wrapped_not_refused(flashlight):
    flashlight.reset(seed=4)
    rect = flashlight.reference_rectangles()[0].astype(np.float64)
    turned = rect.copy()
    turned[2] += np.pi  # the same jaw axis
    assert flashlight.execute_rectangle(turned)["grasp_pose"] == flashlight.execute_rectangle(
        rect)["grasp_pose"]


@pytest.mark.slow
def test_step_after_the_episode_or_after_close_raises(tmp_path):
    env = PyramidGraspEnv(object="cosmetic")
    with pytest.raises(RuntimeError, match="reset"):
        env.step([320, 240, 0, 50, 28])
    env.reset(seed=0)
    rect = env.reference_rectangles()[0]
    env.step(rect)
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(rect)
    env.reset(seed=0)
    env.step(rect)  # a new episode takes a step again
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.step(rect)
    with pytest.raises(RuntimeError, match="closed"):
        env.execute_rectangle(rect)
    env.reset(seed=0)  # reset after close builds the scene again
    env.close()


@pytest.mark.parametrize("kwargs, message", [
    ({"object": ""}, "object"),
    ({"object": 3}, "object"),
    ({"object": "comb", "object_mass": "heavy"}, "object_mass"),
    ({"object": "comb", "object_mass": -1.0}, "object_mass"),
    ({"object": "comb", "settle_seconds": "long"}, "settle_seconds"),
    ({"object": "comb", "settle_seconds": float("nan")}, "settle_seconds"),
    ({"object": "comb", "settle_seconds": 1e6}, r"settle_seconds must be in \[0, 5\]"),
    ({"object": "comb", "settle_seconds": 5.5}, "settle_seconds"),
    ({"object": "comb", "objects": "paper"}, "not both"),
    ({"objects": "no_such_split"}, "no_such_split"),
    ({"object": "comb", "robot": "no_such_robot"}, "robot must be one of"),
    ({"object": "comb", "camera_jitter": "yes"}, "camera_jitter"),
])
def test_construction_arguments_are_checked(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PyramidGraspEnv(**kwargs)


def test_an_hour_long_settle_is_refused_at_once():
    """MuJoCo's stepping cannot be interrupted: 1e6 s of settling would run for hours."""
    start = time.perf_counter()
    with pytest.raises(ValueError, match="settle_seconds"):
        PyramidGraspEnv(object="comb", settle_seconds=1e6)
    assert time.perf_counter() - start < 5


def test_objects_spec_draws_from_a_split():
    env = PyramidGraspEnv(objects=["comb", "cosmetic"], depth_noise="none")
    names = {env.reset(seed=s)[1]["object"] for s in range(6)}
    assert names == {"comb", "cosmetic"}
    env.close()
    assert PyramidGraspEnv(objects="paper").task.object_choices == grasp_env.PAPER_OBJECTS


def test_object_may_be_a_path(tmp_path):
    import trimesh

    path = tmp_path / "brick.stl"
    trimesh.creation.box((0.05, 0.03, 0.04)).export(path)
    env = PyramidGraspEnv(object=path)  # a pathlib.Path, not only a string
    obs, info = env.reset(seed=0)
    env.close()
    assert info["object"] == str(path) and obs["depth"].shape == (480, 640)
    with pytest.raises(ValueError, match="is a directory, not a mesh file"):
        PyramidGraspEnv(object=tmp_path)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="depth_noise"):
        PyramidGraspEnv(object="comb", depth_noise="perlin")
    with pytest.raises(ValueError, match="render_mode"):
        PyramidGraspEnv(object="comb", render_mode="human")
    with pytest.raises(ValueError, match="no_such_object"):
        PyramidGraspEnv(object="no_such_object")


def test_missing_and_garbage_mesh_files_raise_naming_the_file(tmp_path):
    missing = tmp_path / "missing.obj"
    with pytest.raises(grasp_env.ObjectLoadError, match="missing.obj"):
        gym.make("PyramidGrasp-v0", object=str(missing))
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01not a mesh at all" * 10)
    with pytest.raises(grasp_env.ObjectLoadError, match="garbage.stl"):
        gym.make("PyramidGrasp-v0", object=str(garbage))


def test_user_mesh_object(tmp_path):
    import trimesh

    path = tmp_path / "block.stl"
    trimesh.creation.box((0.05, 0.08, 0.04)).export(path)
    env = gym.make("PyramidGrasp-v0", object=str(path), depth_noise="none")
    obs, info = env.reset(seed=0)
    rects = env.unwrapped.reference_rectangles()
    assert len(rects) >= 1
    _, reward, _, _, info = env.step(rects[0])
    assert info["object"] == str(path) and reward == 1.0
    env.close()


@pytest.mark.slow
def test_random_object_is_drawn_from_the_paper_six():
    env = PyramidGraspEnv(depth_noise="none")
    names = {env.reset(seed=s)[1]["object"] for s in range(8)}
    assert names <= set(grasp_env.PAPER_OBJECTS) and len(names) >= 2
    env.close()


ASYNC_SCRIPT = """
import gymnasium as gym, numpy as np, grasp_env
envs = gym.make_vec("PyramidGrasp-v0", num_envs=2, vectorization_mode="async", object="cosmetic")
obs, _ = envs.reset(seed=0)
assert obs["rgb"].shape == (2, 480, 640, 3), obs["rgb"].shape
actions = np.tile(np.array([319.5, 239.5, 0.0, 60.0, 30.0], np.float32), (2, 1))
_, rewards, terminated, _, _ = envs.step(actions)
assert terminated.all() and rewards.shape == (2,)
envs.close()
print("ok")
"""


FORKED_AFTER_RENDER = """
import gymnasium as gym, grasp_env
if __name__ == "__main__":
    env = gym.make("PyramidGrasp-v0", object="comb")
    env.reset(seed=0)  # this process now holds an EGL context
    try:
        gym.make_vec("PyramidGrasp-v0", num_envs=2, vectorization_mode="async",
                     object="comb").reset(seed=0)
    except RuntimeError as error:
        print("refused:", "spawn" in str(error))
    vec = gym.make_vec("PyramidGrasp-v0", num_envs=2, vectorization_mode="async",
                       vector_kwargs={"context": "spawn"}, object="comb")
    obs, _ = vec.reset(seed=0)
    vec.close()
    print("spawn:", obs["depth"].shape)
"""


@pytest.mark.slow
def test_async_vector_env_after_an_env_rendered_fails_fast_or_works_with_spawn(tmp_path):
    script = tmp_path / "vec.py"  # spawned children import the main module: a real file
    script.write_text(FORKED_AFTER_RENDER)
    done = subprocess.run([sys.executable, "-W", "ignore", str(script)], capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused: True" in done.stdout and "spawn: (2, 480, 640)" in done.stdout


@pytest.mark.slow
def test_async_vector_env():
    # A fresh interpreter, as a user script runs it: forking a process that already holds
    # Mesa's GL threads (as this test process does) can deadlock the children.
    done = subprocess.run(
        [sys.executable, "-c", ASYNC_SCRIPT], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["kinect", "none"])
@pytest.mark.parametrize("name", grasp_env.PAPER_OBJECTS)
def test_reference_grasps_lift_paper_objects(name, noise):
    env = PyramidGraspEnv(object=name, depth_noise=noise)
    successes = 0
    for seed in range(20):
        env.reset(seed=seed)
        rects = env.unwrapped.reference_rectangles()
        assert len(rects) >= 1
        _, reward, _, _, info = env.step(rects[0])
        successes += reward
    env.close()
    assert successes >= 18, f"{name} ({noise}): {successes}/20 reference grasps lifted"


@pytest.mark.parametrize("name", ["scissors", "ycb:005_tomato_soup_can"])
def test_textures_change_the_colour_image_only(name):
    """randomize="none" renders the frame of the untextured scene but for its colours: the
    depth (what the grasp is planned from) is that of the same scene without any material."""
    env = PyramidGraspEnv(object=name)
    textured, _ = env.reset(seed=3)
    model = env._slot.scene.model
    model.geom_matid[:] = -1  # every material and texture off: flat geom colours
    flat, _ = env.reset(seed=3)
    np.testing.assert_array_equal(textured["depth"], flat["depth"])
    assert np.abs(textured["rgb"].astype(int) - flat["rgb"].astype(int)).mean() > 1.0
    env.close()


@pytest.mark.parametrize("options, message", [
    ({"object": "comb"}, r"unknown option\(s\) 'object'; it takes none"),
    ({"seed": 3, "layout": "pile"}, r"unknown option\(s\) 'layout', 'seed'"),
    ("comb", "reset options must be a dict or None, got str 'comb'"),
    ([("object", "comb")], "reset options must be a dict or None, got list"),
])
def test_reset_options_it_does_not_take_are_refused(flashlight, options, message):
    obs, _ = flashlight.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        flashlight.reset(seed=1, options=options)
    again, _ = flashlight.reset(seed=0, options={})  # no options at all is fine
    np.testing.assert_array_equal(again["depth"], obs["depth"])
