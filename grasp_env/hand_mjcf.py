"""A hand's sizes read off its MJCF, and the reference hand the object catalogue plans for.

A robot reads its :class:`~grasp_env.hand.HandGeometry` from its model
(:func:`hand_from_mjcf`) and hands it down: the env, the tasks, the grasp hints and the
agents take it as data and never import :mod:`grasp_env.robots`. The catalogue's grasps
and the generated objects' sizes are planned once for the :func:`reference_hand` (the
gantry gripper's, the default robot's); another hand re-plans them
(:func:`grasp_env.objects.grasp_hints.hand_grasps`). Importing this module loads no
simulator (reading a model does).
"""

from __future__ import annotations

import functools

from grasp_env.hand import HandGeometry
from grasp_env.paths import asset_path

REFERENCE_HAND_MJCF = asset_path("robots/gantry/gantry.xml")
"""The model of the hand the object catalogue's grasps are planned for."""


@functools.cache
def hand_from_mjcf(path: str) -> HandGeometry:
    """A parallel-jaw hand's :class:`~grasp_env.hand.HandGeometry` from its MJCF: the geoms
    ``left_pad`` and ``palm`` and the slide joints ``left_finger`` and ``right_finger``
    (each joint's position is its pad's inner face), with the hand's frame the TCP's.
    Compiled once per file."""
    import mujoco

    model = mujoco.MjSpec.from_file(str(path)).compile()
    pad, palm = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
                 for name in ("left_pad", "palm"))
    fingers = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
               for name in ("left_finger", "right_finger")]
    if min(pad, palm, *fingers) < 0:
        raise RuntimeError(f"{path} lacks the 'left_pad' or 'palm' geom or the finger joints")
    half = model.geom_size[pad]
    # A finger's joint position is its pad's inner face (the pad sits half its thickness
    # out): what max_opening, the grasp script and the clearance check all assume.
    if abs(model.geom_pos[pad][0] - half[0]) > 1e-9:
        raise RuntimeError(f"{path}: 'left_pad' must sit half its thickness from its finger's "
                           "joint, so that the joint position is the pad's inner face")
    return HandGeometry(
        max_opening=float(sum(model.jnt_range[j][1] for j in fingers)),
        pad_thickness=float(2 * half[0]),
        pad_length=float(2 * half[1]),
        pad_height=float(2 * half[2]),
        palm_height=float(model.geom_pos[palm][2]),  # the hand's frame is the TCP's
        palm_half_size=tuple(float(v) for v in model.geom_size[palm]),
    )


def reference_hand() -> HandGeometry:
    """The hand the catalogue's grasps are planned for (:data:`REFERENCE_HAND_MJCF`)."""
    return hand_from_mjcf(str(REFERENCE_HAND_MJCF))
