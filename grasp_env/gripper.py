"""The parallel-jaw gripper's dimensions, read from its MJCF (``assets/gripper.xml``).

The MJCF is the one source of the pad size and the finger travel; everything that plans
grasps (the reference grasps of :mod:`grasp_env.objects`, the grasp script of
:mod:`grasp_env.execution`, the env's opening check) asks :func:`gripper_geometry` instead
of repeating the numbers. The rule that places the pads below the surface the rectangle
sees is defined here too, since both the planner and the script follow it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from grasp_env.paths import asset_path

GRASP_DEPTH = 0.02  # pad centres go this far below the surface the jaws close around ...
PAD_FLOOR_CLEARANCE = 0.002  # ... but the pad bottoms stay this far above the table
OPENING_MARGIN = 0.01  # the jaws open this much wider than the grasp asks


@dataclass(frozen=True)
class GripperGeometry:
    """Sizes of the parallel-jaw gripper (metres), as compiled from its MJCF.

    Attributes:
        max_opening: Distance between the pads' inner faces when fully open.
        pad_thickness: Pad extent along the closing direction.
        pad_length: Pad extent across the closing direction (the rectangle's ``height``).
        pad_height: Pad extent along the vertical.
        palm_height: Height of the palm's centre above the TCP (the palm collides, so a
            grasp that lowers it onto the object is blocked).
        palm_half_size: The palm box's half sizes: along the closing direction, across it,
            vertical.
    """

    max_opening: float
    pad_thickness: float
    pad_length: float
    pad_height: float
    palm_height: float
    palm_half_size: tuple[float, float, float]

    @property
    def jaw_clearance(self) -> float:
        """Distance from the TCP to each open pad's inner face."""
        return self.max_opening / 2

    @property
    def pad_floor(self) -> float:
        """Lowest height of the pad centres above the table."""
        return self.pad_height / 2 + PAD_FLOOR_CLEARANCE

    def half_opening(self, opening):
        """How far each open pad's inner face stands from the TCP when the jaws open for a
        grasp of ``opening`` (metres): :data:`OPENING_MARGIN` wider, at most fully open."""
        return np.minimum(0.5 * (np.asarray(opening) + OPENING_MARGIN), self.max_opening / 2)

    def grasp_height(self, surface_z, table_z: float = 0.0):
        """Height of the pad centres for a grasp whose jaws close around ``surface_z``
        (a number or an array of them)."""
        return np.maximum(np.asarray(surface_z) - GRASP_DEPTH, table_z + self.pad_floor)


@functools.cache
def gripper_geometry() -> GripperGeometry:
    """The gripper's sizes, compiled once per process from ``gripper.xml``.

    MuJoCo is imported here, not at the top: the search agents' finger-clearance check
    reads these sizes, and importing the agents loads no simulator.
    """
    import mujoco

    model = mujoco.MjSpec.from_file(str(asset_path("gripper.xml"))).compile()
    pad, palm = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
                 for name in ("left_pad", "palm"))
    fingers = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
               for name in ("left_finger", "right_finger")]
    if min(pad, palm, *fingers) < 0:
        raise RuntimeError("gripper.xml lacks the 'left_pad' or 'palm' geom or the finger joints")
    half = model.geom_size[pad]
    # A finger's joint position is its pad's inner face (the pad sits half its thickness
    # out): what max_opening, the grasp script and the clearance check all assume.
    if abs(model.geom_pos[pad][0] - half[0]) > 1e-9:
        raise RuntimeError("gripper.xml: 'left_pad' must sit half its thickness from its "
                           "finger's joint, so that the joint position is the pad's inner face")
    return GripperGeometry(
        max_opening=float(sum(model.jnt_range[j][1] for j in fingers)),
        pad_thickness=float(2 * half[0]),
        pad_length=float(2 * half[1]),
        pad_height=float(2 * half[2]),
        palm_height=float(model.geom_pos[palm][2]),  # the hand's frame is the TCP's
        palm_half_size=tuple(float(v) for v in model.geom_size[palm]),
    )
