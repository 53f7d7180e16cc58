"""Seeded procedural objects in two ranges: ``"gen:<seed>"`` to test, ``"gen-train:<seed>"``
to train on.

:func:`generate` turns a seed (any integer >= 0) of a range into an object of one of that
range's families (:mod:`grasp_env.objects.generated_families`):

* the **test range** ``gen:<seed>`` (:data:`TEST_RANGE`, split ``"test"``) draws from the
  ten :data:`FAMILIES` of protocol v1: boxes, cylinders (standing or lying), thin tools (a
  handle and a blade or shaft), flat L and T parts, bowls, rims (rings), mugs with a handle,
  ellipsoids and wedges. Its objects are fixed for good (protocol v1's ``unseen`` suite
  cites ``gen:0..6``): its families, their order and its draws never change. A test set of
  other families would be a new range (a new prefix, a new protocol version), not a change
  to this one;
* the **train range** ``gen-train:<seed>`` (:data:`TRAIN_RANGE`, split ``"train"``) draws
  from those ten and :data:`TRAIN_ONLY_FAMILIES` (thin-walled cups, pans with a long handle,
  plates with lugs, trays with a rim, overhangs, long tools at an angle, clusters of small
  parts), each family as likely, from a random stream of its own: ``gen-train:5`` is not
  ``gen:5``, and no seed of one range makes an object of the other. It is for datasets
  (and validation on generated objects); no test suite holds it.

Every object

* is built from convex pieces (the shapes are unions of convex primitives), so a concave
  one (a bowl, a mug, an L) has its exact convex decomposition at once, with no CoACD run;
* is at most :data:`MAX_EXTENT` and at least :data:`MIN_EXTENT` along every axis of its
  bounding box, and can be closed on by the jaws somewhere: its narrow side (a bowl's or
  a rim's wall, a mug's handle, a tool's handle) is a fraction of the jaws' opening, read
  from :func:`grasp_env.hand_mjcf.reference_hand`;
* weighs its volume times a drawn density, kept within :data:`MASS_RANGE`;
* has a colour from its name (:func:`~grasp_env.objects.visuals.seeded_colour`) and grasp
  hints derived from its geometry (:func:`~grasp_env.objects.grasp_hints.derive_grasps`),
  as the scans have; a draw none of whose grasps clears the jaws is drawn again (from the
  same seed, so the result is still fixed by it).

The same name gives the same pieces, byte for byte, on any machine: every number comes
from ``numpy.random.default_rng`` seeded with the seed and the attempt (and the range's
stream). :func:`generated_mesh` gives the object as one mesh (to export it, say).
"""

from __future__ import annotations

import colorsys
import re
from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects.generated_families import (
    BUILDERS,
    FAMILIES,
    MAX_EXTENT,
    MIN_EXTENT,
    TRAIN_ONLY_FAMILIES,
)
from grasp_env.objects.grasp_hints import GraspHint, derive_grasps
from grasp_env.objects.meshes import ObjectLoadError, hull_mesh, total_volume, validate_mesh
from grasp_env.objects.paper import rest_and_centre
from grasp_env.objects.visuals import Material, VisualMesh, seeded_colour

__all__ = [
    "FAMILIES", "GENERATED_PREFIX", "MASS_RANGE", "MAX_EXTENT", "MIN_EXTENT", "RANGES",
    "TEST_RANGE", "TRAIN_ONLY_FAMILIES", "TRAIN_PREFIX", "TRAIN_RANGE", "GeneratedObject",
    "SeedRange", "check_seed", "family_of", "generate", "generated_mesh", "range_of", "seed_of",
]

GENERATED_PREFIX = "gen:"  # the test range's names
TRAIN_PREFIX = "gen-train:"  # the train range's names
MASS_RANGE = (0.03, 0.6)  # kg
DENSITY_RANGE = (150.0, 1200.0)  # kg/m^3: foam to dense plastic and wood
# The part the jaws close on is at most this fraction of their full opening: the reference
# rectangle opens 2 cm wider and the pads need room on the way down.
GRASPABLE_FRACTION = 0.7
MAX_ATTEMPTS = 20  # draws of one seed before giving up (seeds 0-119 all took the first)


@dataclass(frozen=True, eq=False)
class GeneratedObject:
    """The parts of a generated object, in the catalogue's object frame (z up, resting)."""

    family: str
    hulls: tuple[np.ndarray, ...]
    visual: tuple[VisualMesh, ...]
    rgba: tuple[float, float, float, float]
    mass: float
    grasps: tuple[GraspHint, ...]


