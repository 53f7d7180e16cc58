"""Oriented grasp rectangles in image space.

A rectangle is ``[cx, cy, angle, width, height]`` (pixels, radians):

* ``cx, cy``: centre, image x to the right and y down.
* ``angle``: direction along which the jaws close, from the image x axis,
  counter-clockwise *as seen in the image* (y points down), wrapped into
  ``[-pi/2, pi/2)``. This is the GG-CNN / Cornell-tools convention.
* ``width``: extent along the closing direction (the opening).
* ``height``: extent across it (the jaw size).

Corners follow the Cornell files: edge ``p0 -> p1`` runs along the closing
direction and has length ``width``; ``p1 -> p2`` has length ``height``.
"""

import numpy as np

HALF_PI = np.pi / 2


def wrap_angle(angle):
    """Wrap angles (radians) into ``[-pi/2, pi/2)``: a jaw axis has period pi."""
    return (np.asarray(angle, dtype=np.float64) + HALF_PI) % np.pi - HALF_PI


def closing_direction(angle) -> np.ndarray:
    """Unit image-space vectors ``(dx, dy)`` along the closing axis, shape ``(..., 2)``."""
    angle = np.asarray(angle, dtype=np.float64)
    return np.stack([np.cos(angle), -np.sin(angle)], axis=-1)


def rectangle_corners(rectangles) -> np.ndarray:
    """Corners of one ``(5,)`` or many ``(N, 5)`` rectangles, shape ``(..., 4, 2)`` as ``x, y``."""
    r = np.asarray(rectangles, dtype=np.float64)
    centre = r[..., None, 0:2]
    along = closing_direction(r[..., 2])[..., None, :]
    across = np.stack([-along[..., 1], along[..., 0]], axis=-1)  # along rotated by +90 deg
    half_w = r[..., 3, None, None] / 2
    half_h = r[..., 4, None, None] / 2
    signs_w = np.array([-1.0, 1.0, 1.0, -1.0])[:, None]
    signs_h = np.array([-1.0, -1.0, 1.0, 1.0])[:, None]
    return centre + signs_w * half_w * along + signs_h * half_h * across


def rectangle_from_corners(corners) -> np.ndarray:
    """Inverse of :func:`rectangle_corners` for ``(4, 2)`` or ``(N, 4, 2)`` corner arrays."""
    c = np.asarray(corners, dtype=np.float64)
    centre = c.mean(axis=-2)
    edge_w = c[..., 1, :] - c[..., 0, :]
    edge_h = c[..., 2, :] - c[..., 1, :]
    angle = wrap_angle(np.arctan2(-edge_w[..., 1], edge_w[..., 0]))
    width = np.linalg.norm(edge_w, axis=-1)
    height = np.linalg.norm(edge_h, axis=-1)
    return np.stack([centre[..., 0], centre[..., 1], angle, width, height], axis=-1)
