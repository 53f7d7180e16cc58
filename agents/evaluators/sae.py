"""The stacked sparse auto-encoder evaluator (paper Sec. III-B/C, eqs. 3-6) and its weight file.

The network is ``x -> standardise -> h1 = g(W1 z + b1) -> h2 = g(W2 h1 + b2) -> phi``,
with ``g`` the logistic sigmoid and ``phi = w3 . h2 + b3`` a linear output unit whose
sigmoid is ``P(graspable | x)`` (eq. 6). The score of a rectangle is ``phi`` itself,
the pre-sigmoid value. :class:`StackedSparseAutoencoder` is the trainable network
(trained by :mod:`agents.learning.sae_training`); :class:`GraspEvaluator` scores with it
(:class:`~agents.evaluators.Evaluator`): the input standardisation is folded into the
first layer once, so scoring costs three matrix products and two sigmoids per chunk of
feature vectors, under ``torch.inference_mode``.

Each size is a pair of networks (:data:`EVALUATOR_SIZES`), shipped as
``assets/weights/evaluator_{size}_{stage}.pt``:

* ``"paper"`` (the default): Lenz et al.'s two-stage sizes, whose evaluator the paper uses
  (a first network with fewer hidden units, a second with more): main 4,032-200-200-1,
  cascade first stage 4,032-50-50-1.
* ``"small"``: main 4,032-64-32-1, first stage 4,032-16-8-1; about 3x cheaper per
  candidate than ``"paper"``.

The ``"main"`` network is the evaluator every search agent scores with; ``"cascade"`` is
the first stage of the Lenz et al. two-stage cascade, which only prunes candidates cheaply
before the main network re-scores the best. Run ``python -m agents.train --data DIR
--size SIZE --stage STAGE --out FILE`` to make them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.evaluators.features import score_observation_patches
from agents.evaluators.weight_files import (
    SAE_FORMAT,
    EvaluatorFileError,
    check_header,
    read_torch_file,
)
from agents.perception.spec import FEATURE_DIM
from grasp_env.paths import asset_path
from grasp_env.util.files import write_atomically

_STD_FLOOR = 1e-3  # features this flat are treated as constant instead of blown up


def as_tensor(x) -> torch.Tensor:
    """Wrap a numpy array or tensor without copying when possible."""
    return x if isinstance(x, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(x))


def init_linear(layer: nn.Linear, generator: torch.Generator) -> None:
    """PyTorch's default uniform(+-1/sqrt(fan_in)) initialisation, drawn from ``generator``."""
    bound = 1.0 / np.sqrt(layer.in_features)
    with torch.no_grad():
        for param in (layer.weight, layer.bias):
            param.copy_((torch.rand(param.shape, generator=generator) * 2 - 1) * bound)


