"""The Kinect's frame of a scene: its renderer, its seeded pose jitter, the sensed RGB-D.

The env keeps one :func:`kinect_renderer` per compiled scene and the camera's pose as
compiled; each episode :func:`place_camera` puts the camera back there and jitters it from
the episode's generator, and :func:`sense_frame` renders the colours and the clean depth
(:func:`grasp_env.sensors.rgbd.render_rgbd`: one pass where that is exact) and turns the
depth into the sensor's through the depth model, checked against the observation space.
"""

from __future__ import annotations

import mujoco
import numpy as np

from grasp_env._gl import make_renderer
from grasp_env.geometry.camera import PinholeCamera
from grasp_env.sensors import DepthModel, checked_depth
from grasp_env.sensors.rgbd import render_rgbd

# Camera pose jitter (standard deviations): position (m), tilt and roll (rad), yaw (rad).
CAMERA_JITTER = (0.005, np.radians(0.7), np.radians(1.5))


def kinect_renderer(model: mujoco.MjModel, camera: PinholeCamera) -> mujoco.Renderer:
    """A renderer of ``model`` at ``camera``'s image size, shadows off."""
    renderer = make_renderer(model, camera.height, camera.width)
    # Shadows (scene.xml) are for the overview camera: they would halve the Kinect's fps.
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    return renderer


def place_camera(model: mujoco.MjModel, camera: int, base_pos: np.ndarray,
                 base_quat: np.ndarray, rng: np.random.Generator | None) -> None:
    """Put ``model``'s ``camera`` at ``base_pos``/``base_quat`` (its pose as compiled) and,
    given ``rng``, move it by a random pose of :data:`CAMERA_JITTER`'s standard deviations
    (six normal draws from ``rng``; none without it)."""
    model.cam_pos[camera] = base_pos
    model.cam_quat[camera] = base_quat
    if rng is None:
        return
    pos_sigma, tilt_sigma, yaw_sigma = CAMERA_JITTER
    model.cam_pos[camera] = base_pos + rng.normal(0.0, pos_sigma, 3)
    rotvec = np.array(
        [rng.normal(0, tilt_sigma), rng.normal(0, tilt_sigma), rng.normal(0, yaw_sigma)]
    )
    dq = np.empty(4)
    mujoco.mju_axisAngle2Quat(
        dq, rotvec / max(np.linalg.norm(rotvec), 1e-12), np.linalg.norm(rotvec)
    )
    q = np.empty(4)
    mujoco.mju_mulQuat(q, base_quat, dq)
    model.cam_quat[camera] = q


def sense_frame(renderer: mujoco.Renderer, data: mujoco.MjData, camera: int,
                depth_model: DepthModel, depth_model_name: str, intrinsics: np.ndarray,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``camera``'s ``(H, W, 3)`` uint8 colours and the depth ``depth_model`` (registered as
    ``depth_model_name``, named in its errors) reports for the clean render, checked
    (:func:`grasp_env.sensors.checked_depth`); its noise draws from ``rng``."""
    # One render for both where exact (sensors/rgbd.py): the depth pass was a third of it.
    rgb, depth = render_rgbd(renderer, data, camera)
    sensed = depth_model.apply(depth, intrinsics, rng)
    return rgb, checked_depth(depth_model_name, depth_model, sensed, depth.shape)
