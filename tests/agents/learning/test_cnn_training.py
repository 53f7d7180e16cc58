"""CNN training on a dataset's frames: learns a grasp rule it can only see in the crops,
stops on validation, calibrates, reports, and refuses what it cannot train on."""

import json

import numpy as np
import pytest
import torch

from agents.evaluators import load
from agents.evaluators.cnn import CNNEvaluator
from agents.learning.cnn_training import (
    CNNConfig,
    build_crop_set,
    fit,
    quant_scale,
    scene_crops,
    unseen_objects,
)
from agents.learning.shards import write_frames, write_meta, write_shard
from agents.learning.train import main
from agents.perception.crops import grasp_crops
from agents.perception.spec import FEATURE_DIM

torch.set_num_threads(1)
ROWS, COLS = 480, 640
K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])


def block_scene(rng):
    """A table 0.8 m away with one 3 cm tall block (short side 24-40 px, long 60-90 px) at a
    random place and yaw; returns the frame and the block (centre, yaw, short, long)."""
    depth = np.full((ROWS, COLS), 0.8, np.float32) + rng.normal(0, 0.001, (ROWS, COLS))
    rgb = np.full((ROWS, COLS, 3), 140, np.uint8)
    centre = rng.uniform([240, 180], [400, 300])
    yaw = rng.uniform(-np.pi / 2, np.pi / 2)
    short, long = rng.uniform(24, 40), rng.uniform(60, 90)
    ys, xs = np.mgrid[0:ROWS, 0:COLS]
    d = np.array([np.cos(yaw), -np.sin(yaw)])  # the block's long axis
    u = (xs - centre[0]) * d[0] + (ys - centre[1]) * d[1]
    v = -(xs - centre[0]) * d[1] + (ys - centre[1]) * d[0]
    inside = (np.abs(u) < long / 2) & (np.abs(v) < short / 2)
    depth[inside] -= 0.03
    rgb[inside] = (200, 80, 60)
    return {"rgb": rgb, "depth": depth.astype(np.float32), "intrinsics": K}, (centre, yaw,
                                                                              short, long)


def trials(rng, block, n=40):
    """Rectangles around the block, labelled by a rule only the image shows: the jaws close
    across the block's short side, centred on it, wider than it."""
    centre, yaw, short, long = block
    rects, labels = [], []
    for i in range(n):
        across = i % 2 == 0
        angle = yaw + (np.pi / 2 if across else 0.0) + rng.normal(0, 0.1)
        offset = rng.normal(0, 6 if i % 4 < 2 else 30, 2)
        width = rng.choice([36.0, 50.0, 64.0])
        rect = [*(centre + offset), angle, width, 28.0]
        along_block = abs(np.sin(angle - yaw))  # 1: closing across the short side
        good = along_block > 0.9 and np.hypot(*offset) < 10 and width > short + 4
        rects.append(rect)
        labels.append(int(good))
    return np.array(rects, np.float32), np.array(labels, np.uint8)


