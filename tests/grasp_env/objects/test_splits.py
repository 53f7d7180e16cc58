"""The train / test split and object specs (grasp_env.objects.splits)."""

import pytest

from grasp_env.objects import YCB_OBJECTS, YCB_PREFIX, list_objects, splits
from grasp_env.objects.splits import (
    PAPER_OBJECTS,
    SHAPE_CLASS,
    TEST_OBJECTS,
    TRAIN_OBJECTS,
    resolve_objects,
    split_of,
)

SCANS = {YCB_PREFIX + name for name in YCB_OBJECTS}


def test_every_scan_in_exactly_one_split_and_the_paper_set_in_both():
    train, test = set(TRAIN_OBJECTS) - set(PAPER_OBJECTS), set(TEST_OBJECTS) - set(PAPER_OBJECTS)
    assert train | test == SCANS and not train & test
    assert len(PAPER_OBJECTS) == 6
    assert set(PAPER_OBJECTS) <= set(TRAIN_OBJECTS) and set(PAPER_OBJECTS) <= set(TEST_OBJECTS)
    assert len(train) == 18 and len(test) == 9  # about 2/3 and 1/3
    assert set(SHAPE_CLASS) == set(YCB_OBJECTS)


def test_both_sides_span_the_shapes_and_test_holds_unseen_classes():
    def classes(names):
        return {SHAPE_CLASS[n[len(YCB_PREFIX):]] for n in names if n in SCANS}

    train, test = classes(TRAIN_OBJECTS), classes(TEST_OBJECTS)
    assert {"box", "cylinder", "round", "tool"} <= train & test
    assert len(test - train) >= 2


def test_split_of():
    assert split_of("flashlight") == {"train", "test", "paper"}
    assert split_of("ycb:024_bowl") == {"test"}
    assert split_of("ycb:037_scissors") == {"train"}
    assert split_of("gen:17") == {"test"}
    assert split_of("gen-train:17") == {"train"}  # the generated training range
    assert split_of("my/mesh.obj") == set()
    for name in list_objects():
        assert split_of(name)
    for bad in ("train", "nonsense", "gen:-1", "gen:x", "gen-train:x", "ycb:999_nothing", 3):
        with pytest.raises(ValueError):
            split_of(bad)


def test_resolve_splits_names_and_generated():
    assert resolve_objects("train") == list(TRAIN_OBJECTS)
    assert resolve_objects("test") == list(TEST_OBJECTS)
    assert resolve_objects("paper") == list(PAPER_OBJECTS)
    assert resolve_objects("ycb") == sorted(SCANS)
    assert resolve_objects("catalogue") == list_objects()
    assert resolve_objects("gen:17") == ["gen:17"]
    assert resolve_objects("gen:3..6") == ["gen:3", "gen:4", "gen:5"]
    assert resolve_objects("gen-train:3..5") == ["gen-train:3", "gen-train:4"]
    assert resolve_objects(["gen:3", "gen-train:03"]) == ["gen:3", "gen-train:3"]
    # In order, each once.
    assert resolve_objects(["scissors", "paper", "gen:0..2", "gen:1"]) == (
        ["scissors"] + [n for n in PAPER_OBJECTS if n != "scissors"] + ["gen:0", "gen:1"])


def test_resolve_mesh_paths(tmp_path):
    mesh = tmp_path / "part.stl"
    mesh.write_text("solid x\nendsolid x\n")
    assert resolve_objects([str(mesh), "comb"]) == [str(mesh), "comb"]
    with pytest.raises(ValueError, match="missing.obj"):
        resolve_objects(str(tmp_path / "missing.obj"))


@pytest.mark.parametrize("bad, named", [
    ("tain", "'tain'"), (["paper", "gen:5..5"], "gen:5..5"), ("gen:-3", "gen:-3"),
    ("gen:1.5", "gen:1.5"), ([], "at least one"), ([""], "''"), ([None], "None"),
    (5, "5"), ("ycb:000_nothing", "ycb:000_nothing"), ("gen:0..100000000000", "at most"),
    ("gen-train:4..2", "gen-train:<a>..<b>"), ("gen-train:y", "gen-train:y"),
    ("gen-train:0..100000000000", "at most"), ("gen_train:3", "gen-train:"),
])
def test_resolve_refuses_naming_the_item(bad, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        resolve_objects(bad)


def test_generated_seed():
    assert splits.generated_seed("gen:0") == 0
    assert splits.generated_seed("gen-train:12") == 12
    assert splits.generated_seed("comb") is None
    with pytest.raises(ValueError, match="gen:abc"):
        splits.generated_seed("gen:abc")
