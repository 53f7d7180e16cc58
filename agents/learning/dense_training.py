"""Train the dense grasp network on the simulator's labelled trials, supervised at each
trial's pixel.

    python -m agents.train --model dense --data data/grasps --test-data data/grasps_test \\
        --out assets/weights/dense.pt

Every scene of the dataset (its frame and its trials: :func:`agents.learning.shards.
iter_scenes`) becomes one input image of the network (the view of
:func:`agents.evaluators.dense.view_of` around the search area :mod:`agents.search.area`
finds, as the agent sees it). The network predicts maps, but a trial says something about
one pixel and one angle only, so the loss is read there (VGN's trick; positives and
negatives both count): binary cross-entropy of the quality at the trial's centre, between
the two angle bins around its closing angle, against its label, and, on successful trials
only, the squared error of the opening there against the trial's. Each training image is
rotated by a random angle (the trials' angles turn with it), flipped half the time and
cropped (``--crop``) around a random trial.

Scenes are split, never their trials: a share of them is held out for the report (held-out
scenes), another share steers early stopping (the best epoch by ROC AUC of the quality at
the trial pixels is kept) and calibrates the threshold, by the project's one rule
(:func:`agents.learning.metrics.calibrate_threshold`) on the quality (a probability) at the
validation trials' pixels. ``--test-data`` directories (held-out objects: the test split,
``gen:`` objects) are only ever reported on. Training checkpoints every epoch beside the
report and resumes from it when rerun with the same options.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Any

import cv2
import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from agents.evaluators.dense import (
    ANGLE_BINS,
    DEFAULT_CHANNELS,
    INPUT_SIZE,
    WIDTH_SCALE,
    DenseGraspModel,
    DenseGraspNet,
    InputView,
    network_input,
    view_of,
)
from agents.learning.metrics import calibrate_threshold, roc_auc
from agents.learning.shards import iter_scenes, labelling_hands, read_meta
from agents.learning.trainer import EarlyStopping, check_numbers, check_output, check_scenes
from grasp_env.cli import shared
from grasp_env.util.files import write_atomically

SHIFT = 8
"""Training images are shifted up to this many input pixels each way."""
CANVAS = 2 * int(np.ceil(INPUT_SIZE / np.sqrt(2))) + 2 * SHIFT
"""Side of the stored training view: any rotation and shift of the input lies inside it
(even, so that its centre crop is the agent's input pixel for pixel)."""
FindArea = Callable[[np.ndarray, np.ndarray], "tuple[tuple[int, int, int, int], np.ndarray] | None"]
"""Where the network looks on a frame: ``(depth, intrinsics) -> (bounds, table plane)`` or
None (:func:`agents.search.dense.frame_area`)."""
GOAL_SCENE_AUC = 0.95
GOAL_OBJECT_AUC = 0.93


@dataclass
class SceneSet:
    """Scenes ready for the network.

    Attributes:
        images: Per scene, a ``(side, side, C)`` float16 view (the canvas of a training
            scene, the agent's own input for an evaluated one).
        views: The view of each image.
        trials: Per scene, ``(T, 5)`` float32 trial ``x, y, angle, width`` in the image's
            pixels and the label.
        info: Per scene: ``scene_index``, ``scene`` kind, ``randomize`` look, ``objects``
            (one per trial) and ``source`` (the dataset directory).
    """

    images: list[np.ndarray] = field(default_factory=list)
    views: list[InputView] = field(default_factory=list)
    trials: list[np.ndarray] = field(default_factory=list)
    info: list[dict] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, indices) -> SceneSet:
        """The scenes at ``indices``."""
        return SceneSet(*([part[i] for i in indices] for part in
                          (self.images, self.views, self.trials, self.info)))


