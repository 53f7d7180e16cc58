"""The default robot's hand, under the names the search and object modules import.

The hand's geometry and its grasp rule live in :class:`grasp_env.robots.base.HandGeometry`;
each robot gives its own (``Robot.hand``). :func:`gripper_geometry` is the default robot's
(the gantry gripper, read from ``assets/gripper.xml``), and the constants are the rule's
default numbers. Importing this module loads no simulator.
"""

from __future__ import annotations

from grasp_env.robots.base import (
    GRASP_DEPTH,
    OPENING_MARGIN,
    PAD_FLOOR_CLEARANCE,
    HandGeometry,
)

__all__ = ["GRASP_DEPTH", "OPENING_MARGIN", "PAD_FLOOR_CLEARANCE", "HandGeometry",
           "gripper_geometry"]


def gripper_geometry() -> HandGeometry:
    """The default robot's hand (:func:`grasp_env.robots.default_hand`)."""
    from grasp_env.robots import default_hand

    return default_hand()
