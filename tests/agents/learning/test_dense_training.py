"""Training the dense network: augmentation, trial-pixel losses, calibration, the command."""

import json

import numpy as np
import pytest
import torch

from agents.evaluators.dense import INPUT_SIZE, DenseGraspModel, InputView
from agents.learning import dense_training, shards
from agents.learning.dense_training import (
    CANVAS,
    DenseTrainConfig,
    at_trial_angles,
    augment,
    image_trials,
    load_scenes,
    transformed_angles,
    trial_losses,
)
from agents.learning.metrics import RULE
from agents.perception.spec import FEATURE_DIM
from agents.search.dense import frame_area
from agents.train_dense import main
from grasp_env.geometry.rectangles import wrap_angle

KINECT = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])


def test_rotations_and_flips_turn_the_closing_angle():
    angles = np.array([0.0, 0.4, -1.3])
    turn = np.radians(30)
    # cv2's rotation of +30 degrees: counter-clockwise as seen (y down).
    rotation = np.array([[np.cos(turn), np.sin(turn)], [-np.sin(turn), np.cos(turn)]])
    turned, widths = transformed_angles(rotation, angles, [10, 20, 30])
    np.testing.assert_allclose(wrap_angle(turned - angles - turn), 0, atol=1e-12)
    np.testing.assert_allclose(widths, [10, 20, 30])
    flipped, _ = transformed_angles(np.diag([-1.0, 1.0]), angles, 1.0)
    np.testing.assert_allclose(wrap_angle(flipped + angles), 0, atol=1e-12)
    scaled = transformed_angles(np.eye(2) * 0.5, angles, 10.0)[1]
    np.testing.assert_allclose(scaled, 5.0)


def bar_canvas(x, y, angle, length=30):
    """A canvas (height channel) with a bar of ``length`` along ``angle`` through (x, y)."""
    image = np.zeros((CANVAS, CANVAS, 2), np.float16)
    for t in np.linspace(-length / 2, length / 2, 4 * length):
        for w in (-1.0, 0.0, 1.0):  # 3 pixels thick: it survives bilinear resampling
            row = int(round(y - t * np.sin(angle) + w * np.cos(angle)))
            image[row, int(round(x + t * np.cos(angle) + w * np.sin(angle))), 0] = 1
    return image


def test_augmentation_moves_the_trials_with_the_image():
    rng = np.random.default_rng(4)
    for _ in range(10):
        angle = rng.uniform(-np.pi / 2, np.pi / 2)
        x, y = rng.uniform(100, 140, 2)
        trials = np.array([[x, y, angle, 20.0, 1.0]], np.float32)
        image, moved = augment(bar_canvas(x, y, angle), trials, rng)
        assert image.shape == (2, INPUT_SIZE, INPUT_SIZE) and len(moved) == 1
        mx, my, mangle, mwidth, label = moved[0]
        assert mwidth == pytest.approx(20.0, abs=1e-3) and label == 1
        # Along the moved trial's closing axis the bar is still there, across it not.
        along = [image[0, int(round(my - t * np.sin(mangle))), int(round(mx + t * np.cos(mangle)))]
                 for t in (-10, -5, 5, 10)]
        across = [image[0, int(round(my - t * np.cos(mangle))), int(round(mx - t * np.sin(mangle)))]
                  for t in (-10, 10)]
        assert min(along) > 0.5 and max(across) < 0.05


def test_training_crops_lie_around_a_trial():
    rng = np.random.default_rng(5)
    trials = np.array([[60.0, 180.0, 0.3, 20.0, 1.0]], np.float32)  # far off the centre
    for _ in range(5):
        image, moved = augment(bar_canvas(60, 180, 0.3), trials, rng, size=64)
        assert image.shape == (2, 64, 64) and len(moved) == 1
        assert np.all((moved[0, :2] >= 16) & (moved[0, :2] <= 48))


def test_trials_outside_the_input_are_dropped():
    far = np.array([[2.0, 2.0, 0.0, 20.0, 0.0], [CANVAS / 2, CANVAS / 2, 0, 20, 1]], np.float32)
    _, moved = augment(np.zeros((CANVAS, CANVAS, 2), np.float16), far,
                       np.random.default_rng(0))
    assert len(moved) == 1 and moved[0, 4] == 1


