"""The paper's six objects, built from convex primitives at realistic size and mass.

:data:`PAPER_CATALOGUE` is the table of them: per name, a builder of its convex pieces and
hand-picked grasp spots in the object's design frame, its colour, its mass and the looks of
its parts. The builders only describe shapes (each piece named by the part it belongs to,
plus visual-only details such as a lens or a switch); :func:`build_paper_object` turns the
object onto its stable face and centres it (the frame every
:class:`~grasp_env.objects.ObjectModel` uses) and makes one visual mesh per part. To add an
object of this kind, write a builder from the primitives below and add a row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
import trimesh

from grasp_env.objects.meshes import hull_mesh, mass_properties
from grasp_env.objects.visuals import (
    Material,
    VisualMesh,
    band_texture,
    cylinder_texcoords,
    planar_texcoords,
    stripe_texture,
    wood_texture,
)


def _ring(x: float, radius: float, sections: int) -> np.ndarray:
    """Points of a polygon of ``sections`` sides around the x axis at ``x``, one flat face down."""
    # Two vertices symmetric about straight down: the face between them rests flat.
    angles = -np.pi / 2 + np.pi / sections + 2 * np.pi * np.arange(sections) / sections
    return np.column_stack([np.full(sections, x), radius * np.cos(angles), radius * np.sin(angles)])


def frustum_x(x0: float, x1: float, r0: float, r1: float, sections: int = 24) -> np.ndarray:
    """A (truncated) cone or prism along x between two polygon rings."""
    return np.vstack([_ring(x0, r0, sections), _ring(x1, r1, sections)])


def frustum_z(z0: float, z1: float, r0: float, r1: float, sections: int = 32) -> np.ndarray:
    """An upright cylinder or truncated cone about the z axis."""
    angles = 2 * np.pi * np.arange(sections) / sections
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    return np.vstack(
        [
            np.column_stack([ring * r0, np.full(sections, z0)]),
            np.column_stack([ring * r1, np.full(sections, z1)]),
        ]
    )


def prism(polygon_xy, z0: float, z1: float) -> np.ndarray:
    """A vertical prism over a convex polygon, between heights ``z0`` and ``z1``."""
    poly = np.asarray(polygon_xy, dtype=np.float64)
    n = len(poly)
    return np.vstack(
        [np.column_stack([poly, np.full(n, z0)]), np.column_stack([poly, np.full(n, z1)])]
    )


def box(low, high) -> np.ndarray:
    """The corners of an axis-aligned box between the corners ``low`` and ``high``."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    return low + corners * (high - low)


