"""Reading and writing the Cornell grasping dataset layout.

What the files look like (dataset readme ``readmeRawData.txt``, the PCL
documentation of PCD v.7, and the public loaders of Lenz et al. and GG-CNN):

``pcdNNNNr.png``
    The RGB image, 640 x 480.
``pcdNNNN.txt``
    A point cloud in PCD v.7 ASCII. The header is a comment line
    ``# .PCD v.7 - Point Cloud Data file format`` then ``FIELDS x y z rgb
    index``, ``SIZE 4 4 4 4 4``, ``TYPE F F F F U``, ``COUNT 1 1 1 1 1``,
    ``WIDTH n``, ``HEIGHT 1``, ``VIEWPOINT 0 0 0 1 0 0 0``, ``POINTS n`` and
    ``DATA ascii``; then one row per pixel that has a reading, e.g.
    ``1924.064 -647.111 -119.4176 0 25547``. Coordinates are in millimetres
    (printed with 7 significant digits). ``index`` encodes the pixel:
    ``row = index // 640``, ``col = index % 640`` (0-based; the readme gives
    the 1-based MATLAB form). Pixels without a reading have no row.
``pcdNNNNcpos.txt`` / ``pcdNNNNcneg.txt``
    Positive / negative grasp rectangles, four consecutive lines ``x y`` (one
    corner each, image pixels, floats) per rectangle. The first edge
    ``p0 -> p1`` lies along the gripper closing direction. A few real label
    files contain ``NaN NaN`` corners; such rectangles are skipped with a
    warning.

Frames and units. Cornell's own clouds are in the frame of the robot's base
("global space"), so their ``z`` is not a camera depth: Lenz et al. read the
third column, GG-CNN uses the range ``|(x, y, z)| / 1000``. The clouds this
module writes are in the camera's OpenCV frame (x right, y down, z forward),
so planar depth is exactly ``z``. :func:`read_cornell_scene` therefore takes
``depth_from="z"`` (default; depth = ``z / 1000`` metres) or ``"range"``
(depth = ``|(x, y, z)| / 1000`` metres, for the original data).

Colour in the cloud. PCL packs colour as ``(r << 16) | (g << 8) | b`` in a
4-byte ``rgb`` field; in ASCII files it prints that integer value (the PCL
format example shows ``4.2108e+06`` = ``0x404040``). The original Cornell
clouds carry ``0`` there and keep colour only in the PNG. We write the packed
integer (below 2**24, hence exact in float32), and always read colour from
the PNG. :func:`pack_rgb` / :func:`unpack_rgb` convert.
"""

import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from grasp_env.geometry.camera import deproject
from grasp_env.geometry.metrics import as_rectangles
from grasp_env.geometry.rectangles import rectangle_corners, rectangle_from_corners
from grasp_env.util.files import write_atomically

PCD_FIELDS = ("x", "y", "z", "rgb", "index")
MM_PER_M = 1000.0
_NAME_PATTERN = re.compile(r"^pcd(\d{4})r\.png$")


class CornellFileError(ValueError):
    """A Cornell dataset file is missing or does not follow the format."""

    def __init__(self, path, problem: str):
        self.path = Path(path)
        super().__init__(f"{self.path}: {problem}")


class CornellPaths(NamedTuple):
    """The four files of one Cornell scene."""

    image: Path
    point_cloud: Path
    positives: Path
    negatives: Path


@dataclass(frozen=True)
class CornellScene:
    """One scene of the Cornell layout, in this package's conventions.

    Attributes
    ----------
    rgb : numpy.ndarray
        ``(480, 640, 3)`` uint8, RGB channel order.
    depth : numpy.ndarray
        ``(480, 640)`` float32 metres; 0 where the cloud has no point.
    positives, negatives : numpy.ndarray
        ``(N, 5)`` / ``(M, 5)`` rectangles ``[cx, cy, angle, width, height]``.
    name : str
        File stem, e.g. ``"pcd0100"``.
    index : int
        The ``NNNN`` number.
    """

    rgb: np.ndarray
    depth: np.ndarray
    positives: np.ndarray
    negatives: np.ndarray
    name: str
    index: int


