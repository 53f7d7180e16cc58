"""The labelled-grasp dataset on disk: a directory of ``.npz`` shards plus ``meta.json``.

Layout::

    DIR/meta.json          format version, feature_dim, whatever the generator records
    DIR/shard_00000.npz    one shard of labelled grasp trials
    DIR/shard_00001.npz    ...
    DIR/frames_00000.npz   the frames (RGB-D observations) of shard 0's scenes
    DIR/frames_00001.npz   ...

Every shard holds the arrays named in :data:`SHARD_FIELDS` with one row per grasp trial
(``failure`` only from label version 4 on: :data:`OPTIONAL_FIELDS`). Its frames file holds
the arrays of :data:`FRAME_FIELDS` with one row per scene: the observation every trial of
that scene was planned on, so any evaluator can be trained again from the images
(:func:`load_frames`, :func:`iter_scenes`).
Shards are written atomically (a temporary file in the same directory, then
``os.replace``), so a crash while generating leaves either a whole shard or none; a file
damaged otherwise (a full disk, a copy cut short) is not trusted either: :func:`finished_shards`
reads every shard back and leaves out, with a warning, one that does not load.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import warnings
import zipfile
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.perception.spec import FEATURE_DIM
from grasp_env.util.files import write_atomically

FORMAT_VERSION = 1
META_FILENAME = "meta.json"
_SHARD_PATTERN = re.compile(r"^shard_(\d{5})\.npz$")
MAX_SHARDS = 100_000  # shard_00000 .. shard_99999
FRAMES_COMPRESSLEVEL = 1
FRAME_SIZE = (480, 640)  # rows, columns of a stored frame (the env's Kinect)


@dataclass(frozen=True)
class FieldSpec:
    """How one shard array is stored.

    Attributes:
        dtype: Stored dtype (``"U"`` means any-length unicode string).
        row_shape: Shape of one row; ``None`` entries are filled in at validation time
            (the feature dimension).
        kind: NumPy dtype kinds accepted on input and cast to ``dtype``.
    """

    dtype: Any
    row_shape: tuple
    kind: str


SHARD_FIELDS: dict[str, FieldSpec] = {
    "features": FieldSpec(np.float16, (None,), "f"),
    "labels": FieldSpec(np.uint8, (), "biu"),
    "rectangles": FieldSpec(np.float32, (5,), "fiu"),
    "lift_height": FieldSpec(np.float32, (), "fiu"),
    "scene_seed": FieldSpec(np.int64, (), "iu"),
    "scene_index": FieldSpec(np.int64, (), "iu"),
    "object": FieldSpec("U", (), "U"),
    "scene": FieldSpec("U", (), "U"),
    "randomize": FieldSpec("U", (), "U"),
    "failure": FieldSpec("U", (), "U"),  # the env's failure reason, "" on success
}
# Fields shards of older label versions lack (read, never written, without them).
OPTIONAL_FIELDS = frozenset({"failure"})

FRAME_FIELDS: dict[str, FieldSpec] = {
    "scene_index": FieldSpec(np.int64, (), "iu"),
    "rgb": FieldSpec(np.uint8, (*FRAME_SIZE, 3), "u"),
    "depth": FieldSpec(np.float32, FRAME_SIZE, "f"),
    "intrinsics": FieldSpec(np.float64, (3, 3), "f"),
    # records_digest of the shard these frames belong to (on every row): a frames file is
    # never taken for another shard's, even one of the same scene numbers.
    "shard_digest": FieldSpec("U", (), "U"),
}
# Frames files written before the digest lack it (read without it, bound by scene numbers).
OPTIONAL_FRAME_FIELDS = frozenset({"shard_digest"})


def shard_path(directory: str | os.PathLike, shard_index: int) -> Path:
    """Path of shard number ``shard_index`` inside ``directory``."""
    if not isinstance(shard_index, int | np.integer) or not 0 <= shard_index < MAX_SHARDS:
        raise ValueError(f"shard_index must be an integer in [0, {MAX_SHARDS - 1}], "
                         f"got {shard_index!r}")
    return Path(directory) / f"shard_{int(shard_index):05d}.npz"


def frames_path(directory: str | os.PathLike, shard_index: int) -> Path:
    """Path of the frames file of shard ``shard_index`` inside ``directory``."""
    return shard_path(directory, shard_index).with_name(f"frames_{int(shard_index):05d}.npz")


def _validate_fields(
    records: Mapping[str, Any], fields: Mapping[str, FieldSpec], optional: frozenset,
    feature_dim: int, source: str,
) -> dict[str, np.ndarray]:
    """Check names, dtypes, shapes and lengths; return arrays cast to the stored dtypes."""
    missing = sorted(set(fields) - set(records) - optional)
    extra = sorted(set(records) - set(fields))
    if missing or extra:
        raise ValueError(f"{source}: missing fields {missing}, unexpected fields {extra}")
    out: dict[str, np.ndarray] = {}
    length, first = None, None
    for name, spec in fields.items():
        if name not in records:
            continue
        array = np.asarray(records[name])
        if array.dtype.kind not in spec.kind:
            raise ValueError(
                f"{source}: field '{name}' has dtype {array.dtype}, expected kind(s) "
                f"'{spec.kind}' stored as {np.dtype(spec.dtype)}"
            )
        row_shape = tuple(feature_dim if d is None else d for d in spec.row_shape)
        if array.ndim != 1 + len(row_shape) or array.shape[1:] != row_shape:
            raise ValueError(
                f"{source}: field '{name}' has shape {array.shape}, expected (N, *{row_shape})"
            )
        if length is None:
            length, first = array.shape[0], name
        elif array.shape[0] != length:
            raise ValueError(
                f"{source}: field '{name}' has {array.shape[0]} rows, '{first}' has {length}"
            )
        out[name] = array if spec.dtype == "U" else array.astype(spec.dtype, copy=False)
    if length == 0:
        raise ValueError(f"{source}: a file must hold at least one row")
    return out


def _validate_records(
    records: Mapping[str, Any], feature_dim: int, source: str, optional: frozenset = frozenset()
) -> dict[str, np.ndarray]:
    """A shard's arrays checked and cast (``optional``: the fields it may lack)."""
    out = _validate_fields(records, SHARD_FIELDS, optional, feature_dim, source)
    if not np.isin(out["labels"], (0, 1)).all():
        raise ValueError(f"{source}: labels must be 0 or 1")
    for name in ("features", "rectangles", "lift_height"):
        if not np.isfinite(out[name]).all():
            raise ValueError(f"{source}: field '{name}' holds NaN or inf (after casting)")
    return out


