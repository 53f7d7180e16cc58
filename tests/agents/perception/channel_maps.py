"""Synthetic channel maps shared by the feature tests."""

import cv2
import numpy as np

from agents.perception.spec import DEPTH_CHANNEL


def smooth_channels(rng, height=160, width=200, sigma=3.0):
    """A smooth random (H, W, 7) channel map with valid (positive) depth everywhere."""
    noise = rng.standard_normal((height, width, 7)).astype(np.float32)
    field = np.dstack([cv2.GaussianBlur(np.ascontiguousarray(noise[..., k]), (0, 0), sigma)
                       for k in range(7)])
    field /= field.std(axis=(0, 1))
    field[..., DEPTH_CHANNEL] = 1.0 + 0.05 * field[..., DEPTH_CHANNEL]
    return field
