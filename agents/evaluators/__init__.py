"""Grasp evaluators: an observation and candidate rectangles in, scores out (higher is more
graspable).

An evaluator (:class:`Evaluator`) answers one question, ``score_rectangles(observation,
rectangles (N, 5)) -> (N,) float32``, taking from the observation (``rgb``, ``depth``,
``intrinsics``, as the env gives them) whatever it needs. The search agents call nothing
else, so a new kind of evaluator is one class, passed as ``make(name, evaluator=...)``; a
search hands it each layer of its pyramid as an observation of that layer's pixels
(rectangles in those pixels, see :mod:`agents.search.scoring`).

A network on the built-in 7 x 24 x 24 patches (``input_dim`` and ``score(features)``) is
made an evaluator by the patch-feature adapter (:class:`PatchFeatureEvaluator`,
:mod:`agents.evaluators.features`); the SAE's ``score_rectangles`` is that adapter.

* :mod:`~agents.evaluators.sae`: the paper's stacked sparse auto-encoder, its named sizes
  (``"paper"``, the default, and ``"small"``) and its weight file format.
* :mod:`~agents.evaluators.cnn`: a GQ-CNN-like network on grasp-aligned crops (``"cnn"``).
* :mod:`~agents.evaluators.dense`: the dense agent's fully convolutional network
  (``"dense"``; per-pixel maps of a frame, not an evaluator of rectangles).
* :func:`load`: any of them by name or weight file (the file says which it holds).
"""

from __future__ import annotations

import abc
import os
from pathlib import Path

import numpy as np

from agents.evaluators.features import PatchFeatureEvaluator, checked_scores

# The networks load torch: they are imported on first use (``import agents`` stays light).
_SAE_NAMES = ("DEFAULT_SIZE", "EVALUATOR_SIZES", "STAGES", "GraspEvaluator",
              "StackedSparseAutoencoder", "default_weights_path", "load_default")

__all__ = [
    "DEFAULT_SIZE",
    "EVALUATOR_SIZES",
    "NAMES",
    "STAGES",
    "Evaluator",
    "EvaluatorFileError",
    "GraspEvaluator",
    "PatchFeatureEvaluator",
    "StackedSparseAutoencoder",
    "checked_scores",
    "default_weights_path",
    "load",
    "load_default",
    "shipped_path",
]


class Evaluator(abc.ABC):
    """What a search asks of a grasp evaluator (a structural check: no need to subclass).

    ``isinstance(x, Evaluator)`` holds for any object with ``score_rectangles``.
    """

    @abc.abstractmethod
    def score_rectangles(self, observation: dict, rectangles: np.ndarray) -> np.ndarray:
        """Scores of ``(N, 5)`` float32 rectangles ``[cx, cy, angle, width, height]`` in
        ``observation``'s pixels: ``(N,)`` float32, finite, higher = more graspable."""

    @classmethod
    def __subclasshook__(cls, other):
        if cls is Evaluator and any("score_rectangles" in vars(base) for base in other.__mro__):
            return True
        return NotImplemented


def __getattr__(name: str):
    if name in _SAE_NAMES:
        from agents.evaluators import sae

        return getattr(sae, name)
    if name == "EvaluatorFileError":
        from agents.evaluators.weight_files import EvaluatorFileError

        return EvaluatorFileError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


SHIPPED_SAE_SIZES = ("paper", "small")
"""The SAE sizes (:data:`agents.evaluators.sae.EVALUATOR_SIZES`, checked against it in the
tests: this module names them without loading torch)."""
NAMES = (*SHIPPED_SAE_SIZES, "cnn", "dense")
"""The shipped networks :func:`load` names: the SAE sizes, the CNN and the dense network."""
STAGE_NAMES = ("main", "cascade")
"""An SAE size's two networks (:data:`agents.evaluators.sae.STAGES`)."""


def shipped_path(name: str, stage: str = "main") -> Path:
    """The weight file of the shipped network ``name`` (:data:`NAMES`; ``stage`` picks an
    SAE size's network, the others have one).

    Raises:
        ValueError: An unknown name or stage.
    """
    if stage not in STAGE_NAMES:
        raise ValueError(f"stage must be one of {list(STAGE_NAMES)}, got {stage!r}")
    if name == "cnn":
        from agents.evaluators.cnn import default_cnn_path

        return default_cnn_path()
    if name == "dense":
        from agents.evaluators.dense import default_weights_path as dense_path

        return dense_path()
    from agents.evaluators.sae import default_weights_path

    return default_weights_path(stage, name)  # raises on an unknown size


def load(spec: str | os.PathLike = "paper", stage: str = "main"):
    """The network ``spec`` names: ``"paper"`` or ``"small"`` (that SAE size's ``stage``
    network), ``"cnn"`` (the shipped grasp-aligned CNN), ``"dense"`` (the dense agent's
    network, a :class:`~agents.evaluators.dense.DenseGraspModel`) or the path of a weight
    file of any of these kinds (the file's ``format`` says which). All but the dense network
    are :class:`Evaluator` s; the CNN and the dense network have one stage.

    Raises:
        ValueError: ``spec`` is none of these, or an unknown stage.
        EvaluatorFileError: A weight file that is missing or does not load (naming it).
    """
    from agents.evaluators.weight_files import EvaluatorFileError, file_kind

    if stage not in STAGE_NAMES:
        raise ValueError(f"stage must be one of {list(STAGE_NAMES)}, got {stage!r}")
    if isinstance(spec, str) and spec in SHIPPED_SAE_SIZES:
        from agents.evaluators.sae import load_default

        return load_default(stage, spec)
    if isinstance(spec, str) and spec == "cnn":
        from agents.evaluators.cnn import load_default_cnn

        return load_default_cnn()
    if isinstance(spec, str) and spec == "dense":
        from agents.evaluators.dense import load_dense

        return load_dense()
    if not isinstance(spec, str | os.PathLike) or not str(spec):
        raise ValueError(f"evaluator must be one of {list(NAMES)} or a weight file path, "
                         f"got {spec!r}")
    path = Path(spec)
    if not path.exists():
        raise EvaluatorFileError(f"{spec}: neither a shipped evaluator ({', '.join(NAMES)}) "
                                 "nor an existing weight file")
    kind = file_kind(path)
    if kind == "cnn":
        from agents.evaluators.cnn import load_cnn

        return load_cnn(path)
    if kind == "dense":
        from agents.evaluators.dense import DenseGraspModel

        return DenseGraspModel.load(path)
    from agents.evaluators.sae import GraspEvaluator

    return GraspEvaluator.load(path)
