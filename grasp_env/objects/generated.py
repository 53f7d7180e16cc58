"""Seeded procedural objects: ``"gen:<seed>"``, an unlimited supply of test objects.

:func:`generate` turns a seed (any integer >= 0) into an object of one of
:data:`FAMILIES`: boxes, cylinders (standing or lying), thin tools (a handle and a blade or
shaft), flat L and T parts, bowls, rims (rings), mugs with a handle, ellipsoids and wedges,
with random proportions. Every object

* is built from convex pieces (the shapes are unions of convex primitives), so a concave
  one (a bowl, a mug, an L) has its exact convex decomposition at once, with no CoACD run;
* is at most :data:`MAX_EXTENT` and at least :data:`MIN_EXTENT` along every axis of its
  bounding box, and can be closed on by the jaws somewhere: its narrow side (a bowl's or
  a rim's wall, a mug's handle, a tool's handle) is a fraction of the jaws' opening, read
  from :func:`grasp_env.hand_mjcf.reference_hand`;
* weighs its volume times a drawn density, kept within :data:`MASS_RANGE`;
* has a colour from its seed (:func:`~grasp_env.objects.visuals.seeded_colour`) and grasp
  hints derived from its geometry (:func:`~grasp_env.objects.grasp_hints.derive_grasps`),
  as the scans have; a draw none of whose grasps clears the jaws is drawn again (from the
  same seed, so the result is still fixed by it).

The same seed gives the same pieces, byte for byte, on any machine: every number comes
from ``numpy.random.default_rng`` seeded with the seed and the attempt.
:func:`generated_mesh` gives the object as one mesh (to export it, say).
"""

from __future__ import annotations

import colorsys
import re
from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_env.hand_mjcf import reference_hand
from grasp_env.objects.grasp_hints import GraspHint, derive_grasps
from grasp_env.objects.meshes import ObjectLoadError, hull_mesh, total_volume, validate_mesh
from grasp_env.objects.paper import box, frustum_x, frustum_z, rest_and_centre
from grasp_env.objects.visuals import Material, VisualMesh, seeded_colour

GENERATED_PREFIX = "gen:"
FAMILIES = ("box", "cylinder", "tool", "l_part", "t_part", "bowl", "rim", "mug", "ellipsoid",
            "wedge")
MIN_EXTENT = 0.02  # m, the bounding box's smallest side at least ...
MAX_EXTENT = 0.25  # ... and its largest at most this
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


def seed_of(name: str) -> int | None:
    """The seed of a ``"gen:<seed>"`` name; None for a name without the ``gen:`` prefix.

    Raises :class:`~grasp_env.objects.meshes.ObjectLoadError` (a ValueError) for a ``gen:``
    name whose seed is not an integer >= 0 (written in ASCII digits).
    """
    if not name.startswith(GENERATED_PREFIX):
        return None
    if re.fullmatch(r"[0-9]+", name[len(GENERATED_PREFIX) :]) is None:
        raise ObjectLoadError(
            f"generated object {name!r}: write gen:<seed>, the seed an integer >= 0")
    return int(name[len(GENERATED_PREFIX) :])


def check_seed(seed) -> int:
    """``seed`` as an int, or ValueError if it is not an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"a generated object's seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def family_of(seed: int) -> str:
    """The family of ``seed``'s object (of :data:`FAMILIES`, drawn first from the seed)."""
    return FAMILIES[int(np.random.default_rng([check_seed(seed)]).integers(len(FAMILIES)))]


def generate(seed: int) -> GeneratedObject:
    """The object of ``seed`` (see the module docstring). Deterministic in ``seed``."""
    seed = check_seed(seed)
    family = family_of(seed)
    grip = GRASPABLE_FRACTION * reference_hand().max_opening
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        pieces, parts = _BUILDERS[family](rng, grip)
        hulls, _, _ = rest_and_centre(list(pieces), [])
        extent = np.ptp(np.vstack(hulls), axis=0)
        if extent.min() < MIN_EXTENT - 1e-9 or extent.max() > MAX_EXTENT + 1e-9:
            continue
        grasps = derive_grasps(hulls)
        if grasps:
            break
    else:
        raise RuntimeError(f"gen:{seed}: no {family} with a grasp in {MAX_ATTEMPTS} draws")
    mesh = _merged(hulls)
    validate_mesh(mesh, f"gen:{seed}")
    density = rng.uniform(*DENSITY_RANGE)
    mass = float(np.clip(density * total_volume(hulls), *MASS_RANGE))
    main = seeded_colour(f"gen:{seed}")
    materials = {"main": main, "second": _second_colour(main)}
    shininess = float(rng.uniform(0.1, 0.6))
    visual = tuple(
        VisualMesh(*_arrays(_merged([h for h, p in zip(hulls, parts, strict=True) if p == part])),
                   Material(rgba=rgba, specular=shininess, shininess=shininess))
        for part, rgba in materials.items() if part in parts
    )
    return GeneratedObject(family, hulls, visual, main, mass, grasps)


