"""A GQ-CNN-like grasp-quality network on grasp-aligned crops, and its weight file.

Dex-Net's GQ-CNN scores a grasp from a depth crop centred on it and turned to its axis,
with the depth taken relative to the gripper; this network does the same on the crops of
:mod:`agents.perception.crops` (height relative to the env's grasp height, the depth's
validity and, when the weight file says so, colour), plus the opening and jaw size in
metres. It is small, so that the pyramid's savings survive on a CPU (about 1.2 M
multiply-adds a candidate with colour)::

    crop (C x 32 x 32) -> conv 5x5/2 16 -> conv 3x3/2 32 -> conv 3x3 32 -> max-pool 2
      -> 512 ++ 2 scalars -> 64 -> 1

(ReLU between layers). The score is the logit (higher = more graspable; its sigmoid is the
predicted lift probability). A rectangle the env could not place (no depth reading under
its central strip) scores :data:`~agents.evaluators.features.NO_DEPTH_SCORE`, the rule
of every shipped evaluator. Trained by
:mod:`agents.learning.cnn_training` (``python -m agents.train --model cnn``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.evaluators.features import NO_DEPTH_SCORE, checked_rectangles, checked_scores
from agents.evaluators.weight_files import (
    CNN_FORMAT,
    EvaluatorFileError,
    check_header,
    read_torch_file,
)
from agents.perception import crops as crop_spec
from agents.perception.crops import SCALARS, grasp_crops
from agents.stages import timed
from grasp_env.paths import asset_path
from grasp_env.util.files import write_atomically
from grasp_env.util.threads import score_rows, single_threaded_torch

FORMAT = CNN_FORMAT
FORMAT_VERSION = 1
_REQUIRED_KEYS = ("format", "format_version", "config", "state_dict", "summary")
SCALAR_SCALE_M = 0.1
"""The scalars (metres) are divided by this before they enter the network."""
ROWS_PER_PASS = 512
"""Candidates per forward pass: bounds the activations (16 x 16 x 16 floats a row)."""
PASS_ROUNDING = (8, 64)
"""A pass holds a multiple of 64 rows, or fewer than 64 padded to a multiple of 8: oneDNN
builds its kernels anew for every batch shape it has not seen (2-4 ms, the cost of ~50
candidates), so a batch is cut into passes of these 15 shapes (:func:`passes`), which
:meth:`CNNEvaluator.warm_up` builds once. A row's logit is the same in a pass of any of
them (a multiple of 4 rows keeps the head's matrix product on its full-block kernel;
checked bit for bit in the tests), so how a batch is cut never moves a score."""


def padded_rows(count: int) -> int:
    """Rows a pass of ``count`` candidates is padded to (:data:`PASS_ROUNDING`)."""
    fine, coarse = PASS_ROUNDING
    step = fine if count <= coarse else coarse
    return -(-count // step) * step


def pass_shapes() -> list[int]:
    """Every padded pass size up to :data:`ROWS_PER_PASS`."""
    return sorted({padded_rows(n) for n in range(1, ROWS_PER_PASS + 1)})


def passes(count: int) -> list[tuple[int, int]]:
    """``(start, rows)`` of the passes over ``count`` candidates: whole multiples of 64 up to
    :data:`ROWS_PER_PASS`, then the remainder (< 64, padded to a multiple of 8), so that no
    pass computes more than 7 padding rows (one padded to 64 could compute 63)."""
    fine, coarse = PASS_ROUNDING
    out, start = [], 0
    while count - start >= coarse:
        rows = min(ROWS_PER_PASS, (count - start) // coarse * coarse)
        out.append((start, rows))
        start += rows
    if start < count:
        out.append((start, count - start))
    return out


PARALLEL_MIN_ROWS = 8
"""Batches of at least twice this many candidates are split over the scoring threads: a
candidate costs the network ~50 us, a hand-off ~0.1 ms, so even a pyramid's lower layers
(a few dozen candidates) are worth splitting (the SAE's 10 us rows split from 128 on)."""
ROW_ALIGNMENT = PASS_ROUNDING[0]
"""The scoring threads' parts are multiples of this (the last gets the rest): the parts
stay balanced (a top layer of 581 rows splits 288 + 293, not 256 + 325) and every pass's
shape is one of :func:`pass_shapes`."""
FILTERS = (16, 32, 32)
HIDDEN = 64


def crop_config(colour: bool) -> dict[str, Any]:
    """What a weight file records of the crops it was trained on (checked on load)."""
    return {"channels": list(crop_spec.channels(colour)), "crop_size": crop_spec.CROP_SIZE,
            "crop_span": crop_spec.CROP_SPAN, "height_scale_m": crop_spec.HEIGHT_SCALE_M,
            "height_clip": crop_spec.HEIGHT_CLIP, "scalars": list(SCALARS),
            "scalar_scale_m": SCALAR_SCALE_M}


class GraspCNN(nn.Module):
    """The network (see the module doc).

    Args:
        colour: Crops with colour (5 channels) or without (height and validity, 2).
        generator: Source of the initial weights; None uses a fixed seed of 0.
    """

    def __init__(self, colour: bool = True, generator: torch.Generator | None = None):
        super().__init__()
        self.colour = bool(colour)
        channels = len(crop_spec.channels(self.colour))
        size = crop_spec.CROP_SIZE
        if size % 8:
            raise ValueError(f"the crop size must be a multiple of 8, got {size}")
        f1, f2, f3 = FILTERS
        self.features = nn.Sequential(
            nn.Conv2d(channels, f1, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(f1, f2, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(f2, f3, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2), nn.Flatten(),
        )
        flat = f3 * (size // 8) ** 2
        self.head = nn.Sequential(nn.Linear(flat + len(SCALARS), HIDDEN), nn.ReLU(),
                                  nn.Linear(HIDDEN, 1))
        generator = generator if generator is not None else torch.Generator().manual_seed(0)
        for module in self.modules():
            if isinstance(module, nn.Conv2d | nn.Linear):
                # He-uniform for the ReLU layers, drawn from the explicit generator.
                fan_in = module.weight[0].numel()
                bound = float(np.sqrt(6.0 / fan_in))
                with torch.no_grad():
                    module.weight.copy_((torch.rand(module.weight.shape, generator=generator)
                                         * 2 - 1) * bound)
                    module.bias.zero_()

    def forward(self, crops: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """Logits ``(N,)`` of crops ``(N, C, S, S)`` and scalars ``(N, 2)`` (metres)."""
        x = self.features(crops)
        x = torch.cat([x, scalars / SCALAR_SCALE_M], dim=1)
        return self.head(x).squeeze(1)

    def logits(self, crops: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """:meth:`forward`'s logits bit for bit, for inference only (in place, no autograd):
        the last ReLU after the max-pool (the two commute exactly: both pick or clip
        values, never round them), which is taken as the maximum of four strided views
        (6x faster than ``max_pool2d`` here, a tenth of the network's time), and the other
        ReLUs in place. Training keeps :meth:`forward`, whose pooling gradient picks one of
        tied values."""
        conv1, _, conv2, _, conv3 = self.features[:5]
        x = torch.relu_(conv1(crops))
        x = torch.relu_(conv2(x))
        x = conv3(x)
        x = torch.maximum(torch.maximum(x[:, :, 0::2, 0::2], x[:, :, 0::2, 1::2]),
                          torch.maximum(x[:, :, 1::2, 0::2], x[:, :, 1::2, 1::2]))
        x = torch.cat([torch.relu_(x).flatten(1), scalars / SCALAR_SCALE_M], dim=1)
        return self.head(x).squeeze(1)


class _CropRows:
    """``score(rows)`` over row indices of one batch of crops, so that
    :func:`grasp_env.util.threads.score_rows` can split a batch over its threads."""

    def __init__(self, model: GraspCNN, crops: np.ndarray, scalars: np.ndarray):
        self.model, self.crops, self.scalars = model, crops, scalars

    def score(self, rows: np.ndarray) -> np.ndarray:
        """Logits of ``rows`` (ascending indices), pass by pass (:func:`passes`)."""
        out = np.empty(len(rows), np.float32)
        with torch.inference_mode():
            for start, count in passes(len(rows)):
                part = rows[start : start + count]
                padded = padded_rows(count)
                if padded == count and part[-1] - part[0] == count - 1:  # a slice: no copy
                    window = slice(int(part[0]), int(part[-1]) + 1)
                    x, s = self.crops[window], self.scalars[window]
                else:
                    x = np.zeros((padded, *self.crops.shape[1:]), np.float32)
                    s = np.zeros((padded, self.scalars.shape[1]), np.float32)
                    x[:count], s[:count] = self.crops[part], self.scalars[part]
                logits = self.model.logits(torch.from_numpy(x), torch.from_numpy(s)).numpy()
                out[start : start + count] = logits[:count]
        return out


class CNNEvaluator:
    """Scores rectangles with a trained :class:`GraspCNN` (an
    :class:`~agents.evaluators.Evaluator`).

    Args:
        model: The trained network.
        summary: JSON-like record of its training (kept in the weight file), including the
            calibrated threshold (``summary["threshold"]["score"]``) when it was calibrated.
        source: The weight file it came from (named in messages).
    """

    def __init__(self, model: GraspCNN, summary: dict[str, Any] | None = None,
                 source: str | os.PathLike | None = None):
        self.model = model.eval()
        self.summary = dict(summary or {})
        self.source = None if source is None else str(source)

    @property
    def colour(self) -> bool:
        return self.model.colour

    @property
    def name(self) -> str:
        return "CNN" + (f" ({self.source})" if self.source else "")

    def __repr__(self) -> str:
        return f"CNNEvaluator({self.name})"

    @property
    def threshold(self) -> float | None:
        """The calibrated "nothing graspable" score, or None if the file has none."""
        value = self.summary.get("threshold", {})
        value = value.get("score") if isinstance(value, dict) else None
        return None if value is None else float(value)

    def crops(self, observation: dict, rectangles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The network's inputs of ``rectangles``: :func:`~agents.perception.crops.
        grasp_crops` of the observation, with this network's channels."""
        if not isinstance(observation, dict) or not {"rgb", "depth", "intrinsics"} <= set(
                observation):
            raise ValueError("observation must be a dict with 'rgb', 'depth' and "
                             f"'intrinsics', got {type(observation).__name__}")
        return grasp_crops(observation["rgb"], observation["depth"], observation["intrinsics"],
                           checked_rectangles(rectangles), colour=self.colour)

    def score_crops(self, crops: np.ndarray, scalars: np.ndarray) -> np.ndarray:
        """Logits ``(N,)`` float32 of crops and scalars (rows split over the scoring
        threads)."""
        rows = _CropRows(self.model, crops, scalars)
        return score_rows(rows, np.arange(len(crops)), min_rows=PARALLEL_MIN_ROWS,
                          alignment=ROW_ALIGNMENT)

    def score_rectangles(self, observation: dict, rectangles) -> np.ndarray:
        """Scores ``(N,)`` float32 of ``(N, 5)`` rectangles in ``observation``'s pixels."""
        crops, scalars, surface = timed("features", self.crops, observation, rectangles)
        scores = np.full(len(crops), NO_DEPTH_SCORE, np.float32)
        placed = np.flatnonzero(np.isfinite(surface))
        if len(placed) == len(crops):
            scores = timed("network", self.score_crops, crops, scalars)
        elif len(placed):
            scores[placed] = timed("network", self.score_crops, crops[placed], scalars[placed])
        return checked_scores(scores, len(crops), self)

    def warm_up(self) -> None:
        """Compile the crop kernels and run the network on every padded batch shape, on one
        torch thread as a search scores (once per process and channel count: oneDNN keeps
        what it built per shape, whatever the weights)."""
        crop_spec.warm_up()
        _warm_shapes(self.model)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the weights, the crop configuration and the summary (``torch.save``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config": {**crop_config(self.colour), "colour": self.colour,
                       "filters": list(FILTERS), "hidden": HIDDEN},
            "state_dict": self.model.state_dict(),
            "summary": self.summary,
        }
        write_atomically(path, lambda file: torch.save(payload, file))
        return path


_WARMED: set = set()


def _warm_shapes(model: GraspCNN) -> None:
    key = model.colour
    if key in _WARMED:
        return
    channels = len(crop_spec.channels(model.colour))
    with single_threaded_torch(), torch.inference_mode():
        for rows in pass_shapes():
            model.logits(torch.zeros(rows, channels, crop_spec.CROP_SIZE,
                                     crop_spec.CROP_SIZE), torch.zeros(rows, len(SCALARS)))
    _WARMED.add(key)


def _read(path: Path) -> Any:
    return read_torch_file(path, "evaluator weight file", EvaluatorFileError)


def is_cnn_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a readable weight file that says it holds this network."""
    try:
        payload = _read(Path(path))
    except EvaluatorFileError:
        return False
    return isinstance(payload, dict) and payload.get("format") == FORMAT


def load_cnn(path: str | os.PathLike, warm: bool = True) -> CNNEvaluator:
    """Load a CNN evaluator written by :meth:`CNNEvaluator.save`.

    Raises:
        EvaluatorFileError: Missing, empty or unreadable file, another format or version,
            missing keys, crops of another configuration than this code cuts, weights that
            do not fit the network, non-finite values or a malformed threshold. The message
            names the file.
    """
    path = Path(path)
    payload = check_header(_read(path), path, FORMAT, FORMAT_VERSION, _REQUIRED_KEYS,
                           EvaluatorFileError)
    config = payload["config"]
    if not isinstance(config, dict) or not isinstance(config.get("colour"), bool):
        raise EvaluatorFileError(f"{path}: malformed config {config!r}")
    colour = config["colour"]
    expected = {**crop_config(colour), "colour": colour, "filters": list(FILTERS),
                "hidden": HIDDEN}
    wrong = {key: (config.get(key), value) for key, value in expected.items()
             if config.get(key) != value}
    if wrong:
        raise EvaluatorFileError(
            f"{path}: made for other crops or another network (recorded, expected): {wrong}")
    model = GraspCNN(colour)
    state = payload["state_dict"]
    try:
        model.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError, AttributeError) as error:
        raise EvaluatorFileError(f"{path}: weights do not fit the network: {error}") from None
    broken = [name for name, value in state.items() if not torch.isfinite(value).all()]
    if broken:
        raise EvaluatorFileError(f"{path}: non-finite (NaN or infinite) values in {broken}")
    summary = payload["summary"]
    if not isinstance(summary, dict):
        raise EvaluatorFileError(f"{path}: summary must be a dict, got {type(summary).__name__}")
    evaluator = CNNEvaluator(model, summary, source=path)
    try:
        threshold = evaluator.threshold
    except (TypeError, ValueError):
        threshold = float("nan")
    if threshold is not None and not np.isfinite(threshold):
        raise EvaluatorFileError(f"{path}: threshold {summary.get('threshold')!r} is not a "
                                 "finite score")
    if warm:
        evaluator.warm_up()
    return evaluator


def default_cnn_path() -> Path:
    """Path of the shipped CNN weights."""
    return asset_path("weights", "evaluator_cnn.pt")


_LOADED: dict = {}


def load_default_cnn() -> CNNEvaluator:
    """The shipped CNN evaluator (loaded once per process while its file stays the same:
    the benchmarks build fresh agents for every scene).

    Raises:
        EvaluatorFileError: The weights are missing (train them with ``python -m agents.train
            --model cnn --data DIR --out <that path>``) or invalid.
    """
    path = default_cnn_path()
    if not path.is_file():
        raise EvaluatorFileError(
            f"{path}: CNN evaluator weight file not found; train it with "
            f"`python -m agents.train --model cnn --data DIR --out {path}`")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _LOADED:
        _LOADED.clear()
        _LOADED[key] = load_cnn(path)
    return _LOADED[key]
