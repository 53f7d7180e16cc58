"""Generated objects gen:<seed> (grasp_env.objects.generated) and their loading."""

import dataclasses
import hashlib
import subprocess
import sys

import numpy as np
import pytest

from grasp_env.gripper import gripper_geometry
from grasp_env.objects import ObjectLoadError, generated, load_object
from grasp_env.objects.generated import (
    FAMILIES,
    MASS_RANGE,
    MAX_EXTENT,
    MIN_EXTENT,
    family_of,
    generate,
)

SEEDS = range(50)


def digest(made) -> str:
    """SHA-256 of every array of a generated object (pieces, visual meshes, colours, mass)."""
    h = hashlib.sha256()
    for hull in made.hulls:
        h.update(np.ascontiguousarray(hull).tobytes())
    for mesh in made.visual:
        h.update(np.ascontiguousarray(mesh.vertices).tobytes())
        h.update(np.ascontiguousarray(mesh.faces).tobytes())
        h.update(repr(mesh.material.rgba).encode())
    for hint in made.grasps:
        h.update(np.ascontiguousarray(hint.position).tobytes())
        h.update(repr((hint.yaw, hint.opening)).encode())
    h.update(repr((made.family, made.rgba, made.mass)).encode())
    return h.hexdigest()


@pytest.fixture(scope="module")
def objects():
    return {seed: load_object(f"gen:{seed}") for seed in SEEDS}


@pytest.mark.slow
def test_same_seed_same_bytes_in_another_process():
    script = ("import sys; sys.path.insert(0, 'tests/grasp_env/objects'); "
              "from test_generated import digest; from grasp_env.objects.generated import "
              "generate; print(digest(generate(9)), digest(generate(16)))")
    other = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           check=True).stdout.split()
    assert other == [digest(generate(9)), digest(generate(16))]
    assert digest(generate(9)) != digest(generate(10))
    assert all(generate(seed).family == family_of(seed) for seed in (9, 16))
    mesh = generated.generated_mesh(16)  # the pieces as one mesh, to export
    points = np.vstack(generate(16).hulls)
    np.testing.assert_allclose(mesh.bounds, [points.min(axis=0), points.max(axis=0)])
    assert mesh.is_watertight  # every piece closed


@pytest.mark.slow
def test_variety_sizes_masses_and_grasps(objects):
    families = [family_of(seed) for seed in SEEDS]
    assert len(set(families)) >= 8 and set(families) <= set(FAMILIES)
    for seed, model in objects.items():
        extent = np.ptp(np.vstack(model.hulls), axis=0)
        assert MIN_EXTENT - 1e-9 <= extent.min() and extent.max() <= MAX_EXTENT + 1e-9, seed
        assert np.vstack(model.hulls)[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        assert MASS_RANGE[0] <= model.mass <= MASS_RANGE[1], seed
        assert model.grasps, seed
        assert model.name == f"gen:{seed}" and model.source == "generated"
    # Different seeds, different objects and colours.
    assert len({model.rgba for model in objects.values()}) == len(objects)
    assert len({round(model.mass, 9) for model in objects.values()}) > 40


@pytest.mark.slow
def test_concave_families_are_made_of_several_pieces(objects):
    for seed, model in objects.items():
        family = family_of(seed)
        if family in ("bowl", "rim", "mug", "l_part", "t_part"):
            assert len(model.hulls) > 1, (seed, family)


def test_the_narrow_side_follows_the_jaws(monkeypatch):
    narrow = dataclasses.replace(gripper_geometry(), max_opening=0.06)
    monkeypatch.setattr(generated, "reference_hand", lambda: narrow)
    checked = 0
    for seed in range(60):
        family = family_of(seed)
        if family in ("box", "wedge"):
            extent = np.ptp(np.vstack(generate(seed).hulls), axis=0)
            assert min(extent[:2]) <= generated.GRASPABLE_FRACTION * 0.06 + 1e-9, seed
            checked += 1
    assert checked >= 5


def test_load_object_names():
    assert load_object("gen:007") is load_object("gen:7")
    assert load_object("gen:3", mass=0.2).mass == 0.2
    for bad in ("gen:", "gen:-1", "gen:1.5", "gen:x", "gen:\u0663"):
        with pytest.raises(ObjectLoadError, match="gen:<seed>"):
            load_object(bad)
    with pytest.raises(ObjectLoadError, match="own look"):
        load_object("gen:3", rgba=(1, 0, 0, 1))
    for bad in (-1, 1.0, True, "3"):
        with pytest.raises(ValueError, match="integer >= 0"):
            generate(bad)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [4, 16, 38])  # a mug, a bowl, a tool
def test_reference_grasp_lifts_a_generated_object(seed):
    import gymnasium as gym

    import grasp_env  # noqa: F401

    env = gym.make("PyramidGrasp-v0", object=f"gen:{seed}")
    _, info = env.reset(seed=1)
    assert info["object"] == f"gen:{seed}"
    _, reward, terminated, _, info = env.step(env.unwrapped.reference_rectangles()[0])
    env.close()
    assert terminated and info["success"], info["failure"]
