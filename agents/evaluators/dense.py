"""The dense grasp network, its input view and its weight file.

One pass of a small fully convolutional network over the search area's image gives, for
every output pixel and each of :data:`ANGLE_BINS` closing angles, a grasp quality (a logit;
its sigmoid is the probability that a grasp centred there, closing at that angle, lifts) and
the opening (in input pixels over :data:`WIDTH_SCALE`). That is GG-CNN's representation
(Morrison et al. 2018: per-pixel quality, angle and opening) with the quality split by angle,
as the fully convolutional GQ-CNN (Satish et al. 2019) does: the simulator's trials at one
pixel differ by angle and opening, and a quality of the pixel alone cannot tell them apart
(the labels of the trials within 3-6 px of a trial, any angle, rank it with ROC AUC 0.70-0.74
on our data; those within 15-20 degrees too, 0.78-0.89). The closing angle of a peak is its
best bin's, refined between the neighbouring bins. The agent that decodes the maps into one
rectangle is :mod:`agents.search.dense`; the training is :mod:`agents.learning.dense_training`.

The input (:func:`network_input`) is a square view of the image around the search area's
centre, resampled so that one input pixel spans :data:`INPUT_METRES` of the table whatever
the camera's focal length and distance (a fully convolutional network learns sizes in its
own pixels). Its channels: the height of every pixel above the table plane (metres over
:data:`HEIGHT_SCALE`, 0 without a reading), whether it has a reading, and optionally the
colour. The view is :data:`INPUT_SIZE` pixels a side, more (in steps of
:data:`SIZE_STEP`) when the search area does not fit.

Weight file (``torch.save`` of a dict, validated by :meth:`DenseGraspModel.load`):
``format``, ``format_version``, ``config`` (``colour``, ``channels``, ``angle_bins``),
``state_dict``,
``threshold`` (the calibrated quality below which there is nothing graspable, a probability,
or None) and ``summary`` (how it was trained). Shipped as ``assets/weights/dense.pt``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from agents.evaluators.weight_files import (
    DENSE_FORMAT,
    EvaluatorFileError,
    check_header,
    read_torch_file,
)
from grasp_env.paths import asset_path
from grasp_env.util.files import write_atomically

FORMAT = DENSE_FORMAT
FORMAT_VERSION = 1
INPUT_SIZE = 160
"""Side of the network's input (pixels) when the search area fits in it."""
SIZE_STEP = 16
"""A larger input grows in steps of this (the network's strides divide it)."""
INPUT_METRES = 0.003
"""Table metres one input pixel spans: 2 image pixels of a Kinect 0.8 m above the table."""
HEIGHT_SCALE = 0.1
"""Heights (metres above the table) are divided by this; clipped to [-0.05, 0.3] m first."""
HEIGHT_RANGE = (-0.05, 0.3)
WIDTH_SCALE = 32.0
"""The opening map is the opening in input pixels over this."""
OUTPUT_STRIDE = 2
"""Input pixels per output pixel."""
DEFAULT_CHANNELS = (16, 32, 48)
ANGLE_BINS = 12
"""Closing-angle bins of the quality and opening maps (15 degrees each, the grid agents'
angle step); bin ``k`` is centred on :func:`bin_angles`'s ``k``-th angle."""
_REQUIRED_KEYS = ("format", "format_version", "config", "state_dict", "threshold", "summary")


class DenseFileError(EvaluatorFileError):
    """A dense-network weight file is missing, unreadable or not what it should be."""


def bin_angles(bins: int = ANGLE_BINS) -> np.ndarray:
    """The closing angle (radians, in ``[-pi/2, pi/2)``) at the centre of each angle bin."""
    return -np.pi / 2 + (np.arange(bins) + 0.5) * np.pi / bins


def input_channels(colour: bool) -> int:
    """Channels of the network input: height, reading mask (and R, G, B)."""
    return 5 if colour else 2


