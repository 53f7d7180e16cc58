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


class ShiftySensor:
    """A user's sensor whose answer the test picks (``ShiftySensor.answer(depth)``)."""

    max_range_m = 2.0
    answer = staticmethod(lambda depth: depth)

    def apply(self, depth, intrinsics, rng):
        return ShiftySensor.answer(np.where(depth < 2.0, depth, 0.0).astype(np.float32))


@pytest.fixture(scope="module")
def shifty_env():
    register_depth_model("shifty_test_sensor", ShiftySensor, overwrite=True)
    env = PyramidGraspEnv(object="comb", depth_noise="shifty_test_sensor")
    yield env
    env.close()


@pytest.mark.parametrize("answer, message", [
    (lambda d: d[::2, ::2], r"returned shape \(240, 320\); the camera's is \(480, 640\)"),
    (lambda d: None, "returned NoneType, not a"),
    (lambda d: d.tolist(), "returned list"),
    (lambda d: d - 1.0, r"returned depth in \[-0\.\d+, 0\] m, outside \[0, max_range_m=2\]"),
    (lambda d: d * 3.0, r"returned depth in \[0, 2\.\d+\] m, outside \[0, max_range_m=2\]"),
    (lambda d: np.where(d > 0, np.nan, d), "returned non-finite depth"),
    (lambda d: (d * 1000).astype(np.int32), "returned dtype int32; depth is float metres"),
])
def test_a_depth_model_that_answers_outside_the_observation_space_is_named(
        shifty_env, monkeypatch, answer, message):
    monkeypatch.setattr(ShiftySensor, "answer", staticmethod(answer))
    with pytest.raises(ValueError, match=r"depth model 'shifty_test_sensor' \(ShiftySensor\)"
                                         r"\.apply " + message) as caught:
        shifty_env.reset(seed=0)
    assert "\n" not in str(caught.value)
    monkeypatch.setattr(ShiftySensor, "answer", staticmethod(lambda d: d))
    obs, _ = shifty_env.reset(seed=0)  # the env is intact
    assert shifty_env.observation_space.contains(obs)


@pytest.mark.parametrize("max_range", [-1.0, 0.0, float("nan"), "3", None])
def test_a_depth_model_without_a_positive_range_is_refused_when_made(max_range):
    class Ranged(FlatSensor):
        max_range_m = max_range

    register_depth_model("ranged_test_sensor", Ranged, overwrite=True)
    with pytest.raises(ValueError, match="'ranged_test_sensor': max_range_m must be a finite"):
        PyramidGraspEnv(object="comb", depth_noise="ranged_test_sensor")
