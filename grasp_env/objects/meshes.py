"""Mesh files for grasp objects: loading, validation, convex decomposition, mass properties.

Everything here works in metres and in the object's own frame. Convex pieces
are plain ``(n, 3)`` vertex arrays; MuJoCo rebuilds each piece's hull itself.

Meshes over :data:`MAX_FACES` faces are simplified (quadric decimation, with a
warning) as they are loaded, before anything that grows faster than linearly
with their size (convex hulls, CoACD) sees them.

Decompositions of non-convex meshes (CoACD) are bounded by work, never by time, so the same
mesh file gives the same pieces on any machine at any load: the mesh is simplified to a face
count chosen from its own size (:func:`decompose_faces`), CoACD runs with every option fixed
(:data:`COACD_OPTIONS`: its concavity threshold, piece count, resolutions, search sizes and
seed) on one thread. A run past :data:`DECOMPOSE_LIMIT` is stopped and the load fails with
an error naming the mesh and the ways out (``decompose="coarse"`` or ``"hull"``); nothing
degrades silently. Decompositions are cached on disk under ``$PYRAMID_GRASP_CACHE`` (default
``~/.cache/pyramid_grasp``), keyed by a hash of the mesh geometry, the settings and the
face count CoACD runs on (:func:`coacd_faces`), and
written atomically so concurrent processes never read a half-written file. CoACD runs in a
child process (it has no timeout of its own), with a progress bar after a few seconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from grasp_env.util.files import write_atomically

MESH_SUFFIXES = (".obj", ".stl", ".ply")
# m: a mesh must be this wide somewhere: a smaller one cannot be grasped or seen
MIN_EXTENT = 0.01
MAX_EXTENT = 1.0  # m: a bigger "object" is almost surely in millimetres
CONVEX_VOLUME_RATIO = 0.97  # volume / hull volume above this counts as convex
MIN_HULL_VOLUME = 1e-9  # m^3 (1 mm^3): smaller CoACD fragments are dropped
DEFAULT_THRESHOLD = 0.06  # CoACD concavity threshold
DEFAULT_MAX_HULLS = 24
SMALL_HOLES = 0.05  # holes closed on loading add at most this fraction to the mesh's area
MAX_FACES = 50_000  # loaded meshes above this are simplified (visual quality is still ample)
DECOMPOSE_LIMIT = 900.0  # s: a CoACD run still going then is stopped, and the load fails
# CoACD's options, all of them fixed: the result depends on these and the mesh only. Its
# own defaults (resolution 2000 samples, MCTS of 150 iterations over 20 nodes, depth 3, a
# 50-voxel remesh) with this project's threshold, piece cap and seed.
COACD_OPTIONS = {
    "threshold": DEFAULT_THRESHOLD,
    "max_convex_hull": DEFAULT_MAX_HULLS,
    "preprocess_mode": "auto",
    "preprocess_resolution": 50,
    "resolution": 2000,
    "mcts_nodes": 20,
    "mcts_iterations": 150,
    "mcts_max_depth": 3,
    "pca": False,
    "merge": True,
    "seed": 0,
}
# decompose="coarse": a looser threshold, fewer pieces, a coarser remesh and a shallower
# search on the mesh simplified to COARSE_FACES faces (about 3 s on a 10-face open box or
# a 16k-face cup on 2 cores, where the full settings take 90 s and 10 s).
COARSE_FACES = 2_000
COARSE_COACD = COACD_OPTIONS | {
    "threshold": 0.2,
    "max_convex_hull": 8,
    "preprocess_resolution": 20,
    "resolution": 500,
    "mcts_iterations": 30,
    "mcts_nodes": 10,
    "mcts_max_depth": 2,
}
# The face count decompose_faces chooses: about two triangles per square of CoACD's remesh
# voxel over the surface, within these bounds (finer detail than the voxels is lost anyway).
MIN_DECOMPOSE_FACES, MAX_DECOMPOSE_FACES = 1_000, 20_000
DECOMPOSE_METHODS = ("full", "coarse", "hull")
PROGRESS_DELAY = 3.0  # s before a running decomposition shows a progress bar


class ObjectLoadError(ValueError):
    """A mesh file or object name that cannot become a grasp object."""


def cache_dir() -> Path:
    """Directory of the on-disk decomposition cache (created on first write)."""
    root = os.environ.get("PYRAMID_GRASP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "pyramid_grasp"


def load_mesh_file(path: str | os.PathLike, max_faces: int = MAX_FACES) -> trimesh.Trimesh:
    """Load and validate a ``.obj/.stl/.ply`` mesh in metres.

    A mesh of more than ``max_faces`` faces is simplified to ``max_faces``
    (:func:`simplify`, which warns).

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
    _check_extent(loaded, str(path))  # before any repair: a tiny or huge mesh says so first
    if not loaded.is_watertight:
        # STL stores every triangle's corners separately: merged, a closed surface shows.
        merged = trimesh.Trimesh(loaded.vertices, loaded.faces, process=True)
        if merged.is_watertight or len(merged.faces) > max_faces:  # decimation needs it too
            loaded = merged
        else:
            loaded = _filled(loaded, merged, str(path))
    if len(loaded.faces) > max_faces:
        loaded = simplify(loaded, max_faces, str(path))  # before validate_mesh's hull
    validate_mesh(loaded, str(path))
    return orient_outward(loaded, str(path))


