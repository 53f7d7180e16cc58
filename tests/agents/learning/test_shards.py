"""Tests for agents/shards.py: validated, atomic shard storage of labelled grasps."""

import os

import numpy as np
import pytest

from agents.learning import shards
from agents.learning.shards import (
    FEATURE_DIM,
    encode_frames,
    finished_shards,
    frames_path,
    iter_scenes,
    load_dataset,
    load_frames,
    read_meta,
    shard_path,
    write_frames,
    write_meta,
    write_shard,
)


def make_records(n: int, seed: int, feature_dim: int = FEATURE_DIM) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "features": rng.normal(size=(n, feature_dim)).astype(np.float32),
        "labels": rng.integers(0, 2, size=n).astype(np.uint8),
        "rectangles": rng.uniform(0, 100, size=(n, 5)).astype(np.float32),
        "lift_height": rng.uniform(0, 0.1, size=n).astype(np.float32),
        "scene_seed": np.full(n, seed, dtype=np.int64),
        "scene_index": rng.integers(0, 5, size=n),
        "object": np.array(["box", "mug"])[rng.integers(0, 2, size=n)],
        "scene": np.full(n, "single"),
        "randomize": np.full(n, "none"),
        "failure": np.array(["", "missed", "collision"])[rng.integers(0, 3, size=n)],
    }


def make_frames(scenes, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = len(scenes)
    return {
        "scene_index": np.asarray(scenes, np.int64),
        "rgb": rng.integers(0, 256, (n, 480, 640, 3), dtype=np.uint8),
        "depth": rng.uniform(0.7, 0.8, (n, 480, 640)).astype(np.float32),
        "intrinsics": np.stack([np.array([[525.0 + i, 0, 319.5], [0, 525, 239.5], [0, 0, 1]])
                                for i in range(n)]),
    }


def test_round_trip_concatenates_shards_in_order(tmp_path):
    first, second = make_records(7, seed=1), make_records(5, seed=2)
    write_meta(tmp_path, {"generator": "test"})
    write_shard(tmp_path, 1, second)
    write_shard(tmp_path, 0, first)

    data = load_dataset(tmp_path)

    assert data["features"].dtype == np.float16 and data["features"].shape == (12, FEATURE_DIM)
    np.testing.assert_array_equal(
        data["features"], np.concatenate([first["features"], second["features"]]).astype(np.float16)
    )
    np.testing.assert_array_equal(data["scene_seed"], [1] * 7 + [2] * 5)
    objects = np.concatenate([first["object"], second["object"]])
    np.testing.assert_array_equal(data["object"], objects)
    assert data["labels"].dtype == np.uint8 and data["rectangles"].dtype == np.float32
    assert read_meta(tmp_path)["generator"] == "test"
    assert read_meta(tmp_path)["feature_dim"] == FEATURE_DIM


def test_trial_fields_read_the_named_arrays_of_every_shard_in_order(tmp_path):
    first, second = make_records(7, seed=1), make_records(5, seed=2)
    write_shard(tmp_path, 1, second)
    write_shard(tmp_path, 0, first)
    fields = shards.trial_fields(tmp_path, ("object", "scene_seed", "no_such_field"))
    assert set(fields) == {"object", "scene_seed"}  # never the features
    data = load_dataset(tmp_path)
    for name, values in fields.items():
        np.testing.assert_array_equal(values, data[name])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no shard"):
        shards.trial_fields(tmp_path / "empty", ("object",))


def test_finished_shards_lists_only_complete_shards(tmp_path):
    assert finished_shards(tmp_path / "missing") == set()
    write_shard(tmp_path, 0, make_records(3, seed=0))
    write_shard(tmp_path, 4, make_records(3, seed=4))
    (tmp_path / ".shard_00002.npz.abc.tmp").write_bytes(b"half a shard")
    assert finished_shards(tmp_path) == {0, 4}


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(shards.np, "savez", crash)
    with pytest.raises(OSError, match="disk full"):
        write_shard(tmp_path, 0, make_records(3, seed=0))
    assert os.listdir(tmp_path) == []


def test_truncated_shard_raises_naming_it(tmp_path):
    write_shard(tmp_path, 0, make_records(4, seed=0))
    path = write_shard(tmp_path, 1, make_records(4, seed=1))
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ValueError, match="shard_00001.npz"):
        load_dataset(tmp_path)


def test_empty_or_missing_directory_raises(tmp_path):
    with pytest.raises(ValueError, match="no shard"):
        load_dataset(tmp_path)
    with pytest.raises(ValueError, match="not found"):
        load_dataset(tmp_path / "nowhere")


def test_mismatched_feature_dim_raises_naming_shard(tmp_path):
    write_shard(tmp_path, 0, make_records(3, seed=0, feature_dim=16), feature_dim=16)
    write_shard(tmp_path, 1, make_records(3, seed=1, feature_dim=8), feature_dim=8)
    with pytest.raises(ValueError, match="shard_00001.npz.*features"):
        load_dataset(tmp_path)


def test_meta_feature_dim_must_match_shards(tmp_path):
    write_meta(tmp_path, {"feature_dim": 16})
    write_shard(tmp_path, 0, make_records(3, seed=0, feature_dim=8), feature_dim=8)
    with pytest.raises(ValueError, match="shard_00000.npz"):
        load_dataset(tmp_path)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("labels", np.array([0, 1, 2]), "0 or 1"),
        ("labels", np.zeros(4, dtype=np.uint8), "rows"),
        ("rectangles", np.zeros((3, 4), dtype=np.float32), "rectangles"),
        ("features", np.zeros((3, 10), dtype=np.float32), "features"),
        ("object", np.zeros(3), "object"),
        ("lift_height", np.array([0.0, np.nan, 0.0]), "NaN"),
    ],
)
def test_write_shard_rejects_bad_records(tmp_path, field, value, message):
    records = make_records(3, seed=0)
    records[field] = value
    with pytest.raises(ValueError, match=message):
        write_shard(tmp_path, 0, records)
    assert finished_shards(tmp_path) == set()


