"""agents.perception.channels: the 7-channel map of an RGB-D frame."""

import cv2
import numpy as np
import pytest

from agents.perception.channels import channel_map
from agents.perception.spec import DEPTH_CHANNEL

cv2.setNumThreads(1)

KINECT = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def test_tilted_plane_normals_within_three_degrees():
    true_normal = np.array([0.35, -0.25, -1.0])
    true_normal /= np.linalg.norm(true_normal)  # faces the camera (negative z)
    point = np.array([0.0, 0.0, 1.0])
    v, u = np.mgrid[0:480, 0:640]
    rays = np.stack([(u - 319.5) / 525.0, (v - 239.5) / 525.0, np.ones_like(u, float)], -1)
    depth = (true_normal @ point) / (rays @ true_normal)
    rng = np.random.default_rng(5)
    depth[rng.random(depth.shape) < 0.05] = 0.0  # scattered missing depth
    rgb = np.zeros((480, 640, 3), dtype=np.uint8)
    normals = channel_map(rgb, depth, KINECT)[..., 4:7]
    estimated = np.linalg.norm(normals, axis=-1) > 0.5
    assert estimated[10:-10, 10:-10].mean() > 0.9
    cosine = np.clip(normals[estimated] @ true_normal, -1.0, 1.0)
    assert np.degrees(np.arccos(cosine)).max() < 3.0


def test_channel_map_colour_and_depth_channels():
    rng = np.random.default_rng(6)
    rgb = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.5, (60, 80))
    depth[10:20, 10:20] = 0.0
    depth[30, 30] = np.nan
    channels = channel_map(rgb, depth, KINECT)
    assert channels.shape == (60, 80, 7) and channels.dtype == np.float32
    yuv = cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV) / 255.0
    np.testing.assert_allclose(channels[..., :3], yuv, atol=1e-6)
    assert channels[30, 30, DEPTH_CHANNEL] == 0.0 and channels[15, 15, DEPTH_CHANNEL] == 0.0
    np.testing.assert_allclose(channels[5, 5, DEPTH_CHANNEL], depth[5, 5], rtol=1e-6)
    assert np.all(channels[15, 15, 4:7] == 0.0)


@pytest.mark.parametrize("rgb, depth, intrinsics, name", [
    (np.zeros((40, 50, 3)), np.ones((40, 50)), KINECT, "rgb"),
    (np.zeros((40, 50), np.uint8), np.ones((40, 50)), KINECT, "rgb"),
    (np.zeros((40, 50, 3), np.uint8), np.ones((40, 50), np.uint16), KINECT, "depth"),
    (np.zeros((40, 50, 3), np.uint8), np.ones((40, 51)), KINECT, "depth"),
    (np.zeros((40, 50, 3), np.uint8), np.ones((40, 50)), np.eye(4), "intrinsics"),
    (np.zeros((40, 50, 3), np.uint8), np.ones((40, 50)), np.diag([0.0, 1.0, 1.0]), "intrinsics"),
])
def test_channel_map_rejects_bad_input(rgb, depth, intrinsics, name):
    with pytest.raises(ValueError, match=name):
        channel_map(rgb, depth, intrinsics)
