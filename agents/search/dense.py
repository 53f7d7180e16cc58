"""The dense one-pass agent: one network pass over the search area, its best clear peak.

``agents.make("dense")``: the network of :mod:`agents.evaluators.dense` maps the search
area's image to per-pixel grasp quality and opening for each closing-angle bin (GG-CNN's
representation, its quality split by angle). Each bin's quality map is smoothed with a
Gaussian (GG-CNN's filter: single-pixel spikes are rarely the best grasps), the local peaks
of the best bin's quality inside the search area are ranked, each peak's angle is read from
its bins and its opening from the maps, and the jaw size (the rectangle's height) is the
gripper's pad length seen at the table. The best peak whose rectangle passes
the finger-clearance check (:class:`~agents.search.clearance.FingerClearance`, the grid
agents' own; each peak at its predicted opening, then wider: :data:`OPENING_STEPS`, never
wider than the agent's hand opens, :meth:`DenseAgent.set_hand`) becomes the grasp.
``evaluations`` counts the output pixels the network scored.

With a ``threshold`` the search answers ``found=False`` when that peak's quality (a
probability) is below it: ``"calibrated"`` takes the weight file's, calibrated on
validation trials (:mod:`agents.learning.dense_training`).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from agents.search.area import AreaConfig, find_search_area
from agents.search.base import LayerTrace, SearchAgent, SearchResult, validate_observation
from agents.search.clearance import FingerClearance
from agents.search.grid_agent import _warm_clearance, as_area, resolve_area
from grasp_env.geometry.rectangles import rectangle_corners, wrap_angle
from grasp_env.util.threads import single_threaded_torch

DEFAULT_PEAKS = 32
"""Peaks checked for clearance, best first."""
DEFAULT_SMOOTHING = 1.0
"""Gaussian sigma (output pixels) of the quality map before its peaks are found."""
OPENING_STEPS = (1.0, 1.25, 1.5)
"""Each peak's rectangle is tried at its predicted opening, then wider (a pad that comes down
on the object's rim at the predicted one may clear it at a wider one), before the next peak."""


def decode_maps(maps: np.ndarray, view, jaw_height: float, *, bounds=None,
                smoothing: float = DEFAULT_SMOOTHING, peaks: int = DEFAULT_PEAKS):
    """Rectangles of the best local peaks of a network's maps, best first.

    Args:
        maps: ``(2 B, h, w)``: per closing-angle bin the quality (a probability), then per
            bin the opening (input pixels), as
            :meth:`~agents.evaluators.dense.DenseGraspModel.maps` gives them.
        view: The :class:`~agents.evaluators.dense.InputView` the maps were made on.
        jaw_height: The rectangles' height (image pixels).
        bounds: Inclusive image box ``(x0, y0, x1, y1)`` the centres must lie in (None:
            anywhere).
        smoothing: Gaussian sigma (output pixels) applied to every bin's quality; 0: none.
        peaks: At most this many peaks.

    Returns:
        ``(rectangles (K, 5) float32, qualities (K,) float32)``: image-pixel rectangles of
        the local maxima of the smoothed quality (the best bin's at each pixel; ties: first
        in row-major order), by that quality, best first. A peak's angle is its best bin's
        centre moved towards the better neighbour bin by the parabola through the three
        (circularly: the bins span pi), its opening the best bin's.
    """
    from agents.evaluators.dense import bin_angles  # torch: not at import (see load)

    maps = np.asarray(maps, np.float32)
    if maps.ndim != 3 or maps.shape[0] < 4 or maps.shape[0] % 2:
        raise ValueError(f"maps must be (2 B, h, w) with B >= 2 angle bins, got {maps.shape}")
    if not np.all(np.isfinite(maps)):
        raise ValueError("the dense network's maps hold NaN or infinite values")
    bins = maps.shape[0] // 2
    quality = np.ascontiguousarray(np.moveaxis(maps[:bins], 0, 2))  # (h, w, B) for OpenCV
    if smoothing > 0:
        quality = cv2.GaussianBlur(quality, (0, 0), smoothing, borderType=cv2.BORDER_REPLICATE)
    quality = quality.reshape(*maps.shape[1:], bins)
    best_bin = np.argmax(quality, axis=2)
    best = np.take_along_axis(quality, best_bin[..., None], axis=2)[..., 0]
    rows, cols = best.shape
    peak = best >= cv2.dilate(best, np.ones((3, 3), np.uint8))
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        centres = view.output_to_image(np.arange(rows), np.arange(cols))
        inside_x = (centres[:, 0] >= x0) & (centres[:, 0] <= x1)
        inside_y = (centres[:, 1] >= y0) & (centres[:, 1] <= y1)
        peak &= inside_y[:, None] & inside_x[None, :]
    index = np.flatnonzero(peak)
    index = index[np.argsort(-best.reshape(-1)[index], kind="stable")[:peaks]]
    r, c = np.unravel_index(index, best.shape)
    b = best_bin[r, c]
    middle = quality[r, c, b]
    below, above = quality[r, c, (b - 1) % bins], quality[r, c, (b + 1) % bins]
    curvature = below - 2 * middle + above
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(curvature < 0, 0.5 * (below - above) / curvature, 0.0)
    angle = wrap_angle(bin_angles(bins)[b] + np.clip(offset, -0.5, 0.5) * np.pi / bins)
    width = np.maximum(maps[bins + b, r, c], 0.0) / view.scale
    centre = view.output_to_image(r, c)
    rectangles = np.stack([centre[:, 0], centre[:, 1], angle, width,
                           np.full(len(index), jaw_height)], axis=1).astype(np.float32)
    return rectangles, best.reshape(-1)[index].astype(np.float32)


