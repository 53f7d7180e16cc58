"""Train the grasp evaluator on a labelled-grasp dataset and report how well it generalises.

    python -m agents.train --data data/grasps --out assets/weights/evaluator_paper_main.pt
    python -m agents.train --data data/grasps --stage cascade \\
        --out assets/weights/evaluator_paper_cascade.pt
    python -m agents.train --data data/grasps --size small \\
        --out assets/weights/evaluator_small_main.pt

``--size`` (``paper``, the default, or ``small``) and ``--stage`` pick the layer sizes
(:data:`agents.evaluators.sae.EVALUATOR_SIZES`); ``--hidden H1 H2`` overrides them.
``--model cnn`` trains the CNN evaluator on the dataset's frames instead
(:mod:`agents.learning.cnn_training`). Every trained evaluator records its calibrated
"nothing graspable" threshold (:func:`agents.learning.metrics.calibrate_threshold`) in its
weight file.

Steps:

1. Load the shards (:mod:`agents.learning.shards`) and hold out whole scenes (a scene is one
   ``(scene_seed, scene_index)`` pair: one render, many grasp trials), so no trial of a
   test scene is seen in training.
2. Standardise features, pre-train both hidden layers as sparse auto-encoders, fine-tune
   the stack (:mod:`agents.learning.sae_training`); save the scene-split model as the
   evaluator file.
3. With two or more objects, train a second model with some objects left out entirely
   and report it too (how the evaluator does on objects it never saw); not saved.
4. Calibrate the threshold on the early-stopping scenes (never the held-out ones) and
   save it with the model.
5. Write ``report.json``, ``report.md`` and ``training_curves.png`` to ``--report`` and
   print the markdown, including whether the goals (held-out-scene ROC AUC >= 0.95,
   accuracy >= 85 %, held-out objects >= 0.92) are met.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import torch

from agents.evaluators.sae import (
    DEFAULT_SIZE,
    EVALUATOR_SIZES,
    STAGES,
    GraspEvaluator,
    StackedSparseAutoencoder,
)
from agents.learning.cnn_training import CNNConfig
from agents.learning.metrics import (
    calibrate_threshold,
    group_ids,
    roc_auc,
    threshold_metrics,
    top1_precision,
)
from agents.learning.sae_training import FinetuneConfig, PretrainConfig, finetune, pretrain
from agents.learning.shards import labelling_hands, load_dataset
from agents.learning.trainer import (
    check_numbers,
    check_output,
    check_scenes,
    json_ready,
    kinds_of_scene,
    scene_count,
    single_object_rows,
    split_by_object,
    split_by_scene,
    split_for_stopping,
)
from agents.perception.spec import FEATURE_DIM
from grasp_env.cli import names, parse, shared

GOAL_AUC = 0.95  # held-out scenes (the paper-size evaluator issue's goals)
GOAL_ACCURACY = 0.85
GOAL_OBJECT_AUC = 0.92  # held-out objects


# --- training and evaluation -----------------------------------------------------------


def train_model(
    features: np.ndarray,
    labels: np.ndarray,
    hidden: tuple[int, int],
    pretrain_config: PretrainConfig,
    finetune_config: FinetuneConfig,
    seed: int,
    validation: tuple[np.ndarray, np.ndarray] | None = None,
    progress: bool = True,
    stop_on: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[StackedSparseAutoencoder, dict[str, Any]]:
    """Standardise, pre-train and fine-tune a model; returns it and its loss histories."""
    if np.unique(labels).size < 2:
        raise ValueError("the training split holds only one class; cannot train a classifier")
    generator = torch.Generator().manual_seed(seed)
    model = StackedSparseAutoencoder(features.shape[1], hidden, generator=generator)
    model.fit_normalisation(features)
    layers = pretrain(model, features, pretrain_config, generator, progress=progress)
    tuning = finetune(
        model, features, labels, finetune_config, generator, validation, progress=progress,
        stop_on=stop_on,
    )
    return model.eval(), {"pretrain": layers, "finetune": tuning}


def evaluate(
    evaluator: GraspEvaluator, data: dict[str, np.ndarray], rows: np.ndarray
) -> dict[str, Any]:
    """Held-out metrics of ``evaluator`` on ``rows`` of ``data``."""
    scores = evaluator.score(data["features"][rows])
    labels = data["labels"][rows]
    scenes = group_ids(data["scene_seed"][rows], data["scene_index"][rows])
    return {
        "records": int(rows.size),
        "positive_rate": float(labels.mean()),
        "roc_auc": roc_auc(scores, labels),
        **threshold_metrics(scores, labels),
        "top1_per_scene": top1_precision(scores, labels, scenes),
        "mean_score": {
            "positive": float(scores[labels == 1].mean()) if labels.any() else float("nan"),
            "negative": float(scores[labels == 0].mean()) if not labels.all() else float("nan"),
        },
    }


def run_split(
    name: str,
    data: dict[str, np.ndarray],
    train_rows: np.ndarray,
    test_rows: np.ndarray,
    config: TrainConfig,
    extra: dict[str, Any] | None = None,
) -> tuple[GraspEvaluator, dict[str, Any]]:
    """Train on ``train_rows``, evaluate on ``test_rows``; returns evaluator and result."""
    started = time.perf_counter()
    features, labels = data["features"], data["labels"]
    fit_rows, stop_rows = split_for_stopping(data, train_rows, config.seed)
    model, histories = train_model(
        features[fit_rows],
        labels[fit_rows],
        tuple(config.hidden),
        pretrain_config(config),
        finetune_config(config),
        config.seed,
        validation=(features[test_rows], labels[test_rows]),
        progress=config.progress,
        stop_on=(features[stop_rows], labels[stop_rows]) if len(stop_rows) else None,
    )
    evaluator = GraspEvaluator(model)
    result = {
        "split": name,
        "threshold": calibrate_threshold(evaluator.score(features[stop_rows]),
                                         labels[stop_rows]),
        **(extra or {}),
        "train_records": int(train_rows.size),
        "stopping_records": int(stop_rows.size),
        "best_epoch": histories["finetune"].get("best_epoch"),
        "train_positive_rate": float(labels[train_rows].mean()),
        "held_out": evaluate(evaluator, data, test_rows),
        "held_out_by_kind": {kind: evaluate(evaluator, data, rows)
                             for kind, rows in kinds_of_scene(data, test_rows).items()
                             if np.unique(data["labels"][rows]).size == 2},
        "train_seconds": time.perf_counter() - started,
        "histories": histories,
    }
    return evaluator, result


def pretrain_config(config: TrainConfig) -> PretrainConfig:
    """Pre-training settings from the command line."""
    return PretrainConfig(
        epochs=config.epochs_pretrain,
        batch_size=config.batch_size,
        learning_rate=config.lr,
        lambda_sparse=config.lambda_sparse,
        max_samples=config.pretrain_samples,
    )


def finetune_config(config: TrainConfig) -> FinetuneConfig:
    """Fine-tuning settings from the command line."""
    return FinetuneConfig(
        epochs=FinetuneConfig.epochs if config.epochs is None else config.epochs,
        max_minutes=config.minutes,
        batch_size=config.batch_size,
        learning_rate=config.lr,
        weight_decay=config.weight_decay,
        patience=config.patience,
    )


def goals(result: dict[str, Any], object_result: dict[str, Any] | None = None) -> dict[str, bool]:
    """Whether the held-out-scene (and held-out-object) results meet the project's goals."""
    held_out = result["held_out"]
    met = {
        f"held-out scenes roc_auc >= {GOAL_AUC}": bool(held_out["roc_auc"] >= GOAL_AUC),
        f"held-out scenes accuracy >= {GOAL_ACCURACY}":
            bool(held_out["accuracy"] >= GOAL_ACCURACY),
    }
    if object_result is not None:
        auc = object_result["held_out"]["roc_auc"]
        met[f"held-out objects roc_auc >= {GOAL_OBJECT_AUC}"] = bool(auc >= GOAL_OBJECT_AUC)
    return met


