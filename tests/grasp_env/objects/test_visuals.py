"""How objects look: textured scans, the paper objects' materials, user meshes' textures
and colours, rendered by MuJoCo; and every catalogue object lifted by its reference grasp."""

import mujoco
import numpy as np
import pytest
import trimesh
from PIL import Image

from grasp_env.env import PyramidGraspEnv
from grasp_env.objects import PAPER_OBJECTS, ObjectLoadError, list_objects, load_object
from grasp_env.objects.visuals import cylinder_texcoords
from grasp_env.scene import VISUAL_GROUP, add_object

SIZE = (240, 320)


def top_view(model, flat: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The object's visual geoms seen from 45 cm above, and the mask of its pixels.

    ``flat``: every material loses its texture and takes the object's overall colour
    (highlights kept), so only the textures tell the two renders apart.
    """
    spec = mujoco.MjSpec()
    spec.visual.global_.offheight, spec.visual.global_.offwidth = SIZE
    spec.worldbody.add_light(pos=[0.2, -0.2, 1.0], dir=[-0.2, 0.2, -1.0])
    spec.worldbody.add_camera(name="top", pos=[0, 0, 0.45], fovy=45)
    add_object(spec, model, body_name="object")
    compiled = spec.compile()
    if flat:
        compiled.mat_texid[:] = -1
        compiled.mat_rgba[:] = model.rgba
    data = mujoco.MjData(compiled)
    mujoco.mj_forward(compiled, data)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[VISUAL_GROUP] = 1
    with mujoco.Renderer(compiled, *SIZE) as renderer:
        renderer.update_scene(data, "top", option)
        rgb = renderer.render().astype(np.int16)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, "top", option)
        mask = renderer.render()[..., 0] >= 0
    return rgb, mask


@pytest.mark.slow
@pytest.mark.parametrize("name", list_objects())
def test_every_catalogue_object_renders_with_its_look(name):
    model = load_object(name)
    looked, mask = top_view(model)
    flat, _ = top_view(model, flat=True)
    assert mask.sum() > 500, f"{name}: {mask.sum()} pixels in view"
    changed = np.abs(looked - flat).max(axis=2)[mask] > 20
    # Measured: 10% (the orange's dimpled skin) to 99% (the Rubik's cube) of the pixels.
    assert changed.mean() > 0.05, f"{name}: only {changed.mean():.0%} of pixels differ"


@pytest.mark.parametrize("name", [n for n in list_objects() if n.startswith("ycb:")])
def test_ycb_scans_carry_their_texture(name):
    (visual,) = load_object(name).visual
    texture = visual.material.texture
    assert texture.shape == (512, 512, 3) and texture.dtype == np.uint8
    assert len(visual.faces) == 16_384 and visual.face_texcoords.shape == visual.faces.shape
    assert visual.face_texcoords.max() < len(visual.texcoords)


@pytest.mark.parametrize(
    "name, parts",
    [
        ("flashlight", 4),  # dark metal, knurled grip, lens, switch
        ("plastic_bottle", 3),  # labelled body, clear PET, cap
        ("shovel", 2),  # wooden handle, steel blade
        ("scissors", 3),  # steel blades, pivot, coloured loops
        ("cosmetic", 3),  # labelled tube, shoulder, metallic cap
    ],
)
def test_paper_objects_have_parts_of_distinct_materials(name, parts):
    model = load_object(name)
    assert len(model.visual) == parts
    looks = {(v.material.rgba, v.material.texture is None) for v in model.visual}
    assert len(looks) == parts
    assert name in PAPER_OBJECTS


def test_cylinder_mapping_unwraps_the_seam():
    ring = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=16)
    uv, corners = cylinder_texcoords(ring.vertices, ring.faces, (-0.025, 0.025))
    side = np.all(np.linalg.norm(ring.vertices[ring.faces][..., :2], axis=2) > 0.01, axis=1)
    u = uv[corners[side], 0]
    assert side.sum() == 32
    assert np.all(u.max(axis=1) - u.min(axis=1) < 0.1)  # none smears the texture across
    assert uv[:, 1].min() == pytest.approx(0.0) and uv[:, 1].max() == pytest.approx(1.0)


def textured_box(folder, image: np.ndarray):
    """A 6 x 4 x 3 cm box OBJ with an MTL and a PNG, every face showing the whole image."""
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    faces = box.faces
    # Each face's corners get the image's corners by their place in the face.
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    lines = ["mtllib box.mtl", "usemtl skin"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += [f"vt {u} {v}" for u, v in uv]
    lines += [f"f {a + 1}/1 {b + 1}/2 {c + 1}/3" for a, b, c in faces]
    (folder / "box.obj").write_text("\n".join(lines) + "\n")
    (folder / "box.mtl").write_text("newmtl skin\nmap_Kd skin.png\n")
    Image.fromarray(image).save(folder / "skin.png")
    return folder / "box.obj"


def test_a_textured_user_obj_renders_its_texture(tmp_path, cache_dir):
    image = np.zeros((64, 64, 3), np.uint8)
    image[:, :32] = (220, 30, 30)  # red left half, blue right half
    image[:, 32:] = (30, 30, 220)
    model = load_object(str(textured_box(tmp_path, image)))
    (visual,) = model.visual
    assert visual.material.texture is not None and visual.texcoords is not None
    rgb, mask = top_view(model)
    pixels = rgb[mask]
    reddish = (pixels[:, 0] > pixels[:, 2] + 60).mean()
    bluish = (pixels[:, 2] > pixels[:, 0] + 60).mean()
    assert reddish > 0.1 and bluish > 0.1, (reddish, bluish)


def test_an_untextured_user_mesh_gets_a_given_or_a_seeded_colour(tmp_path, cache_dir):
    paths = [tmp_path / "a.stl", tmp_path / "copy_of_a.stl", tmp_path / "other.stl"]
    for path, size in zip(paths, [(0.05, 0.03, 0.04)] * 2 + [(0.06, 0.03, 0.04)], strict=True):
        trimesh.creation.box(size).export(path)
    a, copy, other = (load_object(str(p)) for p in paths)
    # The colour follows the geometry, not the file's location: the same mesh looks the same
    # at any path (and on any node of a cluster); another mesh gets another colour.
    assert a.rgba == copy.rgba != other.rgba
    assert len(a.rgba) == 4 and all(0.0 <= v <= 1.0 for v in a.rgba)
    assert a.visual[0].material.rgba == a.rgba and a.visual[0].material.texture is None
    green = load_object(str(paths[0]), rgba=(0.1, 0.8, 0.2, 1.0))
    assert green.visual[0].material.rgba == (0.1, 0.8, 0.2, 1.0)
    rgb, mask = top_view(green)
    red, green_level, blue = rgb[mask].mean(axis=0)
    assert green_level > red + 50 and green_level > blue + 50
    with pytest.raises(ObjectLoadError, match="rgba must be 4 numbers"):
        load_object(str(paths[0]), rgba=(1.0, 0.0))
    with pytest.raises(ObjectLoadError, match="has its own look"):
        load_object("comb", rgba=(1.0, 0.0, 0.0, 1.0))


@pytest.mark.slow
@pytest.mark.parametrize("name", list_objects())
def test_every_catalogue_object_is_lifted_by_its_reference_grasp(name):
    # None is too wide for the 10 cm jaws: the README's list of exceptions is empty.
    env = PyramidGraspEnv(object=name)
    lifted = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert info["object"] == name
        _, reward, _, _, info = env.step(env.unwrapped.reference_rectangles()[0])
        lifted.append(info["failure"] or "lifted")
    env.close()
    assert lifted.count("lifted") >= 2, f"{name}: {lifted}"


@pytest.mark.parametrize("damage", ["missing image", "corrupt image", "missing mtl"])
def test_a_broken_texture_warns_naming_the_file(tmp_path, cache_dir, damage):
    path = textured_box(tmp_path, np.full((16, 16, 3), (220, 30, 30), np.uint8))
    if damage == "missing image":
        (tmp_path / "skin.png").unlink()
        named = r"box.mtl: its texture image .*skin.png is missing"
    elif damage == "corrupt image":
        (tmp_path / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 20)
        named = r"skin.png: unreadable texture image"
    else:
        (tmp_path / "box.mtl").unlink()
        named = r"box.obj: its material library .*box.mtl is missing"
    with pytest.warns(UserWarning, match=named + ".*one colour"):
        model = load_object(str(path))
    (visual,) = model.visual
    # Not a silent grey stand-in texture (trimesh's for a missing MTL): the seeded colour.
    assert visual.material.texture is None and visual.material.rgba == model.rgba


def test_an_inside_out_mesh_is_seen(tmp_path, cache_dir):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    box.invert()
    box.export(tmp_path / "inverted.obj")
    with pytest.warns(UserWarning, match="inside out"):
        model = load_object(str(tmp_path / "inverted.obj"))
    rgb, mask = top_view(model)
    lit = np.abs(rgb[mask] - np.asarray(model.rgba[:3]) * 255).max(axis=1) < 80
    assert mask.sum() > 500 and lit.mean() > 0.9  # its top face, in its colour


def test_several_material_libraries_on_one_line(tmp_path, cache_dir, recwarn):
    path = textured_box(tmp_path, np.full((16, 16, 3), (220, 30, 30), np.uint8))
    (tmp_path / "extra.mtl").write_text("newmtl other\nKd 0.5 0.5 0.5\n")
    path.write_text(path.read_text().replace("mtllib box.mtl", "mtllib extra.mtl box.mtl"))
    (visual,) = load_object(str(path)).visual
    assert visual.material.texture is not None
    assert not [w for w in recwarn.list if "box.obj" in str(w.message)]


def test_a_texture_without_texture_coordinates_warns(tmp_path, cache_dir):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    lines = ["mtllib box.mtl", "usemtl skin"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    (tmp_path / "box.obj").write_text("\n".join(lines) + "\n")
    (tmp_path / "box.mtl").write_text("newmtl skin\nmap_Kd skin.png\n")
    Image.fromarray(np.full((16, 16, 3), 200, np.uint8)).save(tmp_path / "skin.png")
    with pytest.warns(UserWarning, match="box.obj: its texture could not be applied"):
        (visual,) = load_object(str(tmp_path / "box.obj")).visual
    assert visual.material.texture is None
