"""agents.evaluators.sae: the network, scoring, weight files and their error handling."""

import numpy as np
import pytest
import torch

from agents.evaluators import load
from agents.evaluators.sae import (
    DEFAULT_SIZE,
    EVALUATOR_SIZES,
    STAGES,
    EvaluatorFileError,
    GraspEvaluator,
    StackedSparseAutoencoder,
    default_weights_path,
    load_default,
)
from agents.perception.spec import FEATURE_DIM
from benchmarks.evaluator_speed import measure_throughput

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def features() -> np.ndarray:
    rng = np.random.default_rng(0)
    return (rng.normal(size=(300, FEATURE_DIM)) * 3 + 1).astype(np.float32)


@pytest.fixture(scope="module")
def evaluator(features) -> GraspEvaluator:
    generator = torch.Generator().manual_seed(7)
    model = StackedSparseAutoencoder(FEATURE_DIM, (12, 6), generator=generator)
    model.fit_normalisation(features)
    return GraspEvaluator(model, summary={"note": "test"}, chunk_size=64)


def test_score_matches_the_model_forward_pass(evaluator, features):
    phi = evaluator.score(features)
    with torch.inference_mode():
        expected = evaluator.model(torch.from_numpy(features)).numpy()
    assert phi.dtype == np.float32 and phi.shape == (300,)
    np.testing.assert_allclose(phi, expected, rtol=1e-4, atol=1e-4)
    assert np.std(phi) > 0  # different inputs, different scores


def test_score_is_chunk_size_invariant_and_accepts_float16(evaluator, features):
    whole = GraspEvaluator(evaluator.model, chunk_size=1000).score(features)
    np.testing.assert_allclose(evaluator.score(features), whole, rtol=1e-5, atol=1e-5)
    half = features.astype(np.float16)
    np.testing.assert_allclose(
        evaluator.score(half), evaluator.score(half.astype(np.float32)), rtol=1e-6
    )
    assert evaluator.score(features[:0]).shape == (0,)


def test_probability_is_sigmoid_of_score(evaluator, features):
    phi = evaluator.score(features[:20]).astype(np.float64)
    np.testing.assert_allclose(evaluator.probability(features[:20]), 1 / (1 + np.exp(-phi)), 1e-6)