def generated_mesh(seed: int) -> trimesh.Trimesh:
    """The object of ``seed`` as one mesh: its convex pieces together (they may overlap)."""
    return _merged(generate(seed).hulls)


def _merged(hulls) -> trimesh.Trimesh:
    return trimesh.util.concatenate([hull_mesh(h) for h in hulls])


def _arrays(mesh: trimesh.Trimesh):
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _second_colour(rgba):
    """A contrasting colour for a second part (a tool's handle, a mug's handle)."""
    h, s, v = colorsys.rgb_to_hsv(*rgba[:3])
    r, g, b = colorsys.hsv_to_rgb((h + 0.45) % 1.0, min(1.0, s + 0.1), 0.35 + 0.4 * v)
    return (r, g, b, 1.0)


# -- builders: (rng, graspable width) -> (convex pieces, the part of each) -----------------
# Sizes in metres; pieces need not rest or be centred (rest_and_centre does that).


def _box(rng, grip):
    width = rng.uniform(MIN_EXTENT, grip)
    length = rng.uniform(width, 0.22)
    height = rng.uniform(MIN_EXTENT, min(0.12, 2.5 * width))
    return [box([0, 0, 0], [length, width, height])], ["main"]


def _cylinder(rng, grip):
    if rng.random() < 0.5:  # standing
        diameter = rng.uniform(0.025, grip)
        height = rng.uniform(0.03, min(0.15, 3.0 * diameter))
        return [frustum_z(0.0, height, diameter / 2, diameter / 2, sections=32)], ["main"]
    # Lying: a many-sided prism on one face (it would roll away as a true cylinder).
    diameter = rng.uniform(MIN_EXTENT, 0.06)
    length = rng.uniform(0.06, 0.22)
    sections = int(rng.choice([6, 8, 12, 16]))
    return [frustum_x(0.0, length, diameter / 2, diameter / 2, sections)], ["main"]


def _tool(rng, grip):
    del grip  # a handle is always narrow
    handle_d = rng.uniform(MIN_EXTENT, 0.035)
    handle_len = rng.uniform(0.07, 0.12)
    sections = int(rng.choice([8, 12]))
    pieces = [frustum_x(0.0, handle_len, handle_d / 2, handle_d / 2, sections)]
    head_len = rng.uniform(0.05, min(0.13, 0.24 - handle_len))
    bottom = -handle_d / 2 * np.cos(np.pi / sections)  # the handle's flat bottom face
    if rng.random() < 0.5:  # a flat blade on the table (spatula, knife)
        thickness = rng.uniform(0.003, 0.008)
        width = rng.uniform(0.01, 0.05)
        pieces.append(box([handle_len - 0.01, -width / 2, bottom],
                          [handle_len + head_len, width / 2, bottom + thickness]))
    else:  # a round shaft on the handle's axis (screwdriver, file)
        shaft = rng.uniform(0.005, 0.012) / 2
        pieces.append(frustum_x(handle_len - 0.01, handle_len + head_len, shaft, shaft, 8))
    return pieces, ["second", "main"]


def _flat_bar(x0, x1, y0, y1, thickness):
    return box([x0, y0, 0.0], [x1, y1, thickness])


def _l_part(rng, grip):
    width = rng.uniform(0.015, min(0.045, grip))
    thickness = rng.uniform(MIN_EXTENT, 0.04)
    a, b = rng.uniform(0.06, 0.2), rng.uniform(0.05, 0.15)
    return [_flat_bar(0, a, 0, width, thickness), _flat_bar(0, width, 0, b, thickness)], [
        "main", "main"]


def _t_part(rng, grip):
    width = rng.uniform(0.015, min(0.045, grip))
    thickness = rng.uniform(MIN_EXTENT, 0.04)
    bar, stem = rng.uniform(0.07, 0.2), rng.uniform(0.05, 0.15)
    return [_flat_bar(-bar / 2, bar / 2, 0, width, thickness),
            _flat_bar(-width / 2, width / 2, width, width + stem, thickness)], ["main", "main"]


