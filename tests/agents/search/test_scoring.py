"""Scorers: how a search asks its evaluator, the default scorer and the checks on the
answers."""

import numpy as np
import pytest

from agents.evaluators import PatchFeatureEvaluator
from agents.perception.spec import FEATURE_DIM
from agents.search.pyramid_image import crop_layer
from agents.search.scoring import DefaultScorer, EvaluatorScorer, score_batch, scorer_for

from .synthetic import BumpEvaluator, observation


class SumEvaluator:
    """Scores a feature vector by its sum: any change in the features shows."""

    input_dim = FEATURE_DIM

    def score(self, features):
        return features.sum(axis=1)


def _layer():
    obs = observation()
    return crop_layer(obs["rgb"], obs["depth"], obs["intrinsics"], (150, 100, 420, 330))


def test_score_batch_checks_length_and_finiteness_naming_the_scorer():
    layer = _layer()
    rects = np.array([[100, 100, 0, 50, 30], [120, 100, 0, 50, 30]], float)
    with pytest.raises(ValueError, match=r"shape \(3,\) for 2 rectangles"):
        score_batch(lambda layer, r: np.zeros(3), layer, rects)
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="non-finite"):
            score_batch(lambda layer, r, bad=bad: np.array([bad, 1.0]), layer, rects)
    scores = score_batch(lambda layer, r: np.array([0.5, 1.0]), layer, rects)
    assert scores.dtype == np.float64 and scores.argmax() == 1


class Broken:
    """A network on the patch features answering NaN or the wrong number of scores."""

    input_dim = FEATURE_DIM
    name = "broken-net"

    def __init__(self, answer):
        self.answer = answer

    def score(self, features):
        return self.answer(len(features))


class BrokenRectangles:
    """An evaluator of rectangles answering NaN or the wrong number of scores."""

    name = "broken-rectangles"

    def __init__(self, answer):
        self.answer = answer

    def score_rectangles(self, observation, rectangles):
        return self.answer(len(rectangles))


@pytest.mark.parametrize("kind", [Broken, BrokenRectangles])
@pytest.mark.parametrize("answer, message", [
    (lambda n: np.full(n, np.nan, np.float32), "non-finite"),
    (lambda n: np.r_[np.zeros(n - 1, np.float32), np.inf], "non-finite"),
    (lambda n: np.zeros(n + 1, np.float32), "shape"),
    (lambda n: np.zeros((n, 2), np.float32), "shape"),
])
@pytest.mark.parametrize("agent", ["global", "cascade", "pyramid-3"])
def test_a_search_refuses_bad_scores_naming_the_evaluator(kind, answer, message, agent):
    from agents import make

    evaluator = kind(answer)
    if kind is Broken:
        evaluator = PatchFeatureEvaluator(evaluator)
    kwargs = {"evaluator": evaluator, "clearance": False}
    if agent == "cascade":
        kwargs["coarse_evaluator"] = evaluator
    with pytest.raises(ValueError, match=f"evaluator {evaluator.name}.*{message}"):
        make(agent, **kwargs).search(observation())


def test_an_evaluator_of_rectangles_scores_each_layer_in_its_pixels():
    from agents import make

    class Recording:
        def __init__(self):
            self.calls = []

        def score_rectangles(self, observation, rectangles):
            self.calls.append((observation["depth"].shape, observation["intrinsics"].copy(),
                               np.array(rectangles)))
            assert observation["rgb"].shape[:2] == observation["depth"].shape
            return -np.hypot(rectangles[:, 0] - 60.0, rectangles[:, 1] - 40.0)

    recording = Recording()
    result = make("pyramid-3", evaluator=recording, clearance=False).search(observation())
    assert len(recording.calls) == 3 and result.found
    (top_shape, top_k, top_rects), _, (_, bottom_k, _) = recording.calls
    assert top_k[0, 0] == pytest.approx(bottom_k[0, 0] / 4)  # the top layer's own pinhole
    assert np.all(top_rects[:, 0] < top_shape[1]) and np.all(top_rects[:, 1] < top_shape[0])


def test_scorer_for_choices():
    bump = BumpEvaluator([0, 0, 0, 1, 1])
    assert isinstance(scorer_for(bump), EvaluatorScorer) and scorer_for(bump).evaluator is bump
    assert isinstance(scorer_for(PatchFeatureEvaluator(SumEvaluator())), EvaluatorScorer)
    assert isinstance(scorer_for(stage="cascade"), DefaultScorer)
    with pytest.raises(ValueError, match="no score_rectangles"):
        scorer_for(3)
    with pytest.raises(ValueError, match="no score_rectangles"):
        EvaluatorScorer(object())
    # A network on the patches is no evaluator by itself: the message names the adapter.
    with pytest.raises(ValueError, match="wrap it in agents.evaluators.PatchFeatureEvaluator"):
        scorer_for(SumEvaluator())

    class Wide(SumEvaluator):
        input_dim = FEATURE_DIM + 1

    with pytest.raises(ValueError, match="input_dim=4033"):
        PatchFeatureEvaluator(Wide())
    with pytest.raises(ValueError, match="stage"):
        DefaultScorer("huge")


def test_the_dense_network_is_refused_as_an_evaluator_of_rectangles():
    from agents import make
    from agents.evaluators import load

    with pytest.raises(ValueError, match=r"dense agent's network.*make\('dense'\)"):
        make("global", evaluator=load("dense"))


def test_default_scorer_loads_once_on_demand():
    scorer = DefaultScorer("cascade", size="small")
    inner = scorer.load()
    assert isinstance(inner, EvaluatorScorer) and inner.evaluator.hidden == (16, 8)
    assert scorer.load() is inner
    assert DefaultScorer("cascade").load().evaluator.hidden == (50, 50)  # paper by default


def test_the_shipped_evaluators_load_once_per_process_and_file(tmp_path, monkeypatch):
    # A benchmark builds its agents afresh for every scene: they share one loaded network.
    from agents.evaluators import shipped_path
    from agents.search import scoring

    first, second = DefaultScorer("cascade", size="small"), DefaultScorer("cascade", size="small")
    assert first.load() is second.load()
    assert DefaultScorer("main", size="small").load() is not first.load()  # another stage
    # Another file (a rewritten one) is read again, never answered from the cache.
    copy = tmp_path / "weights.pt"
    copy.write_bytes(shipped_path("small", "cascade").read_bytes())
    loaded = []
    monkeypatch.setattr("agents.evaluators.load", lambda *a: loaded.append(a) or object())
    with pytest.raises(ValueError):  # the stand-in has no score_rectangles: it was loaded
        scoring._shipped_scorer("small", "cascade", copy)
    assert loaded == [("small", "cascade")]


def test_evaluator_scorer_chunks_give_the_same_scores():
    layer = _layer()
    rng = np.random.default_rng(0)
    rects = np.column_stack([rng.uniform(60, 200, (40, 2)), rng.uniform(-1.5, 1.5, 40),
                             np.full(40, 50.0), np.full(40, 30.0)])
    whole = EvaluatorScorer(PatchFeatureEvaluator(SumEvaluator(), chunk_size=4096))(layer, rects)
    chunked = EvaluatorScorer(PatchFeatureEvaluator(SumEvaluator(), chunk_size=7))(layer, rects)
    assert whole.shape == (40,)
    np.testing.assert_allclose(whole, chunked, rtol=1e-5)
    assert np.ptp(whole) > 0
