"""User meshes that used to hang a load: huge meshes, slow CoACD runs, and their disk cache.

Real meshes and real CoACD runs; the cache is checked by counting decompositions, not by
timing them.
"""

import os
import subprocess
import sys
import time
import warnings

import mujoco
import numpy as np
import pytest
import trimesh

from grasp_env.objects import catalogue, load_object, meshes
from grasp_env.objects.meshes import MAX_FACES, convex_pieces
from grasp_env.scene import add_object

LOAD_LIMIT = 60.0  # s: the promise for any mesh up to 1M faces (this one takes about 10)


@pytest.fixture()
def decompositions(monkeypatch):
    """The list of meshes :func:`meshes.decompose` was run on (it still runs)."""
    calls = []
    real = meshes.decompose

    def counted(mesh, **kwargs):
        calls.append(mesh)
        return real(mesh, **kwargs)

    monkeypatch.setattr(meshes, "decompose", counted)
    return calls


def open_box() -> trimesh.Trimesh:
    """A 6 x 5 x 4 cm box without its lid: 10 faces, open, and so not a volume for CoACD."""
    box = trimesh.creation.box([0.06, 0.05, 0.04])
    box.apply_translation([0, 0, 0.02])
    return trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5], process=False)


def messages(record) -> str:
    return "\n".join(str(w.message) for w in record)


def u_shape() -> trimesh.Trimesh:
    """A closed concave U (a 6 x 4 cm block with a 2 x 3 cm slot), 2 cm tall: CoACD splits it
    into a few pieces in seconds."""
    outline = np.array([[-0.03, 0], [0.03, 0], [0.03, 0.04], [0.01, 0.04], [0.01, 0.01],
                        [-0.01, 0.01], [-0.01, 0.04], [-0.03, 0.04]])  # counter-clockwise
    n = len(outline)
    vertices = np.vstack([np.column_stack([outline, np.zeros(n)]),
                          np.column_stack([outline, np.full(n, 0.02)])])
    top = np.array([[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4], [0, 5, 6], [0, 6, 7]])
    sides = [[i, (i + 1) % n, (i + 1) % n + n] for i in range(n)]
    sides += [[i, (i + 1) % n + n, i + n] for i in range(n)]
    return trimesh.Trimesh(vertices, np.vstack([top + n, top[:, ::-1], sides]), process=False)


def busy(seconds: float) -> subprocess.Popen:
    """A CPU-bound process (one core) for ``seconds``."""
    loop = f"import time\nend = time.time() + {seconds}\nwhile time.time() < end: pass"
    return subprocess.Popen([sys.executable, "-c", loop])


