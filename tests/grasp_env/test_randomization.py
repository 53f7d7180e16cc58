"""grasp_env.randomization: presets, checked ranges, seeded draws applied to the scene."""

import json

import mujoco
import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.objects import load_object
from grasp_env.randomization import FACTORS, PRESETS, TABLE_MATERIALS, Randomizer, resolve
from grasp_env.robots import make_robot
from grasp_env.scene import build_scene
from grasp_env.sensors import make_depth_model


@pytest.fixture(scope="module")
def full_env():
    env = PyramidGraspEnv(object="scissors", randomize="full")
    yield env
    env.close()


def test_presets_name_known_factors_with_valid_ranges():
    assert set(PRESETS) == {"none", "light", "full"} and PRESETS["none"] == {}
    assert set(PRESETS["full"]) == set(FACTORS)  # "full" varies every factor
    for name in PRESETS:
        assert list(resolve(name)) == [f for f in FACTORS if f in PRESETS[name]]  # draw order


@pytest.mark.parametrize(
    "setting, message",
    [
        ("strong", "randomize must be one of 'none', 'light', 'full'"),
        (3, "randomize must be a preset name"),
        ({"lightning": (0, 1)}, "unknown factor 'lightning'"),
        ({"ambient": (0.6, 0.2)}, r"randomize\['ambient'\] must be finite with low <= high"),
        ({"ambient": 0.3}, r"randomize\['ambient'\] must be a \(low, high\) pair"),
        ({"ambient": ("a", "b")}, r"randomize\['ambient'\] must be a \(low, high\) pair"),
        ({"ambient": (0.2, float("nan"))}, r"randomize\['ambient'\] must be finite"),
        ({"camera_height": (-0.5, 0.0)}, r"randomize\['camera_height'\] .* leaves \[-0.1, 0.1\]"),
        ({"mass": (0.0, 1.0)}, r"randomize\['mass'\] .* leaves \(0, 3\]"),
        ({"table_texture": ("marble",)}, r"randomize\['table_texture'\]: unknown table look"),
        ({"table_texture": "table"}, r"randomize\['table_texture'\] must be a non-empty sequence"),
    ],
)
def test_bad_settings_raise_naming_the_factor(setting, message):
    with pytest.raises(ValueError, match=message):
        resolve(setting)
    with pytest.raises(ValueError, match=message):
        PyramidGraspEnv(object="comb", randomize=setting)


def test_kinect_noise_needs_the_kinect_model_unless_a_preset_asks():
    with pytest.raises(ValueError, match="use depth_noise='kinect'"):
        Randomizer({"kinect_noise": (0.5, 2.0)}, make_depth_model("none"))
    Randomizer("full", make_depth_model("none"))  # the preset just leaves the depth model be


def test_none_draws_nothing_and_changes_nothing():
    scene = build_scene([load_object("comb")], robot=make_robot("gantry"))
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    model_before = (scene.model.mat_rgba.copy(), scene.model.light_dir.copy())
    depth_model = make_depth_model("kinect")
    values, episode_model = Randomizer("none", depth_model).apply(rng, scene)
    assert values == {} and episode_model is depth_model
    assert rng.bit_generator.state == before  # the env's random stream is as without it
    np.testing.assert_array_equal(scene.model.mat_rgba, model_before[0])
    np.testing.assert_array_equal(scene.model.light_dir, model_before[1])


def test_every_factor_is_applied_and_restored_before_the_next_draw():
    scene = build_scene([load_object("scissors")], robot=make_robot("gantry"))
    model = scene.model
    original = {
        "diffuse": model.light_diffuse.copy(),
        "ambient": model.vis.headlight.ambient.copy(),
        "rgba": model.mat_rgba.copy(),
        "friction": model.geom_friction.copy(),
        "mass": model.body_mass.copy(),
        "matid": model.geom_matid.copy(),
    }
    randomizer = Randomizer("full", make_depth_model("kinect"))
    body = scene.objects[0].body
    cam_z = model.cam_pos[scene.kinect_camera, 2]
    values, depth_model = randomizer.apply(np.random.default_rng(1), scene)
    assert list(values) == list(FACTORS)
    assert not np.allclose(model.light_diffuse, original["diffuse"])
    assert model.vis.headlight.ambient[0] == pytest.approx(values["ambient"])
    assert model.body_mass[body] == pytest.approx(original["mass"][body] * values["mass"][0])
    geoms = sorted(scene.objects[0].geoms)
    np.testing.assert_allclose(
        model.geom_friction[geoms, 0], original["friction"][geoms, 0] * values["friction"][0]
    )
    assert model.cam_pos[scene.kinect_camera, 2] == pytest.approx(cam_z + values["camera_height"])
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    material = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, values["table_texture"])
    assert model.geom_matid[table] == material
    # The scissors' three plain parts (steel, pivot, loops) are recoloured.
    assert len(values["object_colour"][0]) == 3
    assert depth_model.axial_a == pytest.approx(values["kinect_noise"]["axial_a"])
    assert depth_model.axial_a != make_depth_model("kinect").axial_a
    json.dumps(values)  # ready for info and logs

    # A second draw starts from the shipped look, not from the first draw.
    again, _ = randomizer.apply(np.random.default_rng(1), scene)
    assert again == values
    assert model.body_mass[body] == pytest.approx(original["mass"][body] * values["mass"][0])
    np.testing.assert_array_equal(model.geom_matid[:table], original["matid"][:table])


def test_a_seed_gives_the_same_randomization_and_the_same_frame(full_env):
    obs_a, info_a = full_env.reset(seed=11)
    obs_b, info_b = full_env.reset(seed=12)
    obs_c, info_c = full_env.reset(seed=11)
    assert info_a["randomization"] == info_c["randomization"]
    np.testing.assert_array_equal(obs_a["rgb"], obs_c["rgb"])
    np.testing.assert_array_equal(obs_a["depth"], obs_c["depth"])
    assert info_a["randomization"] != info_b["randomization"]
    for factor in ("light_intensity", "ambient", "camera_height", "mass"):
        assert info_a["randomization"][factor] != info_b["randomization"][factor], factor
    assert not np.array_equal(obs_a["rgb"], obs_b["rgb"])
    _, _, _, _, step_info = full_env.step(full_env.reference_rectangles()[0])
    assert step_info["randomization"] == info_c["randomization"]


@pytest.mark.slow
def test_randomized_looks_vary_and_a_grasp_still_works(full_env):
    tables = set()
    lifted = 0
    for seed in range(8):
        _, info = full_env.reset(seed=seed)
        tables.add(info["randomization"]["table_texture"])
        assert info["randomization"]["table_texture"] in TABLE_MATERIALS
        _, reward, _, _, _ = full_env.step(full_env.reference_rectangles()[0])
        lifted += reward
    assert len(tables) >= 3
    assert lifted >= 6, f"{lifted}/8 reference grasps lifted on randomized scenes"



def test_the_setting_survives_pickling():
    import pickle

    env = PyramidGraspEnv(object="comb", randomize={"ambient": (0.2, 0.3)})
    copy = pickle.loads(pickle.dumps(env))
    assert copy.randomizer.ranges == {"ambient": (0.2, 0.3)}
    env.close()
    copy.close()