def scene_name(index: int) -> str:
    """The stem ``pcdNNNN`` of scene ``index`` (0 to 9999)."""
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise ValueError(f"Cornell index must be an integer, got {index!r}")
    if not 0 <= index <= 9999:
        raise ValueError(f"Cornell index must be in [0, 9999], got {index}")
    return f"pcd{int(index):04d}"


def cornell_paths(directory, index: int) -> CornellPaths:
    """Paths of the image, cloud and label files of scene ``index`` in ``directory``."""
    stem = Path(directory) / scene_name(index)
    return CornellPaths(
        image=stem.with_name(stem.name + "r.png"),
        point_cloud=stem.with_name(stem.name + ".txt"),
        positives=stem.with_name(stem.name + "cpos.txt"),
        negatives=stem.with_name(stem.name + "cneg.txt"),
    )


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """PCL colour packing ``(r << 16) | (g << 8) | b`` of ``(..., 3)`` uint8 colours."""
    c = np.asarray(rgb).astype(np.uint32)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


def unpack_rgb(packed) -> np.ndarray:
    """Inverse of :func:`pack_rgb`: ``(...)`` packed values to ``(..., 3)`` uint8."""
    p = np.asarray(packed).astype(np.uint32)
    return np.stack([(p >> 16) & 0xFF, (p >> 8) & 0xFF, p & 0xFF], axis=-1).astype(np.uint8)


# ----------------------------------------------------------------------------- reading


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise CornellFileError(path, "file is missing") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CornellFileError(path, f"cannot be read as ASCII text ({error})") from error