def _filled(mesh: trimesh.Trimesh, merged: trimesh.Trimesh, source: str) -> trimesh.Trimesh:
    """``mesh`` with its holes closed (warning naming ``source``) when a few small ones
    (:data:`SMALL_HOLES` of its surface at most) are all that keep it open: a lost triangle
    is a defect, a missing lid a shape (an open box, a bowl's shell), kept as it is."""
    filled = _closed(merged)
    if filled is None or filled.area - merged.area > SMALL_HOLES * merged.area:
        return mesh
    warnings.warn(
        f"{source}: the mesh had holes; closed them with {len(filled.faces) - len(merged.faces)} "
        "faces",
        stacklevel=3,
    )
    return filled


def _closed(mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """``mesh`` (vertices merged) with its triangle and quad holes filled, if that closes
    it; else None."""
    filled = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    trimesh.repair.fill_holes(filled)
    return filled if filled.is_watertight else None


def open_volume(mesh: trimesh.Trimesh) -> tuple[float, str]:
    """The volume (m^3) of a mesh that is not closed, and how it was found: ``"closed"``,
    its volume with its holes filled where that closes it, else ``"hull"``, its convex
    hull's (an upper bound: an open surface encloses no definite volume)."""
    filled = _closed(mesh)
    if filled is not None:
        return abs(float(filled.volume)), "closed"
    return hull_volume(mesh.vertices), "hull"


def signed_volume(mesh: trimesh.Trimesh) -> float:
    """The volume the faces enclose, negative when they face inwards (m^3; for an open mesh
    the same sum taken about its centroid, whose sign still tells in from out)."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    a, b, c = (vertices[np.asarray(mesh.faces)[:, i]] for i in range(3))
    centre = vertices.mean(axis=0)
    return float(np.einsum("ij,ij->", np.cross(b - a, c - a), (a + b + c) / 3 - centre) / 6)


def orient_outward(mesh: trimesh.Trimesh, source: str, warn: bool = True) -> trimesh.Trimesh:
    """``mesh`` with its faces wound consistently and facing outwards.

    An inside-out mesh renders see-through (faces are drawn from the front only) and
    collides wrongly, so it is turned (in place) with a warning naming ``source`` unless
    ``warn`` is False; so are faces wound against their neighbours.
    """
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        if warn and mesh.is_winding_consistent:
            warnings.warn(f"{source}: some faces were wound against their neighbours; "
                          "re-wound them", stacklevel=2)
    if signed_volume(mesh) < 0:
        mesh.invert()
        if warn:
            warnings.warn(f"{source}: the mesh was inside out (its faces pointed inwards); "
                          "turned it outwards", stacklevel=2)
    return mesh


def simplify(
    mesh: trimesh.Trimesh, max_faces: int, source: str, *, warn: bool = True
) -> trimesh.Trimesh:
    """``mesh`` reduced to at most ``max_faces`` faces by quadric decimation.

    Closed meshes stay closed in practice (a 1.3M-face sphere at 50,000 faces is still
    closed, its volume 0.01 % smaller).
    Warns (naming ``source`` and both face counts) unless ``warn`` is False.
    """
    if len(mesh.faces) <= max_faces:
        return mesh
    try:
        simpler = mesh.simplify_quadric_decimation(face_count=max_faces)
    except Exception as error:  # fast_simplification fails on some broken topologies
        raise ObjectLoadError(f"{source}: cannot simplify the mesh ({error})") from error
    if warn:
        warnings.warn(
            f"{source}: simplified from {len(mesh.faces)} to {len(simpler.faces)} faces "
            f"(more than {max_faces} make hulls and decomposition too slow)",
            stacklevel=2,
        )
    return simpler


def validate_mesh(mesh: trimesh.Trimesh, source: str) -> None:
    """Raise :class:`ObjectLoadError` naming ``source`` if ``mesh`` is unusable."""
    extent = _check_extent(mesh, source)
    if extent.min() <= 0.0 or mesh.area <= 0.0:
        raise ObjectLoadError(f"{source}: mesh is flat (zero extent along one axis)")
    if hull_volume(mesh.vertices) <= MIN_HULL_VOLUME:
        raise ObjectLoadError(f"{source}: mesh encloses no volume")


def _check_extent(mesh: trimesh.Trimesh, source: str) -> np.ndarray:
    """The mesh's bounding-box extent, or :class:`ObjectLoadError` naming ``source`` and the
    limit if it has no faces or vertices that are not finite, or it is too small or too big
    (:data:`MIN_EXTENT`, :data:`MAX_EXTENT`)."""
    vertices = np.asarray(mesh.vertices)
    if len(vertices) == 0 or len(mesh.faces) == 0:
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
        raise ObjectLoadError(
            f"{source}: mesh is {1000 * extent.max():.3g} mm across at most; an object must be "
            f"at least {1000 * MIN_EXTENT:g} mm across (smaller ones cannot be grasped or "
            "seen); meshes must be in metres"
        )
    return extent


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


def decompose_faces(mesh: trimesh.Trimesh, preprocess_resolution: int) -> int:
    """The face count a mesh is simplified to before CoACD: about two triangles per square
    of CoACD's remesh voxel (its largest extent / ``preprocess_resolution``) over its surface,
    within :data:`MIN_DECOMPOSE_FACES` and :data:`MAX_DECOMPOSE_FACES` (never more than it
    has). A function of the mesh alone, so the work (and the result) is the same anywhere."""
    extent = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    voxel = extent / preprocess_resolution
    wanted = int(round(2 * float(mesh.area) / voxel**2))
    return min(len(mesh.faces), max(MIN_DECOMPOSE_FACES, min(MAX_DECOMPOSE_FACES, wanted)))


def coacd_faces(mesh: trimesh.Trimesh, method: str, max_faces: int | None = -1) -> int:
    """How many faces ``mesh`` has when CoACD runs on it with ``method`` (``"full"`` or
    ``"coarse"``): ``max_faces`` resolved (-1: :func:`decompose_faces` for ``"full"``,
    :data:`COARSE_FACES` for ``"coarse"``; None: as it is), never more than it has (a
    smaller mesh is not simplified)."""
    if max_faces == -1:
        resolution = decompose_settings(method)["preprocess_resolution"]
        max_faces = decompose_faces(mesh, resolution) if method == "full" else COARSE_FACES
    return len(mesh.faces) if max_faces is None else min(int(max_faces), len(mesh.faces))


def decompose_settings(
    method: str = "full", threshold: float = DEFAULT_THRESHOLD,
    max_hulls: int = DEFAULT_MAX_HULLS, seed: int = 0,
) -> dict[str, object]:
    """CoACD's options for ``method`` (``"full"``: :data:`COACD_OPTIONS`, ``"coarse"``:
    :data:`COARSE_COACD`, never finer than ``threshold`` and ``max_hulls`` ask)."""
    if method == "coarse":
        return COARSE_COACD | {"threshold": max(threshold, COARSE_COACD["threshold"]),
                               "max_convex_hull": min(max_hulls, COARSE_COACD["max_convex_hull"]),
                               "seed": seed}
    return COACD_OPTIONS | {"threshold": threshold, "max_convex_hull": max_hulls, "seed": seed}


def decompose(
    mesh: trimesh.Trimesh,
    *,
    method: str = "full",
    threshold: float = DEFAULT_THRESHOLD,
    max_hulls: int = DEFAULT_MAX_HULLS,
    seed: int = 0,
    max_faces: int | None = -1,
    limit: float | None = DECOMPOSE_LIMIT,
    source: str = "mesh",
) -> tuple[np.ndarray, ...]:
    """Split ``mesh`` into convex pieces (no caching; can take minutes).

    ``method`` ``"full"`` or ``"coarse"`` runs CoACD with :func:`decompose_settings` on the
    mesh simplified to ``max_faces`` faces (-1: :func:`decompose_faces` for ``"full"``,
    :data:`COARSE_FACES` for ``"coarse"``; None: as it is); ``"hull"`` is the mesh's convex
    hull (its concavities filled). The result depends on the mesh and these settings only.
    Fragments under :data:`MIN_HULL_VOLUME` are dropped; if CoACD yields nothing usable the
    mesh's own hull is returned.

    Raises
    ------
    ObjectLoadError
        ``method`` is unknown, or CoACD crashed or ran past ``limit`` seconds (None: no
        limit); the message names ``source``, the settings and the other methods.
    """
    if method not in DECOMPOSE_METHODS:
        raise ObjectLoadError(f"{source}: decompose must be one of {DECOMPOSE_METHODS}, "
                              f"got {method!r}")
    if method != "hull":
        settings = decompose_settings(method, threshold, max_hulls, seed)
        mesh = simplify(mesh, coacd_faces(mesh, method, max_faces), source, warn=False)
        parts, failure = _run_coacd(mesh, settings, limit, f"{source}: CoACD ({method})")
        if parts is None:
            others = " or ".join(f"decompose={m!r}" for m in DECOMPOSE_METHODS if m != method)
            raise ObjectLoadError(
                f"{source}: the {method} CoACD decomposition {failure} (threshold "
                f"{settings['threshold']:g}, at most {settings['max_convex_hull']} pieces, "
                f"{len(mesh.faces)} faces); load it with {others} (e.g. "
                f"load_object(path, decompose='coarse')), or give the pieces as a hull file "
                "(grasp_env.objects.meshes.save_hulls)")
        hulls = tuple(h for h in parts if hull_volume(h) > MIN_HULL_VOLUME)
        if hulls:
            return hulls
    return (np.asarray(hull_mesh(mesh.vertices).vertices),)


# Runs in a fresh interpreter (not a fork: the parent may hold a GL context) that imports
# only numpy and coacd, so it starts in a fraction of a second and can be killed at any time.
_COACD_WORKER = """
import json, os, sys, threading, time
import numpy as np
import coacd
parent = os.getppid()
def orphaned():  # the parent died (even by SIGKILL): nobody waits for this result
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)
threading.Thread(target=orphaned, daemon=True).start()
coacd.set_log_level("error")
with np.load(sys.argv[1]) as data:
    mesh = coacd.Mesh(data["vertices"], data["faces"])
