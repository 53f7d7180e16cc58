"""Grasp evaluators: an observation and candidate rectangles in, scores out (higher is more
graspable).

An evaluator (:class:`Evaluator`) answers ``score_rectangles(observation, rectangles (N, 5))
-> (N,) float32``, taking from the observation (``rgb``, ``depth``, ``intrinsics``, as the env
gives them) whatever it needs. The search agents call nothing else, so a new kind of
evaluator is one class, passed as ``make(name, evaluator=...)``; a search hands it each
layer of its pyramid as an observation of that layer's pixels (rectangles in those pixels).

A *feature evaluator* (``input_dim`` = :data:`agents.perception.spec.FEATURE_DIM` and
``score(features (N, 4032)) -> (N,)``: a network on the built-in 7 x 24 x 24 patches) is an
evaluator too: the searches cut the patches from their own channel map and call ``score``
(from a few threads at once on disjoint rows, :func:`agents.threads.score_rows`; a torch
module in inference mode is safe so), and :class:`~agents.evaluators.features.
PatchFeatureEvaluator` gives it ``score_rectangles`` for a user's own calls.

* :mod:`~agents.evaluators.sae`: the paper's stacked sparse auto-encoder, its named sizes
  (``"paper"``, the default, and ``"small"``), its weight file format and the shipped
  weights (:func:`load_default`; :func:`load_evaluator` takes a size or a file).
* :mod:`~agents.evaluators.cnn`: a GQ-CNN-like network on grasp-aligned crops
  (``"cnn"``).
* :func:`load`: any of them by name or weight file.
"""

from __future__ import annotations

import abc
import os
from pathlib import Path

import numpy as np

from agents.evaluators.features import PatchFeatureEvaluator, checked_scores

# The SAE's names load torch: they are imported on first use (``import agents`` stays light).
_SAE_NAMES = ("DEFAULT_SIZE", "EVALUATOR_SIZES", "STAGES", "EvaluatorFileError",
              "GraspEvaluator", "StackedSparseAutoencoder", "default_weights_path",
              "load_default", "load_evaluator")

__all__ = [
    "DEFAULT_SIZE",
    "EVALUATOR_SIZES",
    "NAMES",
    "STAGES",
    "Evaluator",
    "EvaluatorFileError",
    "FeatureEvaluator",
    "GraspEvaluator",
    "PatchFeatureEvaluator",
    "StackedSparseAutoencoder",
    "checked_scores",
    "default_weights_path",
    "load",
    "load_default",
    "load_evaluator",
]


class Evaluator(abc.ABC):
    """What a search asks of a grasp evaluator (a structural check: no need to subclass).

    ``isinstance(x, Evaluator)`` holds for any object with ``score_rectangles``, and for a
    feature evaluator (``input_dim`` and ``score``), which the searches score on patches.
    """

    @abc.abstractmethod
    def score_rectangles(self, observation: dict, rectangles: np.ndarray) -> np.ndarray:
        """Scores of ``(N, 5)`` float32 rectangles ``[cx, cy, angle, width, height]`` in
        ``observation``'s pixels: ``(N,)`` float32, finite, higher = more graspable."""

    @classmethod
    def __subclasshook__(cls, other):
        if cls is Evaluator:
            if _has(other, "score_rectangles") or (_has(other, "score")
                                                   and _has(other, "input_dim")):
                return True
        return NotImplemented


class FeatureEvaluator(abc.ABC):
    """A network on the built-in patch features: ``input_dim`` and ``score(features)``."""

    input_dim: int

    @abc.abstractmethod
    def score(self, features: np.ndarray) -> np.ndarray:
        """Scores of ``(N, input_dim)`` float features, shape ``(N,)`` float32."""

    @classmethod
    def __subclasshook__(cls, other):
        if cls is FeatureEvaluator and _has(other, "score") and _has(other, "input_dim"):
            return True
        return NotImplemented


def _has(cls, name: str) -> bool:
    return any(name in vars(base) or name in getattr(base, "__annotations__", {})
               for base in cls.__mro__)


def __getattr__(name: str):
    if name in _SAE_NAMES:
        from agents.evaluators import sae

        return getattr(sae, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


SHIPPED_SAE_SIZES = ("paper", "small")
"""The SAE sizes (:data:`agents.evaluators.sae.EVALUATOR_SIZES`, checked against it in the
tests: this module names them without loading torch)."""
NAMES = (*SHIPPED_SAE_SIZES, "cnn")
"""The shipped evaluators :func:`load` names: the SAE sizes and the CNN."""


def load(spec: str | os.PathLike = "paper", stage: str = "main"):
    """The evaluator ``spec`` names: ``"paper"`` or ``"small"`` (that SAE size's ``stage``
    network), ``"cnn"`` (the shipped grasp-aligned CNN; it has one stage) or the path of a
    weight file of either kind (told apart by the format it records).

    Raises:
        ValueError: ``spec`` is none of these, or an unknown stage.
        EvaluatorFileError: A weight file that is missing or does not load (naming it).
    """
    from agents.evaluators.sae import (
        EVALUATOR_SIZES,
        STAGES,
        EvaluatorFileError,
        GraspEvaluator,
        load_default,
    )

    if stage not in STAGES:
        raise ValueError(f"stage must be one of {list(STAGES)}, got {stage!r}")
    if isinstance(spec, str) and spec in EVALUATOR_SIZES:
        return load_default(stage, spec)
    if isinstance(spec, str) and spec == "cnn":
        from agents.evaluators.cnn import load_default_cnn

        return load_default_cnn()
    if not isinstance(spec, str | os.PathLike) or not str(spec):
        raise ValueError(f"evaluator must be one of {list(NAMES)} or a weight file path, "
                         f"got {spec!r}")
    path = Path(spec)
    if not path.exists():
        raise EvaluatorFileError(f"{spec}: neither a shipped evaluator ({', '.join(NAMES)}) "
                                 "nor an existing weight file")
    from agents.evaluators.cnn import is_cnn_file, load_cnn

    if is_cnn_file(path):
        return load_cnn(path)
    return GraspEvaluator.load(path)