def write_shard(
    directory: str | os.PathLike,
    shard_index: int,
    records: Mapping[str, np.ndarray],
    feature_dim: int = FEATURE_DIM,
) -> Path:
    """Validate ``records`` and write them atomically as shard ``shard_index``.

    Args:
        directory: Dataset directory (created if missing).
        shard_index: Shard number, 0..99999; an existing shard of that number is replaced.
        records: One array per name in :data:`SHARD_FIELDS`, all with the same length N.
            Floats are cast to the stored dtypes (features to float16).
        feature_dim: Expected length of one feature vector.

    Returns:
        The path of the written shard.

    Raises:
        ValueError: A field is missing, has the wrong dtype kind, shape or length, labels
            are not 0/1, or float fields are not finite.
    """
    path = shard_path(directory, shard_index)
    arrays = _validate_records(records, feature_dim, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda file: np.savez(file, **arrays))
    return path


def records_digest(records: Mapping[str, Any], feature_dim: int = FEATURE_DIM) -> str:
    """SHA-256 of a shard's arrays as stored (validated and cast, in :data:`SHARD_FIELDS`
    order, dtype and shape included): what a frames file names as its shard."""
    arrays = _validate_records(records, feature_dim, "records", OPTIONAL_FIELDS)
    digest = hashlib.sha256()
    for name, array in arrays.items():
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def check_frames_belong(directory: str | os.PathLike, shard_index: int,
                        shard: Mapping[str, np.ndarray],
                        frames: Mapping[str, np.ndarray]) -> None:
    """Raise ValueError, naming the frames file, unless ``frames`` are those of ``shard``
    (shard ``shard_index``'s arrays): the same scenes and, where the file records it, the
    shard's digest (a frames file copied from another dataset holds other images)."""
    path = frames_path(directory, shard_index)
    scenes = np.unique(shard["scene_index"])
    if not np.array_equal(np.sort(frames["scene_index"]), scenes):
        raise ValueError(f"{path}: scenes {frames['scene_index'].tolist()}, its shard's rows "
                         f"hold {scenes.tolist()}")
    if "shard_digest" in frames:
        held = set(frames["shard_digest"].tolist())
        if held != {records_digest(shard, shard["features"].shape[1])}:
            raise ValueError(f"{path}: these frames belong to another shard than "
                             f"{shard_path(directory, shard_index).name} (another dataset's, "
                             "copied?): its trials were not planned on them")


