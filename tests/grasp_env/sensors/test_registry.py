"""grasp_env.sensors: the registry of depth models, and the env using a registered one."""

import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.sensors import (
    CleanDepth,
    KinectNoise,
    available_depth_models,
    make_depth_model,
    register_depth_model,
)


class FlatSensor:
    """A sensor that sees everything at 1.2 m (a test model, easy to recognise)."""

    max_range_m = 2.0

    def apply(self, depth, intrinsics, rng):
        return np.full_like(depth, 1.2)


def test_built_in_models():
    assert {"kinect", "none"} <= set(available_depth_models())
    assert isinstance(make_depth_model("kinect"), KinectNoise)
    clean = make_depth_model("none")
    assert isinstance(clean, CleanDepth)
    depth = np.array([[0.8, np.inf, 5.0, np.nan]], np.float32)
    np.testing.assert_array_equal(clean.apply(depth, None, None), np.float32([[0.8, 0, 0, 0]]))


def test_a_registered_model_renders_the_env_depth():
    register_depth_model("flat_test_sensor", FlatSensor, overwrite=True)
    env = PyramidGraspEnv(object="comb", depth_noise="flat_test_sensor")
    obs, _ = env.reset(seed=0)
    env.close()
    assert np.all(obs["depth"] == np.float32(1.2))
    assert env.observation_space["depth"].high.max() == pytest.approx(2.0)


def test_bad_names_and_factories_are_refused():
    with pytest.raises(ValueError, match="depth_noise must be one of .*kinect"):
        make_depth_model("lidar")
    with pytest.raises(ValueError, match="depth_noise must be one of"):
        PyramidGraspEnv(object="comb", depth_noise="lidar")
    with pytest.raises(ValueError, match="already registered"):
        register_depth_model("kinect", KinectNoise)
    with pytest.raises(ValueError, match="callable"):
        register_depth_model("broken_test_sensor", 3)
    register_depth_model("hollow_test_sensor", object, overwrite=True)
    with pytest.raises(ValueError, match="lacks max_range_m or apply"):
        make_depth_model("hollow_test_sensor")
