"""pyramid-grasp's simulated grasping environment.

``import grasp_env`` registers ``PyramidGrasp-v0`` and ``PyramidGraspClutter-v0`` and nothing
else: MuJoCo, trimesh and shapely load only when an env, an object or the metric is used, so
the numpy-only geometry (:mod:`grasp_env.geometry`) imports without them::

    import gymnasium as gym
    import grasp_env  # noqa: F401

    env = gym.make("PyramidGrasp-v0", object="flashlight")

The names below are importable from the package top; each loads its module on first use.
"""

from grasp_env import _cpu  # noqa: F401, I001  (pins the renderer before any GL context)
from grasp_env import _gl  # noqa: F401, I001  (must run before mujoco is imported)

import importlib

import gymnasium

ENV_ID = "PyramidGrasp-v0"
CLUTTER_ENV_ID = "PyramidGraspClutter-v0"

# Both envs end their episodes themselves (one grasp; a cleared table or the attempt
# limits), so neither needs a TimeLimit. gym.make_vec builds them autoresetting in the same
# step (grasp_env.vector): no action is spent on a reset.
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="grasp_env.env:PyramidGraspEnv",
                       vector_entry_point="grasp_env.vector:single_object_vector_env")
if CLUTTER_ENV_ID not in gymnasium.registry:
    gymnasium.register(id=CLUTTER_ENV_ID,
                       entry_point="grasp_env.clutter_env:PyramidGraspClutterEnv",
                       vector_entry_point="grasp_env.vector:clutter_vector_env")

# Public name -> the module that defines it (loaded lazily, PEP 562).
_LAZY = {
    "PyramidGraspEnv": "grasp_env.env",
    "PyramidGraspClutterEnv": "grasp_env.clutter_env",
    "GraspPose": "grasp_env.geometry.grasp_pose",
    "NoDepthError": "grasp_env.geometry.grasp_pose",
    "pose_to_rectangle": "grasp_env.geometry.grasp_pose",
    "rectangle_to_pose": "grasp_env.geometry.grasp_pose",
    "PAPER_OBJECTS": "grasp_env.objects",
    "ObjectLoadError": "grasp_env.objects",
    "list_objects": "grasp_env.objects",
    "load_object": "grasp_env.objects",
    "register_depth_model": "grasp_env.sensors",
    "available_depth_models": "grasp_env.sensors",
}

__all__ = ["ENV_ID", "CLUTTER_ENV_ID", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'grasp_env' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