def image_trials(matrix: np.ndarray, rectangles, labels) -> np.ndarray:
    """Trials ``(T, 5)``: the rectangles' centres, angles and widths mapped by the affine
    ``matrix`` (image to input pixels), and the labels."""
    rectangles = np.asarray(rectangles, np.float64)
    linear = matrix[:, :2]
    centres = rectangles[:, :2] @ linear.T + matrix[:, 2]
    return np.column_stack([centres, *transformed_angles(linear, rectangles[:, 2],
                                                         rectangles[:, 3]),
                            np.asarray(labels, np.float64)]).astype(np.float32)


def transformed_angles(linear: np.ndarray, angles, widths):
    """Closing angles and widths after the linear map ``linear`` (2 x 2, image pixels; y
    down, angles counter-clockwise as seen): the closing direction ``(cos a, -sin a)`` is
    mapped and read back, so rotations and flips need no case of their own."""
    angles = np.asarray(angles, np.float64)
    direction = np.stack([np.cos(angles), -np.sin(angles)]) * np.asarray(widths, np.float64)
    mapped = linear @ direction
    return np.arctan2(-mapped[1], mapped[0]), np.hypot(mapped[0], mapped[1])


def load_scenes(directory, colour: bool, canvas: bool, find_area: FindArea,
                progress: bool = True) -> SceneSet:
    """The scenes of one dataset directory: training canvases (``canvas=True``) or the
    agent's own inputs (for evaluation), around the area ``find_area`` finds on each
    frame. Scenes where it finds none are left out (the agent answers those without the
    network)."""
    out = SceneSet()
    scenes = iter_scenes(directory)
    for obs, trials in tqdm(scenes, desc=f"scenes of {directory}", unit="scene",
                            disable=not progress, leave=False):
        depth = np.asarray(obs["depth"], np.float32)
        intrinsics = np.asarray(obs["intrinsics"], np.float64)
        found = find_area(depth, intrinsics)
        if found is None:
            continue
        bounds, plane = found
        view = view_of(bounds, intrinsics, float(plane[3]))
        if canvas:
            view = InputView(view.centre, view.scale, CANVAS)
        image = network_input(obs["rgb"], depth, intrinsics, plane, view, colour)
        out.images.append(np.moveaxis(image, 0, 2).astype(np.float16))
        out.views.append(view)
        out.trials.append(image_trials(view.matrix(), trials["rectangles"],
                                       trials["labels"]))
        out.info.append({"scene_index": int(trials["scene_index"][0]),
                         "scene": str(trials["scene"][0]),
                         "randomize": str(trials["randomize"][0]),
                         "objects": trials["object"].astype(str),
                         "source": str(directory)})
    return out


def augment(image: np.ndarray, trials: np.ndarray, rng: np.random.Generator,
            size: int = INPUT_SIZE):
    """A random rotation, flip and placement of a canvas into a ``size`` input, and its trials
    mapped alike (those that leave the input dropped).

    The input is placed around a random trial (at a random spot of its middle half), as far
    from the canvas's centre as keeps the whole input inside the canvas's inscribed circle:
    with ``size`` = :data:`INPUT_SIZE` that is :data:`SHIFT` pixels, the agent's view shifted;
    smaller inputs (training crops) reach further out.
    """
    side = image.shape[0]
    turn = rng.uniform(0.0, 360.0)
    flip = rng.random() < 0.5
    rotation = np.vstack([cv2.getRotationMatrix2D((side / 2, side / 2), turn, 1.0), [0, 0, 1]])
    mirror = np.array([[-1.0, 0, side], [0, 1, 0], [0, 0, 1]]) if flip else np.eye(3)
    offset = (size - side) / 2  # the canvas's centre to the input's
    centred = np.array([[1.0, 0, offset], [0, 1, offset], [0, 0, 1]]) @ rotation @ mirror
    shift = rng.uniform(-SHIFT, SHIFT, 2)
    if len(trials):
        target = trials[rng.integers(len(trials)), :2] @ centred[:2, :2].T + centred[:2, 2]
        shift = rng.uniform(size / 4, 3 * size / 4, 2) - target
    reach = max(side / 2 - size / np.sqrt(2), 0.0)
    length = float(np.hypot(*shift))
    if length > reach:
        shift *= reach / length
    matrix = (np.array([[1.0, 0, shift[0]], [0, 1, shift[1]], [0, 0, 1]]) @ centred)[:2]
    warped = cv2.warpAffine(image.astype(np.float32), matrix, (size, size),
                            flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=0)
    warped = warped.reshape(size, size, -1)
    centres = trials[:, :2] @ matrix[:, :2].T + matrix[:, 2]
    angles, widths = transformed_angles(matrix[:, :2], trials[:, 2], trials[:, 3])
    moved = np.column_stack([centres, angles, widths, trials[:, 4]]).astype(np.float32)
    inside = np.all((centres >= 0) & (centres < size), axis=1)
    return np.moveaxis(warped, 2, 0), moved[inside]


