"""stable-baselines3 compatibility: its env checker passes (with the style warnings the
README names) and its vectorised wrapper runs the env."""

import warnings

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

from grasp_env.env import PyramidGraspEnv

# What SB3 says about our spaces, by design (see the README): depth is Cornell-style (H, W)
# metres and intrinsics a 3x3 matrix, neither an image nor a vector; the action is in pixels.
EXPECTED_WARNINGS = ("observation depth has an unconventional shape",
                     "observation intrinsics has an unconventional shape",
                     "symmetric and normalized Box action space")


@pytest.mark.slow
def test_check_env_passes_with_only_the_documented_style_warnings():
    env = PyramidGraspEnv(object="comb")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    env.close()
    messages = [str(w.message) for w in caught]
    unexpected = [m for m in messages if not any(e in m for e in EXPECTED_WARNINGS)]
    assert not unexpected, unexpected
    for expected in EXPECTED_WARNINGS:
        assert any(expected in m for m in messages), expected


def test_dummy_vec_env_steps_a_reference_grasp():
    vec = DummyVecEnv([lambda: PyramidGraspEnv(object="cosmetic")])
    vec.seed(0)
    obs = vec.reset()
    assert obs["depth"].shape == (1, 480, 640)
    rect = vec.envs[0].unwrapped.reference_rectangles()[:1]
    _, reward, done, infos = vec.step(rect)
    vec.close()
    assert done[0] and reward[0] in (0.0, 1.0) and "success" in infos[0]
    assert np.isfinite(infos[0]["lift_height"])

