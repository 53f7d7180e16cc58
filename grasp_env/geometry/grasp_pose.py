"""Mapping between image-space grasp rectangles and 3-D grasp poses.

A vertical parallel-jaw grasp is a position (the point between the pads), a yaw
(the closing axis in the table plane) and an opening. It is read off the depth
image alone, as a real robot would: nothing here knows the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from grasp_env.geometry import camera
from grasp_env.geometry.rectangles import closing_direction, wrap_angle
from grasp_env.hand import HandGeometry, strip_percentile, strip_pixels


class NoDepthError(ValueError):
    """No valid depth reading lies under the rectangle."""


@dataclass(frozen=True)
class GraspPose:
    """A vertical grasp in world coordinates.

    Attributes:
        position: ``(3,)`` world point on the grasped surface at the rectangle centre (m).
        yaw: closing-axis angle in the world xy plane, wrapped into ``[-pi/2, pi/2)``.
        opening: jaw opening the rectangle asks for (m).
        tcp: ``(3,)`` where a hand's TCP goes for the grasp (its grasp-height rule applied
            to ``position``), or None before a hand is chosen (:meth:`for_hand`).
        half_opening: how far each open pad's inner face stands from the TCP (the hand's
            opening rule applied to ``opening``), or None before a hand is chosen.
    """

    position: np.ndarray
    yaw: float
    opening: float
    tcp: np.ndarray | None = None
    half_opening: float | None = None

    def for_hand(self, hand: HandGeometry, table_z: float) -> GraspPose:
        """This grasp as ``hand`` makes it on a table at height ``table_z``: the TCP at the
        hand's grasp height under the surface, the jaws opened by its opening rule."""
        z = float(hand.grasp_height(float(self.position[2]), table_z))
        return replace(self, tcp=np.array([self.position[0], self.position[1], z]),
                       half_opening=float(hand.half_opening(self.opening)))

    def as_dict(self) -> dict:
        return {
            "position": [float(v) for v in self.position],
            "yaw": float(self.yaw),
            "opening": float(self.opening),
        }


def surface_height(
    rectangle: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray
) -> float:
    """Robust world height of the surface under the rectangle's central strip (the grasp
    rule's surface, :mod:`grasp_env.hand`, on the deprojected samples' world heights).

    Raises:
        NoDepthError: if no pixel of the strip has a reading.
    """
    pts = strip_pixels(rectangle)
    h, w = depth.shape
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
    pts = pts[inside]
    z = depth[pts[:, 1], pts[:, 0]]
    good = np.isfinite(z) & (z > 0)
    if not np.any(good):
        raise NoDepthError("no depth reading under the rectangle")
    world = camera.to_world(camera.deproject(pts[good], z[good], intrinsics), camera_pose)
    return float(strip_percentile(world[:, 2]))


def _rays_to_height(pixels: np.ndarray, height: float, intrinsics, camera_pose) -> np.ndarray:
    """World points where the rays of ``pixels`` (N, 2) meet the plane z = ``height``."""
    directions = camera.deproject(pixels, np.ones(len(pixels)), intrinsics) @ camera_pose[:3, :3].T
    origin = camera_pose[:3, 3]
    t = (height - origin[2]) / directions[:, 2]
    return origin + t[:, None] * directions


def rectangle_to_pose(
    rectangle, depth: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray,
    hand: HandGeometry | None = None, table_z: float = 0.0,
) -> GraspPose:
    """Map an image rectangle to a vertical grasp pose.

    The height of the grasped surface is read robustly from the depth under the
    rectangle's central strip; the grasp point is where the ray of the rectangle centre
    meets that height, and the closing axis is the rectangle's, deprojected onto the same
    horizontal plane (so a tilted camera is handled exactly).

    Args:
        rectangle: ``[cx, cy, angle, width, height]`` (see :mod:`grasp_env.geometry.rectangles`).
        depth: ``(H, W)`` planar depth in metres, 0 where there is no reading.
        intrinsics: ``(3, 3)`` pinhole matrix.
        camera_pose: ``(4, 4)`` camera-to-world transform, OpenCV axes.
        hand: The robot's hand (:class:`grasp_env.hand.HandGeometry`): with it the
            pose carries where the hand's TCP goes and how far its jaws open
            (:meth:`GraspPose.for_hand`).
        table_z: The table top's world height (the hand's pad floor stands on it).

    Returns:
        The grasp pose: position on the surface under the centre, yaw of the closing axis
        and the rectangle's width in metres at that height (and the hand's TCP and opening
        with ``hand``).

    Raises:
        NoDepthError: if the rectangle covers no depth reading.
    """
    rect = np.asarray(rectangle, dtype=np.float64)
    top = surface_height(rect, depth, intrinsics, camera_pose)
    half = 0.5 * rect[3] * closing_direction(rect[2])
    pixels = np.stack([rect[:2], rect[:2] - half, rect[:2] + half])
    world = _rays_to_height(pixels, top, intrinsics, camera_pose)
    axis = world[2, :2] - world[1, :2]
    yaw = float(wrap_angle(np.arctan2(axis[1], axis[0])))
    pose = GraspPose(position=world[0], yaw=yaw, opening=float(np.linalg.norm(axis)))
    return pose if hand is None else pose.for_hand(hand, table_z)


def pose_to_rectangle(
    position,
    yaw: float,
    opening: float,
    jaw_length: float,
    intrinsics: np.ndarray,
    camera_pose: np.ndarray,
) -> np.ndarray:
    """Project a horizontal grasp (centre, closing yaw, opening, jaw length) into the image."""
    p = np.asarray(position, dtype=np.float64)
    along = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    across = np.array([-along[1], along[0], 0.0])
    pts = np.stack(
        [
            p,
            p - 0.5 * opening * along,
            p + 0.5 * opening * along,
            p - 0.5 * jaw_length * across,
            p + 0.5 * jaw_length * across,
        ]
    )
    uv, _ = camera.project(pts, intrinsics, camera_pose)
    d = uv[2] - uv[1]
    angle = float(wrap_angle(np.arctan2(-d[1], d[0])))
    height = float(np.linalg.norm(uv[4] - uv[3]))
    return np.array([uv[0, 0], uv[0, 1], angle, np.linalg.norm(d), height])
