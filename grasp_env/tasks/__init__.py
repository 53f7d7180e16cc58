"""The tasks of the grasp envs: the rules of an episode (:mod:`grasp_env.tasks.base`).

:class:`~grasp_env.tasks.single.SingleObjectTask` is the paper's one-object, one-grasp
episode (``PyramidGrasp-v0``), :class:`~grasp_env.tasks.clutter.ClutterTask` VGN's
clear-the-table rounds (``PyramidGraspClutter-v0``); :mod:`grasp_env.tasks.template` is the
one to copy for a new kind of episode.
"""

from grasp_env.tasks.base import (
    SUCCESS_LIFT,
    AfterAttempt,
    EpisodeRecord,
    Failure,
    Outcome,
    Simulation,
    Task,
    judge,
)

__all__ = ["SUCCESS_LIFT", "AfterAttempt", "EpisodeRecord", "Failure", "Outcome", "Simulation",
           "Task", "judge"]