def sample_maps(output: torch.Tensor, points: torch.Tensor, size: int) -> torch.Tensor:
    """``(N, 2 B, T)``: the network's raw maps read (bilinearly) at ``points`` ``(N, T, 2)``,
    input pixels of an input ``size`` a side."""
    grid = points / size * 2 - 1  # align_corners=False: -1 and 1 are the input's outer edges
    return nn.functional.grid_sample(output, grid[:, None], mode="bilinear",
                                     padding_mode="border", align_corners=False)[:, :, 0]


def at_trial_angles(sampled: torch.Tensor, angles: torch.Tensor) -> tuple[torch.Tensor,
                                                                          torch.Tensor]:
    """The quality logit and opening map ``(N, T)`` at each trial's own closing angle:
    ``sampled`` (:func:`sample_maps`) interpolated linearly between the two bins whose
    centres (:func:`~agents.evaluators.dense.bin_angles`) bracket the angle, circularly."""
    bins = sampled.shape[1] // 2
    position = (angles + np.pi / 2) / (np.pi / bins) - 0.5  # bin k's centre is at k
    below = torch.floor(position)
    fraction = position - below
    low = below.long() % bins
    high = (low + 1) % bins

    def read(first):
        pick = sampled[:, first : first + bins]
        return ((1 - fraction) * pick.gather(1, low[:, None])[:, 0]
                + fraction * pick.gather(1, high[:, None])[:, 0])

    return read(0), read(bins)


def trial_losses(output: torch.Tensor, trials: torch.Tensor, mask: torch.Tensor, size: int,
                 positive_weight: float) -> dict[str, torch.Tensor]:
    """The losses at the trial pixels and angles (``trials (N, T, 5)``, ``mask (N, T)``):
    weighted BCE of the quality, and on positives the squared error of the opening."""
    quality, opening = at_trial_angles(sample_maps(output, trials[..., :2], size),
                                       trials[..., 2])
    labels = trials[..., 4]
    weights = mask * torch.where(labels > 0.5, positive_weight, 1.0)
    bce = nn.functional.binary_cross_entropy_with_logits(quality, labels, weight=weights,
                                                         reduction="sum")
    bce = bce / weights.sum().clamp_min(1.0)
    positive = mask * (labels > 0.5)
    width_error = (opening - trials[..., 3] / WIDTH_SCALE) ** 2
    return {"quality": bce, "width": (width_error * positive).sum() / positive.sum().clamp_min(1)}


def batch_tensors(inputs, trials):
    """Stack inputs ``(N, C, S, S)`` and pad trials to ``(N, T, 5)`` with a mask."""
    most = max(1, max(len(t) for t in trials))
    padded = np.zeros((len(trials), most, 5), np.float32)
    mask = np.zeros((len(trials), most), np.float32)
    for k, t in enumerate(trials):
        padded[k, : len(t)] = t
        mask[k, : len(t)] = 1
    return (torch.from_numpy(np.stack(inputs).astype(np.float32)), torch.from_numpy(padded),
            torch.from_numpy(mask))


