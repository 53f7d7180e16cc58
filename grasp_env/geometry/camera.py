"""Pinhole camera model in OpenCV's convention.

Camera frame: x right, y down, z forward (along the optical axis). MuJoCo's
camera frame is x right, y up, looking down -z, i.e. OpenCV's (x, -y, -z).
``camera_pose`` matrices are 4x4 camera-to-world transforms in OpenCV's frame.
Pixel centres are integers, so the principal point of a W x H image is
``((W - 1) / 2, (H - 1) / 2)``.
"""

import math
from dataclasses import dataclass

import numpy as np

# Rotation from OpenCV's camera axes to MuJoCo's: flip y and z.
CV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Return the 3x3 pinhole matrix ``K``."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class PinholeCamera:
    """An image size and a focal length, principal point at the image centre.

    The one description of a camera: the env's observation intrinsics and the rendering
    camera's field of view (:mod:`grasp_env.scene`) both come from it.
    """

    width: int
    height: int
    focal_px: float
    """``fx = fy`` in pixels."""

    def intrinsics(self) -> np.ndarray:
        """The 3x3 matrix ``K`` (float64)."""
        return intrinsics_matrix(self.focal_px, self.focal_px, (self.width - 1) / 2,
                                 (self.height - 1) / 2)

    @property
    def fovy_degrees(self) -> float:
        """Vertical field of view: what MuJoCo's ``fovy`` must be to render this camera."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.focal_px))


def pose_from_mujoco(position: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """Camera-to-world transform (OpenCV axes) from MuJoCo's ``cam_xpos``/``cam_xmat``."""
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(xmat, dtype=np.float64).reshape(3, 3) @ CV_TO_MUJOCO
    pose[:3, 3] = position
    return pose


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world transform (OpenCV axes) of a camera at ``eye`` looking at ``target``.

    ``up`` is the world direction that should point *up* in the image (to -y).
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, -np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: 'up' is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def project(points_world: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray):
    """Project world points ``(..., 3)``; returns pixels ``(..., 2)`` and depths ``(...)``."""
    p = np.asarray(points_world, dtype=np.float64)
    world_to_cam = np.linalg.inv(camera_pose)
    pc = p @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    z = pc[..., 2]
    uv = pc[..., :2] / z[..., None] * np.diag(intrinsics)[:2] + intrinsics[:2, 2]
    return uv, z


def deproject(pixels: np.ndarray, depth, intrinsics: np.ndarray) -> np.ndarray:
    """Camera-frame points ``(..., 3)`` of pixels ``(..., 2)`` at planar depth ``depth``."""
    uv = np.asarray(pixels, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    xy = (uv - intrinsics[:2, 2]) / np.diag(intrinsics)[:2]
    return np.concatenate([xy * z[..., None], z[..., None]], axis=-1)


def to_world(points_camera: np.ndarray, camera_pose: np.ndarray) -> np.ndarray:
    """Transform camera-frame points ``(..., 3)`` to the world frame."""
    return np.asarray(points_camera) @ camera_pose[:3, :3].T + camera_pose[:3, 3]