def frame_area(depth, intrinsics, area_config: AreaConfig | None = None):
    """``(bounds, plane)`` of one frame as the dense agent looks at it: the search area's
    inclusive pixel box and the table plane (:func:`~agents.search.area.find_search_area`),
    or None when nothing stands above the table. Training takes its views from here too
    (:mod:`agents.learning.dense_training`), so that it sees what the agent will."""
    area = find_search_area(depth, intrinsics, area_config)
    if not area.found or area.plane is None:
        return None
    return area.bounds, area.plane


def _check_threshold(threshold):
    if threshold is None or threshold == "calibrated":
        return threshold
    if isinstance(threshold, bool) or not isinstance(threshold, int | float) \
            or not np.isfinite(threshold):
        raise ValueError(f"threshold must be None, 'calibrated' or a number (a quality, "
                         f"0-1), got {threshold!r}")
    return float(threshold)


class DenseAgent(SearchAgent):
    """One pass of the dense grasp network, the best clear peak (see the module docstring).

    Args:
        weights: None (the shipped network), a weight file, or a
            :class:`~agents.evaluators.dense.DenseGraspModel`.
        threshold: None (off: always answer the best peak), ``"calibrated"`` (the weight
            file's) or a quality in [0, 1]; below it the search answers ``found=False``.
        clearance: True (the simulated gripper's check), a ``FingerClearance``, or False
            (the best peak, cleared or not).
        area: Fixed search area ``(x0, y0, x1, y1)``; None = find it on each depth image.
        area_config: Thresholds of the area finder.
        peaks: Peaks checked for clearance, best first.
        smoothing: Gaussian sigma (output pixels) of the quality map.
    """

    name = "dense"

    def __init__(self, *, weights=None, threshold=None, clearance=True, area=None,
                 area_config: AreaConfig | None = None, peaks: int = DEFAULT_PEAKS,
                 smoothing: float = DEFAULT_SMOOTHING):
        self.weights = weights
        self.threshold = _check_threshold(threshold)
        self.clearance_follows_hand = clearance is True
        if clearance is True:
            clearance = FingerClearance()
        elif clearance is False or clearance is None:
            clearance = None
        elif not isinstance(clearance, FingerClearance):
            raise ValueError(f"clearance must be True, False or a FingerClearance, got "
                             f"{clearance!r}")
        self.clearance = clearance
        if area_config is not None and not isinstance(area_config, AreaConfig):
            raise ValueError(f"area_config must be an AreaConfig, got {area_config!r}")
        self.area_config = area_config or AreaConfig()
        self.fixed_area = as_area(area)
        if isinstance(peaks, bool) or not isinstance(peaks, int) or peaks < 1:
            raise ValueError(f"peaks must be an integer >= 1, got {peaks!r}")
        self.peaks = peaks
        if not isinstance(smoothing, int | float) or not np.isfinite(smoothing) or smoothing < 0:
            raise ValueError(f"smoothing must be a sigma >= 0 (output pixels), got {smoothing!r}")
        self.smoothing = float(smoothing)
        self._model = None

    @property
    def model(self):
        """The network (loaded on first use)."""
        if self._model is None:
            from agents.evaluators.dense import load_dense

            model = load_dense(self.weights)
            if self.threshold == "calibrated" and model.threshold is None:
                raise ValueError("threshold='calibrated', but the dense weight file records no "
                                 "calibrated threshold")
            self._model = model
        return self._model

    @property
    def quality_threshold(self) -> float | None:
        """The threshold in effect (a quality), None when off."""
        return self.model.threshold if self.threshold == "calibrated" else self.threshold

    def load(self) -> None:
        """Load the network, run it once and compile the clearance kernels."""
        from agents.evaluators.dense import INPUT_SIZE, input_channels

        model = self.model
        with single_threaded_torch():
            model.maps(np.zeros((input_channels(model.colour), INPUT_SIZE, INPUT_SIZE),
                                np.float32))
        if self.clearance is not None:
            _warm_clearance(self.clearance)

    def set_hand(self, hand) -> None:
        """Grasp with ``hand`` (see :meth:`SearchAgent.set_hand`): the default clearance
        checks its footprints, the jaw size is its pads' and no opening is wider than it
        opens."""
        super().set_hand(hand)
        if self.clearance_follows_hand:
            self.clearance = FingerClearance(self.hand)

    def _geometry(self):
        if self.clearance is not None:
            return self.clearance.geometry()
        return self.hand or FingerClearance().geometry()

    def jaw_height(self, intrinsics, table_distance: float) -> float:
        """The rectangle height (image pixels): the pad length seen at the table."""
        focal = float(np.sqrt(intrinsics[0, 0] * intrinsics[1, 1]))
        return float(self._geometry().pad_length * focal / table_distance)

    def widest(self, intrinsics, table_distance: float) -> float:
        """The widest rectangle (image pixels): the hand's full opening seen at the table."""
        focal = float(np.sqrt(intrinsics[0, 0] * intrinsics[1, 1]))
        return float(self._geometry().max_opening * focal / table_distance)

    def search(self, obs: dict) -> SearchResult:
        from agents.evaluators.dense import network_input, view_of

        start = time.perf_counter()
        rgb, depth, intrinsics = validate_observation(obs)
        model = self.model
        if self.fixed_area is None:
            found = frame_area(depth, intrinsics, self.area_config)
        else:  # checked against the image; the table still has to be found
            bounds = resolve_area(self.fixed_area, self.area_config, depth, intrinsics).bounds
            plane = find_search_area(depth, intrinsics, self.area_config).plane
            found = None if plane is None else (bounds, plane)
        if found is None:
            return SearchResult.nothing_found(time.perf_counter() - start)
        bounds, plane = found
        view = view_of(bounds, intrinsics, float(plane[3]))
        image = network_input(rgb, depth, intrinsics, plane, view, model.colour)
        with single_threaded_torch():
            maps = model.maps(image)
        evaluations = int(maps[0].size)
        rectangles, qualities = decode_maps(
            maps, view, self.jaw_height(intrinsics, float(plane[3])), bounds=bounds,
            smoothing=self.smoothing, peaks=self.peaks)
        # No opening wider than the hand opens at the table (nearer, the same pixels are
        # fewer metres): a prediction beyond it, and the wider tries, stop there.
        widest = np.float32(self.widest(intrinsics, float(plane[3])))
        rectangles[:, 3] = np.minimum(rectangles[:, 3], widest)
        if self.clearance is not None and len(rectangles):
            steps = np.asarray(OPENING_STEPS, np.float32)
            rectangles = np.repeat(rectangles, len(steps), axis=0)
            rectangles[:, 3] = np.minimum(rectangles[:, 3] * np.tile(steps, len(qualities)),
                                          widest)
            qualities = np.repeat(qualities, len(steps))
            corners = rectangle_corners(rectangles).reshape(-1, 2)
            box = (*np.floor(corners.min(0)).astype(int), *np.ceil(corners.max(0)).astype(int))
            rows, cols = depth.shape
            box = (max(box[0], 0), max(box[1], 0), min(box[2], cols - 1), min(box[3], rows - 1))
            check = self.clearance.view(depth, intrinsics, plane, box)
            clear = np.flatnonzero(check(rectangles))
            rectangles, qualities = rectangles[clear], qualities[clear]
        threshold = self.quality_threshold
        if len(rectangles) == 0 or (threshold is not None and qualities[0] < threshold):
            return SearchResult.nothing_found(time.perf_counter() - start, evaluations)
        seconds = time.perf_counter() - start
        trace = [LayerTrace("dense", evaluations, rectangles[0], float(qualities[0]), seconds)]
        return SearchResult(rectangles[0], float(qualities[0]), evaluations, seconds, trace)