class StackedSparseAutoencoder(nn.Module):
    """Two sigmoid hidden layers and a linear score unit, with built-in standardisation.

    Args:
        input_dim: Length of one feature vector (4,032 for 7 x 24 x 24 patches).
        hidden: Sizes ``(h1, h2)`` of the two hidden layers (the named sizes:
            :data:`EVALUATOR_SIZES`).
        generator: Source of the initial weights; ``None`` uses a fixed seed of 0.

    The per-feature mean and standard deviation (buffers ``input_mean``, ``input_std``)
    start as 0 and 1; set them from the training set with :meth:`fit_normalisation`.
    """

    def __init__(
        self,
        input_dim: int,
        hidden: Sequence[int],
        generator: torch.Generator | None = None,
    ):
        super().__init__()
        hidden = tuple(int(h) for h in hidden)
        if int(input_dim) <= 0:
            raise ValueError(f"input_dim must be positive, got {input_dim}")
        if len(hidden) != 2 or min(hidden) <= 0:
            raise ValueError(f"hidden must be two positive layer sizes, got {hidden}")
        self.input_dim = int(input_dim)
        self.hidden = hidden
        generator = generator if generator is not None else torch.Generator().manual_seed(0)
        sizes = (self.input_dim, *hidden)
        self.encoders = nn.ModuleList(
            nn.Linear(a, b) for a, b in zip(sizes, sizes[1:], strict=False)
        )
        self.output = nn.Linear(hidden[-1], 1)
        for layer in (*self.encoders, self.output):
            init_linear(layer, generator)
        self.register_buffer("input_mean", torch.zeros(self.input_dim))
        self.register_buffer("input_std", torch.ones(self.input_dim))

    def set_normalisation(self, mean, std) -> None:
        """Set the per-feature standardisation; stds below 1e-3 are raised to 1."""
        mean = torch.as_tensor(mean, dtype=torch.float32)
        std = torch.as_tensor(std, dtype=torch.float32)
        if mean.shape != (self.input_dim,) or std.shape != (self.input_dim,):
            raise ValueError(
                f"normalisation mean/std must have shape ({self.input_dim},), "
                f"got {tuple(mean.shape)} and {tuple(std.shape)}"
            )
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all()):
            raise ValueError("normalisation mean/std must be finite")
        self.input_mean.copy_(mean)
        self.input_std.copy_(torch.where(std < _STD_FLOOR, torch.ones_like(std), std))

    def fit_normalisation(self, features, chunk_size: int = 2048) -> None:
        """Set mean/std from ``features`` (N, input_dim), accumulated in float64 chunks."""
        features = as_tensor(features)
        self._check_features(features)
        total = torch.zeros(self.input_dim, dtype=torch.float64)
        total_sq = torch.zeros(self.input_dim, dtype=torch.float64)
        for start in range(0, features.shape[0], chunk_size):
            chunk = features[start : start + chunk_size].to(torch.float64)
            total += chunk.sum(0)
            total_sq += (chunk * chunk).sum(0)
        n = features.shape[0]
        mean = total / n
        std = (total_sq / n - mean * mean).clamp_min(0).sqrt()
        self.set_normalisation(mean, std)

    def _check_features(self, features: torch.Tensor) -> None:
        if features.ndim != 2 or features.shape[1] != self.input_dim:
            raise ValueError(
                f"features must have shape (N, {self.input_dim}), got {tuple(features.shape)}"
            )
        if features.shape[0] == 0:
            raise ValueError("features must hold at least one row")

    def standardise(self, x: torch.Tensor) -> torch.Tensor:
        """Standardised float32 inputs ``(x - mean) / std``."""
        return (x.to(torch.float32) - self.input_mean) / self.input_std

    def encode(self, x: torch.Tensor, depth: int | None = None) -> torch.Tensor:
        """Hidden codes of raw inputs ``x`` after the first ``depth`` layers (default all)."""
        a = self.standardise(x)
        for layer in self.encoders[:depth]:
            a = torch.sigmoid(layer(a))
        return a

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Score ``phi`` (pre-sigmoid output), shape ``(N,)``, of raw inputs ``x``."""
        return self.output(self.encode(x)).squeeze(-1)



FORMAT = SAE_FORMAT
FORMAT_VERSION = 1
STAGES = ("main", "cascade")
"""The two networks of a size: the main evaluator and the cascade's first stage."""
EVALUATOR_SIZES: dict[str, dict[str, tuple[int, int]]] = {
    "paper": {"main": (200, 200), "cascade": (50, 50)},
    "small": {"main": (64, 32), "cascade": (16, 8)},
}
"""Hidden layer sizes ``(h1, h2)`` of each named size and stage (the one home of them)."""
DEFAULT_SIZE = "paper"
_REQUIRED_KEYS = ("format", "format_version", "config", "state_dict", "normalisation", "summary")

__all__ = ["DEFAULT_SIZE", "EVALUATOR_SIZES", "STAGES", "EvaluatorFileError", "GraspEvaluator",
           "StackedSparseAutoencoder", "check_size", "default_weights_path", "load_default"]