def _validate_frames(frames: Mapping[str, Any], source: str) -> dict[str, np.ndarray]:
    out = _validate_fields(frames, FRAME_FIELDS, OPTIONAL_FRAME_FIELDS, 0, source)
    if len(np.unique(out["scene_index"])) != len(out["scene_index"]):
        raise ValueError(f"{source}: a scene_index appears twice")
    for name in ("depth", "intrinsics"):
        if not np.isfinite(out[name]).all():
            raise ValueError(f"{source}: field '{name}' holds NaN or inf")
    return out


def encode_frames(frames: Mapping[str, np.ndarray]) -> bytes:
    """A shard's frames (one array per name in :data:`FRAME_FIELDS`, one row per scene)
    validated and compressed into the bytes of a frames file: a worker encodes, the writing
    process only writes (:func:`write_frames`).

    The file is what ``np.savez_compressed`` writes (a deflated zip of ``.npy`` members,
    read by ``np.load``), at zlib level :data:`FRAMES_COMPRESSLEVEL`: the noisy depth
    compresses little better at numpy's level 6, at several times the cost."""
    arrays = _validate_frames(frames, "frames")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED,
                         compresslevel=FRAMES_COMPRESSLEVEL) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.ascontiguousarray(array),
                                          allow_pickle=False)
    return buffer.getvalue()


def write_frames(directory: str | os.PathLike, shard_index: int,
                 frames: Mapping[str, np.ndarray] | bytes) -> Path:
    """Write shard ``shard_index``'s frames file atomically, from the arrays or from
    :func:`encode_frames`'s bytes (checked by reading them back)."""
    path = frames_path(directory, shard_index)
    content = frames if isinstance(frames, bytes) else encode_frames(frames)
    _read_frames(io.BytesIO(content), str(path))
    write_atomically(path, content)
    return path


def _read_frames(source, name: str) -> dict[str, np.ndarray]:
    try:
        with np.load(source, allow_pickle=False) as archive:
            frames = {key: archive[key] for key in archive.files}
    except FileNotFoundError:
        raise ValueError(f"{name}: frames file not found (datasets of label version 4 and "
                         "later have one per shard)") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise ValueError(f"{name}: truncated or corrupt frames file ({error})") from None
    return _validate_frames(frames, name)


