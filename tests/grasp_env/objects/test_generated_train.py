"""The two ranges of generated objects: gen:<seed> (test, fixed) and gen-train:<seed> (train,
with the train-only families), grasp_env.objects.generated and generated_families."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from grasp_env.objects import ObjectLoadError, load_object
from grasp_env.objects.generated import (
    FAMILIES,
    MASS_RANGE,
    MAX_EXTENT,
    MIN_EXTENT,
    TEST_RANGE,
    TRAIN_ONLY_FAMILIES,
    TRAIN_RANGE,
    family_of,
    generate,
    range_of,
    seed_of,
)


def first_seeds(family: str, count: int = 1) -> list[int]:
    """The first ``count`` train-range seeds of ``family``."""
    seeds = [s for s in range(400) if family_of(s, TRAIN_RANGE) == family]
    return seeds[:count]


def rounded_digest(made) -> str:
    h = hashlib.sha256()
    for hull in made.hulls:
        h.update(np.round(hull, 9).tobytes())
    h.update(repr(round(made.mass, 9)).encode())
    return h.hexdigest()


def test_the_test_range_draws_protocol_v1s_families_unchanged():
    # Pinned on the code before the train range existed (main f5f0457): appending a family
    # to FAMILIES or drawing another stream changes every gen: object.
    assert FAMILIES == ("box", "cylinder", "tool", "l_part", "t_part", "bowl", "rim", "mug",
                        "ellipsoid", "wedge")
    assert " ".join(family_of(s) for s in range(20)) == (
        "ellipsoid t_part ellipsoid ellipsoid mug rim t_part wedge mug t_part mug cylinder rim "
        "ellipsoid cylinder wedge bowl mug ellipsoid bowl")


@pytest.mark.slow
def test_the_test_range_is_protocol_v1s_objects_unchanged():
    # The pieces and masses of gen:0..6 (protocol v1's unseen suite holds gen:0..5), pinned
    # on the code before the train range existed (main f5f0457).
    h = hashlib.sha256()
    for seed in range(7):
        made = generate(seed)
        for hull in made.hulls:
            h.update(np.round(hull, 9).tobytes())
        h.update(repr(round(made.mass, 9)).encode())
    assert h.hexdigest() == "38c0490b381dc6e550ebf1f790943bae8db52c6f1751022f8333cb0310a8045e"
    assert generate(3, TEST_RANGE).mass == generate(3).mass


def test_names_ranges_and_splits():
    assert range_of("gen:7") is TEST_RANGE and range_of("gen-train:7") is TRAIN_RANGE
    assert range_of("comb") is None and range_of("ycb:024_bowl") is None
    assert seed_of("gen-train:007") == 7 and seed_of("gen:7") == 7
    assert (TEST_RANGE.split, TRAIN_RANGE.split) == ("test", "train")
    assert load_object("gen-train:007") is load_object("gen-train:7")
    model = load_object("gen-train:7")
    assert model.name == "gen-train:7" and model.source == "generated"
    for bad in ("gen-train:", "gen-train:-1", "gen-train:x", "gen-train:1.5"):
        with pytest.raises(ObjectLoadError, match="gen-train:<seed>"):
            load_object(bad)


def test_train_objects_are_not_test_objects():
    # Another stream: no seed's train object is that seed's test object (nor its colour).
    for seed in range(3):
        train, test = generate(seed, TRAIN_RANGE), generate(seed)
        assert rounded_digest(train) != rounded_digest(test), seed
        assert train.rgba != test.rgba
    assert TRAIN_RANGE.families[: len(FAMILIES)] == FAMILIES
    assert not set(TRAIN_ONLY_FAMILIES) & set(FAMILIES)


def test_the_train_range_draws_every_family_about_equally():
    counts = {f: 0 for f in TRAIN_RANGE.families}
    for seed in range(3400):
        counts[family_of(seed, TRAIN_RANGE)] += 1
    assert all(140 <= n <= 260 for n in counts.values()), counts  # 200 each on average
    assert {family_of(s) for s in range(3400)} == set(FAMILIES)  # gen: never the new ones


@pytest.mark.slow
def test_same_train_seed_same_bytes_in_another_process():
    seed = first_seeds("cluster")[0]
    script = ("import sys; sys.path.insert(0, 'tests/grasp_env/objects'); "
              "from test_generated_train import rounded_digest; "
              "from grasp_env.objects.generated import TRAIN_RANGE, generate; "
              f"print(rounded_digest(generate({seed}, TRAIN_RANGE)))")
    other = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert other == rounded_digest(generate(seed, TRAIN_RANGE))


@pytest.mark.parametrize("family", TRAIN_ONLY_FAMILIES)
def test_train_only_families_are_bounded_convex_unions_with_grasps(family):
    seed = first_seeds(family)[0]
    made = load_object(f"gen-train:{seed}")
    assert generate(seed, TRAIN_RANGE).family == family
    points = np.vstack(made.hulls)
    extent = np.ptp(points, axis=0)
    assert MIN_EXTENT - 1e-9 <= extent.min() and extent.max() <= MAX_EXTENT + 1e-9
    assert points[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    assert MASS_RANGE[0] <= made.mass <= MASS_RANGE[1]
    assert len(made.hulls) > 1  # every train-only family is a union of convex pieces
    assert made.grasps  # derived and clearing the jaws (derive_grasps ranks only those)


@pytest.mark.slow
@pytest.mark.parametrize("family", TRAIN_ONLY_FAMILIES)
def test_reference_grasp_lifts_a_train_only_family(family):
    import gymnasium as gym

    import grasp_env  # noqa: F401

    name = f"gen-train:{first_seeds(family)[0]}"
    env = gym.make("PyramidGrasp-v0", object=name)
    _, info = env.reset(seed=0)
    assert info["object"] == name
    _, _, terminated, _, info = env.step(env.unwrapped.reference_rectangles()[0])
    env.close()
    assert terminated and info["success"], info["failure"]


def test_the_check_tool_picks_families(monkeypatch, capsys):
    # tools/generated_objects.py: --families and --per-family pick the objects it checks.
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).parents[3] / "tools"))
    import generated_objects

    result = generated_objects.main(["--objects", "gen-train:0..60", "--families", "cluster",
                                     "--per-family", "1"])
    assert list(result["families"]) == ["cluster"] and result["episodes"] == 1
    printed = capsys.readouterr()
    assert "gen-train:1 cluster" in printed.out + printed.err  # the first cluster, seed 1
    with pytest.raises(SystemExit):
        generated_objects.main(["--objects", "gen-train:0..5", "--families", "teapot"])