parts = coacd.run_coacd(mesh, **json.loads(sys.argv[3]))
np.savez(sys.argv[2], **{f"hull_{i:04d}": np.asarray(v, float) for i, (v, _) in enumerate(parts)})
"""
# CoACD's search runs on OpenMP threads; one thread makes its order, and so the pieces, the
# same on machines with any number of cores.
_COACD_THREADS = {"OMP_NUM_THREADS": "1", "OMP_DYNAMIC": "false"}


def _run_coacd(
    mesh: trimesh.Trimesh, settings: dict, limit: float | None, label: str
) -> tuple[list[np.ndarray] | None, str]:
    """CoACD's pieces of ``mesh`` (vertex arrays), or None and why not (past ``limit``
    seconds, a crash)."""
    from tqdm import tqdm  # only decompositions need it

    with tempfile.TemporaryDirectory(prefix="pyramid-grasp-coacd-") as folder:
        mesh_file, hulls_file = Path(folder, "mesh.npz"), Path(folder, "hulls.npz")
        np.savez(
            mesh_file,
            vertices=np.asarray(mesh.vertices, dtype=np.float64),
            faces=np.asarray(mesh.faces, dtype=np.int64),
        )
        with open(Path(folder, "stderr.txt"), "w+b") as stderr:
            command = [sys.executable, "-c", _COACD_WORKER, str(mesh_file), str(hulls_file)]
            worker = subprocess.Popen(
                [*command, json.dumps(settings)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=stderr,
                env=os.environ | _COACD_THREADS,
            )
            start = time.monotonic()
            bar = tqdm(desc=label, bar_format="{desc}: {elapsed} (the result does not depend "
                       "on the time it takes)", delay=PROGRESS_DELAY, leave=False)
            try:
                while worker.poll() is None:
                    if limit is not None and time.monotonic() - start > limit:
                        return None, f"did not finish in {limit:g} s"
                    bar.refresh()
                    time.sleep(0.05)
            finally:
                bar.close()
                if worker.poll() is None:  # past the limit, or interrupted (Ctrl-C)
                    worker.kill()
                    worker.wait()
            if worker.returncode != 0:
                stderr.seek(0)
                last = stderr.read().decode(errors="replace").strip().splitlines()[-1:]
                detail = "".join(f": {line}" for line in last)
                return None, f"failed (exit code {worker.returncode}{detail})"
        with np.load(hulls_file) as data:
            return [data[key] for key in sorted(data.files)], ""


def pieces_digest(hulls: tuple[np.ndarray, ...]) -> str:
    """SHA-256 (16 hex digits) of collision pieces' vertex bytes, in order (float64)."""
    digest = hashlib.sha256()
    for hull in hulls:
        digest.update(np.ascontiguousarray(hull, dtype=np.float64).tobytes() + b"\0")
    return digest.hexdigest()[:16]