class GraspEvaluator:
    """Scores grasp-rectangle feature vectors with a trained :class:`StackedSparseAutoencoder`.

    Args:
        model: The trained network (its normalisation buffers set).
        summary: JSON-like record of how it was trained (kept in the weight file).
        chunk_size: Rows scored per matrix product; bounds memory to about
            ``chunk_size * input_dim * 4`` bytes beyond the input.
        source: The weight file it was loaded from (named in error messages).

    An :class:`~agents.evaluators.Evaluator` (:meth:`score_rectangles`: the patch features
    of the rectangles, scored by :meth:`score`, the network on ``(N, input_dim)`` features).
    """

    def __init__(
        self,
        model: StackedSparseAutoencoder,
        summary: dict[str, Any] | None = None,
        chunk_size: int = 4096,
        source: str | os.PathLike | None = None,
    ):
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        self.model = model.eval()
        self.summary = dict(summary or {})
        self.chunk_size = int(chunk_size)
        self.source = None if source is None else str(source)
        self._folded = self._fold_layers()

    @property
    def name(self) -> str:
        """``SAE h1-h2`` and the file it came from, for messages and reports."""
        h1, h2 = self.hidden
        return f"SAE {h1}-{h2}" + (f" ({self.source})" if self.source else "")

    def __repr__(self) -> str:
        return f"GraspEvaluator({self.name})"

    @property
    def threshold(self) -> float | None:
        """The calibrated "nothing graspable" score (the weight file's metadata), or None
        for a file trained before calibration."""
        value = self.summary.get("threshold", {})
        value = value.get("score") if isinstance(value, dict) else None
        return None if value is None else float(value)

    @property
    def input_dim(self) -> int:
        """Length of one feature vector."""
        return self.model.input_dim

    @property
    def hidden(self) -> tuple[int, int]:
        """Sizes of the two hidden layers."""
        return self.model.hidden

    def _fold_layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(W^T, b) per layer, with ``(x - mean) / std`` folded into layer 1 (in float64)."""
        model = self.model
        with torch.no_grad():
            first = model.encoders[0]
            scale = 1.0 / model.input_std.double()
            w1 = first.weight.double() * scale
            b1 = first.bias.double() - w1 @ model.input_mean.double()
            layers = [
                (w1, b1),
                *(
                    (m.weight.double(), m.bias.double())
                    for m in (*model.encoders[1:], model.output)
                ),
            ]
            return [(w.T.float().contiguous(), b.float().contiguous()) for w, b in layers]

    def score(self, features: np.ndarray) -> np.ndarray:
        """Scores ``phi`` (pre-sigmoid output; higher is more graspable), shape ``(N,)`` float32.

        Args:
            features: ``(N, input_dim)`` array, float16/32/64; ``N`` may be 0.

        Raises:
            ValueError: Wrong shape or a non-float dtype.
        """
        features = np.asarray(features)
        if features.ndim != 2 or features.shape[1] != self.input_dim:
            raise ValueError(
                f"features must have shape (N, {self.input_dim}), got {features.shape}"
            )
        if features.dtype.kind != "f":
            raise ValueError(f"features must be floating point, got dtype {features.dtype}")
        out = np.empty(features.shape[0], dtype=np.float32)
        (w1, b1), (w2, b2), (w3, b3) = self._folded
        with torch.inference_mode():
            for start in range(0, features.shape[0], self.chunk_size):
                x = torch.from_numpy(
                    np.ascontiguousarray(features[start : start + self.chunk_size])
                )
                h = torch.sigmoid(torch.addmm(b1, x.to(torch.float32), w1))
                h = torch.sigmoid(torch.addmm(b2, h, w2))
                out[start : start + x.shape[0]] = torch.addmm(b3, h, w3).squeeze(1).numpy()
        return out

    def score_rectangles(self, observation: dict, rectangles) -> np.ndarray:
        """Scores ``phi`` of ``(N, 5)`` rectangles in ``observation``'s pixels, shape
        ``(N,)`` float32: their patch features (:func:`~agents.evaluators.features.
        score_observation_patches`: the search's window's channel map when the observation
        carries one, else the whole frame's), scored by :meth:`score`."""
        return score_observation_patches(self, observation, rectangles)

    def probability(self, features: np.ndarray) -> np.ndarray:
        """``P(graspable)`` = sigmoid(phi), shape ``(N,)`` float32."""
        phi = self.score(features)
        return (1.0 / (1.0 + np.exp(-phi.astype(np.float64)))).astype(np.float32)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the weights, normalisation, config and training summary with ``torch.save``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {k: v for k, v in self.model.state_dict().items() if not k.startswith("input_")}
        payload = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config": {"input_dim": self.input_dim, "hidden": list(self.hidden)},
            "state_dict": state,
            "normalisation": {
                "mean": self.model.input_mean.clone(),
                "std": self.model.input_std.clone(),
            },
            "summary": self.summary,
        }
        # Never leave a half-written weight file behind.
        write_atomically(path, lambda file: torch.save(payload, file))
        return path

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        input_dim: int | None = FEATURE_DIM,
        chunk_size: int = 4096,
        hidden: Sequence[int] | None = None,
    ) -> GraspEvaluator:
        """Load an evaluator written by :meth:`save`.

        Args:
            path: The ``.pt`` file.
            input_dim: Feature length the caller will pass; ``None`` accepts any.
            chunk_size: See :class:`GraspEvaluator`.
            hidden: Hidden layer sizes the file must record (e.g. a named size's);
                ``None`` accepts any.

        Raises:
            EvaluatorFileError: Missing or unreadable file, another format or version,
                missing keys, a different input dimension or layer sizes, weights that do not
                fit the recorded configuration, or non-finite values. The message names the
                file.
        """
        path = Path(path)
        payload = check_header(read_torch_file(path, "evaluator weight file",
                                               EvaluatorFileError),
                               path, FORMAT, FORMAT_VERSION, _REQUIRED_KEYS, EvaluatorFileError)
        try:
            file_dim = int(payload["config"]["input_dim"])
            hidden_sizes = tuple(int(h) for h in payload["config"]["hidden"])
            mean, std = payload["normalisation"]["mean"], payload["normalisation"]["std"]
        except (KeyError, TypeError, ValueError) as error:
            raise EvaluatorFileError(f"{path}: malformed config/normalisation ({error})") from None
        if input_dim is not None and file_dim != input_dim:
            raise EvaluatorFileError(f"{path}: input_dim {file_dim}, expected {input_dim}")
        if hidden is not None and hidden_sizes != tuple(hidden):
            raise EvaluatorFileError(
                f"{path}: hidden layers {list(hidden_sizes)}, expected {list(hidden)}"
            )
        try:
            model = StackedSparseAutoencoder(file_dim, hidden_sizes)
            model.load_state_dict(payload["state_dict"], strict=False)
            expected = {k for k in model.state_dict() if not k.startswith("input_")}
            if set(payload["state_dict"]) != expected:
                raise ValueError(
                    f"state_dict keys {sorted(payload['state_dict'])}, expected {sorted(expected)}"
                )
            model.set_normalisation(mean, std)
        except (RuntimeError, ValueError, TypeError) as error:
            raise EvaluatorFileError(
                f"{path}: weights do not fit input_dim={file_dim}, hidden={hidden_sizes}: {error}"
            ) from None
        broken = [name for name, value in payload["state_dict"].items()
                  if not torch.isfinite(value).all()]
        if broken:
            raise EvaluatorFileError(f"{path}: non-finite (NaN or infinite) values in {broken}")
        return cls(model, summary=payload["summary"], chunk_size=chunk_size, source=path)