class DenseGraspNet(nn.Module):
    """Fully convolutional grasp network: ``(N, C, S, S)`` in, ``(N, 2 B, S/2, S/2)`` out.

    Two strided convolutions down to a quarter of the input, three dilated ones there
    (dilation 1, 2, 4: a receptive field of about 60 input pixels, 18 cm of table), then
    up (nearest) to half the input, joined with the first layer's features, and 1x1 heads:
    per angle bin, the quality logit (channels ``0..B-1``) and the opening over
    :data:`WIDTH_SCALE` (``B..2B-1``).

    Args:
        colour: Whether the input has the three colour channels.
        channels: Feature channels ``(first, second, deep)``.
        angle_bins: ``B``, the closing-angle bins.
        generator: Source of the initial weights (None: a fixed seed of 0).
    """

    def __init__(self, colour: bool = False, channels: Sequence[int] = DEFAULT_CHANNELS,
                 angle_bins: int = ANGLE_BINS, generator: torch.Generator | None = None):
        super().__init__()
        channels = tuple(int(c) for c in channels)
        if len(channels) != 3 or min(channels) < 1:
            raise ValueError(f"channels must be three positive counts, got {channels}")
        if isinstance(angle_bins, bool) or int(angle_bins) != angle_bins or angle_bins < 2:
            raise ValueError(f"angle_bins must be an integer >= 2, got {angle_bins!r}")
        self.colour = bool(colour)
        self.channels = channels
        self.angle_bins = int(angle_bins)
        first, second, deep = channels
        relu = nn.ReLU(inplace=True)
        self.down = nn.Sequential(nn.Conv2d(input_channels(colour), first, 5, 2, 2), relu)
        self.deep = nn.Sequential(
            nn.Conv2d(first, second, 3, 2, 1), relu,
            nn.Conv2d(second, deep, 3, 1, 1), relu,
            nn.Conv2d(deep, deep, 3, 1, 2, dilation=2), relu,
            nn.Conv2d(deep, deep, 3, 1, 4, dilation=4), relu,
        )
        self.up = nn.Upsample(scale_factor=2, mode="nearest")  # bilinear: 4x dearer
        self.join = nn.Sequential(nn.Conv2d(first + deep, first, 1), relu,
                                  nn.Conv2d(first, first, 3, 1, 1), relu)
        self.heads = nn.Conv2d(first, 2 * self.angle_bins, 1)
        generator = generator if generator is not None else torch.Generator().manual_seed(0)
        with torch.no_grad():
            for module in self.modules():
                if isinstance(module, nn.Conv2d):
                    fan_in = module.in_channels * module.kernel_size[0] * module.kernel_size[1]
                    bound = np.sqrt(6.0 / fan_in)  # He-uniform for ReLU layers
                    module.weight.copy_((torch.rand(module.weight.shape, generator=generator)
                                         * 2 - 1) * bound)
                    module.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        low = self.down(x)
        joined = torch.cat([low, self.up(self.deep(low))], dim=1)
        return self.heads(self.join(joined))


@dataclass(frozen=True)
class InputView:
    """Where the network's input lies in the image: ``input = (image - centre) * scale +
    size / 2`` (pixels; no rotation).

    Attributes:
        centre: ``(x, y)`` image pixel at the input's centre.
        scale: Input pixels per image pixel.
        size: Side of the (square) input in pixels.
    """

    centre: tuple[float, float]
    scale: float
    size: int

    def matrix(self) -> np.ndarray:
        """``(2, 3)`` affine map from image to input pixels (``cv2.warpAffine``'s)."""
        half = self.size / 2
        return np.array([[self.scale, 0.0, half - self.scale * self.centre[0]],
                         [0.0, self.scale, half - self.scale * self.centre[1]]])

    def output_to_image(self, rows, cols) -> np.ndarray:
        """Image pixels ``(N, 2)`` (x, y) of the centres of output pixels ``(rows, cols)``."""
        x = (np.asarray(cols, np.float64) + 0.5) * OUTPUT_STRIDE
        y = (np.asarray(rows, np.float64) + 0.5) * OUTPUT_STRIDE
        half = self.size / 2
        return np.stack([(x - half) / self.scale + self.centre[0],
                         (y - half) / self.scale + self.centre[1]], axis=-1)


