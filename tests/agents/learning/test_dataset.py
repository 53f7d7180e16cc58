"""agents.learning.dataset end to end: labels, shards, Cornell export, resume, training."""

import shutil
from dataclasses import replace

import numpy as np
import pytest

from agents.evaluators.sae import GraspEvaluator
from agents.learning import shards
from agents.learning.cornell import read_cornell_scene
from agents.learning.dataset import (
    LABELS_VERSION,
    DatasetConfig,
    _env_for,
    candidate_rectangles,
    generate,
    label_scene,
    label_shard,
)
from agents.learning.dataset import main as dataset_main
from agents.learning.train import main as train_main
from grasp_env.env import FAILURE_REASONS
from grasp_env.objects.splits import TEST_OBJECTS, TRAIN_OBJECTS, split_of
from grasp_env.robots.motion import sleep_at_rest
from grasp_env.util.files import DirectoryInUse, exclusive_lock

OBJECTS = ("flashlight", "cosmetic")


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasps")
    config = DatasetConfig(scenes=2, trials_per_scene=8, out=out, objects=OBJECTS,
                           scenes_per_shard=1)
    stats = generate(config)
    return out, config, stats


@pytest.fixture(scope="module")
def other_seed_dataset(tiny_dataset, tmp_path_factory):
    """One scene of tiny_dataset's options under another seed (50): shards to copy in."""
    _, config, _ = tiny_dataset
    other = replace(config, out=tmp_path_factory.mktemp("seed50"), seed=50, scenes=1)
    generate(other)
    return other


@pytest.mark.slow
def test_shards_hold_labelled_simulator_trials(tiny_dataset):
    out, _, stats = tiny_dataset
    data = shards.load_dataset(out)
    assert stats["new_trials"] == 16 and len(data["labels"]) == 16
    assert data["features"].shape == (16, 4032)
    assert set(data["object"]) == set(OBJECTS)
    assert set(np.unique(data["labels"])) <= {0, 1}
    # Reference grasps are among the candidates, so each scene has successes, and
    # the sampled rectangles give failures.
    for scene in (0, 1):
        labels = data["labels"][data["scene_index"] == scene]
        assert 0 < labels.sum() < len(labels)
    lifted = data["lift_height"][data["labels"] == 1]
    assert np.all(lifted >= 0.05)


@pytest.mark.slow
def test_cornell_export_matches_the_labels(tiny_dataset):
    out, _, _ = tiny_dataset
    data = shards.load_dataset(out)
    scene = read_cornell_scene(out / "cornell", 0)
    mask = data["scene_index"] == 0
    assert len(scene.positives) == int(data["labels"][mask].sum())
    assert len(scene.positives) + len(scene.negatives) == int(mask.sum())
    assert scene.rgb.shape == (480, 640, 3) and (scene.depth > 0).mean() > 0.5


@pytest.mark.slow
def test_resume_completes_a_partial_run_without_duplicates(tiny_dataset, tmp_path):
    out, config, _ = tiny_dataset
    partial = tmp_path / "partial"
    shutil.copytree(out, partial)  # the whole run, made once for the module
    other = replace(config, out=partial)
    first = shards.shard_path(partial, 0).read_bytes()
    shards.shard_path(partial, 1).unlink()  # as if interrupted before the second shard
    stats = generate(replace(other, workers=2))  # the worker count is not part of the data
    assert stats["new_trials"] == 8  # only the missing shard was redone
    assert shards.shard_path(partial, 0).read_bytes() == first
    a, b = shards.load_dataset(out), shards.load_dataset(partial)
    assert len(b["labels"]) == 16
    np.testing.assert_array_equal(a["labels"], b["labels"])  # same seeds, same labels
    np.testing.assert_array_equal(a["rectangles"], b["rectangles"])


@pytest.mark.slow
def test_rerun_with_other_arguments_is_refused(tiny_dataset):
    out, config, _ = tiny_dataset
    with pytest.raises(ValueError, match="other options: --trials-per-scene 8 in the "
                                         "dataset, now 9; use the dataset's options") as caught:
        generate(replace(config, trials_per_scene=9))
    assert len(str(caught.value)) < 300  # the option, not the dataset's whole config