def test_score_rejects_wrong_shape_and_dtype(evaluator):
    with pytest.raises(ValueError, match=r"shape \(N, 4032\)"):
        evaluator.score(np.zeros((3, 100), dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(N, 4032\)"):
        evaluator.score(np.zeros(FEATURE_DIM, dtype=np.float32))
    with pytest.raises(ValueError, match="floating point"):
        evaluator.score(np.zeros((3, FEATURE_DIM), dtype=np.int32))


def test_save_load_round_trip_gives_identical_scores(evaluator, features, tmp_path):
    path = evaluator.save(tmp_path / "weights" / "evaluator.pt")
    loaded = GraspEvaluator.load(path)
    assert loaded.hidden == (12, 6) and loaded.input_dim == FEATURE_DIM
    assert loaded.summary == {"note": "test"}
    np.testing.assert_array_equal(loaded.score(features), evaluator.score(features))
    assert not list(path.parent.glob("*.tmp"))


def test_missing_file_raises_naming_it(tmp_path):
    with pytest.raises(EvaluatorFileError, match="nothing.pt.*not found"):
        GraspEvaluator.load(tmp_path / "nothing.pt")


def test_truncated_file_raises_naming_it(evaluator, tmp_path):
    path = evaluator.save(tmp_path / "cut.pt")
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(EvaluatorFileError, match="cut.pt.*corrupt"):
        GraspEvaluator.load(path)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="garbage.pt"):
        GraspEvaluator.load(garbage)


def _resave(evaluator, path, **changes):
    evaluator.save(path)
    payload = torch.load(path, weights_only=True)
    for key, value in changes.items():
        if value is None:
            del payload[key]
        else:
            payload[key] = value
    torch.save(payload, path)
    return path


def test_wrong_version_missing_keys_and_wrong_dim_raise(evaluator, tmp_path):
    with pytest.raises(EvaluatorFileError, match=r"old.pt.*version 99.*expected"):
        GraspEvaluator.load(_resave(evaluator, tmp_path / "old.pt", format_version=99))
    with pytest.raises(EvaluatorFileError, match=r"nokeys.pt.*missing keys \['state_dict'\]"):
        GraspEvaluator.load(_resave(evaluator, tmp_path / "nokeys.pt", state_dict=None))
    path = evaluator.save(tmp_path / "dim.pt")
    with pytest.raises(EvaluatorFileError, match="dim.pt.*input_dim 4032, expected 2016"):
        GraspEvaluator.load(path, input_dim=2016)
    wrong_hidden = {"input_dim": FEATURE_DIM, "hidden": [13, 6]}
    with pytest.raises(EvaluatorFileError, match="hidden.pt.*do not fit"):
        GraspEvaluator.load(_resave(evaluator, tmp_path / "hidden.pt", config=wrong_hidden))


def test_default_weights_paths_sizes_and_stages():
    assert DEFAULT_SIZE == "paper"
    assert default_weights_path("main").name == "evaluator_paper_main.pt"
    assert default_weights_path("cascade", "small").name == "evaluator_small_cascade.pt"
    assert default_weights_path("cascade").parent.name == "weights"
    with pytest.raises(ValueError, match="stage"):
        default_weights_path("huge")
    with pytest.raises(ValueError, match=r"size must be one of \['paper', 'small'\]"):
        default_weights_path("main", "huge")
    assert EVALUATOR_SIZES["paper"] == {"main": (200, 200), "cascade": (50, 50)}
    for stages in EVALUATOR_SIZES.values():
        main, cascade = stages["main"], stages["cascade"]
        assert cascade[0] * 4 <= main[0]  # the first cascade stage is much cheaper


@pytest.mark.slow
@pytest.mark.parametrize("size", list(EVALUATOR_SIZES))
@pytest.mark.parametrize("stage", STAGES)
def test_shipped_weights_of_every_size_load_score_and_round_trip(size, stage, features,
                                                                  tmp_path):
    shipped = load_default(stage, size)
    assert shipped.hidden == EVALUATOR_SIZES[size][stage]
    phi = shipped.score(features[:50])
    assert phi.shape == (50,) and np.isfinite(phi).all() and np.std(phi) > 0
    assert load(size, stage).hidden == shipped.hidden
    copy = GraspEvaluator.load(shipped.save(tmp_path / f"{size}_{stage}.pt"),
                               hidden=EVALUATOR_SIZES[size][stage])
    np.testing.assert_array_equal(copy.score(features[:50]), phi)
    assert load(tmp_path / f"{size}_{stage}.pt").hidden == shipped.hidden


def test_a_file_of_other_layer_sizes_than_expected_is_refused_naming_it(evaluator, tmp_path):
    path = evaluator.save(tmp_path / "twelve.pt")
    with pytest.raises(EvaluatorFileError, match=r"twelve.pt: hidden layers \[12, 6\], "
                                                 r"expected \[200, 200\]"):
        GraspEvaluator.load(path, hidden=EVALUATOR_SIZES["paper"]["main"])
    # Tensors of another shape than the file's recorded sizes: named too.
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["encoders.1.weight"] = torch.zeros(7, 12)
    torch.save(payload, tmp_path / "reshaped.pt")
    with pytest.raises(EvaluatorFileError, match="reshaped.pt: weights do not fit"):
        GraspEvaluator.load(tmp_path / "reshaped.pt")


def test_load_refuses_what_is_neither_a_name_nor_a_file(tmp_path):
    with pytest.raises(ValueError, match="huge: neither a shipped evaluator"):
        load("huge")
    with pytest.raises(ValueError, match="or a weight file path, got 3"):
        load(3)
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(EvaluatorFileError, match="junk.pt.*corrupt"):
        load(tmp_path / "junk.pt")


def test_throughput_measurement_is_positive(evaluator):
    assert measure_throughput(evaluator, n_candidates=256, repeats=1) > 0


def test_non_finite_empty_and_directory_weight_files_are_refused(evaluator, tmp_path):
    path = evaluator.save(tmp_path / "ok.pt")
    payload = torch.load(path, weights_only=True)
    name = next(iter(payload["state_dict"]))
    payload["state_dict"][name] = payload["state_dict"][name].clone()
    payload["state_dict"][name].view(-1)[3] = float("nan")
    torch.save(payload, tmp_path / "nan.pt")
    with pytest.raises(EvaluatorFileError, match=f"nan.pt: non-finite.*{name}"):
        GraspEvaluator.load(tmp_path / "nan.pt")
    payload = torch.load(path, weights_only=True)
    payload["normalisation"]["std"][5] = float("nan")
    torch.save(payload, tmp_path / "nan_std.pt")
    with pytest.raises(EvaluatorFileError, match="nan_std.pt.*must be finite"):
        GraspEvaluator.load(tmp_path / "nan_std.pt")
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(EvaluatorFileError, match="empty.pt: the evaluator weight file is empty"):
        GraspEvaluator.load(tmp_path / "empty.pt")
    (tmp_path / "folder.pt").mkdir()
    with pytest.raises(EvaluatorFileError, match="folder.pt: is a directory"):
        GraspEvaluator.load(tmp_path / "folder.pt")