# --- report ----------------------------------------------------------------------------


def plot_curves(results: list[dict[str, Any]], path: Path) -> None:
    """Pre-training reconstruction and fine-tuning loss per epoch, one row per split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 3, figsize=(13, 3.4 * len(results)), squeeze=False)
    for row, result in zip(axes, results, strict=True):
        for layer, (ax, history) in enumerate(
            zip(row[:2], result["histories"]["pretrain"], strict=True), start=1
        ):
            epochs = np.arange(1, len(history["reconstruction"]) + 1)
            ax.plot(epochs, history["reconstruction"], marker="o", label="reconstruction")
            ax.set_title(f"{result['split']}: layer {layer} auto-encoder")
            ax.set_xlabel("epoch")
            ax.set_ylabel("squared error per input")
            twin = ax.twinx()
            twin.plot(epochs, history["sparsity"], color="tab:orange", ls="--", label="mean |a|")
            twin.set_ylabel("mean |a|")
            handles = ax.get_lines() + twin.get_lines()
            ax.legend(handles, [h.get_label() for h in handles], loc="upper right", fontsize=8)
        tuning = result["histories"]["finetune"]
        epochs = np.arange(1, len(tuning["loss"]) + 1)
        row[2].plot(epochs, tuning["loss"], marker="o", label="train (class-weighted)")
        if "validation_loss" in tuning:
            row[2].plot(epochs, tuning["validation_loss"], marker="s", label="held out")
        if "stop_auc" in tuning:
            twin = row[2].twinx()
            twin.plot(epochs, tuning["stop_auc"], color="tab:green", marker="^",
                      label=f"ROC AUC, stopping split (kept epoch {tuning['best_epoch']})")
            twin.set_ylabel("ROC AUC")
            twin.legend(fontsize=8, loc="center right")
        row[2].set_title(f"{result['split']}: fine-tuning")
        row[2].set_xlabel("epoch")
        row[2].set_ylabel("binary cross-entropy")
        row[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(report: dict[str, Any]) -> str:
    """Human-readable summary of ``report``."""
    lines = [
        f"# Evaluator training report ({report['size']} {report['stage']}, "
        f"hidden={report['hidden']})",
        "",
        f"Data: `{report['data']}`, {report['records']} records, "
        f"{report['positive_rate']:.1%} positive, {report['scenes']} scenes, "
        f"objects: {', '.join(report['objects'])}",
        "",
        "| split | train | held out | pos. rate | ROC AUC | accuracy | precision | recall "
        "| top-1/scene (achievable) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for result in report["splits"]:
        h = result["held_out"]
        top = h["top1_per_scene"]
        name = result["split"]
        if "held_out_objects" in result:
            name += f" ({', '.join(result['held_out_objects'])})"
        lines.append(
            f"| {name} | {result['train_records']} | {h['records']} | {h['positive_rate']:.1%} "
            f"| {h['roc_auc']:.3f} | {h['accuracy']:.1%} | {h['precision']:.1%} "
            f"| {h['recall']:.1%} | {top['precision']:.1%} of {top['groups']} "
            f"({top['achievable']:.1%}) |"
        )
    by_kind = report["splits"][0].get("held_out_by_kind", {})
    if by_kind:
        lines += ["", "Held-out scenes by kind:", "",
                  "| scenes | held out | pos. rate | ROC AUC | accuracy |", "|---|---|---|---|---|"]
        for kind, h in by_kind.items():
            lines.append(f"| {kind} | {h['records']} | {h['positive_rate']:.1%} "
                         f"| {h['roc_auc']:.3f} | {h['accuracy']:.1%} |")
    threshold = report["splits"][0].get("threshold")
    if threshold is not None:
        score = "none reached" if threshold["score"] is None else f"{threshold['score']:.3f}"
        lines += ["", f"Calibrated threshold (saved with the model): {score} "
                  f"({threshold['rule']}; {threshold['validation_trials']} validation trials)"]
    lines += ["", "Goals:"]
    for goal, met in report["goals"].items():
        lines.append(f"- {goal}: {'MET' if met else 'NOT MET'}")
    lines += ["", f"Model: `{report['model']}`; curves: `{report['curves']}`"]
    return "\n".join(lines) + "\n"


# --- command line ----------------------------------------------------------------------


@dataclass
class TrainConfig:
    """Train the SAE grasp evaluator (python -m agents.train)."""

    data: Path
    """Dataset directory (shards; with --model cnn, their frames too)."""
    out: Annotated[Path, shared("out", None)]  # the evaluator file to write (.pt)
    size: str = DEFAULT_SIZE
    """Named evaluator size: paper (Lenz et al.'s) or small."""
    stage: str = "main"
    """Which network of the size: main (the main evaluator) or cascade (the cascade's first
    stage)."""
    hidden: Annotated[tuple[int, int] | None, names("by --size and --stage: " + "; ".join(
        f"{size} {stage} {h1} {h2}" for size, stages in EVALUATOR_SIZES.items()
        for stage, (h1, h2) in stages.items()), "H1 H2")] = None
    """Hidden layer sizes (overrides --size)."""
    lambda_sparse: float = PretrainConfig.lambda_sparse
    """L1 code penalty of the auto-encoders (eq. 5)."""
    epochs_pretrain: int = PretrainConfig.epochs
    """Pre-training epochs per layer."""
    pretrain_samples: int = PretrainConfig.max_samples
    """Pre-train on a random subset of at most this many records."""
    epochs: Annotated[int | None,
                      names(f"sae {FinetuneConfig.epochs}, cnn {CNNConfig.epochs}", "N")] = None
    """Most epochs of the supervised fitting (the SAE's fine-tuning, the CNN's training)."""
    minutes: float | None = None
    """Time budget of the supervised fitting, minutes: it stops after the epoch that passes
    it, keeping the best epoch (default: none)."""
    batch_size: int = 256
    lr: float = 1e-3
    """Adam(W) learning rate."""
    weight_decay: float = FinetuneConfig.weight_decay
    patience: int = FinetuneConfig.patience
    """Training stops after this many epochs without a better ROC AUC on 10% of the
    training scenes kept out of fitting, and keeps the best epoch (cnn: 4 by default)."""
    model: Literal["sae", "cnn", "dense"] = "sae"
    """Which network: sae (the paper's auto-encoder, --size and --stage), cnn (the
    grasp-aligned crop network) or dense (the dense agent's network; its options:
    python -m agents.train --model dense --help)."""
    colour: bool = True
    """The CNN's crops have colour channels (--model cnn; --no-colour: height and validity
    only)."""
    test_data: tuple[Path, ...] = ()
    """Datasets of objects the network never saw (--model cnn: the test split, gen:
    objects), each reported as held-out objects."""
    test_fraction: float = 0.2
    """Share of scenes (and of objects) held out."""
    seed: int = 0
    """Seed of splits, initialisation and batches."""
    threads: int = 1
    """Torch intra-op threads. One: batch-256 products are too small to split well;
    measured 53 s vs 96 s (2 threads) for 30k records on the shared 2-core machine."""
    report: Path | None = None
    """Report directory (default: <out without .pt>_report)."""
    object_split: bool = True
    """Also train and report the leave-objects-out model."""
    progress: bool = True
    """Show progress bars."""
    calibrate_only: bool = False
    """Train nothing: calibrate the existing --out weight file's threshold (either model)
    on every trial of --data (a dataset it was not trained on) and write it into the file."""

    def __post_init__(self):
        if self.hidden is None:
            self.hidden = EVALUATOR_SIZES.get(self.size, {}).get(self.stage)
        self.hidden = tuple(self.hidden) if self.hidden is not None else None
        if self.report is None:
            self.report = self.out.with_name(f"{self.out.stem}_report")

    def check(self) -> None:
        """Raise ValueError on options no training could use (before any work)."""
        check_output(self.out, "--out")
        if self.calibrate_only and not Path(self.out).is_file():
            raise ValueError(f"--calibrate-only: --out {self.out} is no weight file to calibrate")
        if self.report is not None:
            check_output(self.report, "--report", directory=True)
        if not Path(self.data).is_dir():
            raise ValueError(f"--data {self.data}: no such dataset directory")
        for path in self.test_data:
            if not Path(path).is_dir():
                raise ValueError(f"--test-data {path}: no such dataset directory")
        if self.model == "dense":
            raise ValueError("--model dense is trained by python -m agents.train --model dense "
                             "(agents.train_dense), which joins the dense agent's views")
        if self.model not in ("sae", "cnn"):
            raise ValueError(f"--model must be sae, cnn or dense, got {self.model!r}")
        if self.test_data and self.model != "cnn":
            raise ValueError("--test-data is read by --model cnn only")
        check_numbers(self, positive=("epochs", "epochs_pretrain", "pretrain_samples",
                                      "batch_size", "patience", "threads", "lr", "minutes"),
                      not_negative=("weight_decay", "lambda_sparse"))
        if not 0 < self.test_fraction < 1:
            raise ValueError("--test-fraction must be in (0, 1)")
        if self.model == "cnn":
            return
        if self.size not in EVALUATOR_SIZES:
            raise ValueError(f"--size must be one of {list(EVALUATOR_SIZES)}, got {self.size!r}")
        if self.stage not in STAGES:
            raise ValueError(f"--stage must be one of {list(STAGES)}, got {self.stage!r}")
        if len(self.hidden) != 2 or min(self.hidden) < 1:
            raise ValueError(f"--hidden must be two positive sizes, got {self.hidden}")


def calibrate_file(config: TrainConfig) -> dict[str, Any]:
    """``--calibrate-only``: the threshold of the weight file ``--out`` (an SAE or a CNN) on
    every trial of ``--data``, written into the file's metadata; returns the record."""
    from agents.evaluators import load
    from agents.evaluators.cnn import CNNEvaluator

    evaluator = load(config.out)
    if isinstance(evaluator, CNNEvaluator):
        from agents.learning.cnn_training import build_crop_set, predict

        data = build_crop_set(config.data, evaluator.colour, 1, config.progress)
        labels = data.trials["labels"]
        scores = predict(evaluator.model, data, np.arange(len(data)))
    else:
        data = load_dataset(config.data)
        labels, scores = data["labels"], evaluator.score(data["features"])
    record = calibrate_threshold(scores, labels) | {"data": str(config.data)}
    evaluator.summary = json_ready(evaluator.summary | {"threshold": record})
    evaluator.save(config.out)
    score = "none reached" if record["score"] is None else f"{record['score']:.3f}"
    print(f"{config.out}: calibrated threshold {score} ({record['rule']}; "
          f"{record['validation_trials']} trials of {config.data})")
    return record


def train(config: TrainConfig) -> dict[str, Any]:
    """Run the whole training and reporting; returns the report dict."""
    config.check()
    if config.calibrate_only:
        return calibrate_file(config)
    if config.model == "cnn":
        from agents.learning.cnn_training import train_cnn

        return train_cnn(config)
    torch.set_num_threads(config.threads)
    data = load_dataset(config.data)
    if data["features"].shape[1] != FEATURE_DIM:
        raise ValueError(
            f"{config.data}: features have {data['features'].shape[1]} values, "
            f"the evaluator expects {FEATURE_DIM}"
        )
    check_scenes(scene_count(data), config.data, config.test_fraction)
    rng = np.random.default_rng(config.seed)
    train_rows, test_rows = split_by_scene(data, config.test_fraction, rng)
    evaluator, scene_result = run_split("held-out scenes", data, train_rows, test_rows, config)
    results = [scene_result]
    objects = [o for o in np.unique(data["object"]).tolist() if o]  # "": clutter, none held
    object_result = None
    if len(np.unique(data["object"][single_object_rows(data)])) >= 2 and config.object_split:
        train_rows, test_rows, held_out = split_by_object(data, config.test_fraction, rng)
        _, object_result = run_split(
            "held-out objects",
            data,
            train_rows,
            test_rows,
            config,
            extra={"held_out_objects": held_out},
        )
        results.append(object_result)

    config.report.mkdir(parents=True, exist_ok=True)
    curves = config.report / "training_curves.png"
    plot_curves(results, curves)
    report = {
        "size": config.size if tuple(config.hidden) == EVALUATOR_SIZES[config.size][
            config.stage] else "custom",
        "stage": config.stage,
        "hidden": list(config.hidden),
        "data": str(config.data),
        "labelled_by": labelling_hands(config.data),
        "records": int(data["labels"].size),
        "positive_rate": float(data["labels"].mean()),
        "scenes": scene_count(data),
        "objects": objects,
        "settings": {
            "pretrain": asdict(pretrain_config(config)),
            "finetune": asdict(finetune_config(config)),
            "seed": config.seed,
            "test_fraction": config.test_fraction,
        },
        "splits": results,
        "goals": goals(scene_result, object_result),
        "model": str(config.out),
        "curves": str(curves),
    }
    evaluator.summary = json_ready(
        {k: v for k, v in report.items() if k not in ("splits", "model", "curves")}
        | {"held_out_scenes": scene_result["held_out"], "threshold": scene_result["threshold"]}
    )
    evaluator.save(config.out)
    (config.report / "report.json").write_text(json.dumps(json_ready(report), indent=2))
    text = markdown(report)
    (config.report / "report.md").write_text(text)
    print(text)
    return report


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m agents.train``; returns the exit status."""
    config = parse(TrainConfig, argv)
    try:
        train(config)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