def write_dataset(directory, scenes, seed, objects):
    rng = np.random.default_rng(seed)
    per_shard = 4
    for shard in range(scenes // per_shard):
        records, frames = [], {"scene_index": [], "rgb": [], "depth": [], "intrinsics": []}
        for k in range(per_shard):
            index = shard * per_shard + k
            obs, block = block_scene(rng)
            rects, labels = trials(rng, block)
            n = len(labels)
            records.append({
                "features": np.zeros((n, FEATURE_DIM), np.float16), "labels": labels,
                "rectangles": rects, "lift_height": labels * 0.15,
                "scene_seed": np.full(n, seed + index), "scene_index": np.full(n, index),
                "object": np.full(n, objects[index % len(objects)]),
                "scene": np.full(n, "single"),
                "randomize": np.full(n, "none" if index % 2 else "full"),
                "failure": np.where(labels == 1, "", "missed")})
            for name, value in (("scene_index", index), ("rgb", obs["rgb"]),
                                ("depth", obs["depth"]), ("intrinsics", obs["intrinsics"])):
                frames[name].append(value)
        merged = {key: np.concatenate([r[key] for r in records]) for key in records[0]}
        write_frames(directory, shard, {k: np.stack(v) for k, v in frames.items()})
        write_shard(directory, shard, merged)
    write_meta(directory, {"label_version": 4, "objects": list(objects)})
    return directory


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("cnn_data")
    train = write_dataset(root / "train", 40, 0, ["block_a", "block_b", "block_c"])
    test = write_dataset(root / "test", 8, 100, ["block_x", "block_y"])
    return train, test


def test_stored_crops_are_the_evaluators_crops_quantised(datasets):
    rng = np.random.default_rng(5)
    obs, block = block_scene(rng)
    rects, _ = trials(rng, block, n=6)
    stored, scalars, placed = scene_crops(obs, rects, colour=True, levels=2)
    exact, exact_scalars, _ = grasp_crops(obs["rgb"], obs["depth"], K, rects)
    scale = quant_scale(True)
    assert stored.dtype == np.int8 and stored.shape[:2] == (2, 6) and placed.all()
    np.testing.assert_allclose(stored[0] * scale, exact, atol=scale.max() / 2 + 1e-6)
    np.testing.assert_array_equal(scalars[0], exact_scalars)
    data = build_crop_set(datasets[1], colour=False, levels=1, progress=False)
    assert data.crops.shape == (1, 320, 2, 32, 32) and len(data) == 320
    assert set(data.trials["object"]) == {"block_x", "block_y"}


def test_the_time_budget_ends_a_training_without_stopping_rows(datasets):
    data = build_crop_set(datasets[1], colour=False, levels=1, progress=False)
    rows = np.arange(len(data))
    config = CNNConfig(colour=False, epochs=4, levels=1, batch_size=64, max_minutes=1e-9)
    _, history = fit(data, rows, rows[:0], config, seed=0, progress=False)
    assert len(history["loss"]) == 1 and history["stopped_by_time"]
    assert history["best_epoch"] is None


@pytest.mark.slow
def test_training_learns_the_rule_calibrates_and_reports(datasets, tmp_path):
    train, test = datasets
    out = tmp_path / "cnn.pt"
    status = main(["--model", "cnn", "--data", str(train), "--out", str(out),
                   "--test-data", str(test), "--epochs", "8", "--patience", "8",
                   "--no-progress", "--test-fraction", "0.25"])
    assert status == 0
    evaluator = load(out)
    assert isinstance(evaluator, CNNEvaluator) and evaluator.colour
    report = json.loads((tmp_path / "cnn_report" / "report.json").read_text())
    scenes, objects = report["splits"]
    assert scenes["split"] == "held-out scenes" and objects["split"] == str(test)
    assert scenes["held_out"]["roc_auc"] > 0.85 and objects["held_out"]["roc_auc"] > 0.85
    assert set(scenes["roc_auc_by_level"]) == {"level 0", "level 1", "level 2"}
    assert {"full", "plain"} <= set(scenes["held_out_by_kind"])
    assert report["threshold"]["rule"] and report["histories"]["best_epoch"] >= 1
    assert evaluator.summary["threshold"] == report["threshold"]
    assert (tmp_path / "cnn_report" / "report.md").read_text().startswith("# CNN evaluator")
    # Calibrating again on another dataset rewrites only the threshold.
    assert main(["--model", "cnn", "--data", str(test), "--out", str(out), "--calibrate-only",
                 "--no-progress"]) == 0
    again = load(out)
    assert again.summary["threshold"]["data"] == str(test)
    assert again.summary["threshold"]["validation_trials"] == 320
    np.testing.assert_array_equal(again.model.head[2].weight.detach(),
                                  evaluator.model.head[2].weight.detach())


def test_held_out_objects_are_only_the_unseen_ones(datasets, tmp_path, capsys, monkeypatch):
    from agents.learning import cnn_training

    train, test = datasets
    with monkeypatch.context() as patch:  # refused before any crop is cut
        patch.setattr(cnn_training, "build_crop_set",
                      lambda *a, **k: pytest.fail("crops cut before the refusal"))
        status = main(["--model", "cnn", "--data", str(train), "--out", str(tmp_path / "c.pt"),
                       "--test-data", str(train), "--epochs", "1", "--no-progress"])
    assert status == 2 and "never saw" in capsys.readouterr().err
    assert not (tmp_path / "c.pt").exists()
    seen = build_crop_set(train, colour=False, levels=1, progress=False)
    mixed = build_crop_set(test, colour=False, levels=1, progress=False)
    mixed.trials["object"][:40] = "block_a"  # one scene of a trained object
    unseen = unseen_objects(seen, mixed, "mixed")
    assert len(unseen) == len(mixed) - 40 and "block_a" not in set(unseen.trials["object"])
    np.testing.assert_array_equal(unseen.crops, mixed.crops[:, 40:])


@pytest.mark.parametrize("out, message", [
    (lambda tmp: tmp, "is a directory"),
    (lambda tmp: tmp / "a_file" / "cnn.pt", "is a file"),
])
def test_a_bad_out_is_refused_before_any_work(datasets, tmp_path, capsys, out, message):
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(SystemExit) as exit_info:
        main(["--model", "cnn", "--data", str(datasets[0]), "--out", str(out(tmp_path))])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="epochs"):
        CNNConfig(epochs=0).check()
    with pytest.raises(ValueError, match="learning rate"):
        CNNConfig(learning_rate=0.0).check()
