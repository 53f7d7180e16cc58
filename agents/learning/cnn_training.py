"""Training the CNN evaluator (:mod:`agents.evaluators.cnn`) on a dataset's frames.

    python -m agents.train --model cnn --data data/grasps --out assets/weights/evaluator_cnn.pt \\
        --test-data data/test_objects data/gen_objects

Steps:

1. Read every scene (:func:`agents.learning.shards.iter_scenes`: the frame each trial's
   rectangle was chosen on) and cut the crops of its trials (:func:`~agents.perception.
   crops.grasp_crops`) on the frame and on the next :data:`LEVELS` - 1 layers of its
   Gaussian pyramid (the rectangle halved each time), so that the network ranks the coarse
   layers the pyramid search scores as well as the full-resolution one. Crops are kept as
   int8 (:data:`QUANT`: 0.04 units of height, 1/127 of validity, 1/254 of colour).
2. Split by scene (a scene is one render): 20% held out for the report, 10% of the rest for
   early stopping and calibration (validation), the rest fitted.
3. Fit with Adam, class-balanced binary cross-entropy, on each trial at a random pyramid
   level with random flips of either crop axis (a grasp mirrored across its closing axis
   or across the jaws is the mirrored scene's grasp; both flips are the same grasp turned
   by 180 degrees) and a random shift of up to :data:`SHIFT_PX` crop pixels; stop when the
   validation ROC AUC (full resolution, no augmentation) has not improved for ``patience``
   epochs and keep the best epoch.
4. Calibrate the "nothing graspable" threshold on the validation trials
   (:func:`agents.learning.metrics.calibrate_threshold`), report held-out scenes (per scene
   kind, look and pyramid level) and every ``--test-data`` dataset (held-out objects: the
   test split, generated objects), on its single-object trials of objects absent from the
   training data (the paper's six, in both splits, are left out there).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from agents.evaluators.cnn import NO_DEPTH_SCORE, CNNEvaluator, GraspCNN
from agents.learning.metrics import (
    calibrate_threshold,
    group_ids,
    roc_auc,
    threshold_metrics,
    top1_precision,
)
from agents.learning.shards import iter_scenes, labelling_hands, trial_fields
from agents.learning.trainer import (
    EarlyStopping,
    check_scenes,
    json_ready,
    kinds_of_scene,
    split_by_scene,
    split_for_stopping,
)
from agents.perception.crops import channels, grasp_crops
from agents.perception.downsampling import down_observation

GOAL_CNN_AUC = 0.95  # held-out scenes (issue 22)
GOAL_OBJECT_AUC_CNN = 0.93  # held-out objects
LEVELS = 3
"""Pyramid levels the crops are cut at (pyramid-3 scores levels 0-2)."""
SHIFT_PX = 2
"""Largest random shift of a training crop, crop pixels (about 1.5-3 image pixels)."""
TRIAL_FIELDS = ("labels", "rectangles", "scene_seed", "scene_index", "object", "scene",
                "randomize", "failure")
"""The trial fields kept beside the crops (the SAE features are not needed)."""
QUANT = {"height": 5.0 / 127, "valid": 1.0 / 127, "red": 0.5 / 127, "green": 0.5 / 127,
         "blue": 0.5 / 127}
"""Value of one int8 step per channel (each channel's range over 127)."""


@dataclass(frozen=True)
class CNNConfig:
    """Settings of the CNN's training.

    Attributes:
        colour: Crops with colour channels.
        epochs: Most passes over the fitted trials.
        batch_size: Mini-batch size.
        learning_rate: Adam step size.
        weight_decay: Decoupled weight decay (AdamW) on weights.
        patience: Epochs without a better validation ROC AUC before stopping.
        levels: Pyramid levels trained on (0 = full resolution only).
        max_minutes: Stop after the epoch that passes this much training time (None: no
            limit); the best epoch so far is kept, as when stopping early.
    """

    colour: bool = True
    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    patience: int = 4
    levels: int = LEVELS
    max_minutes: float | None = None

    def check(self) -> None:
        for name in ("epochs", "batch_size", "patience", "levels"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"CNN {name} must be an integer >= 1, got {value!r}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"CNN max_minutes must be > 0, got {self.max_minutes!r}")
        if not self.learning_rate > 0 or not self.weight_decay >= 0:
            raise ValueError("CNN learning rate must be > 0 and weight decay >= 0")


# --- crops of a dataset ----------------------------------------------------------------


@dataclass
class CropSet:
    """Every trial's crops at every level, and its trial fields.

    Attributes:
        crops: ``(levels, N, C, S, S)`` int8 (:data:`QUANT`).
        scalars: ``(levels, N, 2)`` float32.
        placed: ``(levels, N)`` bool: the strip had a depth reading (else the evaluator
            scores :data:`~agents.evaluators.cnn.NO_DEPTH_SCORE`).
        trials: The :data:`TRIAL_FIELDS` arrays, one row per trial.
        colour: Whether the crops have colour channels.
    """

    crops: np.ndarray
    scalars: np.ndarray
    placed: np.ndarray
    trials: dict[str, np.ndarray]
    colour: bool

    def __len__(self) -> int:
        return self.crops.shape[1]


def quant_scale(colour: bool) -> np.ndarray:
    """``(C, 1, 1)`` float32 value of one int8 step per channel."""
    return np.array([QUANT[name] for name in channels(colour)], np.float32)[:, None, None]


def scene_crops(observation: dict, rectangles: np.ndarray, colour: bool, levels: int):
    """Crops ``(levels, n, C, S, S)`` int8, scalars ``(levels, n, 2)`` and placed
    ``(levels, n)`` of one scene's trial rectangles (full-resolution pixels), level ``j``
    cut on the ``j``-th pyramid layer with the rectangle scaled by ``2^-j``."""
    scale = quant_scale(colour)
    out_crops, out_scalars, out_placed = [], [], []
    layer = observation
    for level in range(levels):
        if level:
            layer = down_observation(layer)
        rects = np.array(rectangles, np.float64)
        rects[:, [0, 1, 3, 4]] *= 2.0**-level
        crops, scalars, surface = grasp_crops(layer["rgb"], layer["depth"],
                                              layer["intrinsics"], rects, colour=colour)
        out_crops.append(np.clip(np.rint(crops / scale), -127, 127).astype(np.int8))
        out_scalars.append(scalars)
        out_placed.append(np.isfinite(surface))
    return np.stack(out_crops), np.stack(out_scalars), np.stack(out_placed)


def build_crop_set(directory, colour: bool, levels: int = LEVELS,
                   progress: bool = True) -> CropSet:
    """The :class:`CropSet` of a dataset directory (frames and shards).

    Raises:
        ValueError: The dataset is missing, holds no frames (older than label version 4),
            or its frames and shards disagree (see :func:`~agents.learning.shards.iter_scenes`).
    """
    crops, scalars, placed = [], [], []
    trials: dict[str, list] = {name: [] for name in TRIAL_FIELDS}
    for observation, scene in tqdm(iter_scenes(directory), desc=f"crops of {directory}",
                                   disable=not progress, leave=False, unit="scene"):
        c, s, p = scene_crops(observation, scene["rectangles"], colour, levels)
        crops.append(c)
        scalars.append(s)
        placed.append(p)
        for name in TRIAL_FIELDS:
            if name in scene:
                trials[name].append(scene[name])
            elif name == "failure":  # shards older than label version 4
                trials[name].append(np.full(len(scene["labels"]), "", "U1"))
    if not crops:
        raise ValueError(f"{directory}: the dataset holds no scenes")
    return CropSet(np.concatenate(crops, axis=1), np.concatenate(scalars, axis=1),
                   np.concatenate(placed, axis=1),
                   {name: np.concatenate(parts) for name, parts in trials.items() if parts},
                   colour)


# --- fitting ---------------------------------------------------------------------------


def _batch(data: CropSet, rows: np.ndarray, levels: np.ndarray, scale: torch.Tensor,
           augment: bool, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    crops = torch.from_numpy(data.crops[levels, rows]).to(torch.float32) * scale
    scalars = torch.from_numpy(data.scalars[levels, rows])
    if augment:
        n = len(rows)
        flip_x = torch.rand(n, generator=generator) < 0.5
        flip_y = torch.rand(n, generator=generator) < 0.5
        crops[flip_x] = crops[flip_x].flip(-1)
        crops[flip_y] = crops[flip_y].flip(-2)
        shift = torch.randint(-SHIFT_PX, SHIFT_PX + 1, (2,), generator=generator).tolist()
        if shift != [0, 0]:  # one shift a batch: a roll with the wrapped edge cleared
            crops = torch.roll(crops, shifts=shift, dims=(-2, -1))
            for axis, amount in zip((-2, -1), shift, strict=True):
                if amount > 0:
                    crops.narrow(axis, 0, amount).zero_()
                elif amount < 0:
                    crops.narrow(axis, crops.shape[axis] + amount, -amount).zero_()
    return crops, scalars


def predict(model: GraspCNN, data: CropSet, rows: np.ndarray, level: int = 0,
            chunk: int = 1024) -> np.ndarray:
    """Scores of ``rows`` at ``level`` as the evaluator gives them (unplaced rectangles
    :data:`~agents.evaluators.cnn.NO_DEPTH_SCORE`)."""
    scale = torch.from_numpy(quant_scale(data.colour))
    out = np.full(len(rows), NO_DEPTH_SCORE, np.float32)
    model.eval()
    levels = np.full(len(rows), level)
    with torch.inference_mode():
        for start in range(0, len(rows), chunk):
            part = slice(start, start + chunk)
            crops, scalars = _batch(data, rows[part], levels[part], scale, False, None)
            out[part] = model(crops, scalars).numpy()
    placed = data.placed[level, rows]
    out[~placed] = NO_DEPTH_SCORE
    return out


def fit(data: CropSet, fit_rows: np.ndarray, stop_rows: np.ndarray, config: CNNConfig,
        seed: int, progress: bool = True) -> tuple[GraspCNN, dict[str, Any]]:
    """Train a :class:`GraspCNN` on ``fit_rows``, stopping on ``stop_rows``' ROC AUC.

    Rows whose rectangle has no depth under its strip are left out of fitting (the
    evaluator never asks the network about them).
    """
    config.check()
    generator = torch.Generator().manual_seed(seed)
    model = GraspCNN(data.colour, generator=generator)
    labels = data.trials["labels"]
    fit_rows = fit_rows[data.placed[0, fit_rows]]
    if np.unique(labels[fit_rows]).size < 2:
        raise ValueError("the training split holds only one class; cannot train a classifier")
    positive = labels[fit_rows].mean()
    weights = torch.tensor([0.5 / (1 - positive), 0.5 / positive], dtype=torch.float32)
    decay = [p for name, p in model.named_parameters() if name.endswith("weight")]
    rest = [p for name, p in model.named_parameters() if not name.endswith("weight")]
    optimiser = torch.optim.AdamW([{"params": decay, "weight_decay": config.weight_decay},
                                   {"params": rest, "weight_decay": 0.0}],
                                  lr=config.learning_rate)
    scale = torch.from_numpy(quant_scale(data.colour))
    history: dict[str, Any] = {"loss": [], "stop_auc": [], "best_epoch": None,
                               "epoch_seconds": []}
    stopping = EarlyStopping(config.patience, config.max_minutes)
    level_count = min(config.levels, data.crops.shape[0])
    bar = tqdm(range(config.epochs), desc="cnn epochs", disable=not progress, leave=False)
    for epoch in bar:
        started = time.perf_counter()
        model.train()
        order = fit_rows[torch.randperm(len(fit_rows), generator=generator).numpy()]
        total = 0.0
        for start in range(0, len(order), config.batch_size):
            rows = order[start : start + config.batch_size]
            levels = torch.randint(0, level_count, (len(rows),), generator=generator).numpy()
            crops, scalars = _batch(data, rows, levels, scale, True, generator)
            target = torch.from_numpy(labels[rows].astype(np.int64))
            loss = nn.functional.binary_cross_entropy_with_logits(
                model(crops, scalars), target.float(), weight=weights[target])
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            total += loss.item() * len(rows)
        history["loss"].append(total / len(order))
        auc = roc_auc(predict(model, data, stop_rows), labels[stop_rows]) if len(stop_rows) \
            else float("nan")
        history["stop_auc"].append(auc)
        history["epoch_seconds"].append(time.perf_counter() - started)
        bar.set_postfix(loss=f"{history['loss'][-1]:.3f}", val_auc=f"{auc:.3f}")
        stop = stopping.after_epoch(epoch + 1, auc if len(stop_rows) else None, model)
        history["best_epoch"] = stopping.best_epoch
        if stopping.stopped_by_time:
            history["stopped_by_time"] = True
        if stop:
            break
    if len(stop_rows) and stopping.best_state is not None:
        model.load_state_dict(stopping.best_state)
    return model.eval(), history


# --- evaluation ------------------------------------------------------------------------


def metrics(scores: np.ndarray, labels: np.ndarray, scenes: np.ndarray) -> dict[str, Any]:
    """ROC AUC, accuracy / precision / recall of ``score > 0`` and top-1 per scene."""
    return {"records": int(len(labels)), "positive_rate": float(labels.mean()),
            "roc_auc": roc_auc(scores, labels), **threshold_metrics(scores, labels),
            "top1_per_scene": top1_precision(scores, labels, scenes)}


def scene_ids(trials: dict[str, np.ndarray]) -> np.ndarray:
    return group_ids(trials["scene_seed"], trials["scene_index"])


def evaluate(model: GraspCNN, data: CropSet, rows: np.ndarray) -> dict[str, Any]:
    """Held-out figures of ``rows``: overall (full resolution), per scene kind and look, per
    pyramid level."""
    labels = data.trials["labels"]
    scenes = scene_ids(data.trials)
    scores = predict(model, data, rows)
    result = metrics(scores, labels[rows], scenes[rows])
    by_kind = {}
    for kind, kind_rows in kinds_of_scene(data.trials, rows).items():
        if np.unique(labels[kind_rows]).size == 2:
            by_kind[kind] = metrics(predict(model, data, kind_rows), labels[kind_rows],
                                    scenes[kind_rows])
    by_level = {f"level {level}": roc_auc(predict(model, data, rows, level), labels[rows])
                for level in range(data.crops.shape[0])}
    return {"held_out": result, "held_out_by_kind": by_kind, "roc_auc_by_level": by_level}


def evaluate_objects(model: GraspCNN, data: CropSet, name: str) -> dict[str, Any]:
    """Figures on a dataset of objects the network never saw, overall and per object."""
    labels = data.trials["labels"]
    rows = np.arange(len(data))
    result = evaluate(model, data, rows)
    per_object = {}
    for obj in np.unique(data.trials["object"]):
        obj_rows = rows[data.trials["object"] == obj]
        if obj and np.unique(labels[obj_rows]).size == 2:
            per_object[str(obj)] = roc_auc(predict(model, data, obj_rows), labels[obj_rows])
    return {"split": name, **result, "per_object_roc_auc": per_object,
            "objects": sorted(str(o) for o in np.unique(data.trials["object"]) if o)}


def unseen_objects(train: CropSet, test: CropSet, name: str) -> CropSet:
    """The trials of ``test`` on objects ``train`` never holds: its single-object scenes
    of unseen objects (the paper's six are in both splits, so a test-split dataset holds
    some seen ones; a clutter image may show seen ones beside the one grasped).

    Raises:
        ValueError: No such trial: every object of ``name`` was trained on.
    """
    keep = _unseen_rows(train.trials, test.trials, name)
    return CropSet(test.crops[:, keep], test.scalars[:, keep], test.placed[:, keep],
                   {field: values[keep] for field, values in test.trials.items()}, test.colour)


def _unseen_rows(train_trials: dict, test_trials: dict, name: str) -> np.ndarray:
    """Rows of ``test_trials`` that are single-object scenes of an object ``train_trials``
    never holds (see :func:`unseen_objects`); ValueError when there is none."""
    seen = set(np.unique(train_trials["object"]).tolist()) - {""}
    objects = test_trials["object"]
    single = test_trials["scene"] == "single" if "scene" in test_trials else \
        np.ones(len(objects), bool)
    keep = np.flatnonzero(single & ~np.isin(objects, sorted(seen)) & (objects != ""))
    if not len(keep):
        raise ValueError(f"--test-data {name}: no single-object trial of an object the network "
                         "never saw (held-out objects must be ones absent from --data)")
    return keep


def check_test_data(data, test_data) -> None:
    """Refuse, before any crop is cut, a ``--test-data`` dataset without a trial of an object
    ``data`` never holds (read from the shards' trial fields alone)."""
    if not test_data:
        return
    fields = ("object", "scene")
    seen = trial_fields(data, fields)
    for path in test_data:
        _unseen_rows(seen, trial_fields(path, fields), str(path))


# --- the whole training ----------------------------------------------------------------


def train_cnn(config) -> dict[str, Any]:
    """Run the CNN training of :class:`agents.learning.train.TrainConfig` ``config``
    (``--model cnn``): fit, calibrate, report, save. Returns the report."""
    cnn_config = CNNConfig(colour=config.colour,
                           epochs=CNNConfig.epochs if config.epochs is None else config.epochs,
                           batch_size=config.batch_size, learning_rate=config.lr,
                           weight_decay=config.weight_decay, patience=config.patience,
                           max_minutes=config.minutes)
    cnn_config.check()
    check_test_data(config.data, config.test_data)
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    data = build_crop_set(config.data, cnn_config.colour, cnn_config.levels, config.progress)
    tests = [(str(path), unseen_objects(
        data, build_crop_set(path, cnn_config.colour, 1, config.progress), str(path)))
        for path in config.test_data]
    crop_seconds = time.perf_counter() - started
    check_scenes(int(scene_ids(data.trials).max()) + 1, config.data, config.test_fraction)
    rng = np.random.default_rng(config.seed)
    train_rows, test_rows = split_by_scene(data.trials, config.test_fraction, rng)
    fit_rows, stop_rows = split_for_stopping(data.trials, train_rows, config.seed)
    if not len(stop_rows):
        raise ValueError(f"{config.data}: too few scenes to keep 10% for early stopping and "
                         "calibration (at least 10 training scenes are needed)")
    model, history = fit(data, fit_rows, stop_rows, cnn_config, config.seed, config.progress)
    labels = data.trials["labels"]
    threshold = calibrate_threshold(predict(model, data, stop_rows), labels[stop_rows])
    scene_result = {"split": "held-out scenes", "train_records": int(len(fit_rows)),
                    "stopping_records": int(len(stop_rows)),
                    "best_epoch": history["best_epoch"], **evaluate(model, data, test_rows)}
    object_results = [evaluate_objects(model, test, name) for name, test in tests]
    goals = {f"held-out scenes roc_auc >= {GOAL_CNN_AUC}":
             bool(scene_result["held_out"]["roc_auc"] >= GOAL_CNN_AUC)}
    for result in object_results:
        goals[f"held-out objects ({result['split']}) roc_auc >= {GOAL_OBJECT_AUC_CNN}"] = bool(
            result["held_out"]["roc_auc"] >= GOAL_OBJECT_AUC_CNN)
    report = {
        "model": "cnn", "channels": list(channels(cnn_config.colour)),
        "data": str(config.data), "labelled_by": labelling_hands(config.data),
        "records": int(len(data)),
        "positive_rate": float(labels.mean()),
        "scenes": int(scene_ids(data.trials).max() + 1),
        "objects": sorted(str(o) for o in np.unique(data.trials["object"]) if o),
        "settings": {**asdict(cnn_config), "seed": config.seed,
                     "test_fraction": config.test_fraction},
        "threshold": threshold,
        "splits": [scene_result, *object_results],
        "goals": goals,
        "histories": history,
        "seconds": {"crops": crop_seconds, "total": time.perf_counter() - started},
        "weights": str(config.out),
    }
    evaluator = CNNEvaluator(model, summary=json_ready(
        {k: v for k, v in report.items() if k not in ("splits", "histories", "weights")}
        | {"held_out_scenes": scene_result["held_out"],
           "held_out_objects": {r["split"]: r["held_out"] for r in object_results}}))
    evaluator.save(config.out)
    config.report.mkdir(parents=True, exist_ok=True)
    plot_curves(history, config.report / "training_curves.png")
    (config.report / "report.json").write_text(json.dumps(json_ready(report), indent=2))
    text = markdown(report)
    (config.report / "report.md").write_text(text)
    print(text)
    return report


def plot_curves(history: dict[str, Any], path: Path) -> None:
    """Training loss and validation ROC AUC per epoch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    epochs = np.arange(1, len(history["loss"]) + 1)
    ax.plot(epochs, history["loss"], marker="o", label="train (class-weighted BCE)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("binary cross-entropy")
    twin = ax.twinx()
    twin.plot(epochs, history["stop_auc"], color="tab:green", marker="^",
              label=f"validation ROC AUC (kept epoch {history['best_epoch']})")
    twin.set_ylabel("ROC AUC")
    handles = ax.get_lines() + twin.get_lines()
    ax.legend(handles, [h.get_label() for h in handles], fontsize=8, loc="center right")
    ax.set_title("CNN evaluator training")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(report: dict[str, Any]) -> str:
    """Human-readable summary of a CNN training report."""
    t = report["threshold"]
    lines = [
        f"# CNN evaluator training report (channels: {', '.join(report['channels'])})", "",
        f"Data: `{report['data']}`, {report['records']} trials, {report['positive_rate']:.1%} "
        f"positive, {report['scenes']} scenes, objects: {', '.join(report['objects'])}", "",
        "| split | held out | pos. rate | ROC AUC | accuracy | precision | recall "
        "| top-1/scene (achievable) |", "|---|---|---|---|---|---|---|---|",
    ]
    for result in report["splits"]:
        h, top = result["held_out"], result["held_out"]["top1_per_scene"]
        lines.append(f"| {result['split']} | {h['records']} | {h['positive_rate']:.1%} "
                     f"| {h['roc_auc']:.3f} | {h['accuracy']:.1%} | {h['precision']:.1%} "
                     f"| {h['recall']:.1%} | {top['precision']:.1%} of {top['groups']} "
                     f"({top['achievable']:.1%}) |")
    for result in report["splits"]:
        lines += ["", f"{result['split']} by kind:", "",
                  "| scenes | trials | pos. rate | ROC AUC | accuracy |", "|---|---|---|---|---|"]
        for kind, h in result["held_out_by_kind"].items():
            lines.append(f"| {kind} | {h['records']} | {h['positive_rate']:.1%} "
                         f"| {h['roc_auc']:.3f} | {h['accuracy']:.1%} |")
        levels = ", ".join(f"{k} {v:.3f}" for k, v in result["roc_auc_by_level"].items())
        lines.append(f"\nROC AUC by pyramid level: {levels}")
        if "per_object_roc_auc" in result:
            lines.append("\nPer object: " + ", ".join(
                f"{k} {v:.3f}" for k, v in result["per_object_roc_auc"].items()))
    score = "none reached" if t["score"] is None else f"{t['score']:.3f}"
    lines += ["", f"Calibrated threshold: {score} ({t['rule']}; on {t['validation_trials']} "
              "validation trials" + ("" if t["score"] is None else
                                     f": precision {t['precision']:.1%}, recall "
                                     f"{t['recall']:.1%}") + ")", "", "Goals:"]
    for goal, met in report["goals"].items():
        lines.append(f"- {goal}: {'MET' if met else 'NOT MET'}")
    stopped = " (stopped by the time budget)" if report["histories"].get("stopped_by_time") \
        else ""
    lines += ["", f"Weights: `{report['weights']}`; best epoch "
              f"{report['histories']['best_epoch']} of {len(report['histories']['loss'])}"
              f"{stopped}; {report['seconds']['total'] / 60:.1f} min"]
    return "\n".join(lines) + "\n"
