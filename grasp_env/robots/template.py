"""Copy me: a new robot is one module like this one (and an MJCF).

To add a hand or an arm (say a Robotiq 2F-85 on the gantry, or another arm):

1. **MJCF.** Write the robot's MJCF (its ``worldbody`` in world coordinates, the table top
   at z = 0.75 m, its centre at the origin; hinge and slide joints; angles in radians):
   the pads are geoms ``left_pad`` / ``right_pad``, the TCP (midway between the pad
   centres, z up, closing along x) a site ``tcp``, and a ``palm`` geom if the hand's
   geometry is read from the model (:func:`grasp_env.hand_mjcf.hand_from_mjcf`).
   Ship it under ``assets/`` (with its licence, as the YCB scans are).
2. **Robot.** Subclass :class:`grasp_env.robots.base.Robot`: ``name``, ``mjcf``, ``hand``
   (a :class:`~grasp_env.hand.HandGeometry`, read from the MJCF or given),
   ``home()`` (every joint and actuator, out of the camera's view, hand open) and
   ``motion()``.
3. **Motion.** A :class:`~grasp_env.robots.base.Motion`: ``refusal(pose)`` (reach, IK:
   decided before any simulation), ``run(data, pose, settled_z)`` (the grasp phases, built
   on :class:`grasp_env.robots.motion.PhaseRunner`) and ``retreat(data)``. A hand on the gantry
   reuses :class:`~grasp_env.robots.gantry.GantryMotion`, as this template does.
4. **Register** it: ``register_robot("name", factory)`` (:mod:`grasp_env.robots`; a
   built-in one gets its line in ``grasp_env/robots/__init__.py``). The envs then take
   ``robot="name"``, and the rectangle-to-pose mapping, the grasp hints, the reference
   rectangles and ``agents.search.clearance.FingerClearance.for_robot("name")`` follow its
   hand.

:class:`TemplateRobot` is a working example: the gantry with a hand of other sizes (its
MJCF is ``assets/robots/gantry/gantry.xml`` with the pads and the finger travel changed),
which the tests register as a toy robot.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import mujoco

from grasp_env.hand import HandGeometry
from grasp_env.hand_mjcf import hand_from_mjcf
from grasp_env.paths import asset_path
from grasp_env.robots.base import Robot
from grasp_env.robots.gantry import HOME_CTRL, HOME_QPOS, GantryMotion


class TemplateRobot(Robot):
    """The gantry gripper with pads ``pad_length`` long (across the closing axis) and each
    finger travelling ``finger_travel`` (the jaws open twice that), in metres.

    Args:
        name: The robot's name (as registered).
        pad_length: Pad extent across the closing direction (the gantry's: 0.04).
        finger_travel: Each finger's slide range (the gantry's: 0.05).
    """

    def __init__(self, name: str = "template", pad_length: float = 0.04,
                 finger_travel: float = 0.05):
        for label, value in (("pad_length", pad_length), ("finger_travel", finger_travel)):
            if not isinstance(value, int | float) or not 0.005 <= value <= 0.2:
                raise ValueError(f"TemplateRobot: {label} must be in [0.005, 0.2] m, "
                                 f"got {value!r}")
        self.name = name
        self.finger_travel = float(finger_travel)
        self.mjcf = _resized_gripper(float(pad_length), self.finger_travel)

    @property
    def hand(self) -> HandGeometry:
        return hand_from_mjcf(str(self.mjcf))

    def home(self):
        qpos = {**HOME_QPOS, "left_finger": self.finger_travel,
                "right_finger": self.finger_travel}
        return qpos, {**HOME_CTRL, "grip": self.finger_travel}

    def motion(self, scene, frame_callback=None, frame_every: int = 20) -> GantryMotion:
        return GantryMotion(scene, self, frame_callback, frame_every)


@functools.cache
def _resized_gripper(pad_length: float, finger_travel: float) -> Path:
    """The gantry's MJCF with these pad and finger sizes, written once per process and size
    (the pads keep their thickness, so each finger's joint stays its pad's inner face)."""
    spec = mujoco.MjSpec.from_file(str(asset_path("robots/gantry/gantry.xml")))
    spec.compiler.degree = False
    for pad in ("left_pad", "right_pad"):
        geom = spec.geom(pad)
        geom.size = [geom.size[0], pad_length / 2, geom.size[2]]
    for finger in ("left_finger", "right_finger"):
        spec.joint(finger).range = [0.0, finger_travel]
    spec.actuator("grip").ctrlrange = [0.0, finger_travel]
    path = Path(tempfile.mkdtemp(prefix="pyramid_grasp_robot_")) / "gripper.xml"
    path.write_text(spec.to_xml())
    return path
