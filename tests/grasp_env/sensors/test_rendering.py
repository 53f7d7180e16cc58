"""grasp_env.sensors.rendering: the Kinect's renderer, its seeded camera jitter and the
sensed frame, on a real compiled scene and a real MuJoCo renderer."""

import mujoco
import numpy as np
import pytest

from grasp_env.objects import load_object
from grasp_env.robots import make_robot
from grasp_env.scene import build_scene
from grasp_env.sensors import CleanDepth, KinectNoise
from grasp_env.sensors.kinect import KINECT_V1
from grasp_env.sensors.rendering import (
    CAMERA_JITTER,
    kinect_renderer,
    place_camera,
    sense_frame,
)


@pytest.fixture(scope="module")
def scene():
    return build_scene([load_object("comb")], KINECT_V1, robot=make_robot("gantry"))


def _base(scene):
    cam = scene.kinect_camera
    return cam, scene.model.cam_pos[cam].copy(), scene.model.cam_quat[cam].copy()


def test_jitter_is_the_generators_and_small_and_no_generator_puts_the_camera_back(scene):
    cam, pos, quat = _base(scene)
    model = scene.model
    poses = []
    for seed in (3, 3, 4):
        place_camera(model, cam, pos, quat, np.random.default_rng(seed))
        poses.append((model.cam_pos[cam].copy(), model.cam_quat[cam].copy()))
    assert all(np.array_equal(a, b) for a, b in zip(poses[0], poses[1], strict=True))
    assert not np.array_equal(poses[0][0], poses[2][0])
    assert np.all(np.abs(poses[0][0] - pos) < 5 * CAMERA_JITTER[0])
    angle = 2 * np.arccos(min(1.0, abs(float(np.dot(poses[0][1], quat)))))
    assert 0 < angle < 5 * np.linalg.norm(CAMERA_JITTER[1:])
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    place_camera(model, cam, pos, quat, None)
    assert np.array_equal(model.cam_pos[cam], pos) and np.array_equal(model.cam_quat[cam], quat)
    assert rng.bit_generator.state == state  # nothing drawn without jitter


def test_the_sensed_frame_is_the_depth_models_answer_on_the_clean_render(scene):
    cam, pos, quat = _base(scene)
    place_camera(scene.model, cam, pos, quat, None)
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key)
    mujoco.mj_forward(scene.model, data)
    renderer = kinect_renderer(scene.model, KINECT_V1)
    try:
        assert (renderer.height, renderer.width) == (KINECT_V1.height, KINECT_V1.width)
        assert not renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
        intrinsics = KINECT_V1.intrinsics().astype(np.float32)
        rgb, clean = sense_frame(renderer, data, cam, CleanDepth(), "none", intrinsics,
                                 np.random.default_rng(0))
        assert rgb.shape == (KINECT_V1.height, KINECT_V1.width, 3) and rgb.dtype == np.uint8
        assert clean.dtype == np.float32 and 0.5 < np.median(clean) < 1.0
        frames = [sense_frame(renderer, data, cam, KinectNoise(), "kinect", intrinsics,
                              np.random.default_rng(seed))[1] for seed in (1, 1, 2)]
        assert np.array_equal(frames[0], frames[1]) and not np.array_equal(frames[0], frames[2])
        assert not np.array_equal(frames[0], clean)

        class Wrong:
            max_range_m = 4.0

            def apply(self, depth, intrinsics, rng):
                return depth[:10]

        with pytest.raises(ValueError, match="depth model 'wrong'"):
            sense_frame(renderer, data, cam, Wrong(), "wrong", intrinsics,
                        np.random.default_rng(0))
    finally:
        renderer.close()
