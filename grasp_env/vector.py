"""Vector envs of the grasp envs that spend no action on a reset.

A ``PyramidGrasp-v0`` episode is one step. Gymnasium's default autoreset (``NEXT_STEP``)
resets a finished copy on the *next* call of ``step`` and ignores that call's action, so
half of a vector loop's actions would be dropped; ``SAME_STEP`` resets within the step that
ended the episode (the envs declare it in ``metadata["autoreset_mode"]``). Both envs are
registered with :func:`make_vector_env` as their ``vector_entry_point``, so
``gym.make_vec(id, num_envs)`` builds it; with ``vectorization_mode="sync"`` or
``"async"`` pass ``vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}``:
without it each copy warns when it is made (:func:`warn_if_built_to_drop_actions`).
"""

from __future__ import annotations

import sys
import warnings
import weakref

import gymnasium as gym
from gymnasium.vector import AutoresetMode

_WARNED: weakref.WeakSet = weakref.WeakSet()
_FRAMES_UP = 16  # make_vec -> Sync/AsyncVectorEnv.__init__ -> gym.make -> wrappers -> env


def warn_if_built_to_drop_actions(env_name: str) -> None:
    """Warn (once per vector env) when the env being made is a copy inside a Gymnasium
    vector env that autoresets on the next step: that vector env would spend every other
    action of a one-step episode on a reset, without a word. Gymnasium gives a sub-env no
    handle on its vector env, so the constructing one is found on the call stack."""
    frame = sys._getframe(1)
    for _ in range(_FRAMES_UP):
        if frame is None:
            return
        owner = frame.f_locals.get("self")
        if isinstance(owner, gym.vector.VectorEnv):
            if (getattr(owner, "autoreset_mode", None) == AutoresetMode.NEXT_STEP
                    and owner not in _WARNED):
                _WARNED.add(owner)
                warnings.warn(
                    f"{env_name} in a {type(owner).__name__} with next-step autoreset: every "
                    "other step's action is dropped for a reset (each episode is one step). "
                    "Leave vectorization_mode out of gym.make_vec, or pass vector_kwargs="
                    "{'autoreset_mode': gym.vector.AutoresetMode.SAME_STEP}", stacklevel=2)
            return
        frame = frame.f_back


def make_vector_env(env_id: str, num_envs: int = 1, asynchronous: bool = False,
                    **env_kwargs) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id`` (made with ``env_kwargs``) in a sync (or, with
    ``asynchronous``, an async) vector env that autoresets in the same step."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
    kind = gym.vector.AsyncVectorEnv if asynchronous else gym.vector.SyncVectorEnv
    return kind([lambda: gym.make(env_id, **env_kwargs) for _ in range(num_envs)],
                autoreset_mode=AutoresetMode.SAME_STEP)


def single_object_vector_env(num_envs: int = 1, **kwargs) -> gym.vector.VectorEnv:
    """``PyramidGrasp-v0``'s ``vector_entry_point`` (:func:`make_vector_env`)."""
    return make_vector_env("PyramidGrasp-v0", num_envs, **kwargs)


def clutter_vector_env(num_envs: int = 1, **kwargs) -> gym.vector.VectorEnv:
    """``PyramidGraspClutter-v0``'s ``vector_entry_point`` (:func:`make_vector_env`)."""
    return make_vector_env("PyramidGraspClutter-v0", num_envs, **kwargs)
