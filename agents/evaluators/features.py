"""The patch-feature adapter: ``score_rectangles`` for a network on the 7 x 24 x 24 patch
features, and the checks every evaluator's input and answer pass.

A network on the patches (the SAE, a user's own) has ``input_dim``
(:data:`~agents.perception.spec.FEATURE_DIM`) and ``score(features (N, input_dim)) -> (N,)``;
it is no evaluator by itself. :func:`score_observation_patches` makes it one: it cuts the
patches of the rectangles from the observation's channel map (the map of the search's window
when the observation carries one, computed once a window) and scores them chunk by chunk on
a few threads (:func:`grasp_env.util.threads.score_rows`). The SAE's ``score_rectangles`` and
:class:`PatchFeatureEvaluator` (a user's network) are this one path, so a user's call scores
exactly as a search does on the same channel map.

Every shipped evaluator follows one rule where it has nothing to judge: a rectangle with no
depth reading under it scores :data:`NO_DEPTH_SCORE` (a sure failure), so a search on a
frame without depth never answers with confidence.
"""

from __future__ import annotations

import threading

import numpy as np

from agents.perception.channels import channel_map
from agents.perception.patches import patch_features
from agents.perception.sampling import group_order
from agents.perception.spec import FEATURE_DIM, NORMAL_CHANNEL, PATCH_SIZE
from agents.stages import timed
from grasp_env.util.threads import score_rows

DEFAULT_CHUNK_SIZE = 4096
"""Rectangles per feature batch, to bound memory (4,096 x 4,032 float32 is 66 MB)."""

NO_DEPTH_SCORE = -30.0
"""Score (a logit) of a rectangle without a depth reading under it: a sure failure."""

# A patch's normals are unit vectors facing the camera where it has depth (their z is never
# 0 there) and 0 where it has none: its normal_z channel alone says whether it has any.
_NORMAL_Z = slice((NORMAL_CHANNEL + 2) * PATCH_SIZE**2, (NORMAL_CHANNEL + 3) * PATCH_SIZE**2)

_SCRATCH = threading.local()


def _feature_buffer(rows: int, dim: int) -> np.ndarray:
    """A ``(>= rows, dim)`` float32 scratch buffer shared by the scorers of this thread.

    A fresh 16 kB per candidate costs page faults comparable to the feature work itself;
    sharing the buffer keeps that cost out of searches even when agents are rebuilt (the
    benchmark builds fresh ones per scene). Batches fill and score it chunk by chunk, so
    sequential calls never see each other's features.
    """
    buffer = getattr(_SCRATCH, "features", None)
    if buffer is None or len(buffer) < rows or buffer.shape[1] != dim:
        buffer = np.empty((rows, dim), dtype=np.float32)
        _SCRATCH.features = buffer
    return buffer


def describe(evaluator) -> str:
    """A short name of ``evaluator`` for error messages (its ``name`` or its repr)."""
    name = getattr(evaluator, "name", None)
    return name if isinstance(name, str) and name else repr(evaluator)


def checked_scores(scores, count: int, evaluator, dtype=np.float32) -> np.ndarray:
    """``scores`` as ``(count,)`` ``dtype``, or a ValueError naming ``evaluator`` when they
    are not ``count`` finite numbers (a NaN would rank as nothing and an infinity as
    everything; the wrong number cannot be matched to the rectangles)."""
    try:
        values = np.asarray(scores, dtype=dtype)
    except (TypeError, ValueError) as error:
        raise ValueError(f"evaluator {describe(evaluator)} returned scores that are not "
                         f"numbers: {error}") from None
    if values.shape != (count,):
        raise ValueError(f"evaluator {describe(evaluator)} returned scores of shape "
                         f"{values.shape} for {count} rectangles; expected ({count},)")
    bad = ~np.isfinite(values)
    if bad.any():
        raise ValueError(f"evaluator {describe(evaluator)} returned {int(bad.sum())} "
                         f"non-finite scores (NaN or infinite) of {count}, e.g. at rectangle "
                         f"{int(np.flatnonzero(bad)[0])}")
    return values


def checked_rectangles(rectangles) -> np.ndarray:
    """``rectangles`` as an ``(N, 5)`` float32 array, or a one-line ValueError saying what
    they must be (a wrong shape is never reshaped into rows it does not have)."""
    try:
        values = np.asarray(rectangles, dtype=np.float32)
    except (TypeError, ValueError):
        values = None
    if values is not None and values.shape == (0,):
        return values.reshape(0, 5)  # an empty list: no rectangles
    if values is None or values.ndim != 2 or values.shape[1] != 5:
        got = (f"shape {values.shape}" if values is not None
               else f"{type(rectangles).__name__} {str(rectangles)[:40]!r}")
        raise ValueError("rectangles must be an (N, 5) array of [cx, cy, angle, width, "
                         f"height] rows (pixels, radians), got {got}")
    return values


def check_feature_evaluator(evaluator) -> None:
    """ValueError unless ``evaluator`` scores features of :data:`FEATURE_DIM` values."""
    if not callable(getattr(evaluator, "score", None)):
        raise ValueError(f"evaluator {evaluator!r} has no score(features) method")
    if getattr(evaluator, "input_dim", None) != FEATURE_DIM:
        raise ValueError(
            f"evaluator {evaluator!r} takes input_dim="
            f"{getattr(evaluator, 'input_dim', 'missing')}; the patch features have "
            f"{FEATURE_DIM} values (agents.perception.spec.FEATURE_DIM)")


