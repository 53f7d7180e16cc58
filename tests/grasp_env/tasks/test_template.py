"""grasp_env.tasks.template: a new kind of episode on the env base, without touching it."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from grasp_env.env import GraspEnv
from grasp_env.tasks.base import Task
from grasp_env.tasks.template import RetryTask

MISS = np.array([500.0, 240.0, 0.0, 50.0, 28.0], np.float32)  # bare table, within reach


@pytest.fixture(scope="module")
def retry_env():
    env = GraspEnv(RetryTask(["cosmetic"], max_attempts=2), depth_noise="none")
    yield env
    env.close()


def test_the_template_is_a_task_and_the_base_runs_it(retry_env):
    assert isinstance(retry_env.task, Task)
    check_env(retry_env, skip_render_check=True)


def test_failed_attempts_get_new_frames_until_the_limit(retry_env):
    retry_env.reset(seed=0)
    _, reward, terminated, truncated, info = retry_env.step(MISS)
    assert (reward, terminated, truncated, info["attempts"]) == (0.0, False, False, 1)
    assert info["failure"] == "missed" and "settle_s" in info["timing"]
    _, _, terminated, truncated, info = retry_env.step(MISS)
    assert not terminated and truncated and info["attempts"] == 2
    with pytest.raises(RuntimeError, match="episode is over"):
        retry_env.step(MISS)


def test_a_lift_ends_the_episode(retry_env):
    retry_env.reset(seed=1)
    retry_env.step(MISS)  # the object stays where it is: its references still hold
    _, reward, terminated, truncated, info = retry_env.step(retry_env.reference_rectangles()[0])
    assert reward == 1.0 and terminated and not truncated and info["object"] == "cosmetic"


def test_a_bad_limit_is_refused():
    with pytest.raises(ValueError, match="max_attempts"):
        RetryTask(["comb"], max_attempts=0)
    with pytest.raises(ValueError, match="Task"):
        GraspEnv(object())
