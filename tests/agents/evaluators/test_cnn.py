"""The CNN evaluator: scores rectangles from grasp-aligned crops; its weight file is checked."""

import numpy as np
import pytest
import torch

from agents import make
from agents.evaluators import Evaluator, EvaluatorFileError, load
from agents.evaluators.cnn import (
    FORMAT,
    NO_DEPTH_SCORE,
    CNNEvaluator,
    GraspCNN,
    is_cnn_file,
    load_cnn,
)
from agents.perception.crops import grasp_crops
from tests.agents.search.synthetic import observation


@pytest.fixture(scope="module")
def evaluator():
    return CNNEvaluator(GraspCNN(colour=True, generator=torch.Generator().manual_seed(3)),
                        summary={"threshold": {"score": 0.25}})


@pytest.fixture(scope="module")
def saved(evaluator, tmp_path_factory):
    return evaluator.save(tmp_path_factory.mktemp("cnn") / "cnn.pt")


@pytest.mark.slow
def test_scores_are_the_networks_on_the_crops(evaluator):
    obs = observation()
    rects = np.array([[290, 225, 0.3, 50, 28], [300, 220, -1.0, 36, 28],
                      [200, 150, 0.0, 64, 28]], np.float32)
    scores = evaluator.score_rectangles(obs, rects)
    assert isinstance(evaluator, Evaluator)
    assert scores.shape == (3,) and scores.dtype == np.float32 and np.all(np.isfinite(scores))
    crops, scalars, _ = grasp_crops(obs["rgb"], obs["depth"], obs["intrinsics"], rects)
    with torch.inference_mode():
        direct = evaluator.model(torch.from_numpy(crops), torch.from_numpy(scalars)).numpy()
    np.testing.assert_allclose(scores, direct, rtol=1e-5, atol=1e-5)
    # One at a time, padded to the network's batch rounding, the same scores.
    np.testing.assert_allclose([evaluator.score_rectangles(obs, r[None])[0] for r in rects],
                               scores, rtol=1e-5, atol=1e-5)


@pytest.mark.slow
def test_a_rectangle_without_depth_under_it_scores_lowest(evaluator):
    obs = observation(holes=0.0)
    obs["depth"][200:250, 260:330] = 0.0
    scores = evaluator.score_rectangles(obs, [[295, 225, 0.0, 36, 28], [200, 150, 0, 50, 28]])
    assert scores[0] == NO_DEPTH_SCORE and scores[1] != NO_DEPTH_SCORE


@pytest.mark.slow
def test_weight_file_round_trip_and_threshold(evaluator, saved):
    assert is_cnn_file(saved)
    loaded = load(saved)
    assert isinstance(loaded, CNNEvaluator) and loaded.threshold == 0.25
    obs = observation()
    rects = np.array([[290, 225, 0.3, 50, 28]], np.float32)
    np.testing.assert_array_equal(loaded.score_rectangles(obs, rects),
                                  evaluator.score_rectangles(obs, rects))


def _rewrite(saved, tmp_path, change):
    payload = torch.load(saved, weights_only=True)
    change(payload)
    path = tmp_path / "changed.pt"
    torch.save(payload, path)
    return path


@pytest.mark.parametrize("change, message", [
    (lambda p: p.update(format="other"), "format"),
    (lambda p: p.pop("state_dict"), "missing keys"),
    (lambda p: p["config"].update(crop_size=24), "other crops"),
    (lambda p: p["config"].update(channels=["height"]), "other crops"),
    (lambda p: p["config"].update(colour="yes"), "malformed config"),
    (lambda p: p["state_dict"].pop("head.0.bias"), "do not fit"),
    (lambda p: p["state_dict"].update({"head.0.weight": torch.zeros(3, 3)}), "do not fit"),
    (lambda p: p["state_dict"]["head.2.bias"].fill_(float("nan")), "non-finite"),
    (lambda p: p["summary"].update(threshold={"score": float("inf")}), "threshold"),
    (lambda p: p.update(summary=[1, 2]), "summary"),
])
def test_a_bad_weight_file_is_refused_naming_it(saved, tmp_path, change, message):
    path = _rewrite(saved, tmp_path, change)
    with pytest.raises(EvaluatorFileError, match=f"changed.pt.*{message}"):
        load_cnn(path, warm=False)


def test_truncated_empty_and_missing_files_are_refused(saved, tmp_path):
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(saved.read_bytes()[:500])
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    for path, message in ((truncated, "corrupt"), (empty, "empty"),
                          (tmp_path / "none.pt", "not found"), (tmp_path, "directory")):
        with pytest.raises(EvaluatorFileError, match=message):
            load_cnn(path, warm=False)
    assert not is_cnn_file(truncated)
    # An SAE file is no CNN file, and load() tells them apart by their format.
    from agents.evaluators.sae import default_weights_path

    assert not is_cnn_file(default_weights_path())
    assert torch.load(saved, weights_only=True)["format"] == FORMAT


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["global", "cascade", "pyramid-3"])
def test_the_grid_agents_search_with_a_cnn_weight_file(saved, agent):
    result = make(agent, evaluator=str(saved)).search(observation())
    assert result.found and np.isfinite(result.score) and result.evaluations > 0