def rest_and_centre(hulls: list[np.ndarray], spots, decor=()) -> tuple[tuple, list, list]:
    """Turn the object onto the stable hull face nearest to "down", then centre it.

    A face is stable when the centre of mass projects inside it; the object
    frame then has its lowest point at z = 0 and its footprint's bounding box
    centred on x/y = 0. Grasp spots ``(x, y, yaw)`` of the design frame are
    moved along (the turn is a small tilt, so yaws are kept), and so are the
    visual-only ``decor`` pieces (``(points, part)``).
    """
    _, com, _ = mass_properties(tuple(hulls), 1.0)
    hull = hull_mesh(np.vstack(hulls))
    best_normal, best_score = None, -np.inf
    for normal in np.unique(np.round(hull.face_normals, 9), axis=0):
        normal = normal / np.linalg.norm(normal)
        support = hull.vertices @ normal
        on_face = hull.vertices[support >= support.max() - 1e-7]
        # Project onto the face plane in 2D and test the centre of mass against the face polygon.
        basis = np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2]
        face = shapely.MultiPoint(on_face @ basis).convex_hull
        if face.area > 0 and face.buffer(-1e-4).contains(shapely.Point(com @ basis)):
            if -normal[2] > best_score:
                best_normal, best_score = normal, -normal[2]
    if best_normal is None:
        raise RuntimeError("object has no stable resting face")
    rotation = trimesh.geometry.align_vectors(best_normal, [0.0, 0.0, -1.0])[:3, :3]
    turned = [h @ rotation.T for h in hulls]
    stacked = np.vstack(turned)
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    shift = np.array([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    moved = [(*(rotation @ [x, y, 0.0] + shift)[:2], yaw) for x, y, yaw in spots]
    decor = [(points @ rotation.T + shift, part) for points, part in decor]
    return tuple(h + shift for h in turned), moved, decor


def _flashlight():
    """22 cm aluminium torch lying on its side; the octagonal head stops it rolling."""
    hulls = [
        frustum_x(-0.110, -0.095, 0.0165, 0.0165),  # tail cap
        frustum_x(-0.095, 0.040, 0.016, 0.016),  # 3.2 cm barrel
        frustum_x(0.040, 0.060, 0.016, 0.021, sections=8),  # flared neck
        frustum_x(0.060, 0.110, 0.022, 0.022, sections=8),  # 4.4 cm octagonal head
        box([-0.060, -0.004, 0.012], [-0.020, 0.004, 0.019]),  # pocket clip on the barrel
    ]
    spots = [
        (-0.075, 0.0, np.pi / 2),
        (-0.035, 0.0, np.pi / 2),
        (0.005, 0.0, np.pi / 2),
        (0.085, 0.0, np.pi / 2),
    ]
    parts = ["metal", "grip", "metal", "metal", "metal"]
    decor = [
        (frustum_x(0.1095, 0.1103, 0.0185, 0.0185), "lens"),
        (box([-0.008, -0.005, 0.0125], [0.006, 0.005, 0.0172]), "switch"),
    ]
    return hulls, spots, parts, decor


def _comb():
    """18 x 4 cm comb: a 1.2 cm thick spine and 16 thin teeth."""
    teeth = np.linspace(-0.082, 0.082, 16)
    hulls = [box([-0.09, 0.005, 0.0], [0.09, 0.020, 0.012])]
    hulls += [box([x - 0.0015, -0.020, 0.0], [x + 0.0015, 0.006, 0.004]) for x in teeth]
    # Across spine and teeth, centred on a tooth so the grasp centre lies on material.
    spots = [(teeth[k], 0.0, np.pi / 2) for k in (2, 7, 13)]
    return hulls, spots, ["plastic"] * len(hulls), []


def _plastic_bottle():
    """21.5 cm PET bottle, 6.5 cm across, standing, part filled (0.15 kg)."""
    hulls = [
        frustum_z(0.0, 0.150, 0.0325, 0.0325),  # body
        frustum_z(0.150, 0.180, 0.0325, 0.014),  # shoulder
        frustum_z(0.180, 0.200, 0.014, 0.014),  # neck
        frustum_z(0.200, 0.215, 0.0155, 0.0155),  # cap
    ]
    spots = [(0.0, 0.0, yaw) for yaw in (0.0, np.pi / 3, -np.pi / 3)]
    return hulls, spots, ["label", "pet", "pet", "cap"], []


def _shovel():
    """30 cm hand trowel: 3 cm round handle, a shank, a tapered blade with low side walls."""
    blade = [(0.0, -0.042), (0.0, 0.042), (0.15, 0.012), (0.15, -0.012)]
    hulls = [
        frustum_x(-0.150, -0.030, 0.015, 0.015),  # wooden handle, axis 1.5 cm up
        box([-0.035, -0.006, 0.002], [0.005, 0.006, 0.014]),  # steel shank down to the blade
        prism(blade, 0.0, 0.003),  # blade
        prism([(0.0, 0.039), (0.0, 0.042), (0.15, 0.012), (0.15, 0.009)], 0.0, 0.022),  # wall
        prism([(0.0, -0.042), (0.0, -0.039), (0.15, -0.009), (0.15, -0.012)], 0.0, 0.022),
    ]
    hulls[0] = hulls[0] + np.array([0.0, 0.0, 0.015])
    spots = [
        (-0.135, 0.0, np.pi / 2),
        (-0.105, 0.0, np.pi / 2),
        (-0.075, 0.0, np.pi / 2),
        (0.115, 0.0, np.pi / 2),
    ]
    return hulls, spots, ["wood", "steel", "steel", "steel", "steel"], []


def _scissors():
    """19.5 cm closed scissors lying flat: blades, pivot, shanks and two 1 cm thick loops."""
    hulls = [
        prism([(-0.005, 0.0), (0.02, 0.010), (0.125, 0.002), (0.125, 0.0)], 0.0, 0.007),
        prism([(-0.005, 0.0), (0.02, -0.010), (0.125, -0.002), (0.125, 0.0)], 0.0, 0.007),
        frustum_z(0.0, 0.010, 0.008, 0.008, sections=16) + np.array([0.010, 0.0, 0.0]),
    ]
    for sign in (1.0, -1.0):
        hulls.append(
            prism(
                [
                    (0.005, 0.0),
                    (0.005, 0.006 * sign),
                    (-0.040, 0.020 * sign),
                    (-0.040, 0.011 * sign),
                ],
                0.0,
                0.010,
            )
        )
        centre = np.array([-0.055, 0.022 * sign])
        for k in range(6):  # a ring of 6 convex segments
            a0, a1 = 2 * np.pi * k / 6, 2 * np.pi * (k + 1) / 6
            arc = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(a0, a1, 4)])
            hulls.append(
                prism(np.vstack([centre + 0.016 * arc, centre + 0.010 * arc[::-1]]), 0.0, 0.010)
            )
    # Across the pivot and the closed blades: grasps across a finger loop slip (tried in the env).
    spots = [(x, 0.0, np.pi / 2) for x in (0.01, 0.035, 0.055, 0.07)]
    return hulls, spots, ["steel", "steel", "pivot"] + ["loops"] * (len(hulls) - 3), []


