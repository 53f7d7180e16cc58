"""User meshes that used to hang a load: huge meshes, slow CoACD runs, and their disk cache.

Real meshes and real CoACD runs; budgets are cut to a few seconds (the fallbacks are the
point), and the cache is checked by counting decompositions, not by timing them.
"""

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


@pytest.mark.slow
def test_500k_face_torus_is_simplified_and_loads_in_bounded_time(tmp_path, cache_dir, monkeypatch):
    path = tmp_path / "ring.obj"
    torus = trimesh.creation.torus(0.04, 0.012, major_sections=1000, minor_sections=250)
    assert len(torus.faces) == 500_000
    torus.export(path)
    monkeypatch.setattr(catalogue, "DECOMPOSE_BUDGET", 2.0)  # the full run cannot finish
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        model = load_object(str(path))
    assert time.perf_counter() - start < LOAD_LIMIT
    text = messages(record)
    assert f"ring.obj: simplified from 500000 to {MAX_FACES} faces" in text
    assert "ring.obj: CoACD did not finish in 2 s; falling back" in text
    assert len(model.visual[0].faces) <= MAX_FACES
    assert len(model.hulls) >= 2 or "single convex hull" in text  # coarse, unless very busy
    assert model.mass == pytest.approx(catalogue.DEFAULT_DENSITY * torus.volume, rel=0.01)
    spec = mujoco.MjSpec()
    add_object(spec, model, body_name="object")
    spec.compile()


@pytest.mark.slow
def test_open_box_falls_back_to_a_coarse_decomposition_within_its_budget(cache_dir):
    # The defaults take about 90 s on this 10-face box; the coarse settings about 3 s.
    start = time.perf_counter()
    with pytest.warns(UserWarning, match="box.obj: CoACD did not finish in 2 s") as record:
        hulls = convex_pieces(open_box(), budget=2.0, source="box.obj")
    assert time.perf_counter() - start < 2.0 + meshes.COARSE_BUDGET + 5.0  # + starts, hulls
    if "single convex hull" in messages(record):  # the coarse run too was out of time
        assert len(hulls) == 1
    else:
        assert 2 <= len(hulls) <= meshes.COARSE_COACD["max_convex_hull"]
        points = np.vstack(hulls)
        assert np.all(np.abs(points[:, :2]) < [0.032, 0.027])  # no piece far outside the box
        assert meshes.total_volume(hulls) < 0.06 * 0.05 * 0.04  # pieces are walls, not a fill


def test_out_of_time_everywhere_gives_the_convex_hull(cache_dir, monkeypatch):
    monkeypatch.setattr(meshes, "COARSE_BUDGET", 0.01)
    with pytest.warns(UserWarning) as record:
        hulls, method = meshes.decompose(open_box(), budget=0.01, source="box.obj")
    assert method == "hull"
    assert "box.obj: CoACD did not finish in 0.01 s" in messages(record)
    assert "using the single convex hull" in messages(record)
    (hull,) = hulls
    assert meshes.hull_volume(hull) == pytest.approx(0.06 * 0.05 * 0.04)


def test_a_crashing_coacd_run_is_reported_not_raised():
    parts, why = meshes._run_coacd(open_box(), {"no_such_option": 1}, 30.0, "box.obj")
    assert parts is None
    assert why.startswith("failed (exit code 1") and "no_such_option" in why


@pytest.mark.slow
def test_second_load_uses_the_disk_cache_and_settings_change_the_key(
    tmp_path, cache_dir, decompositions, monkeypatch
):
    path = tmp_path / "box.obj"
    open_box().export(path)
    monkeypatch.setattr(catalogue, "DECOMPOSE_BUDGET", 2.0)
    with pytest.warns(UserWarning, match="falling back"):
        model = load_object(str(path))
    assert len(decompositions) == 1
    (cache_file,) = cache_dir.glob("hulls-*.npz")

    catalogue._load_user_mesh.cache_clear()  # a new process, as far as the cache can tell
    with pytest.warns(UserWarning, match=f"using the cached .* delete {cache_file}"):
        again = load_object(str(path))
    assert len(decompositions) == 1  # read from disk, not decomposed again
    assert again is not model and len(again.hulls) == len(model.hulls)
    for a, b in zip(again.hulls, model.hulls, strict=True):
        np.testing.assert_array_equal(a, b)

    # Other fallback settings must not reuse that result (both run out of time at once here).
    monkeypatch.setattr(meshes, "COARSE_BUDGET", 0.01)
    catalogue._load_user_mesh.cache_clear()
    with pytest.warns(UserWarning) as record:
        load_object(str(path))
    assert "falling back" in messages(record) and "single convex hull" in messages(record)
    assert len(decompositions) == 2
    assert len(list(cache_dir.glob("hulls-*.npz"))) == 2
