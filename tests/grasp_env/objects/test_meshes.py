"""Mesh helpers: hulls, mass properties, validation and the hull file format."""

import numpy as np
import pytest
import trimesh

from grasp_env.objects import meshes
from grasp_env.objects.meshes import (
    ObjectLoadError,
    flatten_base,
    hull_mesh,
    hull_volume,
    is_nearly_convex,
    load_hulls,
    load_mesh_file,
    mass_properties,
    save_hulls,
    simplify,
    validate_mesh,
)


def box_points(low, high) -> np.ndarray:
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    return low + corners * (high - low)


def test_hull_mesh_is_closed_and_faces_outward():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(200, 3)) * [0.03, 0.02, 0.01]
    mesh = hull_mesh(points)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # negative if the faces pointed inward
    assert mesh.volume == pytest.approx(trimesh.convex.convex_hull(points).volume)
    assert hull_volume(points) == pytest.approx(mesh.volume)


def test_degenerate_points_have_no_hull_volume():
    flat = np.column_stack([np.random.default_rng(0).random((20, 2)), np.zeros(20)])
    assert hull_volume(flat) == 0.0


def test_mass_properties_of_a_box_split_in_two_match_the_formula():
    a, b, c, mass = 0.1, 0.2, 0.3, 0.6
    halves = (box_points([0, 0, 0], [a / 2, b, c]), box_points([a / 2, 0, 0], [a, b, c]))
    hull_masses, com, inertia = mass_properties(halves, mass)
    np.testing.assert_allclose(hull_masses, [mass / 2, mass / 2])
    np.testing.assert_allclose(com, [a / 2, b / 2, c / 2], atol=1e-12)
    expected = mass / 12 * np.diag([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    np.testing.assert_allclose(inertia, expected, atol=1e-12)


def test_hull_files_round_trip_in_order(tmp_path):
    hulls = tuple(np.random.default_rng(i).random((5 + i, 3)) for i in range(12))
    path = tmp_path / "sub" / "hulls.npz"
    save_hulls(path, hulls)
    loaded = load_hulls(path)
    assert len(loaded) == 12
    for a, b in zip(hulls, loaded, strict=True):
        np.testing.assert_array_equal(a, b)
    assert path.stat().st_mode & 0o044 == 0o044  # readable by others, unlike mkstemp's 0600
    assert list(path.parent.iterdir()) == [path]  # no temporary file left behind


def test_convexity_check_tells_a_box_from_an_l():
    assert is_nearly_convex(trimesh.creation.box([0.05, 0.04, 0.03]))
    notched = trimesh.Trimesh(*_extrude_l(), process=False)
    assert notched.is_watertight
    assert not is_nearly_convex(notched)  # fills about 0.6 of its hull


def _extrude_l():
    """Vertices and faces of an L-shaped prism (counter-clockwise outline, 2 cm tall)."""
    outline = np.array([[0, 0], [0.08, 0], [0.08, 0.02], [0.02, 0.02], [0.02, 0.08], [0, 0.08]])
    n = len(outline)
    vertices = np.vstack(
        [np.column_stack([outline, np.zeros(n)]), np.column_stack([outline, np.full(n, 0.02)])]
    )
    top = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [3, 4, 5]])
    sides = [[i, (i + 1) % n, (i + 1) % n + n] for i in range(n)]
    sides += [[i, (i + 1) % n + n, i + n] for i in range(n)]
    return vertices, np.vstack([top + n, top[:, ::-1], sides])


@pytest.mark.parametrize(
    ("vertices", "faces", "problem"),
    [
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), "no faces"),
        (np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0.0]]) * 0.05, [[0, 1, 2]], "non-finite"),
        (box_points([0, 0, 0], [0.002, 0.002, 0.002]), [[0, 1, 2]], "at least 10 mm"),
        (box_points([0, 0, 0], [0.05, 0.05, 0.0]), [[0, 1, 2]], "flat"),
    ],
)
def test_validate_mesh_names_source_and_problem(vertices, faces, problem):
    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=float), np.asarray(faces), process=False)
    with pytest.raises(ObjectLoadError, match=problem) as error:
        validate_mesh(mesh, "thing.obj")
    assert str(error.value).startswith("thing.obj:")


def test_flatten_base_puts_a_bulged_bottom_on_the_plane():
    bulged = box_points([0, 0, 0], [0.05, 0.05, 0.04])
    bulged = np.vstack([bulged, [[0.025, 0.025, -0.001]]]) + [0, 0, 0.001]  # 1 mm bulge
    bulged[:, 2] -= bulged[:, 2].min()
    (flat,) = flatten_base((bulged,), 0.0015)
    bottom = flat[flat[:, 2] < 0.0015]
    assert len(bottom) == 4 and np.all(bottom[:, 2] == 0.0)  # the bulge tip is now inside
    (thin,) = flatten_base((box_points([0, 0, 0], [0.05, 0.05, 0.002]),), 0.0015)
    assert thin[:, 2].max() == pytest.approx(0.002)  # too thin to flatten: left alone


def test_simplify_warns_with_both_face_counts_and_keeps_a_sphere_closed():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.05)  # 20480 faces
    with pytest.warns(UserWarning, match="ball.obj: simplified from 20480 to 2000 faces"):
        simpler = simplify(sphere, 2000, "ball.obj")
    assert len(simpler.faces) == 2000 and simpler.is_watertight
    assert simpler.volume == pytest.approx(sphere.volume, rel=0.01)
    assert simplify(sphere, 20480, "ball.obj") is sphere  # small enough: untouched