def test_write_shard_rejects_missing_field_and_bad_index(tmp_path):
    records = make_records(3, seed=0)
    del records["scene_seed"]
    with pytest.raises(ValueError, match="scene_seed"):
        write_shard(tmp_path, 0, records)
    with pytest.raises(ValueError, match="shard_index"):
        shard_path(tmp_path, -1)


def test_read_meta_rejects_missing_corrupt_and_other_versions(tmp_path):
    with pytest.raises(ValueError, match="meta.json.*not found"):
        read_meta(tmp_path)
    (tmp_path / "meta.json").write_text("{not json")
    with pytest.raises(ValueError, match="meta.json"):
        read_meta(tmp_path)
    (tmp_path / "meta.json").write_text('{"format_version": 99, "feature_dim": 4032}')
    with pytest.raises(ValueError, match="format_version 99"):
        read_meta(tmp_path)


def test_finished_shards_leaves_out_bad_files_with_a_warning_naming_them(tmp_path):
    for index in range(4):
        write_shard(tmp_path, index, make_records(4, seed=index))
    truncated = shard_path(tmp_path, 1)
    truncated.write_bytes(truncated.read_bytes()[:-100])
    shard_path(tmp_path, 2).write_bytes(b"not a zip at all")
    write_shard(tmp_path, 3, make_records(3, seed=3))  # complete, but one record short
    with pytest.warns(UserWarning) as caught:
        done = finished_shards(tmp_path, expected_rows=lambda index: 4)
    assert done == {0}
    messages = " ".join(str(w.message) for w in caught)
    for name in ("shard_00001.npz", "shard_00002.npz", "shard_00003.npz"):
        assert name in messages
    assert "3 records, expected 4" in messages
    write_shard(tmp_path / "dim", 0, make_records(2, seed=0))
    with pytest.warns(UserWarning, match="shard_00000.npz.*features"):
        assert finished_shards(tmp_path / "dim", feature_dim=8) == set()


def test_frames_round_trip_exactly_and_iter_scenes_pairs_them_with_their_rows(tmp_path):
    records = make_records(9, seed=0)
    records["scene_index"] = np.array([4, 4, 4, 7, 7, 7, 7, 5, 5])
    frames = make_frames([4, 5, 7], seed=0)
    write_shard(tmp_path, 0, records)
    write_frames(tmp_path, 0, encode_frames(frames))
    loaded = load_frames(tmp_path, 0)
    for name, array in frames.items():
        np.testing.assert_array_equal(loaded[name], array)
        assert loaded[name].dtype == array.dtype
    assert frames_path(tmp_path, 0).name == "frames_00000.npz"
    seen = []
    for observation, trials in iter_scenes(tmp_path):
        scene = int(trials["scene_index"][0])
        k = [4, 5, 7].index(scene)
        assert set(observation) == {"rgb", "depth", "intrinsics"}
        assert observation["intrinsics"].dtype == np.float32  # as the env gives it
        np.testing.assert_array_equal(observation["depth"], frames["depth"][k])
        np.testing.assert_array_equal(trials["failure"],
                                      records["failure"][records["scene_index"] == scene])
        seen.append((scene, len(trials["labels"])))
    assert sorted(seen) == [(4, 3), (5, 2), (7, 4)]


def test_frames_are_checked_and_missing_ones_named(tmp_path):
    bad = make_frames([0], seed=0)
    bad["depth"] = bad["depth"][:, :100]
    with pytest.raises(ValueError, match="depth"):
        encode_frames(bad)
    twice = make_frames([3, 3], seed=0)
    with pytest.raises(ValueError, match="twice"):
        encode_frames(twice)
    write_shard(tmp_path, 0, make_records(3, seed=0))
    with pytest.raises(ValueError, match="frames_00000.npz.*not found"):
        load_frames(tmp_path, 0)
    with pytest.raises(ValueError, match="frames_00000.npz"):
        list(iter_scenes(tmp_path))
    frames_path(tmp_path, 0).write_bytes(b"PK broken")
    with pytest.raises(ValueError, match="frames_00000.npz.*corrupt"):
        load_frames(tmp_path, 0)


def test_finished_shards_with_frames_leaves_out_a_shard_without_its_frames(tmp_path):
    for index in range(3):
        records = make_records(2, seed=index)
        records["scene_index"] = np.array([index, index])
        write_shard(tmp_path, index, records)
    write_frames(tmp_path, 0, make_frames([0], seed=0))
    write_frames(tmp_path, 2, make_frames([5], seed=2))  # another scene than its rows
    assert finished_shards(tmp_path) == {0, 1, 2}
    with pytest.warns(UserWarning) as caught:
        assert finished_shards(tmp_path, with_frames=True) == {0}
    messages = " ".join(str(w.message) for w in caught)
    assert "frames_00001.npz" in messages and "frames_00002.npz" in messages


def test_shards_of_older_label_versions_load_without_failure_reasons(tmp_path):
    old = make_records(3, seed=0)
    del old["failure"]
    np.savez(shard_path(tmp_path, 0), **old)  # as label version 3 wrote them
    data = load_dataset(tmp_path)
    assert "failure" not in data and len(data["labels"]) == 3
    with pytest.raises(ValueError, match="failure"):
        write_shard(tmp_path, 1, old)  # new shards always carry it