@pytest.mark.parametrize(
    "change, message",
    [({"scenes": 0}, "scenes"), ({"trials_per_scene": 0}, "trials"), ({"objects": ()}, "objects"),
     ({"workers": 0}, "workers"), ({"robot": "no_such_robot"}, "--robot must be one of")],
)
def test_bad_arguments_raise(tmp_path, change, message):
    config = DatasetConfig(**{"scenes": 1, "trials_per_scene": 1, "objects": OBJECTS,
                              "out": tmp_path / "x", **change})
    with pytest.raises(ValueError, match=message):
        generate(config)
    assert not (tmp_path / "x").exists()


def test_unknown_object_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="no_such_thing"):
        generate(DatasetConfig(scenes=1, trials_per_scene=1, objects=("no_such_thing",),
                               out=tmp_path / "y"))
    assert not (tmp_path / "y").exists()


def test_candidates_mix_references_perturbations_and_samples():
    rng = np.random.default_rng(0)
    depth = np.full((480, 640), 0.8, np.float32)
    depth[200:280, 280:360] = 0.75
    obs = {"depth": depth}
    refs = np.array([[320.0, 240.0, 0.3, 45.0, 28.0]], np.float32)
    rects = candidate_rectangles(obs, refs, 200, rng)
    assert rects.shape == (200, 5) and rects.dtype == np.float32
    near_ref = np.linalg.norm(rects[:, :2] - refs[0, :2], axis=1) < 5
    assert 0.1 < near_ref.mean() < 0.9
    assert np.all((rects[:, 2] >= -np.pi / 2) & (rects[:, 2] < np.pi / 2))
    assert np.all(rects[:, 3] > 0)


@pytest.mark.slow
def test_train_on_simulator_data_then_load_and_score(tiny_dataset, tmp_path):
    out, _, _ = tiny_dataset
    data = shards.load_dataset(out)
    # Training needs 10 scenes (agents.learning.trainer.MIN_SCENES): the two simulated
    # scenes' trials, five times over under other scene seeds.
    copies = tmp_path / "copies"
    shards.write_meta(copies, {"generator": "test_dataset copies"})
    for copy in range(5):
        shards.write_shard(copies, copy, {**data, "scene_seed": data["scene_seed"] + 1000 * copy})
    model = tmp_path / "evaluator.pt"
    code = train_main([
        "--data", str(copies), "--out", str(model), "--epochs-pretrain", "1",
        "--epochs", "2", "--no-object-split", "--no-progress", "--test-fraction", "0.5",
    ])
    assert code == 0 and model.exists()
    evaluator = GraspEvaluator.load(model)
    scores = evaluator.score(data["features"])
    assert scores.shape == (16,) and np.all(np.isfinite(scores))


