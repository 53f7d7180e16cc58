"""grasp_env.tasks.base: the Task protocol's hooks, which every built-in task implements."""

import inspect

import pytest

from grasp_env.tasks.base import AfterAttempt, Outcome, Task, success_reward
from grasp_env.tasks.clutter import ClutterTask
from grasp_env.tasks.single import SingleObjectTask
from grasp_env.tasks.template import RetryTask

HOOKS = {"scene_objects", "initialize_episode", "attempt_info", "after_attempt",
         "reference_rectangles"}


def test_the_protocol_has_five_hooks():
    hooks = {name for name, member in vars(Task).items()
             if inspect.isfunction(member) and not name.startswith("_")}
    assert hooks == HOOKS


@pytest.mark.parametrize("task", [SingleObjectTask(["comb"]), ClutterTask(objects=["comb"]),
                                  RetryTask(["comb"])])
def test_every_built_in_task_is_a_task_without_the_old_hooks(task):
    assert isinstance(task, Task)
    assert not {"judge", "episode_end", "step_info", "reward", "outcome"} & set(dir(task))


def test_after_attempt_answers_the_step():
    after = AfterAttempt(reward=1.0, terminated=True)
    assert (after.truncated, after.info, after.new_frame, after.sim_steps) == (False, {},
                                                                                False, 0)
    assert success_reward(Outcome(True, None, 0)) == 1.0
    assert success_reward(Outcome(False, "missed", None)) == success_reward(None) == 0.0
