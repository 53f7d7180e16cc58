"""grasp_env.vector: gym.make_vec of the one-step envs spends no action on a reset."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import grasp_env  # noqa: F401  (registers the envs)
from grasp_env.env import PyramidGraspEnv
from grasp_env.vector import make_vector_env


def test_every_step_of_a_make_vec_loop_executes_its_grasp():
    """With Gymnasium's default (next-step) autoreset every other step would be a reset
    step: its action dropped, no grasp in its info."""
    envs = gym.make_vec("PyramidGrasp-v0", num_envs=2, object="cosmetic", depth_noise="none")
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    envs.reset(seed=0)
    action = np.tile(np.array([319.5, 239.5, 0.0, 60.0, 30.0], np.float32), (2, 1))
    for _ in range(3):
        _, rewards, terminated, truncated, infos = envs.step(action)
        assert terminated.all() and not truncated.any()
        # The episode's last info (the grasp's) as SAME_STEP reports it beside the reset's.
        assert infos["_final_info"].all(), "a step whose action was dropped"
        final = infos["final_info"]
        assert final["_grasp_pose"].all() and np.isfinite(final["lift_height"]).all()
        assert rewards.shape == (2,) and infos["_object"].all()  # the next episode's reset
    envs.close()


def test_the_env_declares_same_step_autoreset():
    assert PyramidGraspEnv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_a_vector_env_needs_a_count():
    with pytest.raises(ValueError, match="num_envs"):
        make_vector_env("PyramidGrasp-v0", 0)


ACTION = np.array([[319.5, 239.5, 0.0, 60.0, 30.0]], np.float32)


def _grasps_executed(envs, steps=2):
    """Of ``steps`` real vector steps, how many executed their grasp (a finished episode)."""
    envs.reset(seed=0)
    return sum(bool(envs.step(ACTION)[2][0]) for _ in range(steps))


def test_sync_make_vec_with_next_step_autoreset_warns_that_it_drops_actions():
    with pytest.warns(UserWarning, match="every other step's action is dropped.*SAME_STEP"):
        envs = gym.make_vec("PyramidGrasp-v0", num_envs=1, vectorization_mode="sync",
                            object="cosmetic", depth_noise="none")
    assert _grasps_executed(envs) == 1  # what the warning says: the second step was a reset
    envs.close()


def test_sync_make_vec_with_same_step_autoreset_executes_every_grasp_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        envs = gym.make_vec("PyramidGrasp-v0", num_envs=1, vectorization_mode="sync",
                            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
                            object="cosmetic", depth_noise="none")
        assert _grasps_executed(envs) == 2
    envs.close()