@dataclass(frozen=True)
class SeedRange:
    """A range of generated objects: names ``<prefix><seed>``, the split they belong to,
    the families they draw from and the random stream they draw with (a
    :class:`numpy.random.SeedSequence` spawn key: ranges with other keys share no draw)."""

    prefix: str
    split: str
    families: tuple[str, ...]
    stream: tuple[int, ...]

    def name(self, seed: int) -> str:
        """The object name of ``seed`` in this range (``gen:7``, ``gen-train:7``)."""
        return f"{self.prefix}{check_seed(seed)}"

    def rng(self, *words: int) -> np.random.Generator:
        """A generator seeded with ``words`` in this range's stream."""
        return np.random.default_rng(np.random.SeedSequence(list(words), spawn_key=self.stream))


TEST_RANGE = SeedRange(GENERATED_PREFIX, "test", FAMILIES, ())
"""``gen:<seed>``: test objects of protocol v1's ten families (its draws as they always were)."""
TRAIN_RANGE = SeedRange(TRAIN_PREFIX, "train", FAMILIES + TRAIN_ONLY_FAMILIES, (1,))
"""``gen-train:<seed>``: training objects of every family, each family as likely."""
RANGES = (TEST_RANGE, TRAIN_RANGE)


def range_of(name: str) -> SeedRange | None:
    """The range of a generated object's name (by its prefix); None for any other name."""
    return next((r for r in RANGES if name.startswith(r.prefix)), None)


def seed_of(name: str) -> int | None:
    """The seed of a ``"gen:<seed>"`` or ``"gen-train:<seed>"`` name; None for any other name
    (:func:`range_of` says which range).

    Raises :class:`~grasp_env.objects.meshes.ObjectLoadError` (a ValueError) for such a
    name whose seed is not an integer >= 0 (written in ASCII digits).
    """
    seeds = range_of(name)
    if seeds is None:
        return None
    if re.fullmatch(r"[0-9]+", name[len(seeds.prefix) :]) is None:
        raise ObjectLoadError(f"generated object {name!r}: write {seeds.prefix}<seed>, the "
                              "seed an integer >= 0")
    return int(name[len(seeds.prefix) :])


def check_seed(seed) -> int:
    """``seed`` as an int, or ValueError if it is not an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"a generated object's seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def family_of(seed: int, seeds: SeedRange = TEST_RANGE) -> str:
    """The family of ``seed``'s object in range ``seeds`` (drawn first from the seed)."""
    families = seeds.families
    return families[int(seeds.rng(check_seed(seed)).integers(len(families)))]


def generate(seed: int, seeds: SeedRange = TEST_RANGE) -> GeneratedObject:
    """The object of ``seed`` in range ``seeds`` (default the test range, ``gen:<seed>``;
    see the module docstring). Deterministic in both."""
    seed = check_seed(seed)
    name = seeds.name(seed)
    family = family_of(seed, seeds)
    grip = GRASPABLE_FRACTION * reference_hand().max_opening
    for attempt in range(MAX_ATTEMPTS):
        rng = seeds.rng(seed, attempt)
        pieces, parts = BUILDERS[family](rng, grip)
        hulls, _, _ = rest_and_centre(list(pieces), [])
        extent = np.ptp(np.vstack(hulls), axis=0)
        if extent.min() < MIN_EXTENT - 1e-9 or extent.max() > MAX_EXTENT + 1e-9:
            continue
        grasps = derive_grasps(hulls)
        if grasps:
            break
    else:
        raise RuntimeError(f"{name}: no {family} with a grasp in {MAX_ATTEMPTS} draws")
    mesh = _merged(hulls)
    validate_mesh(mesh, name)
    density = rng.uniform(*DENSITY_RANGE)
    mass = float(np.clip(density * total_volume(hulls), *MASS_RANGE))
    main = seeded_colour(name)
    materials = {"main": main, "second": _second_colour(main)}
    shininess = float(rng.uniform(0.1, 0.6))
    visual = tuple(
        VisualMesh(*_arrays(_merged([h for h, p in zip(hulls, parts, strict=True) if p == part])),
                   Material(rgba=rgba, specular=shininess, shininess=shininess))
        for part, rgba in materials.items() if part in parts
    )
    return GeneratedObject(family, hulls, visual, main, mass, grasps)


def generated_mesh(seed: int, seeds: SeedRange = TEST_RANGE) -> trimesh.Trimesh:
    """The object of ``seed`` as one mesh: its convex pieces together (they may overlap)."""
    return _merged(generate(seed, seeds).hulls)


def _merged(hulls) -> trimesh.Trimesh:
    return trimesh.util.concatenate([hull_mesh(h) for h in hulls])


def _arrays(mesh: trimesh.Trimesh):
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _second_colour(rgba):
    """A contrasting colour for a second part (a tool's handle, a mug's handle)."""
    h, s, v = colorsys.rgb_to_hsv(*rgba[:3])
    r, g, b = colorsys.hsv_to_rgb((h + 0.45) % 1.0, min(1.0, s + 0.1), 0.35 + 0.4 * v)
    return (r, g, b, 1.0)


