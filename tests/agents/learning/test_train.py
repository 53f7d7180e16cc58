"""agents.learning.train (the SAE) and the scene splits it trains on; an end-to-end run of the
command."""

import json

import numpy as np
import pytest
import torch

from agents.evaluators.sae import GraspEvaluator
from agents.learning.shards import write_meta, write_shard
from agents.learning.train import main
from agents.learning.trainer import split_by_object, split_by_scene
from agents.perception.spec import FEATURE_DIM

torch.set_num_threads(1)


def synthetic_data(n_scenes: int, per_scene: int, seed: int) -> dict[str, np.ndarray]:
    """Scenes of two objects whose labels follow a rule the features encode."""
    rng = np.random.default_rng(seed)
    n = n_scenes * per_scene
    latent = rng.normal(size=(n, 4))
    mixing = rng.normal(size=(4, FEATURE_DIM))
    features = latent @ mixing + 0.5 * rng.normal(size=(n, FEATURE_DIM))
    scene = np.repeat(np.arange(n_scenes), per_scene)
    return {
        "features": features.astype(np.float32),
        "labels": (latent[:, 0] > 0.3).astype(np.uint8),
        "rectangles": rng.uniform(0, 400, size=(n, 5)).astype(np.float32),
        "lift_height": rng.uniform(0, 0.1, size=n).astype(np.float32),
        "scene_seed": 100 + scene,
        "scene_index": scene,
        "object": np.where(scene % 3 == 0, "mug", np.where(scene % 3 == 1, "box", "can")),
        "scene": np.where(scene % 2 == 0, "single", "pile"),
        "randomize": np.where(scene % 4 < 2, "none", "full"),
        "failure": np.where(latent[:, 0] > 0.3, "", "missed"),
    }


def test_splits_hold_out_whole_scenes_and_whole_objects():
    data = synthetic_data(10, 5, seed=0)
    train, test = split_by_scene(data, 0.2, np.random.default_rng(0))
    assert np.intersect1d(data["scene_index"][train], data["scene_index"][test]).size == 0
    assert np.union1d(train, test).size == 50 and np.unique(data["scene_index"][test]).size == 2
    train, test, held_out = split_by_object(data, 0.3, np.random.default_rng(0))
    assert len(held_out) == 1
    assert set(data["object"][test]) == set(held_out)
    assert held_out[0] not in set(data["object"][train])
    with pytest.raises(ValueError, match="single scene"):
        split_by_scene({k: v[:5] for k, v in data.items()}, 0.2, np.random.default_rng(0))


@pytest.mark.slow
def test_cli_trains_end_to_end_and_writes_model_report_and_curves(tmp_path, capsys):
    data = synthetic_data(12, 30, seed=1)
    dataset = tmp_path / "data"
    write_meta(dataset, {"generator": "test_train"})
    for shard in range(3):
        rows = slice(shard * 120, (shard + 1) * 120)
        write_shard(dataset, shard, {k: v[rows] for k, v in data.items()})
    out = tmp_path / "model" / "evaluator.pt"
    argv = [
        "--data",
        str(dataset),
        "--out",
        str(out),
        "--hidden",
        "16",
        "8",
        "--epochs-pretrain",
        "2",
        "--epochs",
        "15",
        "--batch-size",
        "32",
        "--threads",
        "1",
        "--no-progress",
        "--seed",
        "3",
    ]

    assert main(argv) == 0

    printed = capsys.readouterr().out
    report_dir = tmp_path / "model" / "evaluator_report"
    report = json.loads((report_dir / "report.json").read_text())
    assert [s["split"] for s in report["splits"]] == ["held-out scenes", "held-out objects"]
    scene = report["splits"][0]["held_out"]
    assert scene["roc_auc"] > 0.9  # the rule is learnable from 288 training records
    tuning = report["splits"][0]["histories"]["finetune"]
    # Early stopping on the training split's own held-back scenes: 15 epochs at most, and
    # `patience` (3) epochs after the best one unless the 15 ran out first.
    assert len(tuning["loss"]) == min(15, tuning["best_epoch"] + 3)
    assert report["splits"][0]["stopping_records"] > 0
    assert (report_dir / "training_curves.png").stat().st_size > 10_000
    assert (report_dir / "report.md").read_text() in printed
    assert "held-out scenes roc_auc >= 0.95: " in printed
    assert "held-out objects roc_auc >= 0.92: " in printed
    # Per kind of held-out scene: the scene kinds and the randomization.
    by_kind = report["splits"][0]["held_out_by_kind"]
    assert {"single", "pile"} <= set(by_kind) <= {"single", "pile", "plain", "full"}
    assert sum(by_kind[k]["records"] for k in ("single", "pile")) == scene["records"]
    assert sum(by_kind.get(k, {"records": 0})["records"] for k in ("plain", "full")) == \
        scene["records"]
    assert "| pile |" in printed
    # The object split holds single-object scenes only (a clutter image shows several).
    objects_split = report["splits"][1]
    single_rows = int((data["scene"] == "single").sum())
    assert objects_split["train_records"] + objects_split["held_out"]["records"] == single_rows

    evaluator = GraspEvaluator.load(out)
    assert evaluator.hidden == (16, 8)
    assert evaluator.summary["held_out_scenes"]["roc_auc"] == pytest.approx(scene["roc_auc"])
    # The calibrated threshold, from the stopping scenes, travels in the weight file.
    threshold = evaluator.summary["threshold"]
    assert threshold == report["splits"][0]["threshold"] and "precision" in threshold["rule"]
    assert threshold["validation_trials"] == report["splits"][0]["stopping_records"]
    assert evaluator.threshold == threshold["score"]


def test_cli_reports_bad_dataset_as_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:  # checked before any work
        main(["--data", str(tmp_path / "missing"), "--out", str(tmp_path / "m.pt"),
              "--no-progress"])
    assert exit_info.value.code == 2
    assert "missing" in capsys.readouterr().err


def test_size_and_stage_pick_the_layer_sizes(tmp_path, capsys):
    from agents.learning.train import TrainConfig

    def hidden(*extra):
        return TrainConfig(tmp_path, tmp_path / "m.pt", *extra).hidden

    assert hidden() == (200, 200)  # the paper's size by default
    assert hidden("paper", "cascade") == (50, 50)
    assert hidden("small", "main") == (64, 32)
    assert hidden("small", "cascade") == (16, 8)
    assert TrainConfig(tmp_path, tmp_path / "m.pt", hidden=(5, 3)).hidden == (5, 3)
    with pytest.raises(SystemExit) as stop:
        main(["--data", str(tmp_path), "--out", str(tmp_path / "m.pt"), "--size", "huge"])
    assert stop.value.code == 2
    assert "--size must be one of ['paper', 'small']" in capsys.readouterr().err