def read_image(path) -> np.ndarray:
    """Read a ``pcdNNNNr.png`` as ``(H, W, 3)`` uint8 RGB."""
    path = Path(path)
    if not path.is_file():
        raise CornellFileError(path, "file is missing")
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise CornellFileError(path, "not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _parse_pcd_header(path: Path, lines: list[str]) -> tuple[dict[str, list[str]], int]:
    """Header entries (keyword -> values) and the number of header lines."""
    header: dict[str, list[str]] = {}
    for number, line in enumerate(lines):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        header[words[0].upper()] = words[1:]
        if words[0].upper() == "DATA":
            return header, number + 1
    raise CornellFileError(path, "PCD header has no DATA line")


def read_point_cloud(path) -> np.ndarray:
    """Read a Cornell PCD ASCII cloud; returns ``(n, 5)`` float64 rows ``x y z rgb index``."""
    path = Path(path)
    lines = _read_text(path).splitlines()
    header, start = _parse_pcd_header(path, lines)
    fields = tuple(header.get("FIELDS", ()))
    if fields != PCD_FIELDS:
        raise CornellFileError(path, f"PCD FIELDS must be {' '.join(PCD_FIELDS)}, got {fields}")
    if header["DATA"] != ["ascii"]:
        raise CornellFileError(path, f"only 'DATA ascii' is supported, got {header['DATA']}")
    data = [line for line in lines[start:] if line.strip()]
    if not data:
        rows = np.zeros((0, len(PCD_FIELDS)))
    else:
        try:
            rows = np.loadtxt(data, dtype=np.float64, ndmin=2)
        except ValueError as error:
            raise CornellFileError(path, f"bad point data ({error})") from error
    if rows.shape[1] != len(PCD_FIELDS):
        raise CornellFileError(
            path, f"point rows have {rows.shape[1]} values, not {len(PCD_FIELDS)}"
        )
    declared = header.get("POINTS")
    if declared is not None and (len(declared) != 1 or declared[0] != str(len(rows))):
        raise CornellFileError(path, f"header declares POINTS {declared} but has {len(rows)} rows")
    return rows


def depth_from_point_cloud(
    rows: np.ndarray, shape: tuple[int, int], depth_from: str = "z", path=None
) -> np.ndarray:
    """Depth image (metres, float32, 0 = no reading) from cloud rows ``x y z rgb index``.

    ``depth_from="z"`` uses the z column (planar depth in a camera-frame
    cloud); ``"range"`` uses the distance of the point from the origin.
    Points with NaN coordinates count as no reading.
    """
    _check_depth_from(depth_from)
    height, width = shape
    index = rows[:, 4]
    bad = (index != np.round(index)) | (index < 0) | (index >= height * width)
    if bad.any():
        raise CornellFileError(
            path or "point cloud",
            f"index {index[bad][0]!r} is not a pixel of a {width}x{height} image",
        )
    if depth_from == "z":
        millimetres = rows[:, 2]
    else:
        millimetres = np.linalg.norm(rows[:, :3], axis=1)
    # PCL marks invalid points with NaN coordinates: they are "no reading" like a missing row.
    valid = np.isfinite(millimetres)
    depth = np.zeros(height * width, dtype=np.float32)
    depth[index[valid].astype(np.int64)] = millimetres[valid] / MM_PER_M
    return depth.reshape(height, width)


def _check_depth_from(depth_from: str) -> None:
    if depth_from not in ("z", "range"):
        raise ValueError(f"depth_from must be 'z' or 'range', got {depth_from!r}")


def read_rectangles(path) -> np.ndarray:
    """Read a ``cpos``/``cneg`` file; returns ``(N, 5)`` rectangles in our convention.

    Rectangles with a non-finite corner, or with a zero-length edge, are
    skipped with a :class:`UserWarning`.
    """
    path = Path(path)
    lines = [line for line in _read_text(path).splitlines() if line.strip()]
    if len(lines) % 4:
        raise CornellFileError(path, f"{len(lines)} corner lines are not groups of 4")
    try:
        corners = np.array([[float(v) for v in _two_words(line)] for line in lines])
    except ValueError as error:
        raise CornellFileError(path, f"bad corner line ({error})") from error
    corners = corners.reshape(-1, 4, 2)
    rectangles = rectangle_from_corners(corners).reshape(-1, 5)
    usable = np.isfinite(corners).all(axis=(1, 2)) & (rectangles[:, 3] > 0) & (rectangles[:, 4] > 0)
    if not usable.all():
        skipped = np.flatnonzero(~usable).tolist()
        warnings.warn(
            f"{path}: skipped rectangles {skipped} (NaN or degenerate corners)",
            stacklevel=2,
        )
    return rectangles[usable]


def _two_words(line: str) -> list[str]:
    words = line.split()
    if len(words) != 2:
        raise ValueError(f"expected 'x y', got {line!r}")
    return words


def read_cornell_scene(directory, index: int, depth_from: str = "z") -> CornellScene:
    """Read scene ``index`` from a Cornell-layout ``directory``.

    Parameters
    ----------
    directory
        Folder that holds ``pcdNNNNr.png``, ``pcdNNNN.txt``,
        ``pcdNNNNcpos.txt`` and ``pcdNNNNcneg.txt``.
    index
        The scene number ``NNNN``.
    depth_from
        ``"z"`` (camera-frame clouds, as written by
        :func:`write_cornell_scene`) or ``"range"`` (the original Cornell
        clouds, in the robot-base frame). Both convert millimetres to metres.

    Raises
    ------
    CornellFileError
        A file is missing or garbled; the message names it.
    """
    _check_depth_from(depth_from)
    paths = cornell_paths(directory, index)
    rgb = read_image(paths.image)
    rows = read_point_cloud(paths.point_cloud)
    depth = depth_from_point_cloud(rows, rgb.shape[:2], depth_from, paths.point_cloud)
    return CornellScene(
        rgb=rgb,
        depth=depth,
        positives=read_rectangles(paths.positives),
        negatives=read_rectangles(paths.negatives),
        name=scene_name(index),
        index=int(index),
    )


def cornell_indices(directory) -> list[tuple[Path, int]]:
    """``(folder, index)`` of every ``pcdNNNNr.png`` under ``directory`` (recursively), sorted."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CornellFileError(directory, "is not a directory")
    found = []
    for image in directory.rglob("pcd*r.png"):
        match = _NAME_PATTERN.match(image.name)
        if match:
            found.append((image.parent, int(match.group(1))))
    return sorted(found, key=lambda item: (item[1], str(item[0])))


def iter_cornell(directory, depth_from: str = "z") -> Iterator[CornellScene]:
    """Yield every scene under ``directory`` (the real dataset sits in sub-folders 01..10)."""
    _check_depth_from(depth_from)
    for folder, index in cornell_indices(directory):
        yield read_cornell_scene(folder, index, depth_from)


# ----------------------------------------------------------------------------- writing


def point_cloud_text(rgb: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray) -> str:
    """PCD v.7 ASCII text of the camera-frame cloud of every pixel with ``depth > 0``."""
    height, width = depth.shape
    rows, cols = np.nonzero(np.isfinite(depth) & (depth > 0))
    pixels = np.stack([cols, rows], axis=-1).astype(np.float64)
    points_mm = deproject(pixels, depth[rows, cols], intrinsics) * MM_PER_M
    n = len(rows)
    header = (
        "# .PCD v.7 - Point Cloud Data file format\n"
        f"FIELDS {' '.join(PCD_FIELDS)}\n"
        "SIZE 4 4 4 4 4\n"
        "TYPE F F F F U\n"
        "COUNT 1 1 1 1 1\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
    )
    # Packed colour (< 2**24) and index are integers, exact in float64 and printed with %d.
    table = np.column_stack([points_mm, pack_rgb(rgb[rows, cols]), rows * width + cols]).astype(
        np.float64
    )
    # One C-level format call for the whole table instead of a Python loop per point.
    return header + ("%.7g %.7g %.7g %d %d\n" * n) % tuple(table.ravel().tolist())


def rectangles_text(rectangles: np.ndarray) -> str:
    """Cornell label text: four ``x y`` corner lines per rectangle."""
    corners = rectangle_corners(rectangles).reshape(-1, 2)
    return ("%.4f %.4f\n" * len(corners)) % tuple(corners.ravel())


def write_cornell_scene(
    directory,
    index: int,
    rgb,
    depth,
    intrinsics,
    positives,
    negatives,
) -> CornellPaths:
    """Write one scene in the Cornell layout; each file is replaced atomically.

    ``directory`` is the output folder (created if missing); the other parameters are those
    of :func:`cornell_scene_files`.

    Returns
    -------
    CornellPaths
        The files written.
    """
    return write_cornell_files(
        directory, index, cornell_scene_files(index, rgb, depth, intrinsics, positives, negatives))


def write_cornell_files(directory, index: int, files: tuple[bytes, bytes, bytes, bytes]
                        ) -> CornellPaths:
    """Write the four encoded files of scene ``index`` (:func:`cornell_scene_files`), each
    replaced atomically, into ``directory`` (created if missing)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = cornell_paths(directory, index)
    for path, content in zip(paths, files, strict=True):
        write_atomically(path, content)
    return paths


def cornell_scene_files(index: int, rgb, depth, intrinsics, positives, negatives
                        ) -> tuple[bytes, bytes, bytes, bytes]:
    """The contents of one scene's four Cornell files, in :class:`CornellPaths` order.

    Encoding is most of the cost of writing a scene (the ASCII cloud), so dataset workers
    call this and hand the bytes to the one process that writes files.

    Parameters
    ----------
    index
        Scene number ``NNNN`` (0 to 9999).
    rgb
        ``(H, W, 3)`` uint8 RGB image (Cornell: 480 x 640).
    depth
        ``(H, W)`` planar depth in metres; pixels that are 0 or not finite
        have no reading and get no cloud row.
    intrinsics
        ``3 x 3`` pinhole matrix ``K`` of the camera (OpenCV convention).
    positives, negatives
        ``(N, 5)`` / ``(M, 5)`` rectangles; either may be empty.
    """
    name = scene_name(index)
    rgb = np.asarray(rgb)
    depth = np.asarray(depth, dtype=np.float64)
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth shape {depth.shape} does not match rgb {rgb.shape[:2]}")
    if (depth < 0).any():
        raise ValueError("depth has negative values")
    if intrinsics.shape != (3, 3) or not np.isfinite(intrinsics).all() or intrinsics[0, 0] <= 0:
        raise ValueError(f"intrinsics must be a finite 3x3 pinhole matrix, got {intrinsics}")
    positives = as_rectangles(positives, "positives")
    negatives = as_rectangles(negatives, "negatives")

    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"could not encode the image of {name} as PNG")
    return (png.tobytes(), point_cloud_text(rgb, depth, intrinsics).encode("ascii"),
            rectangles_text(positives).encode("ascii"), rectangles_text(negatives).encode("ascii"))
