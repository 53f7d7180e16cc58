"""rectangle_to_pose / pose_to_rectangle on analytic depth images."""

import numpy as np
import pytest

from grasp_env.geometry import camera
from grasp_env.geometry.grasp_pose import NoDepthError, pose_to_rectangle, rectangle_to_pose

K = camera.intrinsics_matrix(525.0, 525.0, 319.5, 239.5)
H, W = 480, 640


def plane_depth(camera_pose: np.ndarray, height: float) -> np.ndarray:
    """Planar depth image of the horizontal plane z = height seen from camera_pose."""
    v, u = np.mgrid[0:H, 0:W]
    rays = camera.deproject(np.stack([u, v], -1), np.ones((H, W)), K)  # z = 1 in camera
    rays_world = rays @ camera_pose[:3, :3].T
    origin = camera_pose[:3, 3]
    t = (height - origin[2]) / rays_world[..., 2]  # scales the z=1 ray, so t is planar depth
    return t.astype(np.float32)


@pytest.mark.parametrize(
    "eye, target",
    [((0.0, 0.0, 0.8), (0.0, 0.0, 0.0)), ((0.25, -0.2, 0.75), (0.05, 0.05, 0.0))],
    ids=["straight-down", "tilted"],
)
def test_round_trip_lands_on_the_rectangle_centre(eye, target):
    pose_cam = camera.look_at(eye, target)
    depth = plane_depth(pose_cam, 0.0)
    rect = np.array([350.0, 200.0, 0.6, 60.0, 30.0])
    pose = rectangle_to_pose(rect, depth, K, pose_cam)
    assert pose.position[2] == pytest.approx(0.0, abs=1e-4)
    uv, _ = camera.project(pose.position, K, pose_cam)
    assert np.linalg.norm(uv - rect[:2]) < 1.0
    back = pose_to_rectangle(pose.position, pose.yaw, pose.opening, 0.04, K, pose_cam)
    assert np.linalg.norm(back[:2] - rect[:2]) < 1.0
    assert back[3] == pytest.approx(rect[3], rel=0.03)
    assert abs(((back[2] - rect[2]) + np.pi / 2) % np.pi - np.pi / 2) < np.radians(2)


def test_opening_and_yaw_straight_down():
    pose_cam = camera.look_at((0.0, 0.0, 0.8), (0.0, 0.0, 0.0))
    depth = plane_depth(pose_cam, 0.0)
    # Closing along the image x axis; 105 px at 0.8 m is 0.16 m.
    pose = rectangle_to_pose(np.array([319.5, 239.5, 0.0, 105.0, 30.0]), depth, K, pose_cam)
    assert pose.opening == pytest.approx(105.0 * 0.8 / 525.0, rel=1e-3)
    assert np.allclose(pose.position, [0.0, 0.0, 0.0], atol=1e-6)
    # look_at with up=+y: image x is world +x.
    assert pose.yaw == pytest.approx(0.0, abs=1e-6)


def test_surface_is_the_near_side():
    pose_cam = camera.look_at((0.0, 0.0, 0.8), (0.0, 0.0, 0.0))
    depth = plane_depth(pose_cam, 0.0)
    depth[220:260, 300:340] = 0.75  # a 5 cm tall block under the centre
    pose = rectangle_to_pose(np.array([319.5, 239.5, 0.0, 60.0, 30.0]), depth, K, pose_cam)
    assert pose.position[2] == pytest.approx(0.05, abs=2e-3)


def test_no_depth_raises():
    pose_cam = camera.look_at((0.0, 0.0, 0.8), (0.0, 0.0, 0.0))
    with pytest.raises(NoDepthError):
        rectangle_to_pose(
            np.array([100.0, 100.0, 0.0, 50, 20]), np.zeros((H, W), np.float32), K, pose_cam
        )