@pytest.mark.slow
def test_a_concave_mesh_gives_the_same_pieces_quietly_and_under_load(cache_dir):
    quiet, method = convex_pieces(u_shape(), use_cache=False, source="u.obj")
    assert method == "full" and len(quiet) >= 2
    hogs = [busy(120) for _ in range(2 * (os.cpu_count() or 1))]
    try:
        loaded, _ = convex_pieces(u_shape(), use_cache=False, source="u.obj")
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert meshes.pieces_digest(loaded) == meshes.pieces_digest(quiet)
    for a, b in zip(loaded, quiet, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_a_decomposition_past_its_limit_fails_naming_the_mesh_and_the_ways_out(cache_dir):
    # The old code fell back to a coarse decomposition here (a warning, then cached).
    with pytest.raises(meshes.ObjectLoadError) as error:
        convex_pieces(open_box(), limit=0.5, source="box.obj")
    text = str(error.value)
    assert text.startswith("box.obj: the full CoACD decomposition did not finish in 0.5 s")
    assert "decompose='coarse'" in text and "decompose='hull'" in text and "hull file" in text
    assert not list(cache_dir.glob("hulls-*.npz"))  # nothing cached


@pytest.mark.slow
def test_the_method_and_the_pieces_digest_are_on_the_model(tmp_path, cache_dir):
    path = tmp_path / "box.obj"
    open_box().export(path)
    coarse = load_object(str(path), decompose="coarse")
    hull = load_object(str(path), decompose="hull")
    assert coarse.collision == f"coarse:{meshes.pieces_digest(coarse.hulls)}"
    assert 2 <= len(coarse.hulls) <= meshes.COARSE_COACD["max_convex_hull"]
    assert hull.collision.startswith("hull:") and len(hull.hulls) == 1
    assert load_object("flashlight").collision.startswith("builtin:")
    with pytest.raises(meshes.ObjectLoadError, match="decompose must be one of"):
        load_object(str(path), decompose="quick")
    with pytest.raises(meshes.ObjectLoadError, match="decompose is for user meshes"):
        load_object("flashlight", decompose="hull")


@pytest.mark.slow
def test_500k_face_torus_is_simplified_and_loads_in_bounded_time(tmp_path, cache_dir):
    path = tmp_path / "ring.obj"
    torus = trimesh.creation.torus(0.04, 0.012, major_sections=1000, minor_sections=250)
    assert len(torus.faces) == 500_000
    torus.export(path)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        model = load_object(str(path), decompose="coarse")
    assert time.perf_counter() - start < LOAD_LIMIT
    assert f"ring.obj: simplified from 500000 to {MAX_FACES} faces" in messages(record)
    assert len(model.visual[0].faces) <= MAX_FACES
    assert len(model.hulls) >= 2
    assert model.mass == pytest.approx(catalogue.DEFAULT_DENSITY * torus.volume, rel=0.01)
    spec = mujoco.MjSpec()
    add_object(spec, model, body_name="object")
    spec.compile()


def test_the_face_count_follows_the_mesh_alone():
    box = open_box()
    assert meshes.decompose_faces(box, 50) == len(box.faces)  # never more than it has
    torus = trimesh.creation.torus(0.04, 0.012, major_sections=400, minor_sections=100)
    faces = meshes.decompose_faces(torus, 50)
    assert meshes.MIN_DECOMPOSE_FACES <= faces <= meshes.MAX_DECOMPOSE_FACES
    assert faces == meshes.decompose_faces(torus.copy(), 50)
    assert meshes.decompose_faces(torus, 20) < faces  # a coarser remesh needs fewer


def test_a_crashing_coacd_run_is_reported_not_raised():
    parts, why = meshes._run_coacd(open_box(), {"no_such_option": 1}, 30.0, "box.obj")
    assert parts is None
    assert why.startswith("failed (exit code 1") and "no_such_option" in why


@pytest.mark.slow
def test_second_load_uses_the_disk_cache_and_settings_change_the_key(
    tmp_path, cache_dir, decompositions
):
    path = tmp_path / "box.obj"
    open_box().export(path)
    model = load_object(str(path), decompose="coarse")
    assert len(decompositions) == 1
    (cache_file,) = cache_dir.glob("hulls-*.npz")

    catalogue._load_user_mesh.cache_clear()  # a new process, as far as the cache can tell
    again = load_object(str(path), decompose="coarse")
    assert len(decompositions) == 1  # read from disk, not decomposed again
    assert again is not model and again.collision == model.collision
    for a, b in zip(again.hulls, model.hulls, strict=True):
        np.testing.assert_array_equal(a, b)

    # Other settings must not reuse that result.
    hulls, _ = convex_pieces(open_box(), method="coarse", max_hulls=3, source="box.obj")
    assert len(decompositions) == 2 and len(hulls) <= 3
    assert len(list(cache_dir.glob("hulls-*.npz"))) == 2


def test_the_cache_key_holds_the_face_count_coacd_runs_on(monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)  # 5,120 faces
    resolved = meshes.coacd_faces(sphere, "full")
    assert resolved == meshes.decompose_faces(sphere, 50) == len(sphere.faces)
    assert meshes.coacd_faces(sphere, "coarse") == meshes.COARSE_FACES
    assert meshes.coacd_faces(sphere, "full", None) == meshes.coacd_faces(sphere, "full", 10**6)
    # The rule's bounds move: the same request (-1) now means another mesh for CoACD.
    monkeypatch.setattr(meshes, "MAX_DECOMPOSE_FACES", 3_000)
    assert meshes.coacd_faces(sphere, "full") == 3_000


@pytest.mark.slow
def test_the_default_face_count_shares_the_cache_with_the_same_count_asked_for(
    cache_dir, decompositions, monkeypatch
):
    shape = u_shape()
    asked, _ = convex_pieces(shape, max_faces=len(shape.faces), source="u.obj")
    default, _ = convex_pieces(shape, source="u.obj")  # -1: the same 28 faces
    assert len(decompositions) == 1 and len(list(cache_dir.glob("hulls-*.npz"))) == 1
    for a, b in zip(asked, default, strict=True):
        np.testing.assert_array_equal(a, b)
    # A rule that asks for fewer faces (the same -1): not that entry.
    monkeypatch.setattr(meshes, "decompose_faces", lambda mesh, resolution: 24)
    convex_pieces(shape, source="u.obj")
    assert len(decompositions) == 2
