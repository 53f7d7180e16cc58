"""The object catalogue: the paper's six objects, 27 textured YCB scans and user meshes.

Every object is an :class:`ObjectModel` in its own frame: z up, resting in
its stable pose on a table at z = 0 (lowest point at z = 0), x/y centred on
the bounding box of its footprint. It carries convex collision pieces, visual
meshes with their materials and textures (:mod:`grasp_env.objects.visuals`), a mass
and known-good vertical parallel-jaw grasps
(:class:`~grasp_env.objects.grasp_hints.GraspHint`).
:func:`grasp_env.scene.add_object` puts one into a ``mujoco.MjSpec``.

* The paper's objects (:data:`PAPER_OBJECTS`, built in :mod:`grasp_env.objects.paper`)
  are built from convex primitives at realistic size and mass, with materials and small
  procedural textures; their grasp locations are chosen by hand and their openings and
  heights computed from the geometry.
* ``"ycb:<name>"`` loads the textured scans prepared by ``tools/prepare_ycb.py``
  (``assets/objects/ycb``); their grasps are derived from the geometry.
* ``"gen:<seed>"`` (any integer seed >= 0) builds a seeded procedural test object,
  ``"gen-train:<seed>"`` a training one (:mod:`grasp_env.objects.generated`, the splits in
  :mod:`grasp_env.objects.splits`).
* Any other string is a ``.obj/.stl/.ply`` path in metres, already in its
  resting pose (z up). Its mass is ``mass``, else ``density`` (default
  :data:`DEFAULT_DENSITY`) times its volume. An OBJ with an MTL naming an image renders
  with that texture; any other mesh in ``rgba`` or, without it, a colour fixed by its
  path (:func:`~grasp_env.objects.visuals.seeded_colour`).
"""

from __future__ import annotations

import functools
import json
import os
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from grasp_env.objects.generated import generate, range_of, seed_of
from grasp_env.objects.grasp_hints import GraspHint, derive_grasps, footprint_of, grasps_at
from grasp_env.objects.meshes import (
    DECOMPOSE_METHODS,
    ObjectLoadError,
    convex_pieces,
    flatten_base,
    geometry_hash,
    load_hulls,
    load_mesh_file,
    open_volume,
    pieces_digest,
    total_volume,
)
from grasp_env.objects.paper import PAPER_CATALOGUE, build_paper_object
from grasp_env.objects.visuals import (
    Material,
    VisualMesh,
    frozen_visual,
    mean_colour,
    seeded_colour,
    textured_obj_visual,
)
from grasp_env.paths import asset_path

PAPER_OBJECTS = tuple(PAPER_CATALOGUE)
YCB_OBJECTS = (
    "004_sugar_box",
    "005_tomato_soup_can",
    "006_mustard_bottle",
    "007_tuna_fish_can",
    "008_pudding_box",
    "009_gelatin_box",
    "010_potted_meat_can",
    "013_apple",
    "014_lemon",
    "017_orange",
    "019_pitcher_base",
    "021_bleach_cleanser",
    "024_bowl",
    "026_sponge",
    "030_fork",
    "031_spoon",
    "033_spatula",
    "037_scissors",
    "040_large_marker",
    "042_adjustable_wrench",
    "043_phillips_screwdriver",
    "044_flat_screwdriver",
    "050_medium_clamp",
    "055_baseball",
    "056_tennis_ball",
    "061_foam_brick",
    "077_rubiks_cube",
)
YCB_PREFIX = "ycb:"
DEFAULT_DENSITY = 500.0  # kg/m^3 for a user mesh of unknown material (plastic/wood-like)
FLAT_BASE_TOLERANCE = 0.0015  # scanned/user hull vertices this close to z = 0 are put on it


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A MuJoCo-ready object in its own frame (see the module docstring)."""

    name: str
    hulls: tuple[np.ndarray, ...]
    visual: tuple[VisualMesh, ...]
    mass: float
    rgba: tuple[float, float, float, float]
    """The object's overall colour (a flat stand-in for its look; collision geoms use it)."""
    grasps: tuple[GraspHint, ...]
    source: str
    collision: str = ""
    """How the collision pieces were made and their digest, ``"<method>:<sha256[:16]>"``:
    ``builtin``, ``generated``, ``ycb`` (the shipped hull file), or for a user mesh
    ``convex`` (its own hull), ``full``/``coarse`` (CoACD) or ``hull``."""


def list_objects() -> list[str]:
    """Names :func:`load_object` knows: the six paper objects, then ``"ycb:<name>"``."""
    return list(PAPER_OBJECTS) + [YCB_PREFIX + name for name in YCB_OBJECTS]


