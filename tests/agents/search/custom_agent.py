"""Third-party agents, importable as ``tests.agents.search.custom_agent:CentreAgent`` and
``...:TinyNetAgent``: the README's examples. CentreAgent grasps the nearest blob from the
depth image alone; TinyNetAgent scores rectangles around it with a (small, untrained) torch
network on the shipped patch features, as a user's own learned agent would.
"""

import time

import numpy as np
import torch
from torch import nn

from agents import SearchAgent, SearchResult
from agents.perception.channels import channel_map
from agents.perception.patches import patch_features
from agents.perception.spec import FEATURE_DIM


class CentreAgent(SearchAgent):
    """Grasp the centroid of everything nearer than the table, closing along image x."""

    name = "centre"

    def __init__(self, width: float = 50.0, height: float = 28.0):
        self.width, self.height = width, height

    def search(self, obs: dict) -> SearchResult:
        start = time.perf_counter()
        depth = obs["depth"]
        valid = depth > 0
        near = valid & (depth < np.median(depth[valid]) - 0.01)
        ys, xs = np.nonzero(near if near.any() else valid)
        rect = np.array([xs.mean(), ys.mean(), 0.0, self.width, self.height], np.float32)
        return SearchResult(rect, float("nan"), 0, time.perf_counter() - start, [])


class TinyNetAgent(SearchAgent):
    """Score 12 angles x 9 offsets around the nearest blob with a small torch network."""

    name = "tiny-net"

    def __init__(self, seed: int = 0):
        with torch.random.fork_rng():  # seeded, leaving torch's global generator as it was
            torch.manual_seed(seed)  # untrained: it stands for a user's own model
            self.net = nn.Sequential(nn.Linear(FEATURE_DIM, 32), nn.Tanh(), nn.Linear(32, 1))

    def search(self, obs: dict) -> SearchResult:
        start = time.perf_counter()
        depth = obs["depth"]
        valid = depth > 0
        ys, xs = np.nonzero(valid & (depth < np.median(depth[valid]) - 0.01))
        cx, cy = (xs.mean(), ys.mean()) if len(xs) else (depth.shape[1] / 2, depth.shape[0] / 2)
        dx, dy, angle = np.meshgrid([-8, 0, 8], [-8, 0, 8], np.arange(12) * np.pi / 12)
        rects = np.column_stack([cx + dx.ravel(), cy + dy.ravel(), angle.ravel(),
                                 np.full(dx.size, 50.0), np.full(dx.size, 28.0)])
        features = patch_features(channel_map(obs["rgb"], depth, obs["intrinsics"]), rects,
                                  fast=True)
        with torch.inference_mode():
            scores = self.net(torch.from_numpy(features)).squeeze(1).numpy()
        best = int(scores.argmax())
        return SearchResult(rects[best].astype(np.float32), float(scores[best]), len(rects),
                            time.perf_counter() - start, [])
