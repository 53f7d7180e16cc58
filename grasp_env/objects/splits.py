"""The fixed train / test split of the object catalogue, and object specs resolved to names.

Every YCB scan is in exactly one split; the paper's six objects are in both and form the
``"paper"`` set (the paper's own comparison runs on them). :data:`SHAPE_CLASS` gives each
scan its shape class; the split was chosen by hand on it, once, so that both sides span
boxes, cylinders, round things and tools, and the test side also holds classes that no
training object has (a bowl, a pitcher with a handle, a clamp):

=============  ======================================================  =======================
class          train                                                   test
=============  ======================================================  =======================
box            sugar box, pudding box, foam brick, Rubik's cube,       gelatin box
               sponge
cylinder       tomato soup can, potted meat can, large marker          tuna fish can
bottle         mustard bottle, bleach cleanser                         --
round          apple, lemon, baseball                                  orange, tennis ball
tool           fork, spoon, spatula, scissors, Phillips screwdriver    adjustable wrench,
                                                                       flat screwdriver
bowl           --                                                      bowl
pitcher        --                                                      pitcher base
clamp          --                                                      medium clamp
=============  ======================================================  =======================

Generated objects (:mod:`grasp_env.objects.generated`) come in two ranges of seeds, told
apart by their names: ``"gen:<seed>"`` are test objects only (they never enter a training
set without ``--allow-test-objects``), ``"gen-train:<seed>"`` are training objects only (no
test suite holds them). A mesh path is in no split.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

from grasp_env.objects.catalogue import PAPER_OBJECTS, YCB_OBJECTS, YCB_PREFIX, list_objects
from grasp_env.objects.generated import GENERATED_PREFIX, TRAIN_PREFIX, range_of, seed_of
from grasp_env.objects.meshes import MESH_SUFFIXES

__all__ = [
    "GENERATED_PREFIX", "PAPER_OBJECTS", "SHAPE_CLASS", "SPLITS", "TEST_OBJECTS", "TRAIN_OBJECTS",
    "TRAIN_PREFIX",
    "generated_seed", "resolve_objects", "split_members", "split_of",
]

SHAPE_CLASS = {
    "004_sugar_box": "box",
    "005_tomato_soup_can": "cylinder",
    "006_mustard_bottle": "bottle",
    "007_tuna_fish_can": "cylinder",
    "008_pudding_box": "box",
    "009_gelatin_box": "box",
    "010_potted_meat_can": "cylinder",
    "013_apple": "round",
    "014_lemon": "round",
    "017_orange": "round",
    "019_pitcher_base": "pitcher",
    "021_bleach_cleanser": "bottle",
    "024_bowl": "bowl",
    "026_sponge": "box",
    "030_fork": "tool",
    "031_spoon": "tool",
    "033_spatula": "tool",
    "037_scissors": "tool",
    "040_large_marker": "cylinder",
    "042_adjustable_wrench": "tool",
    "043_phillips_screwdriver": "tool",
    "044_flat_screwdriver": "tool",
    "050_medium_clamp": "clamp",
    "055_baseball": "round",
    "056_tennis_ball": "round",
    "061_foam_brick": "box",
    "077_rubiks_cube": "box",
}
"""Shape class of each YCB scan (short name), the key the split was chosen on."""

_TEST_SCANS = (
    "009_gelatin_box",
    "007_tuna_fish_can",
    "017_orange",
    "056_tennis_ball",
    "042_adjustable_wrench",
    "044_flat_screwdriver",
    "024_bowl",
    "019_pitcher_base",
    "050_medium_clamp",
)

# PAPER_OBJECTS (the catalogue's, re-exported here): the paper's six, in both splits.
TRAIN_OBJECTS = PAPER_OBJECTS + tuple(
    YCB_PREFIX + name for name in YCB_OBJECTS if name not in _TEST_SCANS
)
"""Objects a learned evaluator may train on: the paper's six and 18 YCB scans."""
TEST_OBJECTS = PAPER_OBJECTS + tuple(
    YCB_PREFIX + name for name in YCB_OBJECTS if name in _TEST_SCANS
)
"""Objects held out of training (but the paper's six): 9 YCB scans; ``gen:*`` too."""
# Generated objects (either range) are unlimited, so no split's member list holds them.

SPLITS = ("train", "test", "paper", "ycb", "catalogue")
MAX_GENERATED = 1_000_000  # seeds one gen:<a>..<b> range may name (each is a list entry)
_SEED_SPAN = re.compile(r"([0-9]+)\.\.([0-9]+)")  # after a range's prefix: gen:<a>..<b>


