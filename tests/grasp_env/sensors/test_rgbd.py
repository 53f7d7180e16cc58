"""grasp_env.sensors.rgbd: one render gives the Kinect's colours and depth exactly as
mujoco.Renderer's two passes (colour, then depth) do, and transparent scenes keep the two
passes."""

import mujoco
import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.sensors.rgbd import drawn_geoms_opaque, render_rgbd


def two_passes(renderer: mujoco.Renderer, data, camera: int):
    """What the env rendered before: mujoco.Renderer's colour pass, then its depth pass."""
    renderer.update_scene(data, camera=camera)
    rgb = renderer.render().copy()
    renderer.enable_depth_rendering()
    depth = renderer.render()
    renderer.disable_depth_rendering()
    return rgb, depth


@pytest.fixture(scope="module")
def env():
    env = PyramidGraspEnv(object="flashlight", randomize="full")  # textures, random looks
    yield env
    env.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_render_equals_the_renderers_two_passes(env, seed):
    env.reset(seed=seed)
    slot = env._slot
    camera = slot.scene.kinect_camera
    rgb, depth = render_rgbd(slot.kinect, slot.data, camera)
    assert drawn_geoms_opaque(slot.kinect.scene)  # the one-pass path was taken
    want_rgb, want_depth = two_passes(slot.kinect, slot.data, camera)
    assert rgb.dtype == np.uint8 and depth.dtype == np.float32
    assert np.array_equal(rgb, want_rgb)
    assert np.array_equal(depth, want_depth)
    assert 0.5 < np.median(depth) < 1.0  # the table, 0.8 m under the camera


def test_a_transparent_scene_renders_its_depth_in_a_pass_of_its_own(env):
    env.reset(seed=0)
    slot = env._slot
    model, camera = slot.scene.model, slot.scene.kinect_camera
    geom_alpha, mat_alpha = model.geom_rgba[:, 3].copy(), model.mat_rgba[:, 3].copy()
    try:
        model.geom_rgba[:, 3] = np.where(geom_alpha > 0, 0.5, 0.0)  # see-through, not hidden
        model.mat_rgba[:, 3] = 0.5
        rgb, depth = render_rgbd(slot.kinect, slot.data, camera)
        assert not drawn_geoms_opaque(slot.kinect.scene)
        want_rgb, want_depth = two_passes(slot.kinect, slot.data, camera)
        assert np.array_equal(rgb, want_rgb) and np.array_equal(depth, want_depth)
    finally:
        model.geom_rgba[:, 3], model.mat_rgba[:, 3] = geom_alpha, mat_alpha