def read_frames(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load and validate one frames file; raises ValueError naming it."""
    return _read_frames(path, str(path))


def load_frames(directory: str | os.PathLike, shard_index: int) -> dict[str, np.ndarray]:
    """The frames of shard ``shard_index``: ``scene_index (S,)`` int64, ``rgb (S, 480, 640, 3)``
    uint8, ``depth (S, 480, 640)`` float32 (exactly the observation the trials' rectangles
    were chosen on) and ``intrinsics (S, 3, 3)`` float64.

    Raises:
        ValueError: The file is missing (a dataset older than label version 4), truncated
            or malformed; the message names it.
    """
    return read_frames(frames_path(directory, shard_index))


def iter_scenes(directory: str | os.PathLike
                ) -> Iterator[tuple[dict[str, np.ndarray], dict[str, np.ndarray]]]:
    """Every scene of a dataset, in shard and scene order, as ``(observation, trials)``.

    ``observation`` is ``{"rgb", "depth", "intrinsics"}`` as the env gives it (intrinsics
    float32); ``trials`` holds the shard fields of that scene's rows. One shard is in
    memory at a time.

    Raises:
        ValueError: As :func:`load_dataset`, or a shard's frames file is missing or does
            not hold exactly the scenes of its rows.
    """
    directory = _dataset_directory(directory)
    for index in sorted(_shard_files(directory)):
        shard = read_shard(shard_path(directory, index))
        frames = load_frames(directory, index)
        check_frames_belong(directory, index, shard, frames)
        for k, scene in enumerate(frames["scene_index"]):
            mask = shard["scene_index"] == scene
            observation = {"rgb": frames["rgb"][k], "depth": frames["depth"][k],
                           "intrinsics": frames["intrinsics"][k].astype(np.float32)}
            yield observation, {name: array[mask] for name, array in shard.items()}


def _shard_files(directory: Path) -> set[int]:
    """Indices of the files named like shards in ``directory``, whatever they hold."""
    if not directory.is_dir():
        return set()
    found = (_SHARD_PATTERN.match(p.name) for p in directory.iterdir())
    return {int(m.group(1)) for m in found if m}


def finished_shards(
    directory: str | os.PathLike,
    expected_rows: Callable[[int], int] | None = None,
    feature_dim: int | None = None,
    with_frames: bool = False,
) -> set[int]:
    """Indices of the complete shards in ``directory`` (empty set if it does not exist).

    Every ``shard_NNNNN.npz`` is read back and validated (as :func:`read_shard` does): one
    that is truncated or corrupt, has other arrays or ``feature_dim``, or holds another number
    of records than ``expected_rows(index)`` says is left out with a warning naming it, so a
    resume regenerates it rather than counting it done and failing on it later. With
    ``with_frames``, so is one whose frames file is missing, damaged or holds other scenes.
    """
    directory = Path(directory)
    good = set()
    for index in sorted(_shard_files(directory)):
        path = shard_path(directory, index)
        try:
            shard = read_shard(path, feature_dim)
            rows = len(shard["labels"])
            if expected_rows is not None and rows != expected_rows(index):
                raise ValueError(f"{path}: {rows} records, expected {expected_rows(index)}")
            if with_frames:
                frames = load_frames(directory, index)
                if not np.array_equal(np.sort(frames["scene_index"]),
                                      np.unique(shard["scene_index"])):
                    raise ValueError(f"{frames_path(directory, index)}: other scenes than "
                                     f"its shard's")
        except ValueError as error:
            warnings.warn(f"{error}; treating shard {index} as missing", stacklevel=2)
            continue
        good.add(index)
    return good


def write_meta(directory: str | os.PathLike, meta: Mapping[str, Any] | None = None) -> Path:
    """Write ``meta.json`` atomically; ``format_version`` and ``feature_dim`` are filled in.

    Args:
        directory: Dataset directory (created if missing).
        meta: JSON-serialisable entries to record (generator settings, object list...).
            ``feature_dim`` defaults to :data:`FEATURE_DIM`.
    """
    meta = dict(meta or {})
    if "format_version" in meta and meta["format_version"] != FORMAT_VERSION:
        raise ValueError(
            f"meta format_version must be {FORMAT_VERSION}, got {meta['format_version']!r}"
        )
    meta["format_version"] = FORMAT_VERSION
    meta.setdefault("feature_dim", FEATURE_DIM)
    if not isinstance(meta["feature_dim"], int) or meta["feature_dim"] <= 0:
        raise ValueError(f"meta feature_dim must be a positive int, got {meta['feature_dim']!r}")
    text = json.dumps(meta, indent=2, sort_keys=True)  # raises TypeError if not serialisable
    path = Path(directory) / META_FILENAME
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda file: file.write(text.encode()))
    return path


def read_meta(directory: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``meta.json``.

    Raises:
        ValueError: The file is missing, not valid JSON, or of another format version.
    """
    path = Path(directory) / META_FILENAME
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: dataset meta file not found") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not readable JSON ({error})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: format_version {meta.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    if not isinstance(meta.get("feature_dim"), int):
        raise ValueError(f"{path}: missing integer 'feature_dim'")
    return meta


def labelling_hands(directories) -> list[dict[str, Any]]:
    """The robots and hands whose lifts labelled the datasets at ``directories`` (one path
    or several), once each: ``{"robot": name, "hand": its numbers in metres}`` from each
    ``meta.json`` (a dataset made before ``--robot`` was the gantry's). Weight files trained
    on them record it."""
    from grasp_env.robots import make_robot

    paths = [directories] if isinstance(directories, str | os.PathLike) else directories
    found: list[dict[str, Any]] = []
    for directory in paths:
        config = read_meta(directory).get("config") or {}
        robot = config.get("robot", "gantry")
        entry = {"robot": robot, "hand": config.get("hand") or make_robot(robot).hand.as_dict()}
        if entry not in found:
            found.append(entry)
    return found


def read_shard(path: str | os.PathLike, feature_dim: int | None = None) -> dict[str, np.ndarray]:
    """Load and validate one shard file.

    Args:
        path: The shard's ``.npz`` file.
        feature_dim: Expected feature length; ``None`` takes it from the file.

    Raises:
        ValueError: The file is unreadable, truncated, or its arrays are malformed;
            the message names the file.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            records = {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: shard file not found") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise ValueError(f"{path}: truncated or corrupt shard ({error})") from None
    features = records.get("features")
    if feature_dim is None:
        if features is None or features.ndim != 2:
            raise ValueError(f"{path}: 'features' missing or not 2-D")
        feature_dim = features.shape[1]
    return _validate_records(records, feature_dim, str(path), OPTIONAL_FIELDS)


def load_dataset(directory: str | os.PathLike) -> dict[str, np.ndarray]:
    """Concatenate every shard in ``directory`` (in index order) into one dict of arrays.

    ``meta.json`` is checked when present; its ``feature_dim`` must match the shards'.

    Raises:
        ValueError: The directory is missing or holds no shards, a shard is truncated or
            corrupt, or shards disagree on the feature dimension; the message names the file.
    """
    directory = _dataset_directory(directory)
    indices = sorted(_shard_files(directory))  # a bad one raises below, naming it
    if not indices:
        raise ValueError(f"{directory}: no shard_NNNNN.npz files in the dataset directory")
    feature_dim = None
    if (directory / META_FILENAME).exists():
        feature_dim = read_meta(directory)["feature_dim"]
    parts = []
    for index in indices:
        shard = read_shard(shard_path(directory, index), feature_dim)
        feature_dim = shard["features"].shape[1]
        parts.append(shard)
    common = [name for name in SHARD_FIELDS if all(name in p for p in parts)]
    return {name: np.concatenate([p[name] for p in parts]) for name in common}


def trial_fields(directory: str | os.PathLike, names) -> dict[str, np.ndarray]:
    """The per-trial arrays ``names`` of every shard in ``directory`` (in index order), read
    without the features, for checks to make before any work; a name no shard holds is left
    out.

    Raises:
        ValueError: The directory is missing or holds no shards, or a shard is unreadable.
    """
    directory = _dataset_directory(directory)
    indices = sorted(_shard_files(directory))
    if not indices:
        raise ValueError(f"{directory}: no shard_NNNNN.npz files in the dataset directory")
    parts: dict[str, list] = {name: [] for name in names}
    for index in indices:
        path = shard_path(directory, index)
        try:
            with np.load(path, allow_pickle=False) as archive:
                for name in names:
                    if name in archive.files:
                        parts[name].append(archive[name])
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
            raise ValueError(f"{path}: truncated or corrupt shard ({error})") from None
    return {name: np.concatenate(values) for name, values in parts.items()
            if len(values) == len(indices)}


def _dataset_directory(directory: str | os.PathLike) -> Path:
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"{directory}: dataset directory not found")
    return directory