def split_members(split: str) -> tuple[str, ...]:
    """The catalogue names of a split name of :data:`SPLITS`."""
    members = {
        "train": TRAIN_OBJECTS,
        "test": TEST_OBJECTS,
        "paper": PAPER_OBJECTS,
        "ycb": tuple(YCB_PREFIX + name for name in YCB_OBJECTS),
        "catalogue": tuple(list_objects()),
    }
    if split not in members:
        raise ValueError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}")
    return members[split]


def generated_seed(name: str) -> int | None:
    """The seed of a generated object's name (``"gen:<seed>"`` or ``"gen-train:<seed>"``),
    None for any other name.

    Raises ValueError for such a name whose seed is not an integer >= 0.
    """
    return seed_of(name)


def resolve_objects(spec: str | Sequence[str]) -> list[str]:
    """Object names of a spec, in order, each once.

    ``spec`` is a string or a sequence of strings, each a split name of :data:`SPLITS`
    (``"train"``, ``"test"``, ``"paper"``, ``"ycb"``, ``"catalogue"``), ``"gen:<seed>"``,
    ``"gen:<a>..<b>"`` (seeds a to b - 1), the same with ``gen-train:`` (the generated
    training objects), a catalogue name (:func:`list_objects`) or the path of a
    ``.obj/.stl/.ply`` mesh file (kept as given).

    Raises
    ------
    ValueError
        Naming the item that is none of these (an empty spec too).
    """
    items = [spec] if isinstance(spec, str | os.PathLike) else spec
    try:
        items = list(items)
    except TypeError:
        raise ValueError(f"objects must be a string or a list of strings, got {spec!r}") from None
    if not items:
        raise ValueError("objects must name at least one object, got an empty list")
    known = set(list_objects())
    names: list[str] = []
    for item in items:
        if isinstance(item, os.PathLike):
            item = os.fspath(item)
        if not isinstance(item, str) or not item.strip():
            raise ValueError(f"objects: {item!r} is not an object name, split or mesh path")
        names += _resolve_item(item, known)
    return list(dict.fromkeys(names))


def _resolve_item(item: str, known: set[str]) -> list[str]:
    if item in SPLITS:
        return list(split_members(item))
    seeds = range_of(item)
    if seeds is not None:
        prefix = seeds.prefix
        span = _SEED_SPAN.fullmatch(item[len(prefix):])
        if span is not None:
            first, stop = int(span.group(1)), int(span.group(2))
            if stop <= first:
                raise ValueError(f"objects: {item!r} names no seed (write {prefix}<a>..<b>, "
                                 "a < b)")
            if stop - first > MAX_GENERATED:
                raise ValueError(f"objects: {item!r} names {stop - first} seeds; at most "
                                 f"{MAX_GENERATED} in one range")
            return [seeds.name(seed) for seed in range(first, stop)]
        try:
            seed = generated_seed(item)
        except ValueError as error:
            raise ValueError(f"objects: {error} (or {prefix}<a>..<b> for seeds a to b - 1)"
                             ) from None
        return [seeds.name(seed)]
    if item in known:
        return [item]
    path = Path(item).expanduser()
    if path.suffix.lower() in MESH_SUFFIXES:
        if not path.is_file():
            raise ValueError(f"objects: mesh file {item!r} not found")
        return [item]
    raise ValueError(
        f"objects: unknown object {item!r}; give a split ({', '.join(SPLITS)}), gen:<seed>, "
        f"gen:<a>..<b> ({TRAIN_PREFIX} for training objects), a catalogue name "
        f"(grasp_env.list_objects()) or a "
        f"{'/'.join(MESH_SUFFIXES)} path"
    )


def split_of(name: str) -> set[str]:
    """The splits ``name`` belongs to: ``{"train"}`` or ``{"test"}`` for a YCB scan,
    ``{"train", "test", "paper"}`` for the paper's six, ``{"test"}`` for ``"gen:<seed>"``,
    ``{"train"}`` for ``"gen-train:<seed>"`` and the empty set for a mesh path (in no split).

    Raises ValueError for a name that is no object (a split name included).
    """
    if not isinstance(name, str):
        raise ValueError(f"split_of: expected an object name, got {name!r}")
    if name in PAPER_OBJECTS:
        return {"train", "test", "paper"}
    if generated_seed(name) is not None:
        return {range_of(name).split}
    if name in TRAIN_OBJECTS:
        return {"train"}
    if name in TEST_OBJECTS:
        return {"test"}
    if Path(name).suffix.lower() in MESH_SUFFIXES:
        return set()
    raise ValueError(f"split_of: {name!r} is not a catalogue name, gen:<seed>, "
                     f"{TRAIN_PREFIX}<seed> or mesh path")
