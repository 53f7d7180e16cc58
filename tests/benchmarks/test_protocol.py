"""benchmarks.protocol: the v1 suites are fixed lists of real objects, seeds and looks."""

import pytest

from benchmarks import protocol
from grasp_env.objects.generated import TEST_RANGE, range_of
from grasp_env.objects.splits import PAPER_OBJECTS, TRAIN_OBJECTS, resolve_objects, split_of


def test_the_suites_of_v1():
    assert protocol.PROTOCOL_VERSION == "1"
    assert list(protocol.SUITES) == ["paper", "unseen", "pile", "packed"]
    (paper,) = protocol.SUITES["paper"]
    assert paper.objects == PAPER_OBJECTS and paper.seeds == 30 and paper.scene == "single"
    plain, randomized = protocol.SUITES["unseen"]
    assert (plain.randomize, randomized.randomize) == ("none", "full")
    assert plain.objects == randomized.objects
    for name in ("pile", "packed"):
        (part,) = protocol.SUITES[name]
        assert part.scene == name and part.n_objects == 5 and part.objects == ("test",)


def test_unseen_objects_are_never_training_objects():
    names = resolve_objects(list(protocol.SUITES["unseen"][0].objects))
    assert len(names) == 9 + 6
    assert not set(names) & set(TRAIN_OBJECTS)
    assert sum(n.startswith("gen:") for n in names) == 6


def test_quick_options_are_a_slice():
    part = protocol.SUITES["unseen"][1]
    quick = part.options(quick=True)
    assert quick["objects"] == part.objects[:2] and quick["seeds"] == "1"
    assert quick["randomize"] == "full" and quick["n_objects"] is None
    assert protocol.SUITES["pile"][0].options(quick=True)["n_objects"] == 3


def test_unknown_suites_are_named():
    assert protocol.suite_names(["pile", "paper", "pile"]) == ["pile", "paper"]
    with pytest.raises(ValueError, match="unknown suite 'kitchen'"):
        protocol.suite_names(["kitchen"])


def test_no_suite_holds_a_training_only_object():
    # Neither a train-split scan nor the generated train range (gen-train:<seed>): every
    # object a suite runs is a test object, or one of the paper's six (in both splits).
    for name, parts in protocol.SUITES.items():
        for part in parts:
            for obj in resolve_objects(list(part.objects)):
                assert "test" in split_of(obj), (name, part.name, obj)
                assert range_of(obj) in (None, TEST_RANGE), (name, part.name, obj)
    # v1's generated objects, unchanged
    assert resolve_objects(protocol.GENERATED) == [f"gen:{seed}" for seed in range(6)]