def _cosmetic():
    """12 cm cosmetics bottle, 4.6 cm across, standing, with a 3.2 cm cap."""
    hulls = [
        frustum_z(0.0, 0.090, 0.023, 0.023),  # body
        frustum_z(0.090, 0.096, 0.023, 0.017),  # shoulder
        frustum_z(0.096, 0.120, 0.016, 0.016),  # cap
    ]
    spots = [(0.0, 0.0, yaw) for yaw in (0.0, np.pi / 3, -np.pi / 3)]
    return hulls, spots, ["label", "tube", "cap"], []


@dataclass(frozen=True)
class Part:
    """The look of one part: its material and how its texture (if any) is laid on.

    Attributes:
        material: Colour, highlights and texture image.
        mapping: ``"top"`` (the texture seen from above from the part's lowest x and y corner,
            ``scale`` metres a repeat) or
            ``"cylinder"`` (wrapped around the z axis over the part's height).
        scale: Metres of the object per texture repeat for ``"top"``.
    """

    material: Material
    mapping: str = "top"
    scale: float = 0.1


_STEEL = Material(rgba=(0.45, 0.47, 0.50, 1.0), specular=0.35, shininess=0.6)
PARTS: dict[str, dict[str, Part]] = {
    "flashlight": {
        "metal": Part(Material(rgba=(0.14, 0.14, 0.16, 1.0), specular=0.7, shininess=0.7)),
        "grip": Part(
            Material(specular=0.6, shininess=0.6,
                     texture=stripe_texture((0.22, 0.22, 0.25), (0.07, 0.07, 0.08), 12)),
            scale=0.06,
        ),  # fmt: skip
        "lens": Part(Material(rgba=(0.85, 0.9, 0.95, 1.0), specular=1.0, shininess=1.0,
                              emission=0.3)),  # fmt: skip
        "switch": Part(Material(rgba=(0.6, 0.08, 0.06, 1.0), specular=0.1, shininess=0.1)),
    },
    "comb": {
        # Glossy plastic with a brand name printed along the spine (v 0.13-0.19 of 0.2 m).
        "plastic": Part(
            Material(specular=0.6, shininess=0.7,
                     texture=band_texture((0.80, 0.12, 0.40), (0.80, 0.12, 0.40), (0.13, 0.19),
                                          marks=(0.97, 0.93, 0.95))),
            scale=0.2,
        ),  # fmt: skip
    },
    "plastic_bottle": {
        "label": Part(
            Material(specular=0.9, shininess=0.9,
                     texture=band_texture((0.80, 0.90, 0.96), (0.96, 0.96, 0.94), (0.35, 0.8),
                                          marks=(0.1, 0.35, 0.75))),
            mapping="cylinder",
        ),  # fmt: skip
        "pet": Part(Material(rgba=(0.80, 0.90, 0.96, 1.0), specular=0.9, shininess=0.9)),
        "cap": Part(Material(rgba=(0.10, 0.30, 0.80, 1.0), specular=0.4, shininess=0.5)),
    },
    "shovel": {
        "wood": Part(
            Material(specular=0.15, shininess=0.2,
                     texture=wood_texture((0.78, 0.58, 0.36), (0.55, 0.36, 0.18), 128, seed=3,
                                          rings=12)),
            scale=0.15,
        ),  # fmt: skip
        "steel": Part(_STEEL),
    },
    "scissors": {
        "steel": Part(_STEEL),
        "pivot": Part(Material(rgba=(0.35, 0.35, 0.38, 1.0), specular=0.8, shininess=0.8)),
        "loops": Part(Material(rgba=(0.95, 0.45, 0.08, 1.0), specular=0.4, shininess=0.5)),
    },
    "cosmetic": {
        "label": Part(
            Material(specular=0.5, shininess=0.6,
                     texture=band_texture((0.96, 0.88, 0.90), (0.72, 0.16, 0.42), (0.3, 0.7),
                                          marks=(0.98, 0.95, 0.95))),
            mapping="cylinder",
        ),  # fmt: skip
        "tube": Part(Material(rgba=(0.96, 0.88, 0.90, 1.0), specular=0.5, shininess=0.6)),
        "cap": Part(Material(rgba=(0.85, 0.72, 0.35, 1.0), specular=0.9, shininess=0.8)),
    },
}
"""Per paper object, the look of each part its builder names."""


