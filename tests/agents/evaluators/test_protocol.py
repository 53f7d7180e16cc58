"""agents.evaluators: the Evaluator protocol, and a new kind of evaluator in one class."""

import numpy as np
import pytest
import torch
from torch import nn

from agents import make
from agents.evaluators import (
    EVALUATOR_SIZES,
    NAMES,
    Evaluator,
    EvaluatorFileError,
    PatchFeatureEvaluator,
    load,
    load_default,
)
from agents.perception.channels import channel_map
from agents.perception.patches import patch_features
from agents.perception.spec import FEATURE_CHANNELS, FEATURE_DIM, PATCH_SIZE
from grasp_env.env import PyramidGraspEnv


class TinyCNN:
    """An untrained CNN on the 7 x 24 x 24 patches: the one class a new evaluator needs
    (an evaluator through :class:`PatchFeatureEvaluator`)."""

    input_dim = FEATURE_DIM

    def __init__(self):
        torch.manual_seed(0)
        self.net = nn.Sequential(
            nn.Conv2d(len(FEATURE_CHANNELS), 4, 5, stride=2), nn.ReLU(), nn.Flatten(),
            nn.LazyLinear(1),
        ).eval()
        self.calls = 0

    def score(self, features):
        self.calls += 1
        x = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
        with torch.inference_mode():
            x = x.reshape(-1, len(FEATURE_CHANNELS), PATCH_SIZE, PATCH_SIZE)
            return self.net(x).squeeze(1).numpy()


def test_the_shipped_evaluator_and_a_wrapped_cnn_are_evaluators():
    assert isinstance(load_default("main"), Evaluator)
    assert isinstance(PatchFeatureEvaluator(TinyCNN()), Evaluator)
    assert not isinstance(TinyCNN(), Evaluator)  # score(features) alone is no evaluator
    assert not isinstance(object(), Evaluator)

    class OfRectangles:
        def score_rectangles(self, observation, rectangles):
            return np.zeros(len(rectangles), np.float32)

    assert isinstance(OfRectangles(), Evaluator)


def test_every_shipped_weight_file_loads_through_the_one_loader():
    from agents.evaluators.cnn import CNNEvaluator
    from agents.evaluators.dense import DenseGraspModel
    from agents.evaluators.sae import GraspEvaluator
    from grasp_env.paths import asset_path

    kinds = {"evaluator_cnn.pt": CNNEvaluator, "dense.pt": DenseGraspModel}
    files = sorted(asset_path("weights").glob("*.pt"))
    assert {f.name for f in files} >= {"evaluator_paper_main.pt", "evaluator_small_cascade.pt",
                                       "evaluator_cnn.pt", "dense.pt"}
    for path in files:
        network = load(path)
        assert isinstance(network, kinds.get(path.name, GraspEvaluator)), path.name
        assert isinstance(network, Evaluator) == (path.name != "dense.pt"), path.name
    # The names load the same files.
    assert isinstance(load("dense"), DenseGraspModel) and isinstance(load("cnn"), CNNEvaluator)
    assert set(NAMES) == {*EVALUATOR_SIZES, "cnn", "dense"}


@pytest.fixture(scope="module")
def frame():
    env = PyramidGraspEnv(object="flashlight")
    obs, _ = env.reset(seed=0)
    rects = env.unwrapped.reference_rectangles()[:3]
    env.close()
    return obs, np.asarray(rects, np.float32)


def test_every_sae_answers_score_rectangles_as_its_features_score(frame):
    obs, rects = frame
    features = patch_features(channel_map(obs["rgb"], obs["depth"],
                                          obs["intrinsics"].astype(np.float32)), rects, fast=True)
    for size in EVALUATOR_SIZES:
        sae = load(size)
        scores = sae.score_rectangles(obs, rects)
        assert scores.dtype == np.float32 and scores.shape == (len(rects),)
        # Same features, same network; the rows may be split over the scoring threads
        # differently (grasp_env.util.threads), which moves a float32 sum in its last bits.
        np.testing.assert_allclose(scores, sae.score(features), rtol=1e-5, atol=1e-5)
    wrapped = PatchFeatureEvaluator(TinyCNN()).score_rectangles(obs, rects)
    np.testing.assert_array_equal(wrapped, TinyCNN().score(features))


def test_load_names_and_files(tmp_path):
    assert set(EVALUATOR_SIZES) <= set(NAMES)
    assert load("small").hidden == (64, 32)
    assert load("small", "cascade").hidden == (16, 8)
    assert load(load_default("main").source).hidden == (200, 200)
    with pytest.raises(EvaluatorFileError, match="neither a shipped evaluator"):
        load(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="stage"):
        load("paper", "third")
    with pytest.raises(ValueError, match="evaluator must be one of"):
        load(3)
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a torch file")
    with pytest.raises(EvaluatorFileError, match="broken.pt"):
        load(broken)


def test_a_search_scores_with_a_plugged_in_evaluator():
    env = PyramidGraspEnv(object="cosmetic")
    obs, _ = env.reset(seed=0)
    env.close()
    cnn = TinyCNN()
    result = make("pyramid-3", evaluator=PatchFeatureEvaluator(cnn)).search(obs)
    assert cnn.calls >= 3 and result.evaluations > 0 and np.isfinite(result.score)



@pytest.fixture(scope="module")
def shipped():
    """Every shipped kind of evaluator: both SAE sizes, the CNN, a user's feature network."""
    return {"paper": load("paper"), "small": load("small"), "cnn": load("cnn"),
            "features": PatchFeatureEvaluator(TinyCNN())}


@pytest.mark.parametrize("rectangles, got", [
    (np.zeros((3, 4)), r"shape \(3, 4\)"), (np.zeros((5, 4)), r"shape \(5, 4\)"),
    ("abc", "str 'abc'"), (np.zeros(5), r"shape \(5,\)"), ([[1, 2, 3, 4, "x"]], "list"),
])
def test_rectangles_that_are_not_n_by_5_are_one_line_for_every_evaluator(frame, shipped,
                                                                          rectangles, got):
    obs, _ = frame
    for evaluator in shipped.values():
        with pytest.raises(ValueError, match=r"rectangles must be an \(N, 5\) array.*" + got):
            evaluator.score_rectangles(obs, rectangles)


def test_a_rectangle_without_depth_scores_a_sure_failure_for_every_evaluator(frame, shipped):
    from agents.evaluators.features import NO_DEPTH_SCORE

    obs, rects = frame
    blind = {**obs, "depth": np.zeros_like(obs["depth"])}
    holed = {**obs, "depth": obs["depth"].copy()}
    cx, cy = rects[0, :2].astype(int)
    holed["depth"][cy - 60 : cy + 60, cx - 60 : cx + 60] = 0.0  # under the first rectangle
    far = np.array([[60, 60, 0.0, 50, 28]], np.float32)  # a corner of the table, with depth
    for name, evaluator in shipped.items():
        assert np.all(evaluator.score_rectangles(blind, rects) == NO_DEPTH_SCORE), name
        scores = evaluator.score_rectangles(holed, np.concatenate([rects[:1], far]))
        assert scores[0] == NO_DEPTH_SCORE and scores[1] != NO_DEPTH_SCORE, name
        assert np.all(evaluator.score_rectangles(obs, rects) > NO_DEPTH_SCORE), name