@torch.no_grad()
def trial_scores(net: DenseGraspNet, scenes: SceneSet) -> list[np.ndarray]:
    """Per scene, the quality logit at each trial's pixel and angle, on the agent's own
    input."""
    net.eval()
    scores = []
    for image, trials in zip(scenes.images, scenes.trials, strict=True):
        x = torch.from_numpy(np.moveaxis(image.astype(np.float32), 2, 0)[None].copy())
        output = net(x)
        sampled = sample_maps(output, torch.from_numpy(trials[None, :, :2]), image.shape[0])
        scores.append(at_trial_angles(sampled, torch.from_numpy(trials[None, :, 2]))[0][0]
                      .numpy())
    return scores


def evaluate(scores: list[np.ndarray], scenes: SceneSet, threshold: float | None) -> dict:
    """ROC AUC (and accuracy at the threshold) of the trial-pixel qualities, over all the
    scenes and by scene kind, look and object."""
    if not len(scenes):
        return {"scenes": 0}
    logits = np.concatenate(scores)
    labels = np.concatenate([t[:, 4] for t in scenes.trials]) > 0.5
    kinds = np.concatenate([[i["scene"]] * len(t) for i, t in zip(scenes.info, scenes.trials,
                                                                   strict=True)])
    looks = np.concatenate([[i["randomize"]] * len(t) for i, t in zip(scenes.info,
                                                                       scenes.trials,
                                                                       strict=True)])
    objects = np.concatenate([i["objects"] for i in scenes.info])

    def summary(rows):
        out = {"trials": int(rows.sum()), "positive_rate": float(labels[rows].mean()),
               "roc_auc": roc_auc(logits[rows], labels[rows])}
        if threshold is not None:
            predicted = 1 / (1 + np.exp(-logits[rows])) >= threshold  # found: quality >= t
            out["accuracy"] = float((predicted == labels[rows]).mean())
        return out

    everything = np.ones(len(labels), bool)
    result = {"scenes": len(scenes), **summary(everything)}
    for name, values in (("by_kind", kinds), ("by_look", looks), ("by_object", objects)):
        result[name] = {str(v): summary(values == v) for v in np.unique(values) if v}
    return result