def convex_pieces(
    mesh: trimesh.Trimesh,
    *,
    method: str = "full",
    threshold: float = DEFAULT_THRESHOLD,
    max_hulls: int = DEFAULT_MAX_HULLS,
    convex_ratio: float = CONVEX_VOLUME_RATIO,
    max_faces: int | None = -1,
    use_cache: bool = True,
    limit: float | None = DECOMPOSE_LIMIT,
    source: str = "mesh",
) -> tuple[tuple[np.ndarray, ...], str]:
    """Convex collision pieces of ``mesh`` and how they were made: its hull if nearly convex
    (``"convex"``), else :func:`decompose` with ``method`` (``"full"``, ``"coarse"``,
    ``"hull"``).

    ``limit`` stops a CoACD run (with an error; None: unbounded); ``source`` names the mesh
    in errors and the progress bar. Results are cached on disk (see :func:`cache_dir`)
    unless ``use_cache`` is False; the limit is not part of the key (it never changes a
    result).
    """
    if is_nearly_convex(mesh, convex_ratio):
        return (np.asarray(hull_mesh(mesh.vertices).vertices),), "convex"
    if method == "hull":
        return decompose(mesh, method="hull", source=source), "hull"
    # Every setting that changes the result is in the key (the mesh is hashed as given,
    # before decompose simplifies it, with the face count it is simplified to, not the -1
    # that asks for it): a cached decomposition is never from other settings.
    settings = sorted(decompose_settings(method, threshold, max_hulls).items())
    key = geometry_hash(mesh, "coacd-3", method, settings, coacd_faces(mesh, method, max_faces))
    cache_file = cache_dir() / f"hulls-{key}.npz"
    if use_cache and cache_file.is_file():
        try:
            return read_hull_file(cache_file)[0], method
        except ObjectLoadError as error:  # truncated by a full disk, edited, not ours ...
            warnings.warn(f"{error}; decomposing {source} again", stacklevel=2)
    hulls = decompose(mesh, method=method, threshold=threshold, max_hulls=max_hulls,
                      max_faces=max_faces, limit=limit, source=source)
    if use_cache:
        save_hulls(cache_file, hulls, method=method)
    return hulls, method