def check_size(size: str, stage: str = "main") -> tuple[int, int]:
    """Hidden layer sizes of a named ``size`` and ``stage``; ValueError naming the choices."""
    if size not in EVALUATOR_SIZES:
        raise ValueError(f"evaluator size must be one of {list(EVALUATOR_SIZES)}, got {size!r}")
    if stage not in STAGES:
        raise ValueError(f"stage must be one of {list(STAGES)}, got {stage!r}")
    return EVALUATOR_SIZES[size][stage]


def default_weights_path(stage: str = "main", size: str = DEFAULT_SIZE) -> Path:
    """Path of the shipped weights of ``size`` ("paper" or "small") and ``stage``
    ("main" or "cascade")."""
    check_size(size, stage)
    return asset_path("weights", f"evaluator_{size}_{stage}.pt")


def load_default(stage: str = "main", size: str = DEFAULT_SIZE) -> GraspEvaluator:
    """Load the shipped evaluator of ``size`` and ``stage``.

    Raises:
        EvaluatorFileError: The weights are missing (train them with ``python -m
            agents.train --size SIZE --stage STAGE --out <that path>``), invalid, or of
            other layer sizes than ``size`` names.
    """
    path = default_weights_path(stage, size)
    if not path.is_file():
        raise EvaluatorFileError(
            f"{path}: evaluator weight file not found; train it with "
            f"`python -m agents.train --data DIR --size {size} --stage {stage} --out {path}`"
        )
    return GraspEvaluator.load(path, hidden=EVALUATOR_SIZES[size][stage])