def test_the_shipped_cnn_by_name_in_make_and_in_a_benchmark_spec():
    from agents.evaluators.cnn import default_cnn_path
    from benchmarks.agent_specs import build_agents

    shipped = load("cnn")
    assert isinstance(shipped, CNNEvaluator) and shipped.source == str(default_cnn_path())
    assert shipped.summary["held_out_scenes"]["roc_auc"] > 0.5
    obs = observation()
    by_name = make("pyramid-3", evaluator="cnn").search(obs)
    by_object = make("pyramid-3", evaluator=shipped).search(obs)
    assert by_name.found and by_name.score == by_object.score
    np.testing.assert_array_equal(by_name.rectangle, by_object.rectangle)
    agents = build_agents(["pyramid-3:evaluator=cnn", "global:evaluator=cnn"])
    assert agents["pyramid-3:evaluator=cnn"].search(obs).score == by_name.score
    assert agents["global:evaluator=cnn"].scorer.evaluator is shipped  # loaded once


def test_the_shipped_cnns_calibrated_threshold_finds_nothing_on_an_ungraspable_frame():
    from grasp_env.env import PyramidGraspEnv

    shipped = load("cnn")
    assert shipped.threshold is not None and shipped.summary["threshold"]["precision"] >= 0.9
    # A 40 x 30 cm slab 6 cm tall under the camera: far wider than the jaws open.
    slab = observation(box=(120, 80, 520, 400), box_height=0.06)
    calibrated = make("pyramid-3", evaluator="cnn", threshold="calibrated")
    nothing = calibrated.search(slab)
    assert not nothing.found and nothing.score < shipped.threshold
    assert make("pyramid-3", evaluator="cnn").search(slab).found  # off by default
    env = PyramidGraspEnv(object="flashlight")
    obs, _ = env.reset(seed=0)
    env.close()
    assert calibrated.search(obs).found


def _crops(count: int, seed: int = 0):
    """Random crops and scalars; every 5th crop is all zeros (ties everywhere in the pools,
    as outside the frame)."""
    rng = np.random.default_rng(seed)
    crops = rng.normal(size=(count, 5, 32, 32)).astype(np.float32)
    crops[::5] = 0.0
    return crops, rng.uniform(0.0, 0.1, (count, 2)).astype(np.float32)


def test_the_inference_pass_is_forward_bit_for_bit(evaluator):
    crops, scalars = _crops(96)
    with torch.inference_mode():
        for rows in (8, 40, 96):
            x, s = torch.from_numpy(crops[:rows]), torch.from_numpy(scalars[:rows])
            torch.testing.assert_close(evaluator.model.logits(x, s), evaluator.model(x, s),
                                       rtol=0, atol=0)


@pytest.mark.slow
def test_a_row_scores_alike_in_a_pass_of_every_shape():
    """What lets a batch be cut into passes (and over threads) freely; the shipped network."""
    from agents.evaluators.cnn import ROWS_PER_PASS, pass_shapes

    model = load("cnn").model
    crops, scalars = (torch.from_numpy(a) for a in _crops(ROWS_PER_PASS, seed=1))
    with torch.inference_mode():
        whole = model.logits(crops, scalars)
        torch.testing.assert_close(whole, model(crops, scalars), rtol=0, atol=0)
        for rows in pass_shapes():
            torch.testing.assert_close(model.logits(crops[:rows], scalars[:rows]),
                                       whole[:rows], rtol=0, atol=0)
            torch.testing.assert_close(model.logits(crops[-rows:], scalars[-rows:]),
                                       whole[-rows:], rtol=0, atol=0)


def test_passes_cover_a_batch_in_warmed_shapes_with_few_padding_rows():
    from agents.evaluators.cnn import ROWS_PER_PASS, padded_rows, pass_shapes, passes

    shapes = set(pass_shapes())
    assert len(shapes) == 15
    for count in range(0, 1500):
        cut = passes(count)
        assert [start for start, _ in cut] == list(np.cumsum([0] + [n for _, n in cut])[:-1])
        assert sum(n for _, n in cut) == count
        assert all(0 < n <= ROWS_PER_PASS and padded_rows(n) in shapes for _, n in cut)
        assert sum(padded_rows(n) - n for _, n in cut) <= 7
    assert passes(581) == [(0, 512), (512, 64), (576, 5)]


@pytest.mark.parametrize("workers", [2, 4])
def test_split_crop_scoring_equals_one_pass_of_the_whole_batch(evaluator, monkeypatch, workers):
    """The scoring threads get balanced parts (multiples of 8 rows, the last the rest) and
    the scores are those of one forward pass over the whole batch, bit for bit."""
    from agents.evaluators import cnn
    from grasp_env.util import threads

    monkeypatch.setattr(threads, "SCORING_WORKERS", workers)
    monkeypatch.setattr(threads, "_POOL", None)
    parts = []
    score = cnn._CropRows.score
    monkeypatch.setattr(cnn._CropRows, "score", lambda self, rows: (
        parts.append(len(rows)), score(self, rows))[1])
    crops, scalars = _crops(1100, seed=2)
    for count in (1, 7, 16, 22, 37, 130, 581, 1100):
        parts.clear()
        split = evaluator.score_crops(crops[:count], scalars[:count])
        padded = -(-count // 8) * 8  # one pass, padded as a pass is
        x, s = np.zeros((padded, 5, 32, 32), np.float32), np.zeros((padded, 2), np.float32)
        x[:count], s[:count] = crops[:count], scalars[:count]
        with torch.inference_mode():
            whole = evaluator.model(torch.from_numpy(x), torch.from_numpy(s)).numpy()[:count]
        np.testing.assert_array_equal(split, whole)
        assert sum(parts) == count
        expected = min(workers, count // 8)
        assert len(parts) == (expected if expected >= 2 else 1)
        if len(parts) > 1:
            # (the parts run at once: the last, the rest, may be counted first)
            assert sum(p % 8 != 0 for p in parts) <= 1 and max(parts) - min(parts) < 8 * workers
