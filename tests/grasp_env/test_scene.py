"""grasp_env.scene: composing the table, the gripper, the cameras and N objects."""

import mujoco
import numpy as np
import pytest

from grasp_env import scene
from grasp_env.objects import list_objects, load_object
from grasp_env.randomization import TABLE_MATERIALS
from grasp_env.robots import make_robot
from grasp_env.scene import add_object, build_scene


def test_add_object_builds_named_visual_and_collision_geoms():
    model = load_object("scissors")
    spec = mujoco.MjSpec()
    add_object(spec, model, body_name="left")
    add_object(spec, model, body_name="right")
    compiled = spec.compile()
    assert compiled.nmesh == 2 * (len(model.visual) + len(model.hulls))
    for body_name in ("left", "right"):
        body = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, body_name)
        assert compiled.body_mass[body] == pytest.approx(model.mass)
        geoms = np.flatnonzero(compiled.geom_bodyid == body)
        visual = geoms[compiled.geom_group[geoms] == scene.VISUAL_GROUP]
        collision = geoms[compiled.geom_group[geoms] == scene.COLLISION_GROUP]
        assert len(visual) == len(model.visual) and len(collision) == len(model.hulls)
        assert np.all(compiled.geom_contype[visual] == 0)
        assert np.all(compiled.geom_conaffinity[visual] == 0)
        assert np.all(compiled.geom_condim[collision] == 4)
        np.testing.assert_allclose(compiled.geom_friction[collision, 0], 0.8)
    assert compiled.njnt == 2 and np.all(compiled.jnt_type == mujoco.mjtJoint.mjJNT_FREE)


def test_a_scene_holds_several_objects_each_with_its_own_body_and_geoms():
    models = [load_object("comb"), load_object("cosmetic"), load_object("comb")]
    built = build_scene(models, robot=make_robot("gantry"))
    assert [o.name for o in built.objects] == ["comb", "cosmetic", "comb"]
    assert len({o.body for o in built.objects}) == 3
    starts = sorted(o.qpos.start for o in built.objects)
    assert all(b - a >= 7 for a, b in zip(starts, starts[1:], strict=False))
    geoms = [o.geoms for o in built.objects]
    assert all(g for g in geoms) and not (geoms[0] & geoms[1]) and not (geoms[0] & geoms[2])
    assert len(geoms[0]) == len(geoms[2]) == len(models[0].hulls)
    # Place them apart on the table: all settle, and the pads touch none of them.
    data = mujoco.MjData(built.model)
    mujoco.mj_resetDataKeyframe(built.model, data, built.home_key)
    for i, obj in enumerate(built.objects):
        data.qpos[obj.qpos] = [0.15 * (i - 1), 0.0, built.table_z + 0.003, 1, 0, 0, 0]
    mujoco.mj_step(built.model, data, nstep=250)
    assert not np.any(data.warning.number)
    for i in range(3):
        assert built.object_position(data, i)[2] == pytest.approx(built.table_z, abs=0.03)
        assert built.pads_touching(data, i) == (False, False)


def test_a_scene_without_objects_is_refused():
    with pytest.raises(ValueError, match="at least one object"):
        build_scene([], robot=make_robot("gantry"))


@pytest.mark.parametrize("name", list_objects())
def test_every_scene_compiles_and_steps_without_warnings(name):
    scene = build_scene([load_object(name)], robot=make_robot("gantry"))
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, scene.home_key)
    data.qpos[scene.objects[0].qpos][:3] = [0.0, 0.0, scene.table_z + 0.003]
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange.T
    for _ in range(50):  # 1 s: a new random control every 20 ms
        data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data, nstep=10)
        assert not np.any(data.warning.number), f"{name}: MuJoCo warnings"
    assert np.all(np.isfinite(data.qpos))


def test_the_kinect_renders_the_camera_its_intrinsics_describe():
    from grasp_env.geometry.camera import PinholeCamera
    from grasp_env.sensors.kinect import KINECT_V1

    for camera in (KINECT_V1, PinholeCamera(width=320, height=200, focal_px=300.0)):
        built = build_scene([load_object("comb")], camera, robot=make_robot("gantry"))
        fy = 0.5 * camera.height / np.tan(np.radians(built.model.cam_fovy[built.kinect_camera]) / 2)
        assert fy == pytest.approx(camera.focal_px, rel=1e-12)
        assert built.model.vis.global_.offwidth == camera.width
        assert built.model.vis.global_.offheight == camera.height


def test_visual_geoms_carry_their_materials_and_textures():
    models = [load_object("shovel"), load_object("ycb:005_tomato_soup_can")]
    model = build_scene(models, robot=make_robot("gantry")).model
    rgb = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for i, obj in enumerate(models):
        for k, visual in enumerate(obj.visual):
            name = f"object_{i}_visual_{k}"
            geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            material = model.geom_matid[geom]
            assert material == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, name)
            np.testing.assert_allclose(model.mat_rgba[material], visual.material.rgba, atol=1e-6)
            texture = model.mat_texid[material, rgb]
            mesh = model.geom_dataid[geom]
            if visual.material.texture is None:
                assert texture == -1 and model.mesh_texcoordnum[mesh] == 0
                continue
            height, width = visual.material.texture.shape[:2]
            assert (model.tex_height[texture], model.tex_width[texture]) == (height, width)
            assert model.mesh_texcoordnum[mesh] > 0
    # The table shows wood, and the scene's four table looks are there to switch between.
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    assert model.mat_texid[model.geom_matid[table], rgb] >= 0
    for name in TABLE_MATERIALS:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, name) >= 0