@pytest.mark.parametrize("closed", [True, False])
def test_big_mesh_files_are_simplified_before_validation(tmp_path, closed):
    path = tmp_path / "ball.stl"  # STL: corners stored per triangle, merged on load
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    if not closed:  # cap cut off: a triangle soup decimates to shreds unless merged first
        cap = sphere.triangles_center[:, 2] > 0.045
        sphere = trimesh.Trimesh(sphere.vertices, sphere.faces[~cap], process=False)
    sphere.export(path)
    with pytest.warns(UserWarning, match=rf"simplified from {len(sphere.faces)} to \d+ faces"):
        mesh = load_mesh_file(path, max_faces=5000)
    assert len(mesh.faces) <= 5000 and mesh.is_watertight == closed
    assert mesh.area == pytest.approx(sphere.area, rel=0.02)


def test_hull_files_keep_the_decomposition_method_apart_from_the_hulls(tmp_path):
    hulls = (box_points([0, 0, 0], [0.05, 0.04, 0.03]),)
    save_hulls(tmp_path / "hulls.npz", hulls, method="coarse")
    (loaded,) = load_hulls(tmp_path / "hulls.npz")
    np.testing.assert_array_equal(loaded, hulls[0])
    with np.load(tmp_path / "hulls.npz") as data:
        assert str(data["method"]) == "coarse"


# -- repairs and refusals of user meshes (each a probe of issue 26) -------------------------


def test_an_inside_out_mesh_is_turned_outwards_with_a_warning(tmp_path):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    box.invert()
    path = tmp_path / "inverted.obj"
    box.export(path)
    with pytest.warns(UserWarning, match="inverted.obj: the mesh was inside out"):
        mesh = load_mesh_file(path)
    assert mesh.volume == pytest.approx(0.06 * 0.04 * 0.03)
    top = mesh.triangles_center[:, 2] > 0.0149
    assert np.all(mesh.face_normals[top, 2] > 0.99)


def test_faces_wound_against_their_neighbours_are_rewound(tmp_path):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    faces = box.faces.copy()
    faces[:3] = faces[:3, ::-1]
    path = tmp_path / "mixed.obj"
    trimesh.Trimesh(box.vertices, faces, process=False).export(path)
    with pytest.warns(UserWarning, match="mixed.obj: some faces were wound against"):
        mesh = load_mesh_file(path)
    assert mesh.is_winding_consistent and mesh.volume == pytest.approx(0.06 * 0.04 * 0.03)


def test_a_closed_outward_mesh_is_left_as_it_is(tmp_path, recwarn):
    box = trimesh.creation.box((0.06, 0.04, 0.03))
    path = tmp_path / "box.obj"
    box.export(path)
    mesh = load_mesh_file(path)
    np.testing.assert_array_equal(mesh.faces, box.faces)
    assert not recwarn.list


def fine_box(missing: int) -> trimesh.Trimesh:
    """A 4 x 4 x 4.5 cm box of 192 faces, its first ``missing`` faces gone."""
    box = trimesh.creation.box((0.04, 0.04, 0.045)).subdivide().subdivide()
    return trimesh.Trimesh(box.vertices, box.faces[missing:], process=False)


@pytest.mark.parametrize("missing", [1, 2])
def test_small_holes_are_closed_with_a_warning(tmp_path, missing):
    path = tmp_path / "holed.stl"
    fine_box(missing).export(path)
    with pytest.warns(UserWarning, match="holed.stl: the mesh had holes"):
        mesh = load_mesh_file(path)
    assert mesh.is_watertight and mesh.volume == pytest.approx(0.04 * 0.04 * 0.045)


def test_a_missing_lid_is_a_shape_not_a_hole(tmp_path, recwarn):
    box = trimesh.creation.box((0.06, 0.05, 0.04))
    path = tmp_path / "tray.stl"
    trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5]).export(path)
    mesh = load_mesh_file(path)
    assert not mesh.is_watertight and len(mesh.faces) == 10
    assert not recwarn.list
    assert meshes.open_volume(mesh) == (pytest.approx(0.06 * 0.05 * 0.04), "closed")


@pytest.mark.parametrize("suffix", [".obj", ".stl"])
def test_a_5_mm_cube_is_refused_naming_the_size_limit(tmp_path, suffix):
    path = tmp_path / f"tiny{suffix}"
    trimesh.creation.box((0.005, 0.005, 0.005)).export(path)
    with pytest.raises(ObjectLoadError, match=rf"tiny\{suffix}: mesh is 5 mm .*at least 10 mm"):
        load_mesh_file(path)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "no hulls", "bad shape"])
def test_a_damaged_hull_file_is_refused_naming_it(tmp_path, damage):
    path = tmp_path / "hulls.npz"
    save_hulls(path, (box_points([0, 0, 0], [0.02, 0.02, 0.02]),), method="coacd")
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a zip file at all" * 10)
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "no hulls":
        np.savez(path, method=np.array("coacd"))
    else:
        np.savez(path, hull_000=np.zeros((3, 2)))
    with pytest.raises(ObjectLoadError, match="hulls.npz"):
        load_hulls(path)