def save_hulls(path: Path, hulls: tuple[np.ndarray, ...], method: str | None = None) -> None:
    """Write hull vertex arrays (and the :func:`decompose` ``method``) to ``path`` atomically."""
    arrays = {f"hull_{i:03d}": np.asarray(h, dtype=np.float64) for i, h in enumerate(hulls)}
    if method is not None:
        arrays["method"] = np.array(method)
    write_atomically(path, lambda handle: np.savez_compressed(handle, **arrays))


def load_hulls(path: Path) -> tuple[np.ndarray, ...]:
    """Read hull vertex arrays written by :func:`save_hulls`, in order.

    Raises :class:`ObjectLoadError` naming the file if it is unreadable (truncated, not a
    hull file) or holds no usable hulls.
    """
    return read_hull_file(path)[0]


def read_hull_file(path: Path) -> tuple[tuple[np.ndarray, ...], str]:
    """The hulls and the :func:`decompose` method (``"coacd"`` if not recorded) of a file
    written by :func:`save_hulls`; :class:`ObjectLoadError` naming it if it is unusable."""
    import zipfile

    try:
        with np.load(path, allow_pickle=False) as data:
            keys = sorted(key for key in data.files if key.startswith("hull_"))
            hulls = tuple(np.asarray(data[key], dtype=np.float64) for key in keys)
            method = str(data["method"]) if "method" in data.files else "coacd"
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as error:
        raise ObjectLoadError(f"{path}: unreadable hull file ({type(error).__name__}: "
                              f"{error})") from error
    if not hulls or any(h.ndim != 2 or h.shape[1] != 3 or len(h) < 4
                        or not np.all(np.isfinite(h)) for h in hulls):
        raise ObjectLoadError(f"{path}: hull file without usable hulls")
    return hulls, method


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