def load_object(
    name_or_path: str,
    *,
    mass: float | None = None,
    density: float | None = None,
    rgba: tuple[float, float, float, float] | None = None,
    decompose: str = "full",
) -> ObjectModel:
    """Load a catalogue object by name or a user mesh by path.

    Parameters
    ----------
    name_or_path : a name from :func:`list_objects`, ``"gen:<seed>"``, ``"gen-train:<seed>"``
        or a ``.obj/.stl/.ply`` file (metres).
    mass : total mass in kg; overrides everything else.
    density : kg/m^3, used with the object's volume when ``mass`` is not given.
        Catalogue objects default to their realistic mass, user meshes to
        :data:`DEFAULT_DENSITY`.
    rgba : colour of a user mesh without a texture (4 values in [0, 1]); default: one
        fixed by its path. Catalogue objects and textured meshes have their own look.
    decompose : how a concave user mesh becomes collision pieces: ``"full"`` (CoACD),
        ``"coarse"`` (CoACD with coarser settings, faster) or ``"hull"`` (its convex hull,
        concavities filled); see :func:`~grasp_env.objects.meshes.decompose`.

    A user mesh of more than :data:`~grasp_env.objects.meshes.MAX_FACES` faces is
    simplified. Its decomposition is bounded by work, not time, so it is the same at any
    load; one still running after :data:`~grasp_env.objects.meshes.DECOMPOSE_LIMIT` seconds
    fails the load (naming the other ``decompose`` methods). Results are cached in-process
    (a changed file is reloaded) and decompositions on disk; arrays are read-only.

    Raises
    ------
    ObjectLoadError
        Unknown name, missing/unreadable/degenerate file, a bad mass, density, colour or
        ``decompose``, a decomposition past its limit.
    """
    if not isinstance(name_or_path, str | os.PathLike):
        raise ObjectLoadError(f"object must be a name or a mesh path, got {name_or_path!r}")
    for label, value in (("mass", mass), ("density", density)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ObjectLoadError(f"{label} must be a positive number, got {value!r}")
    if rgba is not None:
        rgba = _check_rgba(rgba)
    if decompose not in DECOMPOSE_METHODS:
        raise ObjectLoadError(f"decompose must be one of {DECOMPOSE_METHODS}, got {decompose!r}")
    name = os.fspath(name_or_path)
    if not name.strip():
        raise ObjectLoadError("object must name an object or a mesh file, got an empty string")
    seeds = range_of(name)
    if name in PAPER_CATALOGUE or name.startswith(YCB_PREFIX) or seeds is not None:
        if rgba is not None:
            raise ObjectLoadError(f"rgba is for user meshes; {name!r} has its own look")
        if decompose != "full":
            raise ObjectLoadError(f"decompose is for user meshes; {name!r} has its own "
                                  "collision pieces")
        if seeds is not None:
            name = seeds.name(seed_of(name))  # gen:007 is gen:7
        return _load_catalogue(name, mass, density)
    path = Path(name).expanduser()
    if path.suffix.lower() not in (".obj", ".stl", ".ply") and not path.exists():
        raise ObjectLoadError(
            f"unknown object {name!r}; known objects: {', '.join(list_objects())}"
        )
    if path.is_dir():
        raise ObjectLoadError(f"{path}: is a directory, not a mesh file")
    try:
        stat = path.resolve().stat()
    except OSError:
        raise ObjectLoadError(f"{path}: mesh file not found") from None
    return _load_user_mesh(
        str(path.resolve()), stat.st_mtime_ns, stat.st_size, mass, density, rgba, decompose
    )


def footprint(model: ObjectModel) -> shapely.Geometry:
    """The object's footprint: the union of its hulls' xy projections (a shapely geometry)."""
    return footprint_of(model.hulls)


# -- loading ------------------------------------------------------------------------------


@functools.lru_cache(maxsize=64)
def _load_catalogue(name: str, mass: float | None, density: float | None) -> ObjectModel:
    if name in PAPER_CATALOGUE:
        hulls, visual, rgba, default_mass, hint_spots = build_paper_object(name)
        grasps = grasps_at(hulls, hint_spots)
        source = "builtin"
    elif range_of(name) is not None:
        made = generate(seed_of(name), range_of(name))
        hulls, visual, rgba, default_mass, grasps = (
            made.hulls, made.visual, made.rgba, made.mass, made.grasps)
        source = "generated"
    else:
        hulls, visual, rgba, default_mass = _read_ycb(name)
        grasps = derive_grasps(hulls)
        source = "ycb"
    return _frozen_model(
        name, hulls, visual, _choose_mass(hulls, default_mass, mass, density), rgba, grasps, source,
        source,
    )


@functools.lru_cache(maxsize=32)
def _load_user_mesh(
    path: str, mtime_ns: int, size: int, mass: float | None, density: float | None, rgba,
    decompose: str = "full",
) -> ObjectModel:
    del mtime_ns, size  # part of the cache key only: a changed file is reloaded
    mesh = load_mesh_file(path)
    low, high = mesh.bounds
    shift = np.array([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    mesh.apply_translation(shift)
    pieces, method = convex_pieces(mesh, method=decompose, source=path)
    hulls = flatten_base(pieces, FLAT_BASE_TOLERANCE)
    if mass is None:
        mass = (density or DEFAULT_DENSITY) * _mesh_volume(mesh, path)
    textured = textured_obj_visual(path, shift, len(mesh.faces))
    if textured is not None:
        visual = textured
        rgba = mean_colour(textured.material.texture)
    else:
        # Keyed on the file's bytes: the same mesh looks the same at any path, on any node.
        rgba = rgba or seeded_colour(geometry_hash(mesh))
        visual = VisualMesh(mesh.vertices, mesh.faces, Material(rgba=rgba))
    return _frozen_model(
        Path(path).stem, hulls, (visual,), float(mass), rgba, derive_grasps(hulls), path, method
    )


def _mesh_volume(mesh, path: str) -> float:
    """A user mesh's volume (m^3): its own if it is closed, else (with a warning naming the
    file) the one :func:`~grasp_env.objects.meshes.open_volume` finds."""
    if mesh.is_watertight:
        return abs(float(mesh.volume))
    volume, how = open_volume(mesh)
    source = "with its holes closed" if how == "closed" else "of its convex hull"
    warnings.warn(
        f"{path}: the mesh is not closed (not watertight), so it encloses no definite volume; "
        f"its mass is taken from the volume {source}, {volume * 1e6:.4g} cm^3 (pass mass= to "
        "set it)",
        stacklevel=4,
    )
    return volume


def _read_ycb(name: str):
    short = name[len(YCB_PREFIX) :]
    if short not in YCB_OBJECTS:
        raise ObjectLoadError(f"unknown YCB object {name!r}; known: {', '.join(YCB_OBJECTS)}")
    folder = asset_path("objects", "ycb", short)
    if not (folder / "meta.json").is_file():
        raise ObjectLoadError(f"{folder}: YCB assets missing; run tools/prepare_ycb.py")
    # A damaged asset (a truncated download, an edit) names its file: prepare_ycb remakes it.
    redo = "; run tools/prepare_ycb.py"
    try:
        meta = json.loads((folder / "meta.json").read_text())
        rgba, mass = tuple(meta["rgba"]), float(meta["mass"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ObjectLoadError(f"{folder / 'meta.json'}: unreadable ({error}){redo}") from error
    if "texture_px" not in meta:
        raise ObjectLoadError(f"{folder}: YCB assets without a texture{redo}")
    try:
        with np.load(folder / "visual.npz", allow_pickle=False) as data:
            visual = VisualMesh(
                vertices=data["vertices"],
                faces=data["faces"],
                material=Material(
                    specular=0.15, shininess=0.2, texture=_read_png(folder / "texture.png")
                ),
                texcoords=data["texcoords"],
                face_texcoords=data["face_texcoords"],
            )
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as error:
        if isinstance(error, ObjectLoadError):
            raise
        raise ObjectLoadError(f"{folder / 'visual.npz'}: unreadable ({error}){redo}") from error
    try:
        hulls = load_hulls(folder / "hulls.npz")
    except ObjectLoadError as error:
        raise ObjectLoadError(f"{error}{redo}") from error
    return flatten_base(hulls, FLAT_BASE_TOLERANCE), (visual,), rgba, mass


def _read_png(path: Path) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ObjectLoadError(f"{path}: unreadable texture")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _check_rgba(rgba) -> tuple[float, float, float, float]:
    try:
        values = np.asarray(rgba, dtype=np.float64)
    except (TypeError, ValueError):
        values = None
    if values is None or values.shape != (4,) or not np.all((values >= 0) & (values <= 1)):
        raise ObjectLoadError(f"rgba must be 4 numbers in [0, 1], got {rgba!r}")
    return tuple(float(c) for c in values)


def _choose_mass(hulls, default_mass: float, mass: float | None, density: float | None) -> float:
    if mass is not None:
        return float(mass)
    if density is not None:
        return float(density * total_volume(hulls))
    return default_mass


def _frozen_model(name, hulls, visual, mass, rgba, grasps, source, method) -> ObjectModel:
    def frozen(array, dtype):
        array = np.array(array, dtype=dtype)
        array.setflags(write=False)
        return array

    return ObjectModel(
        name=name,
        hulls=tuple(frozen(h, np.float64) for h in hulls),
        visual=tuple(frozen_visual(v) for v in visual),
        mass=float(mass),
        rgba=tuple(float(c) for c in rgba),
        grasps=tuple(
            GraspHint(frozen(g.position, np.float64), float(g.yaw), float(g.opening))
            for g in grasps
        ),
        source=source,
        collision=f"{method}:{pieces_digest(hulls)}",
    )

