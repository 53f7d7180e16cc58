"""Scorers: how an agent turns candidate rectangles of a layer into scores.

A scorer is any callable ``scorer(layer, rectangles) -> (N,) scores`` where the
rectangles are ``(N, 5)`` in ``layer``'s own pixel coordinates (see
:class:`~agents.search.pyramid_image.ImageLayer`; ``layer.to_image`` maps them to
the full observation). Agents call it once per layer or stage with the whole batch.
"""

from __future__ import annotations

import os
from typing import Protocol, runtime_checkable

import numpy as np

from agents.evaluators.features import (
    DEFAULT_CHUNK_SIZE,
    check_feature_evaluator,
    checked_scores,
    describe,
    is_feature_evaluator,
    score_patch_rectangles,
)
from agents.search.pyramid_image import ImageLayer
from agents.stages import timed


@runtime_checkable
class Scorer(Protocol):
    """Scores ``(N, 5)`` rectangles in ``layer``'s pixels; higher is better."""

    def __call__(self, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray: ...


class EvaluatorScorer:
    """Scores a layer's rectangles with an :class:`~agents.evaluators.Evaluator`.

    A feature evaluator (``input_dim`` and ``score``, the SAE among them) scores the
    7-channel patch features cut from the layer's channel map (computed once per layer and
    kept); any other evaluator gets, through ``score_rectangles``, the widest image of the
    layer's level (:meth:`~agents.search.pyramid_image.ImageLayer.widest`: the whole
    observation at full resolution, the whole search area at a coarser pyramid level) as an
    observation of its own pixels (``rgb``, ``depth``, ``intrinsics``), the rectangles in
    those pixels. Either answer is checked here
    (:func:`~agents.evaluators.features.checked_scores`).

    Args:
        evaluator: The evaluator.
        chunk_size: Rectangles per feature batch, to bound memory (4,096 x 4,032 float32
            is 66 MB).
    """

    def __init__(self, evaluator, chunk_size: int = DEFAULT_CHUNK_SIZE):
        if is_feature_evaluator(evaluator):
            check_feature_evaluator(evaluator)
        elif not callable(getattr(evaluator, "score_rectangles", None)):
            raise ValueError(f"evaluator {evaluator!r} has neither score_rectangles(observation, "
                             "rectangles) nor input_dim and score(features)")
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.evaluator = evaluator
        self.chunk_size = int(chunk_size)
        self._features = is_feature_evaluator(evaluator)

    def __repr__(self) -> str:
        return f"EvaluatorScorer({describe(self.evaluator)})"

    @property
    def threshold(self) -> float | None:
        """The evaluator's calibrated "nothing graspable" score, None if it has none."""
        value = getattr(self.evaluator, "threshold", None)
        return None if value is None else float(value)

    def __call__(self, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray:
        rectangles = np.asarray(rectangles, dtype=np.float32).reshape(-1, 5)
        if self._features:
            return score_patch_rectangles(self.evaluator, layer.channels, rectangles,
                                          origin=layer.anchor, chunk_size=self.chunk_size)
        # The widest layer around this one: what a rectangle's surroundings look like does
        # not depend on how far the search cropped its window.
        source = layer.widest()
        if source is not layer:
            rectangles = source.from_image(layer.to_image(rectangles)).astype(np.float32)
        observation = {"rgb": source.rgb, "depth": source.depth,
                       "intrinsics": source.intrinsics}
        scores = timed("network", self.evaluator.score_rectangles, observation, rectangles)
        return checked_scores(scores, len(rectangles), self.evaluator)


class DefaultScorer:
    """:class:`EvaluatorScorer` around a shipped evaluator, loaded on first use.

    Args:
        stage: ``"main"`` or ``"cascade"`` (the small first-stage model of an SAE size; the
            CNN has one network, used for both).
        size: A shipped evaluator: an SAE size of :data:`agents.evaluators.sae.
            EVALUATOR_SIZES` (``"paper"``, the default, or ``"small"``) or ``"cnn"``.

    Raises:
        ValueError: An unknown stage or size, or a shipped weight file that is missing
            (checked here, so that an agent fails when it is made, not mid-benchmark).
    """

    def __init__(self, stage: str = "main", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 size: str | None = None):
        from agents.evaluators.sae import DEFAULT_SIZE, EvaluatorFileError, default_weights_path

        if stage not in ("main", "cascade"):
            raise ValueError(f"evaluator stage must be 'main' or 'cascade', got {stage!r}")
        self.stage = stage
        self.size = DEFAULT_SIZE if size is None else size
        if self.size == CNN:
            from agents.evaluators.cnn import default_cnn_path

            path = default_cnn_path()
        else:
            path = default_weights_path(stage, self.size)  # raises on an unknown size
        if not path.is_file():
            raise EvaluatorFileError(f"{path}: the shipped {self.size} {stage} evaluator's "
                                     "weight file is missing")
        self.chunk_size = chunk_size
        self._scorer: EvaluatorScorer | None = None

    def __repr__(self) -> str:
        return f"DefaultScorer({self.size} {self.stage})"

    def load(self) -> EvaluatorScorer:
        """Load the evaluator now (e.g. before timing searches); returns the inner scorer."""
        if self._scorer is None:
            from agents.evaluators import load

            self._scorer = EvaluatorScorer(load(self.size, self.stage), self.chunk_size)
        return self._scorer

    @property
    def evaluator(self):
        """The shipped evaluator (loaded now if it was not)."""
        return self.load().evaluator

    @property
    def threshold(self) -> float | None:
        """The evaluator's calibrated "nothing graspable" score, None if it has none."""
        return self.load().threshold

    def __call__(self, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray:
        return self.load()(layer, rectangles)


CNN = "cnn"
"""The name of the shipped CNN evaluator (:mod:`agents.evaluators.cnn`)."""


def is_size_name(evaluator) -> bool:
    """Whether ``evaluator`` names one of the shipped SAE sizes (``"paper"``, ``"small"``)."""
    from agents.evaluators.sae import EVALUATOR_SIZES

    return isinstance(evaluator, str) and evaluator in EVALUATOR_SIZES


def resolve_scorer(scorer=None, evaluator=None, stage: str = "main") -> Scorer:
    """The scorer an agent uses: ``scorer``, else ``evaluator``, else the default size's.

    ``evaluator`` is an :class:`~agents.evaluators.Evaluator`, a shipped one's name
    (``"paper"``, ``"small"``: the size's ``stage`` network; ``"cnn"``; loaded on first
    use) or an evaluator weight file of either kind (loaded now).

    Raises:
        ValueError: Both given, a scorer that is not callable, or an evaluator that is none
            of these (a path that does not exist or does not load names the file).
    """
    if scorer is not None and evaluator is not None:
        raise ValueError("pass either scorer= or evaluator=, not both")
    if scorer is not None:
        if not callable(scorer):
            raise ValueError(f"scorer must be callable(layer, rectangles), got {scorer!r}")
        return scorer
    if evaluator is None or is_size_name(evaluator) or evaluator == CNN:
        return DefaultScorer(stage, size=evaluator)
    if isinstance(evaluator, str | os.PathLike):
        from agents.evaluators import load

        return EvaluatorScorer(load(evaluator, stage))
    return EvaluatorScorer(evaluator)


def score_batch(scorer: Scorer, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray:
    """Call ``scorer`` once; its answer as float64, or a ValueError naming the evaluator (the
    scorer) when it is not one finite score a rectangle."""
    who = getattr(scorer, "evaluator", scorer)
    return checked_scores(timed("features", scorer, layer, rectangles), len(rectangles), who,
                          np.float64)