def test_train_on_an_empty_directory_fails_clearly(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code = train_main(["--data", str(tmp_path / "empty"), "--out", str(tmp_path / "m.pt")])
    assert code != 0
    assert "empty" in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()


@pytest.mark.slow
def test_a_truncated_shard_is_made_again_on_resume(tiny_dataset, tmp_path):
    out, config, _ = tiny_dataset
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    damaged = shards.shard_path(copy, 1)
    damaged.write_bytes(damaged.read_bytes()[: damaged.stat().st_size // 2])
    with pytest.warns(UserWarning, match="shard_00001.npz"):
        stats = generate(replace(config, out=copy))
    assert stats["new_trials"] == 8  # that shard only, not counted as done
    a, b = shards.load_dataset(out), shards.load_dataset(copy)
    np.testing.assert_array_equal(a["labels"], b["labels"])
    np.testing.assert_array_equal(a["rectangles"], b["rectangles"])


@pytest.mark.slow
def test_a_second_run_on_the_same_out_is_refused(tiny_dataset):
    out, config, _ = tiny_dataset
    before = {p.name: p.read_bytes() for p in out.glob("shard_*.npz")}
    with exclusive_lock(out / ".lock"), pytest.raises(DirectoryInUse, match="in use"):
        generate(config)
    assert {p.name: p.read_bytes() for p in out.glob("shard_*.npz")} == before


@pytest.mark.parametrize("where", ["file", "under_file"])
def test_a_bad_out_is_one_line_before_any_work(tmp_path, capsys, where):
    blocker = tmp_path / "grasps.txt"
    blocker.write_text("not a folder")
    out = blocker if where == "file" else blocker / "grasps"
    with pytest.raises(SystemExit) as exit_info:
        dataset_main(["--scenes", "1", "--trials-per-scene", "1", "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out") and err.count("\n") == 1 and str(blocker) in err
    with pytest.raises(ValueError, match="--out"):
        generate(DatasetConfig(scenes=1, trials_per_scene=1, objects=OBJECTS, out=out))
    assert blocker.read_text() == "not a folder"


@pytest.mark.slow
def test_clutter_scenes_are_labelled_with_their_kind_and_grasped_object(tmp_path):
    config = DatasetConfig(scenes=7, trials_per_scene=6, out=tmp_path / "mix", scene="mix",
                           objects=("flashlight", "cosmetic", "comb"), clutter_objects=2,
                           scenes_per_shard=7, cornell=False, randomize="mix")
    generate(config)
    data = shards.load_dataset(config.out)
    kinds = ["single", "pile", "single", "packed", "single", "single", "single"]
    assert data["scene"].tolist() == [kind for kind in kinds for _ in range(6)]
    # Single-object scenes take the objects in turn, whatever the mix around them, and
    # flip to "full" at every pass over the objects; clutter scenes alternate by themselves.
    single = [data["object"][6 * i] for i, kind in enumerate(kinds) if kind == "single"]
    assert single == ["flashlight", "cosmetic", "comb", "flashlight", "cosmetic"]
    looks = ["none", "none", "none", "none", "none", "full", "full"]
    assert data["randomize"].tolist() == [look for look in looks for _ in range(6)]
    in_clutter = np.isin(data["scene"], ["pile", "packed"])
    clutter = data["object"][in_clutter]
    # In clutter a trial names the object the pads closed on ("" for none); a lift has one.
    assert set(clutter) <= {"", "flashlight", "cosmetic", "comb"}
    lifted = data["labels"][in_clutter] == 1
    assert all(clutter[lifted] != "")
    assert lifted.any()  # the references' share of the candidates lifts something


def test_clutter_that_cannot_fit_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="do not fit a packed layout"):
        generate(DatasetConfig(scenes=3, trials_per_scene=1, scene="packed", clutter_objects=60,
                               objects=OBJECTS, out=tmp_path / "z"))
    assert not (tmp_path / "z").exists()


@pytest.mark.slow
def test_each_trial_records_its_failure_reason(tiny_dataset):
    out, _, _ = tiny_dataset
    data = shards.load_dataset(out)
    success = data["labels"] == 1
    assert np.all(data["failure"][success] == "")
    assert set(data["failure"][~success]) <= set(FAILURE_REASONS) and (~success).any()


@pytest.mark.slow
def test_frames_are_the_observations_the_trials_were_chosen_on(tiny_dataset):
    out, config, _ = tiny_dataset
    scenes = list(shards.iter_scenes(out))
    assert len(scenes) == 2
    for observation, trials in scenes:
        scene_index = int(trials["scene_index"][0])
        assert np.all(trials["scene_index"] == scene_index) and len(trials["labels"]) == 8
        records, again = label_scene(config, scene_index)  # the same seed renders the same
        for name in ("rgb", "depth", "intrinsics"):
            np.testing.assert_array_equal(observation[name], again[name])
            assert observation[name].dtype == again[name].dtype
        np.testing.assert_array_equal(trials["rectangles"], records["rectangles"])
    frames = shards.load_frames(out, 1)
    assert frames["depth"].dtype == np.float32 and frames["intrinsics"].dtype == np.float64
    assert frames["scene_index"].tolist() == [1]


@pytest.mark.slow
def test_meta_records_the_label_version_the_objects_and_the_split(tiny_dataset):
    out, _, _ = tiny_dataset
    meta = shards.read_meta(out)
    assert meta["label_version"] == LABELS_VERSION == 5
    assert meta["objects"] == list(OBJECTS) and meta["split"] == list(OBJECTS)
    assert meta["allow_test_objects"] is False


def test_objects_default_to_the_train_split():
    config = DatasetConfig(scenes=1, trials_per_scene=1)
    assert config.objects == ("train",)
    assert config.object_names == TRAIN_OBJECTS
    assert config.record()["split"] == ["train"]


@pytest.mark.parametrize("objects", [("test",), ("flashlight", "gen:3"), ("gen:0..2",),
                                     ("ycb:009_gelatin_box",)])
def test_test_and_generated_objects_are_refused_unless_allowed(tmp_path, objects, capsys):
    out = tmp_path / "held_out"
    with pytest.raises(ValueError, match="--allow-test-objects"):
        generate(DatasetConfig(scenes=1, trials_per_scene=1, objects=objects, out=out))
    assert not out.exists()
    with pytest.raises(SystemExit):
        dataset_main(["--scenes", "1", "--trials-per-scene", "1", "--out", str(out),
                      "--objects", *objects])
    assert "--allow-test-objects" in capsys.readouterr().err
    allowed = DatasetConfig(scenes=1, trials_per_scene=1, objects=objects, out=out,
                            allow_test_objects=True)
    allowed.check()
    assert allowed.record()["allow_test_objects"] is True


def test_generated_training_objects_need_no_flag_but_test_range_ones_do(tmp_path):
    train = DatasetConfig(scenes=1, trials_per_scene=1, objects=("gen-train:0..50",),
                          out=tmp_path / "train")
    train.check()
    assert train.object_names == tuple(f"gen-train:{seed}" for seed in range(50))
    assert train.object_files == {}  # made from the code, not a file
    mixed = DatasetConfig(scenes=1, trials_per_scene=1, out=tmp_path / "mixed",
                          objects=("gen-train:0..50", "gen:7"))
    with pytest.raises(ValueError, match=r"gen:7.*--allow-test-objects"):
        mixed.check()


def test_a_bad_objects_item_is_named(tmp_path):
    with pytest.raises(ValueError, match="--objects.*no_such_split"):
        generate(DatasetConfig(scenes=1, trials_per_scene=1, objects=("train", "no_such_split"),
                               out=tmp_path / "bad"))


@pytest.mark.slow
@pytest.mark.parametrize("objects", [("train",), ("gen-train:0..3", "train")])
def test_no_test_or_generated_test_object_lands_in_a_training_run_shard(tmp_path, objects):
    # Every kind of scene, both looks, the default objects or generated training objects
    # (gen-train:, no --allow-test-objects needed) with them: each object a single scene
    # shows, and each one a clutter env may draw, is a training object; no test-split scan
    # and no test-range gen: object.
    config = DatasetConfig(scenes=4, trials_per_scene=4, out=tmp_path / "default",
                           scene="mix", randomize="mix", clutter_objects=3, cornell=False,
                           scenes_per_shard=2, objects=objects)
    generate(config)
    data = shards.load_dataset(config.out)
    named = {name for name in data["object"] if name}
    assert named and all("train" in split_of(name) for name in named)
    assert not named & (set(TEST_OBJECTS) - set(TRAIN_OBJECTS))
    assert not any(name.startswith("gen:") for name in named)
    if objects[0].startswith("gen-train:"):  # single scenes 0 and 2 show gen-train:0 and 1
        assert {"gen-train:0", "gen-train:1"} <= named
    assert set(data["scene"]) == {"single", "pile", "packed"}
    assert all("train" in split_of(name) for name in shards.read_meta(config.out)["objects"])
    from agents.learning.dataset import _ENVS
    clutter = [env for env in _ENVS.values() if hasattr(env.task, "choices")]
    assert clutter
    for env in clutter:  # what the clutter scenes drew from
        assert all("train" in split_of(name) for name in env.task.choices)


@pytest.mark.slow
def test_a_dataset_of_an_older_label_version_is_refused_on_resume(tiny_dataset, tmp_path):
    out, config, _ = tiny_dataset
    old = tmp_path / "old"
    shutil.copytree(out, old)
    meta = shards.read_meta(old)
    del meta["label_version"]
    meta["config"]["labels_version"] = 3
    shards.write_meta(old, meta)
    with pytest.raises(ValueError, match="label version 3"):
        generate(replace(config, out=old))


@pytest.mark.slow
def test_a_resume_with_meta_deleted_and_another_seed_refuses_the_old_shards(tiny_dataset,
                                                                            tmp_path):
    out, config, _ = tiny_dataset
    copy = tmp_path / "no_meta"
    shutil.copytree(out, copy)
    (copy / "meta.json").unlink()
    before = {p.name: p.read_bytes() for p in copy.glob("shard_*.npz")}
    with pytest.raises(ValueError, match=r"shard_00000\.npz.*scene_seed.*another dataset"):
        generate(replace(config, out=copy, seed=7))
    assert {p.name: p.read_bytes() for p in copy.glob("shard_*.npz")} == before
    assert not (copy / "meta.json").exists()  # nothing recorded for a run that did not start
    stats = generate(replace(config, out=copy))  # the run they belong to resumes them
    assert stats["new_trials"] == 0


@pytest.mark.slow
def test_a_shard_copied_in_from_another_seed_is_refused_naming_it(tiny_dataset,
                                                                  other_seed_dataset, tmp_path):
    out, config, _ = tiny_dataset
    other = other_seed_dataset
    mixed = tmp_path / "mixed"
    shutil.copytree(out, mixed)
    for name in ("shard_00001.npz", "frames_00001.npz"):
        (mixed / name).unlink()
    for name in ("shard_00000.npz", "frames_00000.npz"):  # same rows, same width
        shutil.copy(other.out / name, mixed / name.replace("00000", "00001"))
    with pytest.raises(ValueError, match=r"shard_00001\.npz.*scene"):
        generate(replace(config, out=mixed))


@pytest.mark.parametrize("change, message", [
    ({"trials_per_scene": 9}, "9 .*trials|trials.*9"),
    ({"objects": ("comb", "cosmetic")}, "object"),
    ({"scene": "pile", "clutter_objects": 2}, "scene"),
    ({"randomize": "full"}, "randomize"),
])
@pytest.mark.slow
def test_shards_of_other_options_are_refused_when_meta_is_gone(tiny_dataset, tmp_path, change,
                                                               message):
    out, config, _ = tiny_dataset
    copy = tmp_path / "no_meta"
    shutil.copytree(out, copy)
    (copy / "meta.json").unlink()
    with pytest.raises(ValueError, match=r"shard_0000\d\.npz"):
        generate(replace(config, out=copy, **change))


@pytest.mark.parametrize("argv, message", [
    (["--seed", "-1"], "--seed"),
    (["--seed", str(2**63 - 1)], "largest scene seed"),
    (["--scenes", "100000000000", "--no-cornell"], "shards"),
    (["--trials-per-scene", "1000000000"], "--trials-per-scene"),
    (["--clutter-objects", "0"], "--clutter-objects"),
    (["--workers", "100000"], "--workers"),
])
def test_every_option_is_checked_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exit_info:
        dataset_main(["--scenes", "2", "--trials-per-scene", "1", "--objects", *OBJECTS,
                      "--out", str(out), *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert message in err
    assert not out.exists()


@pytest.mark.parametrize("change, message", [
    ({"seed": -1}, "--seed"), ({"scene": "heap"}, "--scene"),
    ({"randomize": "some"}, "--randomize"),
    ({"scenes": 2.5}, "--scenes.*integer"), ({"cornell": "yes"}, "--cornell"),
    ({"objects": "flashlight"}, "--objects.*list"),
])
def test_a_programmatic_config_is_checked_as_the_command_is(tmp_path, change, message):
    config = DatasetConfig(**{"scenes": 2, "trials_per_scene": 1, "objects": OBJECTS,
                              "out": tmp_path / "never", **change})
    with pytest.raises(ValueError, match=message):
        generate(config)
    assert not (tmp_path / "never").exists()


def test_a_mesh_replaced_at_the_same_path_is_another_dataset(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    mesh = tmp_path / "block.obj"
    trimesh.creation.box((0.05, 0.04, 0.04)).export(mesh)
    config = DatasetConfig(scenes=1, trials_per_scene=2, objects=(str(mesh),), cornell=False,
                           out=tmp_path / "user_mesh")
    generate(config)
    assert list(shards.read_meta(config.out)["config"]["object_files"]) == [str(mesh)]
    assert shards.read_meta(config.out)["collision"][str(mesh)].startswith("convex:")
    trimesh.creation.box((0.03, 0.06, 0.05)).export(mesh)  # other content, same path
    with pytest.raises(ValueError, match="--objects mesh files changed since: .*block.obj"):
        generate(replace(config))


def test_a_trial_under_the_datasets_physics_does_not_depend_on_the_trials_before_it(tmp_path):
    # The shards are made with bodies at rest asleep (label_shard's physics); each trial
    # starts from the restored settled state, every body awake, so it gives what it gives
    # alone, and what it gives in any order.
    config = DatasetConfig(scenes=1, trials_per_scene=6, objects=("flashlight",), cornell=False,
                           out=tmp_path / "order")
    records = label_shard(config, 0).records
    env = _env_for("flashlight", config.depth_noise)
    env.reset(seed=config.seed)
    with sleep_at_rest(config.sleep_tolerance):
        backwards = [env.execute_rectangle(r) for r in records["rectangles"][::-1]]
    assert [int(i["success"]) for i in backwards][::-1] == records["labels"].tolist()
    assert [i["failure"] or "" for i in backwards][::-1] == records["failure"].tolist()
    np.testing.assert_allclose([i["lift_height"] for i in backwards][::-1],
                               records["lift_height"], rtol=0, atol=1e-6)


def test_label_shard_leaves_the_process_as_it_found_it():
    import numba

    from grasp_env.robots import motion as execution

    threads = numba.get_num_threads()
    config = DatasetConfig(scenes=1, trials_per_scene=2, objects=("cosmetic",), cornell=False)
    label_shard(config, 0)
    assert numba.get_num_threads() == threads
    assert execution._sleep_tolerance is None  # the trials' sleeping ends with the shard


@pytest.mark.parametrize("tolerance", [-0.1, 2.0, "fast", True])
def test_a_bad_sleep_tolerance_is_refused(tmp_path, tolerance):
    with pytest.raises(ValueError, match="--sleep-tolerance"):
        generate(DatasetConfig(scenes=1, trials_per_scene=1, objects=OBJECTS,
                               sleep_tolerance=tolerance, out=tmp_path / "never"))
    assert not (tmp_path / "never").exists()


@pytest.mark.slow
def test_the_trial_physics_is_part_of_the_dataset(tiny_dataset):
    out, config, _ = tiny_dataset
    assert shards.read_meta(out)["config"]["sleep_tolerance"] == config.sleep_tolerance
    with pytest.raises(ValueError, match="--sleep-tolerance 0.01 in the dataset, now 0.0"):
        generate(replace(config, sleep_tolerance=0.0))  # every body simulated: other labels


@pytest.mark.slow
def test_a_dataset_made_before_the_sleep_option_resumes_with_every_body_simulated(
        tiny_dataset, tmp_path):
    out, config, _ = tiny_dataset
    old = tmp_path / "before_sleep"
    shutil.copytree(out, old)
    meta = shards.read_meta(old)
    del meta["config"]["sleep_tolerance"]
    shards.write_meta(old, meta)
    shards.shard_path(old, 1).unlink()
    with pytest.raises(ValueError, match="--sleep-tolerance 0.0 in the dataset, now 0.01"):
        generate(replace(config, out=old))  # sleeping bodies would label otherwise
    stats = generate(replace(config, out=old, sleep_tolerance=0.0))
    assert stats["new_trials"] == 8


@pytest.mark.slow
def test_meta_records_the_hand_whose_lifts_label_the_dataset(tiny_dataset):
    from grasp_env.robots import make_robot

    directory, _, _ = tiny_dataset
    meta = shards.read_meta(directory)
    assert meta["config"]["robot"] == "gantry"
    assert meta["config"]["hand"] == make_robot("gantry").hand.as_dict()
    assert shards.labelling_hands([directory, directory]) == [
        {"robot": "gantry", "hand": make_robot("gantry").hand.as_dict()}]


@pytest.mark.slow
@pytest.mark.parametrize("change, message", [
    ({"objects": ("comb", "cosmetic")}, "--objects flashlight cosmetic .2 objects., now comb "
                                        "cosmetic"),
    ({"seed": 3, "cornell": False}, "--cornell True in the dataset, now False; --seed 0 in the "
                                    "dataset, now 3"),
    ({"scenes": 1}, "--scenes 2 in the dataset, now 1 .a dataset is extended, never shrunk"),
])
def test_a_resume_with_other_options_names_each_that_differs(tiny_dataset, change, message):
    out, config, _ = tiny_dataset
    with pytest.raises(ValueError, match=message):
        generate(replace(config, **change))


@pytest.mark.slow
def test_frames_copied_in_from_another_dataset_are_refused_naming_them(tiny_dataset,
                                                                       other_seed_dataset,
                                                                       tmp_path):
    out, config, _ = tiny_dataset
    other = other_seed_dataset
    mixed = tmp_path / "mixed"
    shutil.copytree(out, mixed)
    shutil.copy(other.out / "frames_00000.npz", mixed / "frames_00000.npz")  # same scene 0
    with pytest.raises(ValueError, match=r"frames_00000\.npz: these frames belong to another "
                                         r"shard than shard_00000\.npz"):
        generate(replace(config, out=mixed))
    with pytest.raises(ValueError, match=r"frames_00000\.npz: these frames belong"):
        list(shards.iter_scenes(mixed))


@pytest.mark.slow
def test_a_dataset_is_extended_with_more_scenes_without_loss_or_duplicates(tmp_path):
    config = DatasetConfig(scenes=3, trials_per_scene=4, objects=OBJECTS, scenes_per_shard=2,
                           cornell=False, out=tmp_path / "grow")
    generate(config)  # shard 0: scenes 0, 1; shard 1: scene 2 alone
    first, before = shards.shard_path(config.out, 0).read_bytes(), shards.load_dataset(config.out)
    stats = generate(replace(config, scenes=5))  # shard 1 now holds 2, 3; shard 2 scene 4
    assert stats["new_trials"] == 12  # shard 1 again, whole (8), and shard 2 (4)
    assert shards.shard_path(config.out, 0).read_bytes() == first
    after = shards.load_dataset(config.out)
    assert np.array_equal(np.bincount(after["scene_index"]), [4] * 5)  # each scene once
    for field in ("labels", "rectangles", "features", "object", "scene_seed"):
        np.testing.assert_array_equal(after[field][:12], before[field])  # nothing lost
    assert shards.read_meta(config.out)["config"]["scenes"] == 5
    assert len(list(shards.iter_scenes(config.out))) == 5  # frames bound to their shards
    assert generate(replace(config, scenes=5))["new_trials"] == 0


def test_a_scene_of_many_trials_shows_its_own_progress(monkeypatch, capsys, tmp_path):
    from agents.learning import dataset

    monkeypatch.setattr(dataset, "SCENE_BAR_TRIALS", 3)
    config = DatasetConfig(scenes=1, trials_per_scene=3, objects=OBJECTS, out=tmp_path / "x")
    label_scene(config, 0)
    assert "scene 0:" in capsys.readouterr().err
    label_scene(replace(config, workers=2), 0)  # several workers: their bars would interleave
    assert "scene 0:" not in capsys.readouterr().err
