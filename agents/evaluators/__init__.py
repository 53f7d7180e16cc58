"""Grasp evaluators: feature vectors in, scores phi out (higher is more graspable).

An evaluator is any object with ``input_dim`` (the feature length it takes,
:data:`agents.perception.spec.FEATURE_DIM` for the built-in features) and
``score(features (N, input_dim)) -> (N,) float32 phi``: :class:`Evaluator`. The search
agents call nothing else, so a new kind of evaluator (a CNN on the same 7 x 24 x 24
patches, say) is one file with one class, passed as ``make(name, evaluator=...)``. The
scorers call ``score`` from a few threads at once on disjoint rows of one batch
(:func:`agents.threads.score_rows`), each running torch on one thread; a torch module in
inference mode is safe so.

* :mod:`~agents.evaluators.sae`: the paper's stacked sparse auto-encoder, its weight file
  format and the shipped weights (:func:`load_default`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from agents.evaluators.sae import (
    STAGE_HIDDEN,
    EvaluatorFileError,
    GraspEvaluator,
    StackedSparseAutoencoder,
    default_weights_path,
    load_default,
)

__all__ = [
    "STAGE_HIDDEN",
    "Evaluator",
    "EvaluatorFileError",
    "GraspEvaluator",
    "StackedSparseAutoencoder",
    "default_weights_path",
    "load_default",
]


@runtime_checkable
class Evaluator(Protocol):
    """What a search asks of a grasp evaluator."""

    @property
    def input_dim(self) -> int:
        """Length of one feature vector."""
        ...

    def score(self, features: np.ndarray) -> np.ndarray:
        """Scores phi of ``(N, input_dim)`` float features, shape ``(N,)`` float32."""
        ...
