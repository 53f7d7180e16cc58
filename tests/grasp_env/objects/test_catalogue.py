"""The object catalogue: loading, MuJoCo compilation, settling, masses, hulls and grasp hints."""

import re
import time

import mujoco
import numpy as np
import pytest
import shapely
import trimesh
from scipy.spatial import ConvexHull

from grasp_env import objects
from grasp_env.gripper import GRASP_DEPTH, gripper_geometry
from grasp_env.objects import (
    DEFAULT_DENSITY,
    PAPER_OBJECTS,
    YCB_OBJECTS,
    ObjectLoadError,
    catalogue,
    footprint,
    list_objects,
    load_object,
)
from grasp_env.objects.grasp_hints import max_hint_opening
from grasp_env.paths import asset_path
from grasp_env.scene import add_object

PAD_FLOOR = gripper_geometry().pad_floor
PAD_HALF_HEIGHT = gripper_geometry().pad_height / 2

SETTLE_STEPS = 500  # 1 s at the env's 2 ms timestep


def plane_scene(model: objects.ObjectModel, drop: float = 0.01):
    """A ground plane and ``model`` with the env's solver options, the object ``drop`` up."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    add_object(spec, model, body_name="object")
    compiled = spec.compile()
    data = mujoco.MjData(compiled)
    data.qpos[2] = drop
    mujoco.mj_forward(compiled, data)
    return compiled, data


def ycb_masses() -> dict[str, float]:
    """The mass table of the shipped YCB README (copied from the dataset by prepare_ycb)."""
    text = asset_path("objects", "ycb", "README.md").read_text()
    rows = re.findall(r"^\|\s*(\d{3}_\w+)\s*\|.*\|\s*([0-9.]+)\s*\|\s*$", text, re.MULTILINE)
    return {name: float(mass) for name, mass in rows}


def test_list_objects_paper_then_ycb():
    names = list_objects()
    assert names[:6] == list(PAPER_OBJECTS)
    assert names[6:] == ["ycb:" + n for n in YCB_OBJECTS]
    assert len(names) == 33


@pytest.mark.slow
@pytest.mark.parametrize("name", list_objects())
def test_object_settles_on_a_plane(name):
    model = load_object(name)
    compiled, data = plane_scene(model)
    start_xy = data.qpos[:2].copy()
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(compiled, data)
    assert not any(w.number for w in data.warning), name
    assert np.all(np.isfinite(data.qpos))
    # Lowest point at z = 0 in the object frame: the body origin rests near the plane.
    assert -0.003 < data.qpos[2] < 0.006, f"{name} rests at z = {data.qpos[2]:.4f}"
    assert np.linalg.norm(data.qpos[:2] - start_xy) < 0.03, f"{name} rolled away"
    assert np.abs(data.qvel).max() < 0.05, f"{name} still moving"


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_paper_object_is_realistic(name):
    model = load_object(name)
    size = np.ptp(np.vstack(model.hulls), axis=0)
    assert 0.02 <= model.mass <= 1.2
    assert 0.10 <= size.max() <= 0.32, f"{name} is {size.max():.3f} m long"
    assert model.source == "builtin"
    assert all(0.0 <= c <= 1.0 for c in model.rgba) and model.rgba[3] == 1.0


def test_paper_objects_have_distinct_colours():
    colours = {load_object(name).rgba for name in PAPER_OBJECTS}
    assert len(colours) == len(PAPER_OBJECTS)


@pytest.mark.slow
@pytest.mark.parametrize("name", YCB_OBJECTS)
def test_ycb_mass_matches_the_table(name):
    model = load_object("ycb:" + name)
    assert model.mass == pytest.approx(ycb_masses()[name])
    assert model.source == "ycb"


def test_mass_and_density_overrides_reach_the_compiled_body():
    volume = sum(trimesh.convex.convex_hull(h).volume for h in load_object("comb").hulls)
    assert load_object("comb", mass=0.2).mass == pytest.approx(0.2)
    assert load_object("comb", density=1200.0).mass == pytest.approx(1200.0 * volume)
    compiled, _ = plane_scene(load_object("flashlight", mass=0.3))
    body = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, "object")
    assert compiled.body_mass[body] == pytest.approx(0.3)
    assert np.all(compiled.body_inertia[body] > 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", list_objects())
def test_hulls_are_convex_and_frame_is_resting_and_centred(name):
    model = load_object(name)
    for hull in model.hulls:
        qhull = ConvexHull(hull)
        assert qhull.volume > 0
        # Every vertex lies on the hull's boundary (within 0.1 mm): the piece is convex.
        depth = -(hull @ qhull.equations[:, :3].T + qhull.equations[:, 3]).max(axis=1)
        assert depth.max() < 1e-4, f"{name}: a hull vertex is {depth.max():.2e} m inside"
    stacked = np.vstack(model.hulls)
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    assert low[2] == pytest.approx(0.0, abs=2e-3)
    np.testing.assert_allclose((low[:2] + high[:2]) / 2, 0.0, atol=3e-3)
    for visual in model.visual:
        vertices, faces = visual.vertices, visual.faces
        assert faces.max() < len(vertices)
        assert np.all(vertices.min(axis=0) > low - 0.005), f"{name}: visual sticks out below"
        assert np.all(vertices.max(axis=0) < high + 0.005), f"{name}: visual sticks out above"


@pytest.mark.slow
@pytest.mark.parametrize("name", list_objects())
def test_grasp_hints_fit_the_jaws_and_lie_on_the_object(name):
    model = load_object(name)
    if name != "ycb:019_pitcher_base":  # 14.5 cm wide body: may have none (documented)
        assert len(model.grasps) >= 1
    # 2 mm: where a scan's hulls meet at a tapered neck, the midpoint between the pads may
    # sit just outside their union's shadow (1.5 mm on 044_flat_screwdriver's handle).
    shape = footprint(model).buffer(2e-3)
    top = np.vstack(model.hulls)[:, 2].max()
    for hint in model.grasps:
        assert 0.0 < hint.opening <= max_hint_opening() + 1e-9
        assert -np.pi / 2 <= hint.yaw < np.pi / 2
        assert shape.contains(shapely.Point(hint.position[:2])), f"{name}: hint off the object"
        # Pad centres no lower than the floor, and the 3 cm pads cover at least 4 mm of object.
        assert (
            PAD_FLOOR - 1e-9
            <= hint.position[2]
            <= max(top - 0.02, PAD_FLOOR) + 1e-9
        )
        assert hint.position[2] - PAD_HALF_HEIGHT <= top - 0.004 + 1e-9


def test_hand_designed_hints_hold_the_narrow_parts():
    # Across the flashlight barrel (3.2 cm) and across the bottle's neck and cap (3.1 cm).
    flashlight = load_object("flashlight").grasps[0]
    assert flashlight.opening == pytest.approx(0.033, abs=0.002)
    bottle = load_object("plastic_bottle").grasps[0]
    assert bottle.opening == pytest.approx(0.031, abs=0.001)
    assert bottle.position[2] == pytest.approx(0.215 - GRASP_DEPTH, abs=1e-3)


def test_repeated_loads_come_from_the_cache():
    first = load_object("ycb:037_scissors")
    start = time.perf_counter()
    again = load_object("ycb:037_scissors")
    assert time.perf_counter() - start < 0.01
    assert again is first
    with pytest.raises(ValueError):
        first.hulls[0][0, 0] = 1.0  # shared cached arrays are read-only


# -- user meshes -----------------------------------------------------------------------------


def l_shape() -> trimesh.Trimesh:
    """A closed concave L (8 x 3 cm bar plus a 3 x 5 cm bar), 2.5 cm tall, on z = 0."""
    outline = np.array(
        [
            [-0.04, -0.015],
            [0.04, -0.015],
            [0.04, 0.015],
            [-0.01, 0.015],
            [-0.01, 0.065],
            [-0.04, 0.065],
        ]
    )  # counter-clockwise seen from above
    n = len(outline)
    vertices = np.vstack(
        [np.column_stack([outline, np.zeros(n)]), np.column_stack([outline, np.full(n, 0.025)])]
    )
    top = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [3, 4, 5]])
    sides = [[i, (i + 1) % n, (i + 1) % n + n] for i in range(n)]
    sides += [[i, (i + 1) % n + n, i + n] for i in range(n)]
    faces = np.vstack([top + n, top[:, ::-1], sides])
    return trimesh.Trimesh(vertices, faces, process=False)


def test_convex_user_mesh_gets_one_hull_and_density_mass(tmp_path, cache_dir):
    path = tmp_path / "brick.stl"
    box = trimesh.creation.box([0.06, 0.04, 0.03])
    box.apply_translation([0.3, -0.2, 0.1])  # an off-centre file: load_object re-centres it
    box.export(path)
    model = load_object(str(path))
    assert model.source == str(path.resolve())
    assert len(model.hulls) == 1
    assert model.mass == pytest.approx(DEFAULT_DENSITY * 0.06 * 0.04 * 0.03, rel=1e-6)
    low, high = model.hulls[0].min(axis=0), model.hulls[0].max(axis=0)
    np.testing.assert_allclose(low, [-0.03, -0.02, 0.0], atol=1e-6)  # STL is float32
    np.testing.assert_allclose(high, [0.03, 0.02, 0.03], atol=1e-6)
    assert model.grasps and min(h.opening for h in model.grasps) == pytest.approx(0.04, abs=2e-3)
    assert load_object(str(path), mass=0.5).mass == 0.5


@pytest.mark.slow
def test_concave_user_mesh_is_decomposed_and_cached_on_disk(tmp_path, cache_dir):
    path = tmp_path / "ell.obj"
    shape = l_shape()
    shape.export(path)
    model = load_object(str(path), density=800.0)
    assert len(model.hulls) >= 2
    hull_volume = sum(trimesh.convex.convex_hull(h).volume for h in model.hulls)
    assert hull_volume == pytest.approx(shape.volume, rel=0.15)  # no hull of the whole L
    assert model.mass == pytest.approx(800.0 * shape.volume, rel=1e-6)
    assert len(list(cache_dir.glob("hulls-*.npz"))) == 1
    catalogue._load_user_mesh.cache_clear()
    start = time.perf_counter()
    again = load_object(str(path), density=800.0)
    assert time.perf_counter() - start < 1.0  # from the disk cache, no CoACD run
    assert again is not model and len(again.hulls) == len(model.hulls)
    for a, b in zip(again.hulls, model.hulls, strict=True):
        np.testing.assert_array_equal(a, b)
    compiled, data = plane_scene(model)
    for _ in range(200):
        mujoco.mj_step(compiled, data)
    assert not any(w.number for w in data.warning)


@pytest.mark.parametrize(
    ("filename", "content", "problem"),
    [
        (
            "garbage.stl",
            b"\x00\xff\x13 not a mesh at all \x99" * 7,
            "unreadable|no faces|no triangle",
        ),
        ("points.obj", b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n", "no faces|no triangle"),
        ("flat.obj", b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n", "flat|no volume"),
        (
            "huge.obj",
            b"v 0 0 0\nv 2 0 0\nv 0 2 0\nv 0 0 2\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
            "metres",
        ),
        ("model.step", b"solid", "unsupported"),
    ],
)
def test_bad_mesh_files_raise_naming_the_file(tmp_path, cache_dir, filename, content, problem):
    path = tmp_path / filename
    path.write_bytes(content)
    with pytest.raises(ObjectLoadError, match=problem) as error:
        load_object(str(path))
    assert filename in str(error.value)


def test_missing_file_and_unknown_names_raise(tmp_path):
    missing = tmp_path / "nowhere.obj"
    with pytest.raises(ObjectLoadError, match="nowhere.obj.*not found"):
        load_object(str(missing))
    with pytest.raises(ObjectLoadError, match="unknown object 'teapot'"):
        load_object("teapot")
    with pytest.raises(ObjectLoadError, match="unknown YCB object"):
        load_object("ycb:999_nothing")
    with pytest.raises(ValueError, match="mass"):
        load_object("comb", mass=-1.0)


def test_compiled_meshes_sit_where_the_model_puts_them():
    # MuJoCo re-centres every mesh on its own frame; the geom pose must undo that exactly.
    model = load_object("shovel")
    compiled, data = plane_scene(model, drop=0.0)
    meshes = [model.visual[0].vertices, *model.hulls]
    geoms = [
        mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_GEOM, f"object_{n}")
        for n in ["visual_0", *[f"hull_{i}" for i in range(len(model.hulls))]]
    ]
    for vertices, geom in zip(meshes, geoms, strict=True):
        mesh_id = compiled.geom_dataid[geom]
        start, count = compiled.mesh_vertadr[mesh_id], compiled.mesh_vertnum[mesh_id]
        local = compiled.mesh_vert[start : start + count]
        world = local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]
        np.testing.assert_allclose(world.min(axis=0), vertices.min(axis=0), atol=1e-6)
        np.testing.assert_allclose(world.max(axis=0), vertices.max(axis=0), atol=1e-6)


# -- damaged and unusual user meshes (each a probe of issue 26) -----------------------------


def test_a_holed_box_keeps_its_mass_with_a_warning(tmp_path, cache_dir):
    # The probe: a 4 x 4 x 4.5 cm box missing a triangle weighed 0.015 kg, not 0.036.
    box = trimesh.creation.box((0.04, 0.04, 0.045))
    path = tmp_path / "holed.stl"
    trimesh.Trimesh(box.vertices, box.faces[1:], process=False).export(path)
    with pytest.warns(UserWarning) as record:  # its hull: CoACD on an open mesh is slow
        model = load_object(str(path), decompose="hull")
    assert any(re.search(r"holed.stl: the mesh is not closed.*holes closed.*72 cm\^3",
                         str(w.message)) for w in record)
    assert model.mass == pytest.approx(DEFAULT_DENSITY * 0.04 * 0.04 * 0.045, rel=1e-4)


def test_an_open_surface_weighs_its_hull_with_a_warning():
    # Two adjacent faces gone: no small hole to close, the volume is the hull's.
    box = trimesh.creation.box((0.04, 0.04, 0.045))
    keep = (box.face_normals[:, 2] < 0.9) & (box.face_normals[:, 0] < 0.9)
    shell = trimesh.Trimesh(box.vertices, box.faces[keep])
    assert not shell.is_watertight
    with pytest.warns(UserWarning, match="shell.obj: the mesh is not closed.*convex hull.*mass="):
        volume = catalogue._mesh_volume(shell, "shell.obj")
    assert volume == pytest.approx(0.04 * 0.04 * 0.045)


def test_an_inside_out_mesh_loads_outwards(tmp_path, cache_dir):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    box.invert()
    path = tmp_path / "inverted.obj"
    box.export(path)
    with pytest.warns(UserWarning, match="inverted.obj: the mesh was inside out"):
        model = load_object(str(path))
    (visual,) = model.visual
    rendered = trimesh.Trimesh(visual.vertices, visual.faces)
    assert rendered.volume == pytest.approx(0.06 * 0.04 * 0.03)  # faces outward: not see-through
    assert model.mass == pytest.approx(DEFAULT_DENSITY * 0.06 * 0.04 * 0.03)


@pytest.mark.parametrize("size", [0.005, 0.0099])
def test_a_tiny_mesh_is_refused_naming_the_limit(tmp_path, cache_dir, size):
    path = tmp_path / "tiny.obj"
    trimesh.creation.box((size, size, size)).export(path)
    with pytest.raises(ObjectLoadError, match="tiny.obj: .*at least 10 mm across"):
        load_object(str(path))


def test_a_low_plate_loads_without_grasps_instead_of_crashing(tmp_path, cache_dir):
    path = tmp_path / "plate.obj"
    trimesh.creation.box((0.03, 0.03, 0.004)).export(path)  # lower than the pads can hold
    assert load_object(str(path)).grasps == ()


def test_a_truncated_decomposition_cache_is_rebuilt_with_a_warning(tmp_path, cache_dir):
    path = tmp_path / "ell.obj"
    l_shape().export(path)
    model = load_object(str(path))
    (cached,) = cache_dir.glob("hulls-*.npz")
    cached.write_bytes(cached.read_bytes()[:100])
    catalogue._load_user_mesh.cache_clear()
    with pytest.warns(UserWarning, match=rf"{cached.name}: unreadable hull file.*again"):
        again = load_object(str(path))
    assert len(again.hulls) == len(model.hulls)
    assert len(objects.meshes.load_hulls(cached)) == len(model.hulls)  # rewritten whole


def test_a_damaged_ycb_asset_names_its_file(tmp_path, monkeypatch):
    import shutil

    folder = tmp_path / "objects" / "ycb" / "077_rubiks_cube"
    shutil.copytree(asset_path("objects", "ycb", "077_rubiks_cube"), folder)
    (folder / "hulls.npz").write_bytes((folder / "hulls.npz").read_bytes()[:50])
    monkeypatch.setattr(catalogue, "asset_path", lambda *parts: tmp_path.joinpath(*parts))
    catalogue._load_catalogue.cache_clear()
    try:
        with pytest.raises(ObjectLoadError, match="hulls.npz: unreadable.*prepare_ycb"):
            load_object("ycb:077_rubiks_cube")
        (folder / "visual.npz").write_bytes(b"")
        with pytest.raises(ObjectLoadError, match="visual.npz: unreadable.*prepare_ycb"):
            load_object("ycb:077_rubiks_cube")
    finally:
        catalogue._load_catalogue.cache_clear()
