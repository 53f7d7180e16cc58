"""agents.evaluators: the Evaluator protocol, and a new kind of evaluator in one class."""

import numpy as np
import torch
from torch import nn

from agents import make
from agents.evaluators import Evaluator, load_default
from agents.perception.spec import FEATURE_CHANNELS, FEATURE_DIM, PATCH_SIZE
from grasp_env.env import PyramidGraspEnv


class TinyCNN:
    """An untrained CNN on the 7 x 24 x 24 patches: the one file a new evaluator needs."""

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


def test_the_shipped_evaluator_and_a_cnn_are_evaluators():
    assert isinstance(load_default("main"), Evaluator)
    assert isinstance(TinyCNN(), Evaluator)
    assert not isinstance(object(), Evaluator)


def test_a_search_scores_with_a_plugged_in_evaluator():
    env = PyramidGraspEnv(object="cosmetic")
    obs, _ = env.reset(seed=0)
    env.close()
    cnn = TinyCNN()
    result = make("pyramid-3", evaluator=cnn).search(obs)
    assert cnn.calls >= 3 and result.evaluations > 0 and np.isfinite(result.score)
