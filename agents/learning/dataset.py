"""Label grasp rectangles with our own simulator.

    python -m agents.dataset --scenes 120 --trials-per-scene 64 --out data/grasps

Each scene (object, seed) is reset and rendered once; then every candidate rectangle
is executed on the *same* settled state, restored in the simulator, and labelled by
lift success. Candidates mix the object's reference grasps, perturbations of them
(position, angle, width) and rectangles sampled over the object, so that positives
and negatives are both well represented.

Output, in ``--out``:

* ``shard_NNNNN.npz``: ``--scenes-per-shard`` scenes each (see :mod:`agents.learning.shards`):
  features, labels, failure reasons, rectangles, lift heights, objects, scene seeds and
  indices, scene kinds and looks;
* ``frames_NNNNN.npz``: the RGB-D frame (and intrinsics) of each of the shard's scenes,
  exactly the observation its rectangles were chosen on (:func:`shards.load_frames`,
  :func:`shards.iter_scenes`), so any evaluator can be trained again from the images;
* ``cornell/pcdNNNNr.png``, ``pcdNNNN.txt``, ``pcdNNNNcpos.txt``, ``pcdNNNNcneg.txt``:
  every scene in the Cornell grasping dataset layout (:mod:`agents.learning.cornell`);
* ``meta.json``: the arguments, the label version, the objects resolved from ``--objects``
  and the split asked for; a rerun with the same arguments resumes, skipping
  finished shards (each read back first: a truncated or corrupt one is made again, with a
  warning), and a rerun with different ones is refused;
* ``.lock``: held while a run writes, so that a second run on the same ``--out`` exits at
  once instead of writing the same shards beside it.

One task labels one shard (``--workers`` at once, on this machine's processes or, with
``--backend ray [--address ...]``, on a Ray cluster: :mod:`grasp_env.util.backends`); it returns the
shard's records and encoded Cornell files, and this process alone writes them, atomically,
as tasks finish. A shard's content depends only on its scenes' seeds, so every backend and
worker count writes the same arrays.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import time
import warnings
from contextlib import ExitStack, closing, contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Literal

import numba
import numpy as np
from tqdm import tqdm

from agents.learning import shards
from agents.learning.cornell import cornell_scene_files, write_cornell_files
from agents.learning.resume import check_resumable
from agents.perception.channels import channel_map
from agents.perception.patches import patch_features
from agents.perception.spec import FEATURE_DIM
from grasp_env._gl import check_renderer
from grasp_env.cli import parse, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.geometry.rectangles import wrap_angle
from grasp_env.objects import list_objects, load_object
from grasp_env.objects.splits import generated_seed, resolve_objects, split_of
from grasp_env.robots import available_robots, make_robot
from grasp_env.robots.motion import sleep_at_rest
from grasp_env.sensors import available_depth_models
from grasp_env.util.backends import check_backend, run_tasks
from grasp_env.util.files import check_output_dir, exclusive_lock
from grasp_env.util.threads import calling_thread_only

# Bumped whenever the same options would label other candidates or outcomes. 2: reference
# grasps checked against collision, ordered best first and projected at the surface the
# grasp script reads (shards made before are refused on resume). 3: the textured look of
# the objects and the table, the scene kind (single, pile, packed) and the randomization of
# every trial. 4: each trial's failure reason, the frames of every scene, --objects as a
# split spec (default: the train split). 5: parked clutter objects sleep through the trials
# (gravity compensation in place of their applied force, grasp_env.robots.motion.sleep_at_rest):
# with fewer bodies awake MuJoCo's arithmetic is not bit for bit the same (1,536-trial mix
# sample: 0 labels differ, 1 lift height by 3e-5 m).
LABELS_VERSION = 5
SCENES = ("single", "pile", "packed", "mix")
LOOKS = ("none", "light", "full", "mix")
MAX_SEED = 2**63 - 1  # scene seeds are stored as int64
# Bounds of the integer options: beyond them a run is a typo (or an allocation no machine has).
_INTEGER_RANGES = {
    "scenes": (1, MAX_SEED),
    "trials_per_scene": (1, 100_000),
    "scenes_per_shard": (1, 100_000),
    "workers": (1, 4096),
    "clutter_objects": (1, 100),
    "seed": (0, MAX_SEED),
}
# --scene mix: scene i is MIX[i % 6]; a clutter trial costs about four single-object ones,
# so a third of the scenes in clutter is about two thirds of the labelling time.
MIX = ("single", "pile", "single", "packed", "single", "single")
# Fractions of a scene's trials by kind of candidate (the rest: sampled over the object).
REFERENCE_SHARE, PERTURBED_SHARE, TABLE_SHARE = 0.15, 0.45, 0.05
# Rectangles sampled over the object: about the 4 cm pads seen from 0.8 m (fx = 525) across,
# and widths spanning the search agents' sizes (agents.search.space.DEFAULT_SIZES), a little
# beyond on both sides. (learning does not import search, so these are the dataset's own.)
JAW_HEIGHT_PX = 28.0
SAMPLED_WIDTH_PX = (30.0, 72.0)
SCENE_BAR_TRIALS = 500  # a scene of at least this many trials shows its own progress
OBJECT_ABOVE_TABLE = 0.008  # metres: depth this much nearer than the table is "object"


@dataclass(frozen=True)
class DatasetConfig:
    """Label grasp rectangles with the simulator (python -m agents.dataset).

    Every option but --out, --workers, --backend and --address defines the dataset and is
    recorded in meta.json; a rerun with the same ones resumes (on any backend).
    """

    scenes: int
    """Number of scenes (one object each, objects taken in turn)."""
    trials_per_scene: int
    """Rectangles executed per scene."""
    out: Annotated[Path, shared("out", "data/grasps")] = Path("data/grasps")
    # Single scenes take --objects in turn; clutter scenes draw theirs from them.
    objects: Annotated[tuple[str, ...], shared("objects", "train")] = ("train",)
    allow_test_objects: bool = False
    """Let test-split and test-range generated (gen:*) objects in: a training set must never
    hold them (meta.json records the choice). Generated training objects (gen-train:*) need
    no flag."""
    scene: Literal["single", "pile", "packed", "mix"] = "single"
    """single: one object (PyramidGrasp-v0); pile or packed: clutter (PyramidGraspClutter-v0);
    mix: single, pile, single, packed, single, single in turn."""
    clutter_objects: int = 5
    """Objects in a clutter scene."""
    randomize: Literal["none", "light", "full", "mix"] = "none"
    """The env's randomization preset (grasp_env.randomization); mix: plain and full in turn
    (with --scene mix, each scene kind both ways)."""
    seed: int = 0
    """Base seed: scene i uses seed + i for the env and the candidate sampler."""
    scenes_per_shard: int = 4
    """Scenes written together in one shard (the unit of resume)."""
    workers: Annotated[int, shared("workers", "1")] = 1  # shards labelled at once
    backend: Annotated[Literal["local", "ray"], shared("backend", "local")] = "local"
    address: Annotated[str | None, shared("address", "a new local Ray instance")] = None
    depth_noise: str = "kinect"
    """The env's depth model (see grasp_env.sensors)."""
    # --robot: its lifts label the rectangles; meta.json records its hand, and the weights
    # trained on the dataset carry it.
    robot: Annotated[str, shared("robot", "gantry")] = "gantry"
    cornell: bool = True
    """Also write each scene in the Cornell layout."""
    sleep_tolerance: float = 0.01
    """Bodies at rest below this speed (m/s, rad/s) sleep during the trials, untouched
    (grasp_env.robots.motion.sleep_at_rest: about 2x cheaper trials); 0: every body is simulated
    throughout (the path before it)."""

    def check(self) -> None:
        """Raise ValueError on options no dataset could be made with (before any work)."""
        for name, (low, high) in _INTEGER_RANGES.items():
            value = getattr(self, name)
            option = f"--{name.replace('_', '-')}"
            if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
                raise ValueError(f"{option} must be an integer, got {value!r}")
            if not low <= value <= high:
                raise ValueError(f"{option} must be in [{low}, {high}], got {value}")
        if self.seed + self.scenes - 1 > MAX_SEED:
            raise ValueError(f"--seed {self.seed} + --scenes {self.scenes} passes the largest "
                             f"scene seed, {MAX_SEED}")
        shards_needed = -(-self.scenes // self.scenes_per_shard)
        if shards_needed > shards.MAX_SHARDS:
            raise ValueError(f"--scenes {self.scenes} at --scenes-per-shard "
                             f"{self.scenes_per_shard} makes {shards_needed} shards, more than "
                             f"the {shards.MAX_SHARDS} a dataset numbers; raise "
                             "--scenes-per-shard")
        for name, choices in (("scene", SCENES), ("randomize", LOOKS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"--{name} must be one of {', '.join(choices)}, "
                                 f"got {getattr(self, name)!r}")
        tolerance = self.sleep_tolerance
        if (isinstance(tolerance, bool) or not isinstance(tolerance, int | float)
                or not 0.0 <= tolerance <= 1.0):
            raise ValueError(f"--sleep-tolerance must be a number in [0, 1], got {tolerance!r}")
        for name in ("cornell", "allow_test_objects"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"--{name.replace('_', '-')} must be True or False, "
                                 f"got {getattr(self, name)!r}")
        names = self.object_names  # resolves (and so checks) --objects
        held_out = [name for name in names if split_of(name) == {"test"}]
        if held_out and not self.allow_test_objects:
            raise ValueError(
                f"--objects holds test objects ({', '.join(held_out[:5])}"
                f"{', ...' if len(held_out) > 5 else ''}), which a training set must never "
                "hold; add --allow-test-objects to label them anyway")
        if self.depth_noise not in available_depth_models():
            raise ValueError(f"--depth-noise must be one of {available_depth_models()}, "
                             f"got {self.depth_noise!r}")
        if self.robot not in available_robots():
            raise ValueError(f"--robot must be one of {available_robots()}, got {self.robot!r}")
        if self.cornell and self.scenes > 10000:  # the layout numbers scenes pcd0000-pcd9999
            raise ValueError(f"--cornell writes at most 10000 scenes, got --scenes "
                             f"{self.scenes}; add --no-cornell")
        check_backend(self.backend, self.address)
        check_output_dir(self.out)

    @functools.cached_property
    def object_names(self) -> tuple[str, ...]:
        """The objects ``--objects`` resolves to, in order (ValueError naming a bad item)."""
        if isinstance(self.objects, str):
            raise ValueError(f"--objects must be a list of names, got the string "
                             f"{self.objects!r}")
        try:
            return tuple(resolve_objects(self.objects))
        except ValueError as error:
            raise ValueError(f"--{error}") from None

    @functools.cached_property
    def object_files(self) -> dict[str, str]:
        """A digest of each mesh-path object's content as loaded (geometry, texture, mass),
        so a mesh replaced at the same path is another dataset: a resume refuses it."""
        return {name: _object_digest(name) for name in self.object_names
                if name not in set(list_objects()) and generated_seed(name) is None}

    def shard_scenes(self, shard_index: int) -> range:
        """The scene indices shard ``shard_index`` holds."""
        first = shard_index * self.scenes_per_shard
        return range(first, min(first + self.scenes_per_shard, self.scenes))

    def record(self) -> dict:
        """The fields that define the dataset's content, as ``meta.json`` records them, with
        :data:`LABELS_VERSION` (so a resume never mixes shards of two labelling rules)."""
        content = asdict(self)
        del content["out"], content["workers"], content["backend"], content["address"]
        return content | {"objects": list(self.object_names), "split": list(self.objects),
                          "object_files": self.object_files, "labels_version": LABELS_VERSION,
                          "hand": make_robot(self.robot).hand.as_dict()}


def _object_digest(name: str) -> str:
    """sha256 of what :func:`load_object` makes of ``name``: hulls, visuals, mass, colour."""
    model = load_object(name)
    digest = hashlib.sha256(f"{model.mass!r} {model.rgba!r}".encode())
    arrays = list(model.hulls)
    for visual in model.visual:
        arrays += [visual.vertices, visual.faces, visual.texcoords, visual.face_texcoords,
                   visual.material.texture]
    for array in arrays:
        if array is not None:
            array = np.ascontiguousarray(array)
            digest.update(f"{array.dtype}{array.shape}".encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


def candidate_rectangles(
    obs: dict, references: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    """``count`` candidate rectangles for one observation, ``(count, 5)`` float32."""
    depth = obs["depth"]
    h, w = depth.shape
    valid = depth > 0
    table_depth = np.median(depth[valid]) if valid.any() else 0.8
    ys, xs = np.nonzero(valid & (depth < table_depth - OBJECT_ABOVE_TABLE))
    if xs.size == 0:  # nothing above the table: sample anywhere
        ys, xs = np.nonzero(np.ones_like(depth, bool))

    n_ref = round(REFERENCE_SHARE * count) if len(references) else 0
    n_pert = round(PERTURBED_SHARE * count) if len(references) else 0
    n_table = round(TABLE_SHARE * count)
    n_obj = count - n_ref - n_pert - n_table

    parts = []
    if n_ref:
        r = references[rng.integers(len(references), size=n_ref)].astype(np.float64)
        r[:, :2] += rng.normal(0, 1.5, (n_ref, 2))
        r[:, 2] += rng.normal(0, np.radians(4), n_ref)
        parts.append(r)
    if n_pert:
        r = references[rng.integers(len(references), size=n_pert)].astype(np.float64)
        r[:, :2] += rng.normal(0, 10.0, (n_pert, 2))
        r[:, 2] += rng.normal(0, np.radians(35), n_pert)
        r[:, 3] *= rng.uniform(0.6, 1.5, n_pert)
        parts.append(r)
    pick = rng.integers(xs.size, size=n_obj)
    parts.append(_random_rects(xs[pick], ys[pick], rng))
    table = np.stack(
        [rng.uniform(0.2 * w, 0.8 * w, n_table), rng.uniform(0.2 * h, 0.8 * h, n_table)]
    )
    parts.append(_random_rects(table[0], table[1], rng))

    rects = np.concatenate(parts)
    rects[:, 0] = np.clip(rects[:, 0], 0, w - 1)
    rects[:, 1] = np.clip(rects[:, 1], 0, h - 1)
    rects[:, 2] = wrap_angle(rects[:, 2])
    rects[:, 3] = np.clip(rects[:, 3], 12.0, 90.0)
    return rects.astype(np.float32)


def _random_rects(cx, cy, rng: np.random.Generator) -> np.ndarray:
    n = len(cx)
    return np.stack(
        [
            np.asarray(cx, np.float64) + rng.uniform(-0.5, 0.5, n),
            np.asarray(cy, np.float64) + rng.uniform(-0.5, 0.5, n),
            rng.uniform(-np.pi / 2, np.pi / 2, n),
            rng.uniform(*SAMPLED_WIDTH_PX, n),
            np.full(n, JAW_HEIGHT_PX),
        ],
        axis=1,
    )


_ENVS: dict = {}  # per worker process: one env per object, reused across shards


def _env_for(name: str, depth_noise: str, randomize: str = "none",
             robot: str = "gantry") -> PyramidGraspEnv:
    key = (name, depth_noise, randomize, robot)
    if key not in _ENVS:
        _ENVS[key] = PyramidGraspEnv(object=name, depth_noise=depth_noise, randomize=randomize,
                                     robot=robot)
    return _ENVS[key]


def scene_kind(config: DatasetConfig, scene_index: int) -> str:
    """``single``, ``pile`` or ``packed``: the kind of scene ``scene_index`` is."""
    return MIX[scene_index % len(MIX)] if config.scene == "mix" else config.scene


def _clutter_env_for(layout: str, config: DatasetConfig, randomize: str = "none"):
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    key = (layout, config.object_names, config.clutter_objects, config.depth_noise, randomize,
           config.robot)
    if key not in _ENVS:
        _ENVS[key] = PyramidGraspClutterEnv(layout=layout, n_objects=config.clutter_objects,
                                            objects=list(config.object_names),
                                            depth_noise=config.depth_noise,
                                            randomize=randomize, robot=config.robot)
    return _ENVS[key]


def kind_ordinal(config: DatasetConfig, scene_index: int) -> int:
    """How many scenes of its kind come before scene ``scene_index`` (single-object scenes
    take the objects in turn by this count, so with ``--scene mix`` too every object gets as
    many scenes, whatever the lengths of the object list and of :data:`MIX`)."""
    if config.scene != "mix":
        return scene_index
    cycle, k = divmod(scene_index, len(MIX))
    kind = MIX[k]
    return cycle * MIX.count(kind) + MIX[:k].count(kind)


def scene_randomization(config: DatasetConfig, scene_index: int) -> str:
    """The randomization preset of scene ``scene_index``: with ``mix``, plain and ``full`` in
    turn, single-object scenes flipping at every pass over the object list (so every object
    is seen both ways), clutter scenes at every scene of their kind."""
    if config.randomize != "mix":
        return config.randomize
    ordinal = kind_ordinal(config, scene_index)
    if scene_kind(config, scene_index) == "single":
        ordinal //= len(config.object_names)
    return ("none", "full")[ordinal % 2]


def label_scene(config: DatasetConfig, scene_index: int) -> tuple[dict[str, np.ndarray], dict]:
    """Render scene ``scene_index`` once and label its candidates by executing them.

    Returns the shard records of its trials and the observation they were planned on. A
    trial's ``object`` is the scene's object (single) or, in clutter, the one the pads closed
    on (``""`` where they closed on none).
    """
    kind = scene_kind(config, scene_index)
    look = scene_randomization(config, scene_index)
    seed = config.seed + scene_index
    if kind == "single":
        names = config.object_names
        name = names[kind_ordinal(config, scene_index) % len(names)]
        env = _env_for(name, config.depth_noise, look, config.robot)
    else:
        env = _clutter_env_for(kind, config, look)
    obs, _ = env.reset(seed=seed)
    references = env.reference_rectangles(with_owners=False)
    rng = np.random.default_rng([seed, 1])  # the sampler's own stream
    rects = candidate_rectangles(obs, references, config.trials_per_scene, rng)
    # A scene of many trials takes minutes: its own bar where one worker labels in this
    # process, under the shards' bar (several workers' bars would interleave).
    alone = config.workers == 1 and config.backend == "local"
    trials = tqdm(rects, desc=f"scene {scene_index}", unit="trial", leave=False,
                  mininterval=1.0, disable=not alone or len(rects) < SCENE_BAR_TRIALS)
    infos = [env.execute_rectangle(r) for r in trials]
    names = ([name] * len(rects) if kind == "single"
             else [i["grasped_object"] or "" for i in infos])
    labels = np.array([i["success"] for i in infos], np.uint8)
    channels = channel_map(obs["rgb"], obs["depth"], obs["intrinsics"])
    records = {
        "features": patch_features(channels, rects),
        "labels": labels,
        "rectangles": rects,
        "lift_height": np.array([i["lift_height"] for i in infos], np.float32),
        "scene_seed": np.full(len(rects), seed, np.int64),
        "scene_index": np.full(len(rects), scene_index, np.int64),
        "object": np.array(names, dtype=str),
        "scene": np.array([kind] * len(rects)),
        "randomize": np.array([look] * len(rects)),
        "failure": np.array([i["failure"] or "" for i in infos], dtype=str),
    }
    return records, obs


@dataclass(frozen=True)
class LabelledShard:
    """One shard as a worker computed it, for the driver to write (:func:`write_labelled_shard`).
    """

    index: int
    records: dict[str, np.ndarray]
    """The shard's arrays (:data:`agents.learning.shards.SHARD_FIELDS`)."""
    frames: bytes
    """The shard's frames file, encoded (:func:`agents.learning.shards.encode_frames`)."""
    cornell: tuple[tuple[int, tuple[bytes, ...]], ...]
    """``(scene index, its four encoded Cornell files)`` per scene; empty with --no-cornell."""


def label_shard(config: DatasetConfig, shard_index: int) -> LabelledShard:
    """Label the scenes of one shard; writes nothing (workers compute, the driver writes)."""
    with _one_numba_thread(), ExitStack() as stack:
        if config.sleep_tolerance > 0:
            stack.enter_context(sleep_at_rest(config.sleep_tolerance))
        return _label_shard(config, shard_index)


def _label_shard(config: DatasetConfig, shard_index: int) -> LabelledShard:
    parts, cornell, observations = [], [], []
    for scene_index in config.shard_scenes(shard_index):
        records, obs = label_scene(config, scene_index)
        parts.append(records)
        observations.append(obs)
        if config.cornell:
            good = records["labels"] == 1
            cornell.append((scene_index, cornell_scene_files(
                scene_index,
                obs["rgb"],
                obs["depth"],
                obs["intrinsics"],
                records["rectangles"][good],
                records["rectangles"][~good],
            )))
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    scenes = config.shard_scenes(shard_index)
    frames = shards.encode_frames({
        "scene_index": np.array(scenes, np.int64),
        "rgb": np.stack([o["rgb"] for o in observations]),
        "depth": np.stack([o["depth"] for o in observations]),
        "intrinsics": np.stack([o["intrinsics"] for o in observations]).astype(np.float64),
        "shard_digest": np.array([shards.records_digest(merged)] * len(scenes)),
    })
    return LabelledShard(shard_index, merged, frames, tuple(cornell))


def label_shard_task(payload: tuple[DatasetConfig, int]) -> LabelledShard:
    """The worker entry point (one argument, as :func:`grasp_env.util.backends.run_tasks`
    calls it)."""
    return label_shard(*payload)


@contextmanager
def _one_numba_thread():
    """Run the feature kernels on this thread alone: a worker's batches are a few dozen
    rectangles of distinct sizes and angles, one small grid each, for which waking numba's
    pool costs more than the work (measured: 16 ms a rectangle on 2 threads, 1.2 ms on one;
    the kernels are elementwise, so the features are the same bits)."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        with calling_thread_only():  # the patch kernels' split over the scoring workers too
            yield
    finally:
        numba.set_num_threads(before)


def write_labelled_shard(out: Path, shard: LabelledShard) -> None:
    """Write a shard's Cornell scenes and frames, then the shard: a shard on disk means its
    scenes are complete, so an interrupted run redoes (and rewrites) exactly the shards it
    lacks."""
    for scene_index, files in shard.cornell:
        write_cornell_files(out / "cornell", scene_index, files)
    shards.write_frames(out, shard.index, shard.frames)
    shards.write_shard(out, shard.index, shard.records)


def planned_fields(config: DatasetConfig, scene_index: int) -> dict:
    """What this run's plan puts in scene ``scene_index``'s rows: its seed, kind, look and,
    for a single-object scene, the object (a clutter trial names the object grasped)."""
    kind = scene_kind(config, scene_index)
    plan = {"scene_index": scene_index, "scene_seed": config.seed + scene_index,
            "scene": kind, "randomize": scene_randomization(config, scene_index)}
    if kind == "single":
        names = config.object_names
        plan["object"] = names[kind_ordinal(config, scene_index) % len(names)]
    return plan


def check_shard_plan(config: DatasetConfig, shard_index: int, records: dict,
                     scenes: range | None = None) -> None:
    """Raise ValueError, naming the shard's file, unless ``records`` hold exactly the scenes
    this run would make in shard ``shard_index`` (or ``scenes`` of them; scene by scene, in
    order: seed, kind, look, object; clutter trials an object of the run or none): a shard
    of another seed, another dataset or other options is never taken for one of this run's."""
    path = shards.shard_path(config.out, shard_index)
    scenes = config.shard_scenes(shard_index) if scenes is None else scenes
    expected = len(scenes) * config.trials_per_scene
    rows = len(records["labels"])
    if rows != expected:
        raise ValueError(f"{path}: {rows} trials where this run makes {expected} "
                         f"({len(scenes)} scenes of {config.trials_per_scene}): it belongs "
                         "to another dataset; remove it or use another --out")
    allowed = set(config.object_names) | {""}
    for k, scene_index in enumerate(scenes):
        part = slice(k * config.trials_per_scene, (k + 1) * config.trials_per_scene)
        for field, value in planned_fields(config, scene_index).items():
            found = records[field][part]
            if not np.all(found == value):
                raise ValueError(
                    f"{path}: scene {scene_index} has {field} {found[0]!r} where this run "
                    f"plans {value!r}: the shard belongs to another dataset (another "
                    "--seed, --objects, --scene or --randomize); remove it or use another --out")
        if "object" not in planned_fields(config, scene_index):
            strangers = set(records["object"][part].tolist()) - allowed
            if strangers:
                raise ValueError(f"{path}: scene {scene_index} names objects this run does "
                                 f"not have ({sorted(strangers)}): another dataset; remove it "
                                 "or use another --out")


def generate(config: DatasetConfig) -> dict:
    """Generate (or resume) a dataset; returns counts and the measured trial rate."""
    config.check()
    for name in config.object_names:  # fail fast on a bad object name or file
        load_object(name)
    kinds = {scene_kind(config, i) for i in range(min(config.scenes, len(MIX)))}
    for layout in sorted(kinds - {"single"}):
        _clutter_env_for(layout, config)  # ... and on clutter that cannot fit its layout
    with exclusive_lock(config.out / ".lock", "another dataset run"):
        return _generate(config)


def _generate(config: DatasetConfig) -> dict:
    out = config.out
    extends = check_resumable(config, LABELS_VERSION)
    if extends is not None:
        print(f"extending {out} from {extends} to {config.scenes} scenes (the {extends} made "
              "are kept; a shard they left part-filled is labelled again, whole)",
              file=sys.stderr)
    n_shards = -(-config.scenes // config.scenes_per_shard)
    done = shards.finished_shards(out, feature_dim=FEATURE_DIM, with_frames=True)
    for index in sorted(done):  # a whole shard, but is it this run's? (before meta changes)
        if index >= n_shards:
            raise ValueError(f"{shards.shard_path(out, index)}: this run makes {n_shards} "
                             "shards: it belongs to another dataset; remove it or use another "
                             "--out")
        shard = shards.read_shard(shards.shard_path(out, index))
        held = np.unique(shard["scene_index"])
        planned = config.shard_scenes(index)
        if len(held) < len(planned) and np.array_equal(held, planned[: len(held)]):
            # The last shard of a smaller dataset being extended: this run's plan for its
            # scenes, checked, then labelled again whole (the same trials, and the new ones).
            check_shard_plan(config, index, shard, planned[: len(held)])
            done.discard(index)
            continue
        check_shard_plan(config, index, shard)
        shards.check_frames_belong(out, index, shard, shards.load_frames(out, index))
    record = config.record()
    shards.write_meta(out, {"config": record, "label_version": LABELS_VERSION,
                            "objects": record["objects"], "split": record["split"],
                            "allow_test_objects": config.allow_test_objects,
                            # how each mesh-path object's collision pieces were made (the
                            # digests in object_files cover the pieces themselves)
                            "collision": {name: load_object(name).collision
                                          for name in record["object_files"]}})
    todo = sorted(set(range(n_shards)) - done)
    trials, t0 = 0, time.perf_counter()
    tasks = run_tasks(label_shard_task, [(config, i) for i in todo], config.backend,
                      config.workers, config.address)
    with (tqdm(total=n_shards, initial=n_shards - len(todo), desc="shards", unit="shard") as bar,
          closing(tasks) as finished):
        for _, shard in finished:
            if shard.index in done:  # written once, whatever a retry returned again
                continue
            write_labelled_shard(out, shard)
            done.add(shard.index)
            trials += len(shard.records["labels"])
            bar.update()
    seconds = time.perf_counter() - t0
    return {
        "shards": n_shards,
        "new_trials": trials,
        "seconds": seconds,
        "trials_per_s": trials / seconds if trials else 0.0,
    }


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)  # like the errors: no source location


def main(argv=None) -> int:
    config = parse(DatasetConfig, argv)
    try:
        with warnings.catch_warnings():  # restores showwarning on the way out
            warnings.showwarning = _one_line_warning
            if config.backend == "local":  # a bad MUJOCO_GL: one line, before any file
                check_renderer()
            stats = generate(config)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every shard on disk is whole: a rerun does the rest
        print(f"\ninterrupted: rerun the same command to resume in {config.out}",
              file=sys.stderr)
        return 130
    data = shards.load_dataset(config.out)
    rate = data["labels"].mean() if len(data["labels"]) else 0.0
    print(
        f"{len(data['labels'])} labelled trials in {config.out} ({rate:.1%} positive); "
        f"{stats['new_trials']} new in {stats['seconds']:.1f} s = "
        f"{stats['trials_per_s']:.1f} trials/s with {config.workers} worker(s) "
        "(goal: >= 40/s on 2 workers)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
