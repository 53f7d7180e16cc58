"""Inference wrapper around the trained stacked sparse auto-encoder, and its weight files.

:class:`GraspEvaluator` scores feature vectors (N, 4032) in chunks under
``torch.inference_mode``; the input standardisation is folded into the first layer once,
so scoring costs three matrix products and two sigmoids per chunk.

Two model sizes are shipped (``assets/weights/evaluator_{stage}.pt``):

* ``"main"``: the evaluator every search agent uses, sized so that batched scoring runs
  at >= 100,000 candidates/s on two CPU cores (``python -m agents.evaluators.sae --benchmark``).
* ``"cascade"``: the much smaller first-stage model of the Lenz et al. two-stage cascade,
  which only has to prune candidates cheaply before the main model re-scores the best.

Run ``python -m agents.learning.train --data DIR --out FILE --stage main|cascade`` to make them.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.learning.sae_training import StackedSparseAutoencoder

FORMAT = "pyramid-grasp/sae-evaluator"
FORMAT_VERSION = 1
FEATURE_DIM = 4032  # 7 channels x 24 x 24, as agents/features.py makes them
STAGE_HIDDEN: dict[str, tuple[int, int]] = {"main": (64, 32), "cascade": (16, 8)}
_REQUIRED_KEYS = ("format", "format_version", "config", "state_dict", "normalisation", "summary")


class EvaluatorFileError(ValueError):
    """An evaluator weight file is missing, unreadable, or does not match what is expected."""


class GraspEvaluator:
    """Scores grasp-rectangle feature vectors with a trained :class:`StackedSparseAutoencoder`.

    Args:
        model: The trained network (its normalisation buffers set).
        summary: JSON-like record of how it was trained (kept in the weight file).
        chunk_size: Rows scored per matrix product; bounds memory to about
            ``chunk_size * input_dim * 4`` bytes beyond the input.
    """

    def __init__(
        self,
        model: StackedSparseAutoencoder,
        summary: dict[str, Any] | None = None,
        chunk_size: int = 4096,
    ):
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        self.model = model.eval()
        self.summary = dict(summary or {})
        self.chunk_size = int(chunk_size)
        self._folded = self._fold_layers()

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

    def refresh(self) -> None:
        """Recompute the folded weights after ``self.model`` was changed in place."""
        self._folded = self._fold_layers()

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
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save(payload, tmp)
        os.replace(tmp, path)  # never leave a half-written weight file behind
        return path

    @classmethod
    def load(
        cls, path: str | os.PathLike, input_dim: int | None = FEATURE_DIM, chunk_size: int = 4096
    ) -> GraspEvaluator:
        """Load an evaluator written by :meth:`save`.

        Args:
            path: The ``.pt`` file.
            input_dim: Feature length the caller will pass; ``None`` accepts any.
            chunk_size: See :class:`GraspEvaluator`.

        Raises:
            EvaluatorFileError: Missing or unreadable file, another format or version,
                missing keys, a different input dimension, or weights that do not fit the
                recorded configuration. The message names the file.
        """
        path = Path(path)
        if not path.is_file():
            raise EvaluatorFileError(f"{path}: evaluator weight file not found")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as error:  # torch raises many types for corrupt/truncated files
            raise EvaluatorFileError(
                f"{path}: not a readable torch file (corrupt or truncated?): {error}"
            ) from None
        if not isinstance(payload, dict):
            raise EvaluatorFileError(f"{path}: expected a dict, got {type(payload).__name__}")
        missing = [key for key in _REQUIRED_KEYS if key not in payload]
        if missing:
            raise EvaluatorFileError(f"{path}: missing keys {missing}")
        if payload["format"] != FORMAT or payload["format_version"] != FORMAT_VERSION:
            raise EvaluatorFileError(
                f"{path}: format {payload['format']!r} version {payload['format_version']!r}, "
                f"expected {FORMAT!r} version {FORMAT_VERSION}"
            )
        try:
            file_dim = int(payload["config"]["input_dim"])
            hidden = tuple(int(h) for h in payload["config"]["hidden"])
            mean, std = payload["normalisation"]["mean"], payload["normalisation"]["std"]
        except (KeyError, TypeError, ValueError) as error:
            raise EvaluatorFileError(f"{path}: malformed config/normalisation ({error})") from None
        if input_dim is not None and file_dim != input_dim:
            raise EvaluatorFileError(f"{path}: input_dim {file_dim}, expected {input_dim}")
        try:
            model = StackedSparseAutoencoder(file_dim, hidden)
            model.load_state_dict(payload["state_dict"], strict=False)
            expected = {k for k in model.state_dict() if not k.startswith("input_")}
            if set(payload["state_dict"]) != expected:
                raise ValueError(
                    f"state_dict keys {sorted(payload['state_dict'])}, expected {sorted(expected)}"
                )
            model.set_normalisation(mean, std)
        except (RuntimeError, ValueError, TypeError) as error:
            raise EvaluatorFileError(
                f"{path}: weights do not fit input_dim={file_dim}, hidden={hidden}: {error}"
            ) from None
        return cls(model, summary=payload["summary"], chunk_size=chunk_size)


def default_weights_path(stage: str = "main") -> Path:
    """Path of the shipped weights of ``stage`` ("main" or "cascade")."""
    if stage not in STAGE_HIDDEN:
        raise ValueError(f"stage must be one of {sorted(STAGE_HIDDEN)}, got {stage!r}")
    # Imported here: grasp_env's package init pulls in MuJoCo, which scoring never needs.
    from grasp_env.paths import asset_path

    return asset_path("weights", f"evaluator_{stage}.pt")


def load_default(stage: str = "main") -> GraspEvaluator:
    """Load the shipped evaluator of ``stage``.

    Raises:
        EvaluatorFileError: The weights are missing (train them with ``python -m
            agents.learning.train --stage STAGE --out <that path>``) or invalid.
    """
    path = default_weights_path(stage)
    if not path.is_file():
        raise EvaluatorFileError(
            f"{path}: evaluator weight file not found; train it with "
            f"`python -m agents.learning.train --data DIR --stage {stage} --out {path}`"
        )
    return GraspEvaluator.load(path)


def measure_throughput(
    evaluator: GraspEvaluator, n_candidates: int = 32768, repeats: int = 5, seed: int = 0
) -> float:
    """Best-of-``repeats`` scoring rate (candidates/s) on random float32 features."""
    features = np.random.default_rng(seed).normal(size=(n_candidates, evaluator.input_dim))
    features = features.astype(np.float32)
    evaluator.score(features[: evaluator.chunk_size])  # warm-up: allocator, thread pool
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        evaluator.score(features)
        best = min(best, time.perf_counter() - start)
    return n_candidates / best


def _benchmark(threads: int, n_candidates: int) -> None:
    torch.set_num_threads(threads)
    print(f"scoring throughput, torch threads={threads}, {n_candidates} candidates:")
    for stage, hidden in STAGE_HIDDEN.items():
        evaluator = GraspEvaluator(StackedSparseAutoencoder(FEATURE_DIM, hidden))
        rate = measure_throughput(evaluator, n_candidates)
        print(f"  {stage:8s} hidden={hidden}: {rate:,.0f} candidates/s")


def main(argv: list[str] | None = None) -> None:
    """``python -m agents.evaluators.sae --benchmark``: print scoring throughput of both sizes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", action="store_true", help="measure scoring throughput")
    parser.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    parser.add_argument("--candidates", type=int, default=32768, help="batch size to score")
    args = parser.parse_args(argv)
    if not args.benchmark:
        parser.print_help()
        return
    _benchmark(args.threads, args.candidates)


if __name__ == "__main__":
    main()