def view_of(bounds, intrinsics, table_distance: float, min_size: int = INPUT_SIZE
            ) -> InputView:
    """The input view around the inclusive pixel box ``bounds`` (x0, y0, x1, y1): centred on
    it, :data:`INPUT_METRES` a pixel at ``table_distance`` metres (the table plane's ``d``),
    at least ``min_size`` and big enough to hold the box."""
    if not np.isfinite(table_distance) or table_distance <= 0:
        raise ValueError(f"table distance must be positive metres, got {table_distance!r}")
    x0, y0, x1, y1 = bounds
    focal = float(np.sqrt(intrinsics[0, 0] * intrinsics[1, 1]))
    scale = table_distance / (INPUT_METRES * focal)  # input pixels per image pixel
    extent = max(x1 - x0 + 1, y1 - y0 + 1) * scale
    size = max(int(min_size), int(np.ceil(extent / SIZE_STEP)) * SIZE_STEP)
    return InputView(((x0 + x1) / 2, (y0 + y1) / 2), float(scale), size)


def height_map(depth, intrinsics, plane, box) -> tuple[np.ndarray, np.ndarray]:
    """Heights above ``plane`` (metres, 0 without a reading) and the reading mask (float32)
    of the pixels of the inclusive ``box`` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    z = depth[y0 : y1 + 1, x0 : x1 + 1]
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    along_u = (plane[0] * (np.arange(x0, x1 + 1) - cx) / fx).astype(np.float32)
    along_v = (plane[1] * (np.arange(y0, y1 + 1) - cy) / fy + plane[2]).astype(np.float32)
    valid = np.isfinite(z) & (z > 0)
    with np.errstate(invalid="ignore"):
        heights = (along_u[None, :] + along_v[:, None]) * z + np.float32(plane[3])
    heights = np.where(valid, np.clip(heights, *HEIGHT_RANGE), 0.0).astype(np.float32)
    return heights, valid.astype(np.float32)


def network_input(rgb, depth, intrinsics, plane, view: InputView, colour: bool,
                  matrix: np.ndarray | None = None) -> np.ndarray:
    """The ``(C, S, S)`` float32 input of ``view`` (``matrix``: another image-to-input affine
    map of the same output size, as training's augmentation uses)."""
    matrix = view.matrix() if matrix is None else np.asarray(matrix, np.float64)
    rows, cols = depth.shape
    # Only the image pixels the view reads are converted (one pixel beyond for bilinear).
    corners = cv2.invertAffineTransform(matrix) @ np.array(
        [[0, 0, 1], [view.size, 0, 1], [0, view.size, 1], [view.size, view.size, 1]],
        np.float64).T
    x0 = int(np.clip(np.floor(corners[0].min()) - 1, 0, cols - 1))
    x1 = int(np.clip(np.ceil(corners[0].max()) + 1, 0, cols - 1))
    y0 = int(np.clip(np.floor(corners[1].min()) - 1, 0, rows - 1))
    y1 = int(np.clip(np.ceil(corners[1].max()) + 1, 0, rows - 1))
    heights, valid = height_map(depth, intrinsics, plane, (x0, y0, x1, y1))
    layers = [heights / np.float32(HEIGHT_SCALE), valid]
    if colour:
        layers += list(np.moveaxis(rgb[y0 : y1 + 1, x0 : x1 + 1].astype(np.float32)
                                   * np.float32(2 / 255) - 1, 2, 0))
    source = np.ascontiguousarray(np.stack(layers, axis=2))
    shifted = matrix.copy()
    shifted[:, 2] += matrix[:, :2] @ np.array([x0, y0], np.float64)
    out = cv2.warpAffine(source, shifted, (view.size, view.size), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return np.ascontiguousarray(np.moveaxis(out.reshape(view.size, view.size, -1), 2, 0))


class DenseGraspModel:
    """A trained :class:`DenseGraspNet` with its calibrated threshold and training summary.

    Args:
        net: The network (put in eval mode).
        threshold: Quality (a probability) below which a frame holds nothing graspable, as
            calibrated on validation trials; None if never calibrated.
        summary: JSON-like record of the training (kept in the weight file).
    """

    def __init__(self, net: DenseGraspNet, threshold: float | None = None,
                 summary: dict[str, Any] | None = None):
        if threshold is not None and not (np.isfinite(threshold) and 0 <= threshold <= 1):
            raise ValueError(f"threshold must be a probability in [0, 1] or None, got "
                             f"{threshold!r}")
        self.net = net.eval()
        self.threshold = None if threshold is None else float(threshold)
        self.summary = dict(summary or {})

    @property
    def colour(self) -> bool:
        """Whether the network reads colour."""
        return self.net.colour

    def maps(self, network_input: np.ndarray) -> np.ndarray:
        """``(2 B, S/2, S/2)`` float32 maps of one ``(C, S, S)`` input: per angle bin the
        quality (a probability), then per bin the opening in input pixels."""
        x = torch.from_numpy(np.ascontiguousarray(network_input, np.float32))[None]
        bins = self.net.angle_bins
        with torch.inference_mode():
            out = self.net(x)[0]
            out[:bins] = torch.sigmoid(out[:bins])
            out[bins:] = out[bins:] * WIDTH_SCALE
        return out.numpy()

    def save(self, path: str | os.PathLike) -> Path:
        """Write the weight file (atomically)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config": {"colour": self.net.colour, "channels": list(self.net.channels),
                       "angle_bins": self.net.angle_bins},
            "state_dict": self.net.state_dict(),
            "threshold": self.threshold,
            "summary": self.summary,
        }
        write_atomically(path, lambda file: torch.save(payload, file))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> DenseGraspModel:
        """Load a weight file written by :meth:`save`.

        Raises:
            DenseFileError: The file is missing, empty, not a torch file, of another format
                or version, lacks keys, has weights that do not fit its config (wrong
                shapes), non-finite weights or a threshold that is not a probability. The
                message names the file.
        """
        path = Path(path)
        payload = check_header(read_torch_file(path, "dense-network weight file",
                                               DenseFileError),
                               path, FORMAT, FORMAT_VERSION, _REQUIRED_KEYS, DenseFileError)
        config = payload["config"]
        try:
            net = DenseGraspNet(bool(config["colour"]), tuple(config["channels"]),
                                int(config["angle_bins"]))
        except (KeyError, TypeError, ValueError) as error:
            raise DenseFileError(f"{path}: malformed config {config!r} ({error})") from None
        state = payload["state_dict"]
        try:
            net.load_state_dict(state, strict=True)
        except (RuntimeError, TypeError, AttributeError) as error:
            raise DenseFileError(f"{path}: weights do not fit config {config}: {error}") from None
        broken = [name for name, value in state.items() if not torch.isfinite(value).all()]
        if broken:
            raise DenseFileError(f"{path}: non-finite (NaN or infinite) values in {broken}")
        try:
            return cls(net, payload["threshold"], payload["summary"])
        except (ValueError, TypeError) as error:
            raise DenseFileError(f"{path}: {error}") from None


def default_weights_path() -> Path:
    """Path of the shipped dense network."""
    return asset_path("weights", "dense.pt")


def load_dense(choice: str | os.PathLike | DenseGraspModel | None = None) -> DenseGraspModel:
    """The model ``choice`` names: None or ``"default"`` (the shipped weights), a weight
    file, or a model (returned as it is).

    Raises:
        DenseFileError: The file (the shipped one: with the command that trains it) is
            missing or invalid.
    """
    if isinstance(choice, DenseGraspModel):
        return choice
    if choice is None or choice == "default":
        path = default_weights_path()
        if not path.is_file():
            raise DenseFileError(f"{path}: dense-network weight file not found; train it with "
                                 f"`python -m agents.train --model dense --data DIR --out {path}`")
        return DenseGraspModel.load(path)
    if not isinstance(choice, str | os.PathLike):
        raise ValueError(f"dense weights must be None, 'default', a weight file or a "
                         f"DenseGraspModel, got {choice!r}")
    return DenseGraspModel.load(choice)