def test_losses_read_the_maps_at_the_trial_pixels_and_angles():
    bins = 4  # centres -67.5, -22.5, 22.5, 67.5 degrees
    output = torch.full((1, 2 * bins, INPUT_SIZE // 2, INPUT_SIZE // 2), -8.0)
    output[0, 2, 20, 30] = 8.0  # bin 2 (22.5 degrees) at input pixels (60-61, 40-41)
    output[0, bins:] = 0.5  # opening 16 px
    trials = torch.tensor([[[61.0, 41.0, np.radians(22.5), 16.0, 1.0],
                            [61.0, 41.0, np.radians(-67.5), 16.0, 0.0],  # same pixel
                            [10.0, 10.0, 1.0, 50.0, 0.0],
                            [100.0, 100.0, 0.0, 16.0, 1.0]]], dtype=torch.float32)
    mask = torch.tensor([[1.0, 1.0, 1.0, 0.0]])  # the fourth is padding
    losses = trial_losses(output, trials, mask, INPUT_SIZE, 1.0)
    assert losses["quality"] < 1e-3 and losses["width"] < 1e-6
    mask[0, 3] = 1.0  # a positive where the map says no: counted now
    assert trial_losses(output, trials, mask, INPUT_SIZE, 1.0)["quality"] > 1.0


def test_a_trial_angle_reads_between_the_two_nearest_bins_circularly():
    sampled = torch.tensor([[[0.0], [1.0], [2.0], [3.0], [10.0], [11.0], [12.0], [13.0]]])
    angles = torch.tensor([[np.radians(v) for v in (-67.5, 0.0, 67.5, 90.0 - 1e-6, -90.0)]],
                          dtype=torch.float32)
    quality, opening = at_trial_angles(sampled.expand(1, 8, 5), angles)
    # -67.5: bin 0; 0: halfway 1-2; 67.5: bin 3; +-90: halfway between bin 3 and bin 0.
    np.testing.assert_allclose(quality[0], [0.0, 1.5, 3.0, 1.5, 1.5], atol=1e-5)
    np.testing.assert_allclose(opening[0], [10.0, 11.5, 13.0, 11.5, 11.5], atol=1e-5)


def write_bar_dataset(directory, scenes, seed):
    """Scenes of one bar on a table; lifts: across the bar at its middle."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.arange(640), np.arange(480))
    for shard in range(scenes // 2):
        records, frames = [], {"scene_index": [], "rgb": [], "depth": [], "intrinsics": []}
        for scene in (2 * shard, 2 * shard + 1):
            cx, cy, angle = rng.uniform(250, 390), rng.uniform(180, 300), rng.uniform(0, np.pi)
            along = (u - cx) * np.cos(angle) - (v - cy) * np.sin(angle)
            across = (u - cx) * np.sin(angle) + (v - cy) * np.cos(angle)
            depth = np.full((480, 640), 0.8, np.float32)
            depth[(np.abs(along) < 40) & (np.abs(across) < 8)] = 0.76
            closing = angle + np.pi / 2
            good = np.column_stack([cx + rng.normal(0, 2, 16), cy + rng.normal(0, 2, 16),
                                    closing + rng.normal(0, 0.1, 16), np.full(16, 40.0),
                                    np.full(16, 28.0)])
            bad = np.column_stack([rng.uniform(150, 490, 16), rng.uniform(100, 380, 16),
                                   rng.uniform(0, np.pi, 16), np.full(16, 40.0),
                                   np.full(16, 28.0)])
            rectangles = np.concatenate([good, bad]).astype(np.float32)
            rectangles[:, 2] = wrap_angle(rectangles[:, 2])
            records.append({
                "features": np.zeros((32, FEATURE_DIM), np.float16),
                "labels": np.r_[np.ones(16), np.zeros(16)].astype(np.uint8),
                "rectangles": rectangles, "lift_height": np.zeros(32, np.float32),
                "scene_seed": np.full(32, scene), "scene_index": np.full(32, scene),
                "object": np.array(["bar"] * 32), "scene": np.array(["single"] * 32),
                "randomize": np.array(["none"] * 32), "failure": np.array([""] * 32)})
            frames["scene_index"].append(scene)
            frames["rgb"].append(np.zeros((480, 640, 3), np.uint8))
            frames["depth"].append(depth)
            frames["intrinsics"].append(KINECT)
        shards.write_shard(directory, shard, {k: np.concatenate([r[k] for r in records])
                                              for k in records[0]})
        shards.write_frames(directory, shard, {k: np.stack(v) for k, v in frames.items()})
    shards.write_meta(directory, {"label_version": 4})


def test_scenes_load_as_the_agent_sees_them(tmp_path):
    write_bar_dataset(tmp_path / "bars", 2, seed=1)
    canvases = load_scenes(tmp_path / "bars", False, True, frame_area, progress=False)
    inputs = load_scenes(tmp_path / "bars", True, False, frame_area, progress=False)
    assert len(canvases) == len(inputs) == 2
    assert canvases.images[0].shape == (CANVAS, CANVAS, 2)
    assert inputs.images[0].shape == (INPUT_SIZE, INPUT_SIZE, 5)
    # The positives lie on the bar in both images.
    for scenes in (canvases, inputs):
        x, y = scenes.trials[0][0, :2]
        assert scenes.images[0][int(y), int(x), 0] > 0.3
    mapped = image_trials(InputView((10.0, 10.0), 0.5, 64).matrix(),
                          np.array([[10.0, 12.0, 0.3, 40.0, 28.0]]), [1])
    np.testing.assert_allclose(mapped, [[32, 33, 0.3, 20, 1]], atol=1e-5)


def test_the_command_trains_calibrates_reports_and_resumes(tmp_path, capsys, monkeypatch):
    write_bar_dataset(tmp_path / "bars", 24, seed=2)
    write_bar_dataset(tmp_path / "other_bars", 4, seed=3)
    out = tmp_path / "dense.pt"
    arguments = ["--data", str(tmp_path / "bars"), "--test-data", str(tmp_path / "other_bars"),
                 "--out", str(out), "--channels", "4", "8", "8", "--epochs", "2",
                 "--batch-size", "4", "--lr", "0.01", "--no-progress", "--threads", "1"]
    scores, calls = dense_training.trial_scores, []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 2:  # the second epoch's validation: after the first checkpoint
            raise KeyboardInterrupt
        return scores(*args)

    monkeypatch.setattr(dense_training, "trial_scores", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(arguments)
    assert (tmp_path / "dense_report" / "checkpoint.pt").exists() and not out.exists()
    monkeypatch.setattr(dense_training, "trial_scores", scores)
    assert main(arguments) == 0
    assert "resuming from" in capsys.readouterr().out
    model = DenseGraspModel.load(out)
    report = json.loads((tmp_path / "dense_report" / "report.json").read_text())
    assert report["scenes"] == {"fit": 20, "validation": 2, "held_out": 2}
    assert report["held_out_objects"]["scenes"] == 4
    assert len(report["history"]) == 2 and model.summary["best_epoch"] == report["best_epoch"]
    assert model.threshold == report["threshold"] == report["calibration"]["score"]
    assert report["calibration"]["rule"] == RULE
    assert "held out objects" in (tmp_path / "dense_report" / "report.md").read_text()
    assert not (tmp_path / "dense_report" / "checkpoint.pt").exists()
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path / "bars"), "--out", str(out), "--epochs", "0"])
    assert "--epochs must be >= 1" in capsys.readouterr().err


def test_bad_options_are_refused_before_work(tmp_path):
    with pytest.raises(ValueError, match="meta"):
        DenseTrainConfig(data=(tmp_path,), out=tmp_path / "x.pt").check()
    write_bar_dataset(tmp_path / "bars", 2, seed=1)
    config = DenseTrainConfig(data=(tmp_path / "bars",), out=tmp_path / "x.pt",
                              test_fraction=0.6, validation_fraction=0.6)
    with pytest.raises(ValueError, match="sum to less than 1"):
        config.check()


def test_agents_train_hands_model_dense_to_this_command():
    from agents.train import split_model

    assert split_model(["--data", "d", "--model", "dense", "--out", "f"]) == (
        "dense", ["--data", "d", "--out", "f"])
    assert split_model(["--model=dense", "--data", "d"]) == ("dense", ["--data", "d"])
    assert split_model(["--model", "cnn", "--data", "d"]) == ("cnn", ["--data", "d"])
    assert split_model(["--data", "d"]) == ("sae", ["--data", "d"])
