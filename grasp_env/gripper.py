"""The default robot's hand, under the names the search and object modules import.

The hand's geometry and its grasp rule live in :class:`grasp_env.hand.HandGeometry`;
each robot gives its own (``Robot.hand``). :func:`gripper_geometry` is the reference hand
(the gantry gripper's, read from ``assets/robots/gantry/gantry.xml``), and the constants
are the rule's default numbers. Importing this module loads no simulator.
"""

from __future__ import annotations

from grasp_env.hand import (
    GRASP_DEPTH,
    OPENING_MARGIN,
    PAD_FLOOR_CLEARANCE,
    HandGeometry,
)
from grasp_env.hand_mjcf import reference_hand

__all__ = ["GRASP_DEPTH", "OPENING_MARGIN", "PAD_FLOOR_CLEARANCE", "HandGeometry",
           "gripper_geometry"]


def gripper_geometry() -> HandGeometry:
    """The reference hand (:func:`grasp_env.hand_mjcf.reference_hand`: the default robot's)."""
    return reference_hand()
