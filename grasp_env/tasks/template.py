"""Copy me: a new kind of episode is one module like this one.

A task implements the :class:`grasp_env.tasks.base.Task` hooks; the env base
(:class:`grasp_env.env.GraspEnv`) calls them (the order is in :mod:`grasp_env.tasks.base`)
and does everything else: the scene, the camera, the randomization, the frames, planning,
running and judging each grasp with the robot (:func:`~grasp_env.tasks.base.judge`). To add
one:

1. Copy this module to ``grasp_env/tasks/<name>.py`` and rename the class.
2. ``scene_objects``: the bodies the scene holds (one compiled scene per distinct tuple, so
   a fixed tuple never recompiles); ``scene_box`` if it needs the pile box.
3. ``initialize_episode``: place the episode's objects and let physics settle them (bounded
   durations: :func:`grasp_env.robots.motion.check_duration`); return ``reset``'s task info.
4. ``attempt_info``: what an attempt's ``info`` reports of the task (e.g. its object).
5. ``after_attempt``: what the scene does after an attempt, and the step's answer
   (:class:`~grasp_env.tasks.base.AfterAttempt`: reward, terminated, truncated, the task's
   info; ``new_frame=True`` makes the env render the next frame).
6. ``reference_rectangles``: known-good grasps for ``sim.hand`` on the frame (the built-in
   tasks' functions take the hand).
7. An env: subclass :class:`~grasp_env.env.GraspEnv` (and ``EzPickle``) with the task built
   from its arguments and a Gymnasium docstring, or use ``GraspEnv(task)`` directly; register
   it with ``gymnasium.register`` as :mod:`grasp_env` does.

:class:`RetryTask` is a working example: one object, and after a failed grasp the next one
is planned on a new frame of the object where the failure left it, up to ``max_attempts``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grasp_env.robots.motion import SimulationUnstable
from grasp_env.tasks.base import (
    AfterAttempt,
    EpisodeRecord,
    Failure,
    Outcome,
    Simulation,
    success_reward,
)
from grasp_env.tasks.clutter import SETTLE_S, settle
from grasp_env.tasks.single import SingleObjectTask, reference_rectangles


class RetryTask:
    """One object; attempts until one lifts it or ``max_attempts`` have failed.

    Args:
        object_choices: The objects an episode draws from (one per episode).
        max_attempts: Failed attempts that truncate the episode.
    """

    scene_box = None

    def __init__(self, object_choices: Sequence[str], max_attempts: int = 3):
        if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) \
                or max_attempts < 1:
            raise ValueError(f"max_attempts must be a whole number >= 1, got {max_attempts!r}")
        self._single = SingleObjectTask(object_choices)  # its spawning and settling
        self.object_names = self._single.object_names
        self.max_attempts = max_attempts
        self._attempts = 0

    def scene_objects(self, rng: np.random.Generator) -> tuple[str, ...]:
        return self._single.scene_objects(rng)

    def initialize_episode(self, sim: Simulation, rng: np.random.Generator) -> dict:
        self._attempts = 0
        return self._single.initialize_episode(sim, rng)

    def attempt_info(self, info: dict, outcome: Outcome | None, sim: Simulation) -> dict:
        return self._single.attempt_info(info, outcome, sim)

    def after_attempt(self, sim: Simulation, outcome: Outcome | None,
                      info: dict) -> AfterAttempt:
        """A failure leaves the object where it is for the next attempt: the robot goes
        home, the object settles, and the env renders a new frame. The episode ends with a
        lift (terminated) or after ``max_attempts`` failures (truncated)."""
        del info
        self._attempts += 1
        lifted = outcome is not None and outcome.success
        truncated = not lifted and self._attempts >= self.max_attempts
        answer = {"reward": success_reward(outcome), "terminated": lifted,
                  "truncated": truncated, "info": {"attempts": self._attempts}}
        if lifted:
            return AfterAttempt(**answer)
        if outcome is None or outcome.failure == Failure.SIM_UNSTABLE:
            sim.restore()
            return AfterAttempt(**answer, new_frame=outcome is not None)
        try:
            steps = sim.motion.retreat(sim.data)
            steps += settle(sim.scene, sim.data, range(len(sim.scene.objects)), SETTLE_S)
        except SimulationUnstable:
            sim.restore()  # the scene broke: the episode cannot go on
            return AfterAttempt(**{**answer, "truncated": True}, new_frame=True)
        return AfterAttempt(**answer, new_frame=True, sim_steps=steps)

    def reference_rectangles(self, sim: Simulation,
                             record: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
        depth = record.obs["depth"]
        return reference_rectangles(
            [sim.model_of(name) for name in record.objects], record.object_poses,
            record.obs["intrinsics"], record.camera_pose, (depth.shape[1], depth.shape[0]),
            sim.hand)
