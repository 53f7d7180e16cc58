"""Mesh files for grasp objects: loading, validation, convex decomposition, mass properties.

Everything here works in metres and in the object's own frame. Convex pieces
are plain ``(n, 3)`` vertex arrays; MuJoCo rebuilds each piece's hull itself.

Decompositions of non-convex meshes (CoACD) are slow, so they are cached on
disk under ``$PYRAMID_GRASP_CACHE`` (default ``~/.cache/pyramid_grasp``),
keyed by a hash of the mesh geometry and the decomposition settings, and
written atomically so concurrent processes never read a half-written file.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from grasp_env.files import write_atomically

MESH_SUFFIXES = (".obj", ".stl", ".ply")
MIN_EXTENT = 0.005  # m: anything smaller cannot be grasped or seen
MAX_EXTENT = 1.0  # m: a bigger "object" is almost surely in millimetres
CONVEX_VOLUME_RATIO = 0.97  # volume / hull volume above this counts as convex
MIN_HULL_VOLUME = 1e-9  # m^3 (1 mm^3): smaller CoACD fragments are dropped
DEFAULT_THRESHOLD = 0.06  # CoACD concavity threshold
DEFAULT_MAX_HULLS = 24


class ObjectLoadError(ValueError):
    """A mesh file or object name that cannot become a grasp object."""


def cache_dir() -> Path:
    """Directory of the on-disk decomposition cache (created on first write)."""
    root = os.environ.get("PYRAMID_GRASP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "pyramid_grasp"


def load_mesh_file(path: str | os.PathLike) -> trimesh.Trimesh:
    """Load and validate a ``.obj/.stl/.ply`` mesh in metres.

    Raises
    ------
    ObjectLoadError
        The file is missing, has an unsupported suffix, cannot be parsed, or
        holds an empty, degenerate or absurdly sized mesh. The message names
        the file and the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ObjectLoadError(f"{path}: mesh file not found")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectLoadError(f"{path}: unsupported mesh type {path.suffix!r}, use {MESH_SUFFIXES}")
    try:
        # process=False keeps closed scans closed (merging duplicates can open them)
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for garbage input
        raise ObjectLoadError(f"{path}: unreadable mesh file ({error})") from error
    if not isinstance(loaded, trimesh.Trimesh):
        raise ObjectLoadError(f"{path}: file holds no triangle mesh")
    if not loaded.is_watertight and len(loaded.faces):
        # STL stores every triangle's corners separately: merged, a closed surface shows.
        merged = trimesh.Trimesh(loaded.vertices, loaded.faces, process=True)
        if merged.is_watertight:
            loaded = merged
    validate_mesh(loaded, str(path))
    return loaded


def validate_mesh(mesh: trimesh.Trimesh, source: str) -> None:
    """Raise :class:`ObjectLoadError` naming ``source`` if ``mesh`` is unusable."""
    vertices = np.asarray(mesh.vertices)
    faces = np.asarray(mesh.faces)
    if len(vertices) == 0 or len(faces) == 0:
        raise ObjectLoadError(f"{source}: mesh has no faces")
    if not np.all(np.isfinite(vertices)):
        raise ObjectLoadError(f"{source}: mesh has non-finite vertices")
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    if extent.max() > MAX_EXTENT:
        raise ObjectLoadError(
            f"{source}: mesh is {extent.max():.3g} m across (> {MAX_EXTENT} m); "
            "meshes must be in metres"
        )
    if extent.max() < MIN_EXTENT:
        raise ObjectLoadError(f"{source}: mesh is {extent.max():.3g} m across (< {MIN_EXTENT} m)")
    if extent.min() <= 0.0 or mesh.area <= 0.0:
        raise ObjectLoadError(f"{source}: mesh is flat (zero extent along one axis)")
    if hull_volume(vertices) <= MIN_HULL_VOLUME:
        raise ObjectLoadError(f"{source}: mesh encloses no volume")


def hull_volume(vertices: np.ndarray) -> float:
    """Volume (m^3) of the convex hull of ``vertices``; 0 when degenerate."""
    try:
        return float(ConvexHull(np.asarray(vertices, dtype=np.float64)).volume)
    except (QhullError, ValueError):  # coplanar, collinear or too few points
        return 0.0


def hull_mesh(vertices: np.ndarray) -> trimesh.Trimesh:
    """The convex hull of ``vertices`` as a closed, outward-facing mesh of its own vertices."""
    points = np.asarray(vertices, dtype=np.float64)
    hull = ConvexHull(points)
    faces = hull.simplices.copy()
    a, b, c = (points[faces[:, i]] for i in range(3))
    # qhull's simplices have arbitrary winding: flip those facing against the facet normal.
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    used, faces = np.unique(faces, return_inverse=True)
    return trimesh.Trimesh(points[used], faces.reshape(-1, 3), process=False)