@dataclass
class DenseTrainConfig:
    """Train the dense grasp network (python -m agents.train --model dense)."""

    data: tuple[Path, ...]
    """Dataset directories (shards with frames) to train on; their scenes are split."""
    out: Annotated[Path, shared("out", None)]  # the weight file to write (.pt)
    test_data: tuple[Path, ...] = ()
    """Dataset directories of held-out objects (test split, gen: objects): reported only."""
    colour: bool = False
    """Feed the colour too (the height and reading-mask channels always)."""
    channels: tuple[int, int, int] = DEFAULT_CHANNELS
    """Feature channels of the network (first, second, deep)."""
    angle_bins: int = ANGLE_BINS
    """Closing-angle bins of the quality and opening maps."""
    crop: int = 112
    """Side of the training inputs (multiple of 4, at most the agent's 160): crops around
    the trials, half the pixels of the whole view for the same supervision."""
    epochs: int = 40
    batch_size: int = 8
    """Scenes per batch (each with all its trials)."""
    lr: float = 2e-3
    """Adam learning rate (cosine-decayed over --epochs)."""
    weight_decay: float = 1e-4
    patience: int = 6
    """Stop after this many epochs without a better validation ROC AUC (the best kept)."""
    test_fraction: float = 0.1
    """Share of scenes held out for the report."""
    validation_fraction: float = 0.1
    """Share of scenes that steer early stopping and calibrate the threshold."""
    minutes: float | None = None
    """Time budget of the training, minutes: it stops before the epoch that would start
    past it, keeping the best epoch (default: none)."""
    seed: int = 0
    threads: int = 1
    """Torch intra-op threads. One: on the shared 2-core machine a training step of 16
    crops took 0.68 s on one thread and 5.1 s on two (measured)."""
    report: Path | None = None
    """Report directory (default: <out without .pt>_report)."""
    progress: bool = True

    def __post_init__(self):
        self.data = tuple(Path(p) for p in self.data)
        self.test_data = tuple(Path(p) for p in self.test_data)
        self.channels = tuple(int(c) for c in self.channels)
        if self.report is None:
            self.report = self.out.with_name(f"{self.out.stem}_report")

    def check(self) -> None:
        """Raise ValueError on options no training could use."""
        for directory in (*self.data, *self.test_data):
            read_meta(directory)  # names the directory when it is no dataset
        for name in ("epochs", "batch_size", "patience", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
        if not (0 < self.test_fraction < 1 and 0 < self.validation_fraction < 1
                and self.test_fraction + self.validation_fraction < 1):
            raise ValueError("--test-fraction and --validation-fraction must be in (0, 1) "
                             "and sum to less than 1")
        if not (16 <= self.crop <= INPUT_SIZE and self.crop % 4 == 0):
            raise ValueError(f"--crop must be a multiple of 4 in [16, {INPUT_SIZE}], got "
                             f"{self.crop}")
        if self.angle_bins < 2:
            raise ValueError(f"--angle-bins must be >= 2, got {self.angle_bins}")
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ValueError(f"--channels must be three positive counts, got {self.channels}")
        check_numbers(self, positive=("lr", "minutes"), not_negative=("weight_decay",))
        check_output(self.out, "--out")
        check_output(self.report, "--report", directory=True)

    def record(self) -> dict:
        """The options that define the training (a checkpoint resumes only under them)."""
        content = asdict(self)
        del content["progress"], content["report"], content["threads"]
        return json.loads(json.dumps(content, default=str))


def split_scenes(scenes: SceneSet, config: DenseTrainConfig):
    """Indices of the (fit, validation, test) scenes: whole scenes, seeded."""
    rng = np.random.default_rng([config.seed, 7])
    order = rng.permutation(len(scenes))
    n_test = max(1, round(config.test_fraction * len(scenes)))
    n_val = max(1, round(config.validation_fraction * len(scenes)))
    if len(scenes) < n_test + n_val + 1:
        raise ValueError(f"{len(scenes)} usable scenes: too few to split into training, "
                         "validation and held-out scenes")
    return (np.sort(order[n_test + n_val:]), np.sort(order[n_test : n_test + n_val]),
            np.sort(order[:n_test]))


def as_inputs(scenes: SceneSet) -> SceneSet:
    """Evaluation scenes of canvases: their centre crop, the agent's own input where the
    search area fits in :data:`INPUT_SIZE` (trials outside it dropped)."""
    out = SceneSet()
    cut = (CANVAS - INPUT_SIZE) // 2
    for image, view, trials, info in zip(scenes.images, scenes.views, scenes.trials,
                                         scenes.info, strict=True):
        inner = image[cut : cut + INPUT_SIZE, cut : cut + INPUT_SIZE]
        moved = trials.copy()
        moved[:, :2] -= cut
        keep = np.all((moved[:, :2] >= 0) & (moved[:, :2] < INPUT_SIZE), axis=1)
        out.images.append(inner)
        out.views.append(InputView(view.centre, view.scale, INPUT_SIZE))
        out.trials.append(moved[keep])
        out.info.append(info | {"objects": info["objects"][keep]})
    return out


def train(config: DenseTrainConfig, find_area: FindArea) -> dict[str, Any]:
    """Train, calibrate, evaluate and save; returns the report. ``find_area`` is the
    agent's own (:func:`agents.search.dense.frame_area`: the command passes it in, since
    learning does not import search)."""
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    scenes = SceneSet()
    for directory in config.data:
        part = load_scenes(directory, config.colour, True, find_area, config.progress)
        for name in ("images", "views", "trials", "info"):
            getattr(scenes, name).extend(getattr(part, name))
    check_scenes(len(scenes), ", ".join(map(str, config.data)), config.test_fraction)
    fit, validation, test = split_scenes(scenes, config)
    fit_scenes = scenes.subset(fit)
    val_scenes = as_inputs(scenes.subset(validation))
    test_scenes = as_inputs(scenes.subset(test))
    labels = np.concatenate([t[:, 4] for t in fit_scenes.trials])
    if len(np.unique(labels)) < 2:
        raise ValueError("the training scenes hold only one class of trial outcome")
    positive_weight = float((labels < 0.5).sum() / (labels > 0.5).sum())

    net = DenseGraspNet(config.colour, config.channels, config.angle_bins,
                        torch.Generator().manual_seed(config.seed))
    optimiser = torch.optim.AdamW(net.parameters(), lr=config.lr,
                                  weight_decay=config.weight_decay)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, config.epochs)
    config.report.mkdir(parents=True, exist_ok=True)
    checkpoint_path = config.report / "checkpoint.pt"
    history, stopping = [], EarlyStopping(config.patience, config.minutes, started)
    first_epoch = 0
    if checkpoint_path.is_file():
        saved = torch.load(checkpoint_path, weights_only=False)
        if saved["config"] == config.record():
            net.load_state_dict(saved["net"])
            optimiser.load_state_dict(saved["optimiser"])
            schedule.load_state_dict(saved["schedule"])
            history, first_epoch = saved["history"], saved["epoch"] + 1
            stopping.restore(saved["best"], saved["epoch"])
            print(f"resuming from {checkpoint_path} after epoch {saved['epoch']}")
    for epoch in range(first_epoch, config.epochs):
        if stopping.should_stop():  # checked first: a resumed training may be done already
            break
        rng = np.random.default_rng([config.seed, 11, epoch])  # resumable: one per epoch
        net.train()
        order = rng.permutation(len(fit_scenes))
        sums = {"quality": 0.0, "width": 0.0}
        batches = range(0, len(order), config.batch_size)
        for start in tqdm(batches, desc=f"epoch {epoch}", unit="batch",
                          disable=not config.progress, leave=False):
            pairs = [augment(fit_scenes.images[i], fit_scenes.trials[i], rng, config.crop)
                     for i in order[start : start + config.batch_size]]
            x, trials, mask = batch_tensors(*zip(*pairs, strict=True))
            losses = trial_losses(net(x), trials, mask, config.crop, positive_weight)
            loss = losses["quality"] + losses["width"]
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            for name, value in losses.items():
                sums[name] += float(value.detach()) / len(batches)
        schedule.step()
        scores = trial_scores(net, val_scenes)
        auc = roc_auc(np.concatenate(scores),
                      np.concatenate([t[:, 4] for t in val_scenes.trials]) > 0.5)
        history.append({"epoch": epoch, **sums, "validation_auc": auc})
        stopping.update(epoch, auc, net)
        best = stopping.record()
        print(f"epoch {epoch}: loss quality {sums['quality']:.4f} width {sums['width']:.4f}; "
              f"validation ROC AUC {auc:.4f}"
              f" (best {best['auc']:.4f}, epoch {best['epoch']})", flush=True)
        payload = {"config": config.record(), "net": net.state_dict(),
                   "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
                   "history": history, "best": best, "epoch": epoch}
        write_atomically(checkpoint_path, lambda file, p=payload: torch.save(p, file))
    if stopping.best_state is None:
        raise ValueError("no epoch gave a validation ROC AUC (a --minutes too short, or "
                         "validation scenes of one outcome?)")
    net.load_state_dict(stopping.best_state)

    val_logits = np.concatenate(trial_scores(net, val_scenes))
    val_labels = np.concatenate([t[:, 4] for t in val_scenes.trials]) > 0.5
    calibration = calibrate_threshold(1 / (1 + np.exp(-val_logits)), val_labels.astype(int))
    threshold = calibration["score"]
    report: dict[str, Any] = {
        "data": [str(d) for d in config.data],
        "labelled_by": labelling_hands(config.data),
        "test_data": [str(d) for d in config.test_data],
        "settings": config.record(),
        "scenes": {"fit": len(fit_scenes), "validation": len(val_scenes),
                   "held_out": len(test_scenes)},
        "trials": int(sum(len(t) for t in scenes.trials)),
        "parameters": int(sum(p.numel() for p in net.parameters())),
        "best_epoch": stopping.best_epoch,
        "history": history,
        "threshold": threshold,
        "calibration": calibration,
        "validation": evaluate(trial_scores(net, val_scenes), val_scenes, threshold),
        "held_out_scenes": evaluate(trial_scores(net, test_scenes), test_scenes, threshold),
    }
    objects = SceneSet()
    for directory in config.test_data:
        part = load_scenes(directory, config.colour, False, find_area, config.progress)
        for name in ("images", "views", "trials", "info"):
            getattr(objects, name).extend(getattr(part, name))
    report["held_out_objects"] = evaluate(trial_scores(net, objects), objects, threshold)
    report["goals"] = goals(report)
    report["minutes"] = (time.perf_counter() - started) / 60
    summary = {k: v for k, v in report.items() if k != "history"}
    DenseGraspModel(net, threshold, json.loads(json.dumps(summary, default=_plain))).save(
        config.out)
    (config.report / "report.json").write_text(json.dumps(report, indent=2, default=_plain))
    text = markdown(report)
    (config.report / "report.md").write_text(text)
    checkpoint_path.unlink(missing_ok=True)
    print(text)
    return report


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def goals(report: dict) -> dict[str, bool]:
    """Whether the held-out ROC AUCs meet the issue's goals for learned evaluators."""
    met = {f"held-out scenes roc_auc >= {GOAL_SCENE_AUC}":
           bool(report["held_out_scenes"].get("roc_auc", 0) >= GOAL_SCENE_AUC)}
    if report["held_out_objects"].get("scenes"):
        met[f"held-out objects roc_auc >= {GOAL_OBJECT_AUC}"] = bool(
            report["held_out_objects"]["roc_auc"] >= GOAL_OBJECT_AUC)
    return met