def score_patch_rectangles(evaluator, channels: np.ndarray, rectangles: np.ndarray,
                           origin=(0.0, 0.0), chunk_size: int = DEFAULT_CHUNK_SIZE) -> np.ndarray:
    """``(N,)`` float32 scores of ``rectangles`` (``(N, 5)``, the map's pixels) by a feature
    evaluator on the patches of the channel map ``channels`` (``(H, W, 7)``, whose pixel
    (0, 0) is ``origin`` in the whole image, see :func:`~agents.perception.patches.
    patch_features`).

    A rectangle whose patch has no depth reading scores :data:`NO_DEPTH_SCORE`.

    Raises:
        ValueError: ``rectangles`` are not ``(N, 5)``; the evaluator's answer is not one
            finite score a rectangle.
    """
    rectangles = checked_rectangles(rectangles)
    scores = np.empty(len(rectangles), dtype=np.float32)
    buffer = _feature_buffer(min(len(rectangles), chunk_size), FEATURE_DIM)
    # Chunks of whole (angle, size) groups: the features resample each group's region
    # once per call, so a group split over many chunks would be resampled many times.
    order, _ = group_order(rectangles)
    for start in range(0, len(rectangles), chunk_size):
        part = order[start : start + chunk_size]
        out = buffer[: len(part)]
        patch_features(channels, rectangles[part], out=out, fast=True, origin=origin)
        # On threads that never spin: the same speed whoever imported torch first.
        scores[part] = checked_scores(timed("network", score_rows, evaluator, out), len(part),
                                      evaluator)
        blind = ~out[:, _NORMAL_Z].any(axis=1)
        scores[part[blind]] = NO_DEPTH_SCORE
    return scores


def score_observation_patches(network, observation, rectangles,
                              chunk_size: int = DEFAULT_CHUNK_SIZE) -> np.ndarray:
    """``(N,)`` float32 scores by ``network`` (``score(features)``) of the patch features of
    ``(N, 5)`` rectangles in ``observation``'s pixels (:func:`score_patch_rectangles`: one
    without depth under its patch scores :data:`NO_DEPTH_SCORE`).

    A search's observation carries ``"layer"`` (the :class:`~agents.search.pyramid_image.
    ImageLayer` of its pixels) and ``"window"`` (the layer the search cut from it): the
    patches are then cut from the window's channel map (computed once a window and kept), the
    rectangles moved into its pixels; any other observation dict gets the channel map of its
    whole frame.
    """
    window, layer = _search_views(observation)
    rectangles = checked_rectangles(rectangles)
    if window is None:
        return score_patch_rectangles(network, observation_channels(observation), rectangles,
                                      chunk_size=chunk_size)
    if window is not layer:
        rectangles = window.from_image(layer.to_image(rectangles)).astype(np.float32)
    return score_patch_rectangles(network, window.channels, rectangles, origin=window.anchor,
                                  chunk_size=chunk_size)


def _search_views(observation):
    """``(window, layer)`` of a search's observation, ``(None, None)`` for a plain one."""
    if not isinstance(observation, dict):
        return None, None
    window, layer = observation.get("window"), observation.get("layer")
    if window is None or layer is None:
        return None, None
    return window, layer


class PatchFeatureEvaluator:
    """An :class:`~agents.evaluators.Evaluator` of a network on the patch features (a
    user's network; the SAE is one already): ``score_rectangles`` by
    :func:`score_observation_patches`.

    Args:
        evaluator: ``input_dim`` = :data:`FEATURE_DIM` and ``score(features) -> (N,)``.
        chunk_size: Rectangles per feature batch.
    """

    def __init__(self, evaluator, chunk_size: int = DEFAULT_CHUNK_SIZE):
        check_feature_evaluator(evaluator)
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.evaluator = evaluator
        self.chunk_size = int(chunk_size)

    @property
    def name(self) -> str:
        return describe(self.evaluator)

    @property
    def threshold(self) -> float | None:
        """The network's calibrated "nothing graspable" score, None if it has none."""
        value = getattr(self.evaluator, "threshold", None)
        return None if value is None else float(value)

    def __repr__(self) -> str:
        return f"PatchFeatureEvaluator({self.name})"

    def score_rectangles(self, observation: dict, rectangles) -> np.ndarray:
        """``(N,)`` float32 scores of ``(N, 5)`` rectangles in ``observation``'s pixels
        (:func:`score_observation_patches`)."""
        return score_observation_patches(self.evaluator, observation, rectangles,
                                         self.chunk_size)


def observation_channels(observation) -> np.ndarray:
    """The 7-channel map of an observation dict (``rgb``, ``depth``, ``intrinsics``)."""
    if not isinstance(observation, dict) or not {"rgb", "depth", "intrinsics"} <= set(
            observation):
        raise ValueError("observation must be a dict with 'rgb', 'depth' and 'intrinsics', "
                         f"got {type(observation).__name__}"
                         + (f" with keys {sorted(observation)}"
                            if isinstance(observation, dict) else ""))
    return channel_map(observation["rgb"], observation["depth"],
                       np.asarray(observation["intrinsics"], np.float32))