@dataclass(frozen=True)
class PaperObject:
    """One row of :data:`PAPER_CATALOGUE`.

    Attributes:
        shape: Builder of, in the design frame, the convex pieces (point sets), grasp spots
            ``(x, y, yaw)``, each piece's part (a key of its :data:`PARTS` row) and
            visual-only pieces ``(points, part)``.
        rgba: Overall colour (a flat stand-in for its look).
        mass: Mass in kg.
    """

    shape: Callable[[], tuple[list[np.ndarray], list, list[str], list]]
    rgba: tuple[float, float, float, float]
    mass: float


PAPER_CATALOGUE: dict[str, PaperObject] = {
    "flashlight": PaperObject(_flashlight, (0.16, 0.16, 0.18, 1.0), 0.18),
    "comb": PaperObject(_comb, (0.80, 0.12, 0.40, 1.0), 0.035),
    "plastic_bottle": PaperObject(_plastic_bottle, (0.80, 0.90, 0.96, 1.0), 0.15),
    "shovel": PaperObject(_shovel, (0.66, 0.50, 0.32, 1.0), 0.25),
    "scissors": PaperObject(_scissors, (0.95, 0.45, 0.08, 1.0), 0.09),
    "cosmetic": PaperObject(_cosmetic, (0.90, 0.62, 0.70, 1.0), 0.12),
}


def build_paper_object(name: str) -> tuple[tuple[np.ndarray, ...], tuple, tuple, float, list]:
    """Pieces (resting and centred), visual meshes, colour, mass and grasp spots of ``name``."""
    row = PAPER_CATALOGUE[name]
    hulls, spots, parts, decor = row.shape()
    hulls, spots, decor = rest_and_centre(hulls, spots, decor)
    pieces = [*zip(hulls, parts, strict=True), *decor]
    visual = tuple(
        _part_visual([p for p, key in pieces if key == part_name], look)
        for part_name, look in PARTS[name].items()
        if part_name in parts or any(key == part_name for _, key in decor)
    )
    return hulls, visual, row.rgba, row.mass, spots


def _part_visual(pieces: list[np.ndarray], look: Part) -> VisualMesh:
    """One visual mesh for all ``pieces`` of a part (one geom renders faster than many)."""
    merged = trimesh.util.concatenate([hull_mesh(p) for p in pieces])
    vertices, faces = np.asarray(merged.vertices), np.asarray(merged.faces)
    if look.material.texture is None:
        return VisualMesh(vertices, faces, look.material)
    if look.mapping == "cylinder":
        z = vertices[:, 2]
        texcoords, face_texcoords = cylinder_texcoords(vertices, faces, (z.min(), z.max()))
    else:
        origin = vertices[:, :2].min(axis=0)
        texcoords, face_texcoords = planar_texcoords(vertices, faces, look.scale, origin)
    return VisualMesh(vertices, faces, look.material, texcoords, face_texcoords)
