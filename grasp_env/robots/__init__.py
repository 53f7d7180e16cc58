"""The robots the envs can grasp with: ``robot="gantry"`` (the default) and those added with
:func:`register_robot` (see :mod:`grasp_env.robots.base`; copy
:mod:`grasp_env.robots.template` for a new one). Importing this package loads no simulator."""

import importlib.util

from grasp_env.robots.base import (
    HandGeometry,
    Motion,
    Robot,
    available_robots,
    make_robot,
    register_robot,
)

DEFAULT_ROBOT = "gantry"

__all__ = ["DEFAULT_ROBOT", "HandGeometry", "Motion", "Robot", "available_robots",
           "default_hand", "make_robot", "register_robot", "resolve_robot"]


def _gantry() -> Robot:
    from grasp_env.robots.gantry import GantryRobot

    return GantryRobot()


def _panda() -> Robot:
    from grasp_env.robots.panda import PandaRobot

    return PandaRobot()


register_robot("gantry", _gantry)
if importlib.util.find_spec("grasp_env.robots.panda") is not None:  # the optional arm
    register_robot("panda", _panda)


def default_hand() -> HandGeometry:
    """The default robot's hand (the gantry gripper's, read from its MJCF once)."""
    return make_robot(DEFAULT_ROBOT).hand


def resolve_robot(robot) -> Robot:
    """A :class:`Robot` from an env's ``robot=`` argument: a registered name or a Robot."""
    if isinstance(robot, Robot):
        return robot
    if not isinstance(robot, str):
        raise ValueError(f"robot must be a name of {available_robots()} or a Robot, "
                         f"got {robot!r}")
    return make_robot(robot)