def markdown(report: dict) -> str:
    """The report as markdown: overall, by scene kind, look and object."""
    lines = [
        "# Dense grasp network: training report",
        "",
        f"Data: {', '.join(report['data'])} ({report['trials']} trials; scenes: "
        f"{report['scenes']['fit']} fit, {report['scenes']['validation']} validation, "
        f"{report['scenes']['held_out']} held out); held-out objects: "
        f"{', '.join(report['test_data']) or 'none'}.",
        f"Network: {report['parameters']} parameters, colour "
        f"{report['settings']['colour']}; best epoch {report['best_epoch']}; calibrated "
        f"threshold {report['threshold']} (quality); {report['minutes']:.1f} min.",
        "",
        "| split | scenes | trials | pos. rate | ROC AUC | accuracy at threshold |",
        "|---|---|---|---|---|---|",
    ]
    for name in ("validation", "held_out_scenes", "held_out_objects"):
        r = report[name]
        if not r.get("scenes"):
            continue
        lines.append(f"| {name.replace('_', ' ')} | {r['scenes']} | {r['trials']} | "
                     f"{r['positive_rate']:.2f} | {r['roc_auc']:.3f} | "
                     f"{r.get('accuracy', float('nan')):.3f} |")
    for name in ("held_out_scenes", "held_out_objects"):
        r = report[name]
        if not r.get("scenes"):
            continue
        lines += ["", f"{name.replace('_', ' ')} by kind, look and object:", "",
                  "| group | trials | pos. rate | ROC AUC |", "|---|---|---|---|"]
        for group in ("by_kind", "by_look", "by_object"):
            for key, value in r[group].items():
                lines.append(f"| {key} | {value['trials']} | {value['positive_rate']:.2f} | "
                             f"{value['roc_auc']:.3f} |")
    lines += ["", "Goals: " + "; ".join(f"{k}: {'MET' if v else 'NOT MET'}"
                                       for k, v in report["goals"].items()), ""]
    return "\n".join(lines)