def _wall(r_in, r_out, z0, z1, sections, flare=0.0):
    """The ring's wall as ``sections`` convex segments (a flare widens it towards the top)."""
    pieces = []
    for i in range(sections):
        angles = 2 * np.pi * np.array([i, i + 1]) / sections
        points = [[r * np.cos(a), r * np.sin(a), z] for a in angles
                  for r, z in ((r_in, z0), (r_out, z0), (r_in + flare, z1), (r_out + flare, z1))]
        pieces.append(np.array(points))
    return pieces


def _bowl(rng, grip):
    del grip  # held by its wall, whatever its diameter
    radius = rng.uniform(0.04, 0.08)
    height = rng.uniform(0.042, 0.07)  # the pads reach into a shallower one's flaring wall
    wall = rng.uniform(0.004, 0.007)
    # The wall flares out by at most 0.4 of its height (22 deg): the pad inside must clear
    # it on the way down.
    base_r = max(radius * rng.uniform(0.55, 0.8), radius - wall - 0.4 * height)
    base_t = rng.uniform(0.004, 0.007)
    sections = int(rng.choice([16, 20, 24]))
    pieces = [frustum_z(0.0, base_t, base_r, base_r + wall, sections)]
    pieces += _wall(base_r, base_r + wall, 0.0, height, sections, flare=radius - wall - base_r)
    return pieces, ["main"] * len(pieces)


def _rim(rng, grip):
    del grip
    radius = rng.uniform(0.025, 0.07)
    wall = rng.uniform(0.006, min(0.02, radius / 2))
    height = rng.uniform(MIN_EXTENT, 0.05)
    pieces = _wall(radius - wall, radius, 0.0, height, int(rng.choice([16, 20, 24])))
    return pieces, ["main"] * len(pieces)


def _mug(rng, grip):
    radius = rng.uniform(0.028, max(0.03, min(0.045, grip / 2)))
    height = rng.uniform(0.06, 0.11)
    wall = rng.uniform(0.004, 0.006)
    sections = 20
    pieces = [frustum_z(0.0, 0.006, radius, radius, sections)]
    pieces += _wall(radius - wall, radius, 0.0, height, sections)
    reach = rng.uniform(0.02, 0.035)  # how far the handle stands out
    bar = rng.uniform(0.007, 0.012)  # its thickness
    across = rng.uniform(0.01, 0.016) / 2
    low, high = height * rng.uniform(0.15, 0.3), height * rng.uniform(0.7, 0.85)
    x0 = radius - wall  # into the wall, so the handle joins it
    pieces += [
        box([x0, -across, low], [radius + reach, across, low + bar]),
        box([x0, -across, high - bar], [radius + reach, across, high]),
        box([radius + reach - bar, -across, low], [radius + reach, across, high]),
    ]
    return pieces, ["main"] * (len(pieces) - 3) + ["second"] * 3


def _ellipsoid(rng, grip):
    a = rng.uniform(0.015, 0.06)
    b = rng.uniform(0.015, min(a, grip / 2))
    c = rng.uniform(0.013, 0.04)
    points = trimesh.creation.icosphere(subdivisions=2).vertices * [a, b, c]
    cut = -c * rng.uniform(0.6, 0.8)  # a flat base so it does not roll
    points = points[points[:, 2] >= cut]
    rim = np.column_stack([
        a * np.sqrt(1 - (cut / c) ** 2) * np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
        b * np.sqrt(1 - (cut / c) ** 2) * np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
        np.full(24, cut),
    ])
    return [np.vstack([points, rim])], ["main"]


def _wedge(rng, grip):
    length = rng.uniform(0.05, 0.15)
    width = rng.uniform(MIN_EXTENT, grip)
    high = rng.uniform(MIN_EXTENT, 0.06)
    low = high * rng.uniform(0.0, 0.4)  # the thin end's height (0: a sharp edge)
    profile = [[0, 0], [length, 0], [length, low], [0, high]]  # in x, z
    points = [[x, y, z] for x, z in profile for y in (-width / 2, width / 2)]
    return [np.unique(np.array(points, dtype=np.float64), axis=0)], ["main"]


_BUILDERS = {
    "box": _box,
    "cylinder": _cylinder,
    "tool": _tool,
    "l_part": _l_part,
    "t_part": _t_part,
    "bowl": _bowl,
    "rim": _rim,
    "mug": _mug,
    "ellipsoid": _ellipsoid,
    "wedge": _wedge,
}