def is_nearly_convex(mesh: trimesh.Trimesh, ratio: float = CONVEX_VOLUME_RATIO) -> bool:
    """Whether a closed mesh fills at least ``ratio`` of its convex hull's volume."""
    if not mesh.is_watertight:
        return False
    hull_vol = hull_volume(mesh.vertices)
    return hull_vol > 0 and abs(float(mesh.volume)) / hull_vol >= ratio


def geometry_hash(mesh: trimesh.Trimesh, *settings: object) -> str:
    """SHA-256 of the vertex and face bytes plus ``settings`` (a cache key)."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    digest.update(repr(settings).encode())
    return digest.hexdigest()


def decompose(
    mesh: trimesh.Trimesh,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    max_hulls: int = DEFAULT_MAX_HULLS,
    seed: int = 0,
) -> tuple[np.ndarray, ...]:
    """Split ``mesh`` into convex pieces with CoACD (no caching; can take minutes).

    Fragments under :data:`MIN_HULL_VOLUME` are dropped; if CoACD yields
    nothing usable the mesh's own hull is returned.
    """
    import coacd  # imported lazily: its import prints and it is only needed here

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)),
        threshold=threshold,
        max_convex_hull=max_hulls,
        seed=seed,
    )
    hulls = tuple(
        np.asarray(verts, dtype=np.float64)
        for verts, _faces in parts
        if hull_volume(verts) > MIN_HULL_VOLUME
    )
    return hulls or (np.asarray(hull_mesh(mesh.vertices).vertices),)


def convex_pieces(
    mesh: trimesh.Trimesh,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    max_hulls: int = DEFAULT_MAX_HULLS,
    convex_ratio: float = CONVEX_VOLUME_RATIO,
    use_cache: bool = True,
) -> tuple[np.ndarray, ...]:
    """Convex collision pieces of ``mesh``: its hull if nearly convex, else CoACD.

    CoACD results are cached on disk (see :func:`cache_dir`) unless ``use_cache`` is False.
    """
    if is_nearly_convex(mesh, convex_ratio):
        return (np.asarray(hull_mesh(mesh.vertices).vertices),)
    key = geometry_hash(mesh, "coacd", threshold, max_hulls)
    cache_file = cache_dir() / f"hulls-{key}.npz"
    if use_cache and cache_file.is_file():
        return load_hulls(cache_file)
    hulls = decompose(mesh, threshold=threshold, max_hulls=max_hulls)
    if use_cache:
        save_hulls(cache_file, hulls)
    return hulls


def save_hulls(path: Path, hulls: tuple[np.ndarray, ...]) -> None:
    """Write hull vertex arrays to ``path`` (``.npz``) atomically."""
    arrays = {f"hull_{i:03d}": np.asarray(h, dtype=np.float64) for i, h in enumerate(hulls)}
    write_atomically(path, lambda handle: np.savez_compressed(handle, **arrays))


def load_hulls(path: Path) -> tuple[np.ndarray, ...]:
    """Read hull vertex arrays written by :func:`save_hulls`, in order."""
    with np.load(path) as data:
        return tuple(data[key] for key in sorted(data.files))


def mass_properties(
    hulls: tuple[np.ndarray, ...], mass: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform-density mass properties of the hull union (overlaps counted twice).

    Returns
    -------
    hull_masses : (k,) mass of each piece, proportional to its volume, summing to ``mass``.
    com : (3,) centre of mass in the object frame.
    inertia : (3, 3) inertia tensor about ``com`` (kg m^2).
    """
    meshes = [hull_mesh(h) for h in hulls]
    volumes = np.array([m.volume for m in meshes])
    density = mass / volumes.sum()
    hull_masses = volumes * density
    centres = np.array([m.center_mass for m in meshes])
    com = (hull_masses[:, None] * centres).sum(axis=0) / mass
    inertia = np.zeros((3, 3))
    for piece, piece_mass, centre in zip(meshes, hull_masses, centres, strict=True):
        # trimesh's moment_inertia is about the piece's own centre of mass, for unit density
        offset = centre - com
        parallel_axis = piece_mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
        inertia += piece.moment_inertia * density + parallel_axis
    return hull_masses, com, inertia


def flatten_base(hulls: tuple[np.ndarray, ...], tolerance: float) -> tuple[np.ndarray, ...]:
    """Snap hull vertices less than ``tolerance`` above z = 0 down onto it.

    Scanned bases bulge by a millimetre or so; resting on three or four points
    of such a bulge an object rocks for seconds. Each piece is re-hulled so it
    stays a convex set of boundary vertices.
    """
    flattened = []
    for hull in hulls:
        hull = np.array(hull, dtype=np.float64)
        if hull[:, 2].max() > 2 * tolerance:  # a piece that thin would collapse flat
            hull[hull[:, 2] < tolerance, 2] = 0.0
            hull = np.asarray(hull_mesh(hull).vertices)
        flattened.append(hull)
    return tuple(flattened)


def total_volume(hulls: tuple[np.ndarray, ...]) -> float:
    """Sum of the hull volumes (m^3)."""
    return float(sum(hull_volume(h) for h in hulls))
