"""How a search agent asks its evaluator for the scores of one layer's rectangles.

Every evaluator answers one question, :meth:`~agents.evaluators.Evaluator.score_rectangles`
``(observation, rectangles) -> scores``. A search works on layers
(:class:`~agents.search.pyramid_image.ImageLayer`: a crop of the observation, or of a
coarser level of its pyramid); :class:`EvaluatorScorer` turns one call on a layer into that
question: the observation is the widest image of the layer's level (the whole observation at
full resolution, the whole search area at a coarser level: what lies around a rectangle does
not depend on how far the search cropped its window), the rectangles in its pixels. It also
carries ``"layer"`` (the ImageLayer of those pixels) and ``"window"`` (the layer the search
cut from it), so that an evaluator on the patch features (the SAE) cuts them from the
window's channel map, computed once a window. Agents call it once per layer or stage with
the whole batch, and its answer is checked here.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

from agents.evaluators.features import checked_scores, describe
from agents.search.pyramid_image import ImageLayer
from agents.stages import timed

CNN = "cnn"
"""The name of the shipped CNN evaluator (:mod:`agents.evaluators.cnn`)."""


def check_evaluator(evaluator) -> None:
    """ValueError unless ``evaluator`` has ``score_rectangles`` (naming what to do with a
    network on the patch features, or the dense agent's network)."""
    if callable(getattr(evaluator, "score_rectangles", None)):
        return
    if callable(getattr(evaluator, "maps", None)):
        raise ValueError(f"evaluator {describe(evaluator)} is the dense agent's network (maps "
                         "of a frame, not scores of rectangles): use agents.make('dense')")
    if callable(getattr(evaluator, "score", None)) and hasattr(evaluator, "input_dim"):
        raise ValueError(f"evaluator {describe(evaluator)} scores patch features, not "
                         "rectangles: wrap it in agents.evaluators.PatchFeatureEvaluator")
    raise ValueError(f"evaluator {evaluator!r} has no score_rectangles(observation, rectangles)")


class EvaluatorScorer:
    """Scores a layer's rectangles with an :class:`~agents.evaluators.Evaluator` (see the
    module doc).

    Args:
        evaluator: Anything with ``score_rectangles(observation, rectangles)``.
    """

    def __init__(self, evaluator):
        check_evaluator(evaluator)
        self.evaluator = evaluator

    def __repr__(self) -> str:
        return f"EvaluatorScorer({describe(self.evaluator)})"

    @property
    def threshold(self) -> float | None:
        """The evaluator's calibrated "nothing graspable" score, None if it has none."""
        value = getattr(self.evaluator, "threshold", None)
        return None if value is None else float(value)

    def __call__(self, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray:
        rectangles = np.asarray(rectangles, dtype=np.float32).reshape(-1, 5)
        source = layer.widest()
        if source is not layer:
            rectangles = source.from_image(layer.to_image(rectangles)).astype(np.float32)
        observation = {"rgb": source.rgb, "depth": source.depth,
                       "intrinsics": source.intrinsics, "layer": source, "window": layer}
        return checked_scores(self.evaluator.score_rectangles(observation, rectangles),
                              len(rectangles), self.evaluator)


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

    def __init__(self, stage: str = "main", size: str | None = None):
        from agents.evaluators import shipped_path
        from agents.evaluators.sae import DEFAULT_SIZE, EvaluatorFileError

        if stage not in ("main", "cascade"):
            raise ValueError(f"evaluator stage must be 'main' or 'cascade', got {stage!r}")
        self.stage = stage
        self.size = DEFAULT_SIZE if size is None else size
        path = shipped_path(self.size, stage)  # raises on an unknown size
        if not path.is_file():
            raise EvaluatorFileError(f"{path}: the shipped {self.size} {stage} evaluator's "
                                     "weight file is missing")
        self._path = path
        self._scorer: EvaluatorScorer | None = None

    def __repr__(self) -> str:
        return f"DefaultScorer({self.size} {self.stage})"

    def load(self) -> EvaluatorScorer:
        """Load the evaluator now (e.g. before timing searches); returns the inner scorer."""
        if self._scorer is None:
            self._scorer = _shipped_scorer(self.size, self.stage, self._path)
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


# The shipped evaluators loaded in this process, by name, stage and weight file's identity:
# every agent made with a shipped evaluator scores with the same read-only network, so a
# benchmark that builds its agents afresh for every scene reads each file once, not once an
# agent and a scene (a tenth of a second each on 2 cores).
_SHIPPED: dict[tuple, EvaluatorScorer] = {}
_SHIPPED_LOCK = threading.Lock()


def _shipped_scorer(size: str, stage: str, path: Path) -> EvaluatorScorer:
    """The scorer of shipped evaluator ``size``/``stage`` (weight file ``path``), loaded once
    per process and file contents (a rewritten file, by size and modification time, is read
    again)."""
    from agents.evaluators import load

    stat = path.stat()
    key = (size, stage, str(path), stat.st_size, stat.st_mtime_ns)
    with _SHIPPED_LOCK:
        if key not in _SHIPPED:
            _SHIPPED[key] = EvaluatorScorer(load(size, stage))
        return _SHIPPED[key]


def is_size_name(evaluator) -> bool:
    """Whether ``evaluator`` names one of the shipped SAE sizes (``"paper"``, ``"small"``)."""
    from agents.evaluators.sae import EVALUATOR_SIZES

    return isinstance(evaluator, str) and evaluator in EVALUATOR_SIZES


def scorer_for(evaluator=None, stage: str = "main") -> EvaluatorScorer | DefaultScorer:
    """The scorer of an agent's ``evaluator`` argument: an
    :class:`~agents.evaluators.Evaluator`, a shipped one's name (``"paper"``, the default,
    ``"small"``: the size's ``stage`` network; ``"cnn"``; loaded on first use) or a weight
    file (:func:`agents.evaluators.load`, loaded now).

    Raises:
        ValueError: An evaluator that is none of these (a path that does not exist or does
            not load names the file).
    """
    if evaluator is None or is_size_name(evaluator) or evaluator == CNN:
        return DefaultScorer(stage, size=evaluator)
    if isinstance(evaluator, str | os.PathLike):
        from agents.evaluators import load

        return EvaluatorScorer(load(evaluator, stage))
    return EvaluatorScorer(evaluator)


def score_batch(scorer, layer: ImageLayer, rectangles: np.ndarray) -> np.ndarray:
    """Call ``scorer`` once; its answer as float64, or a ValueError naming the evaluator
    when it is not one finite score a rectangle."""
    who = getattr(scorer, "evaluator", scorer)
    return checked_scores(timed("features", scorer, layer, rectangles), len(rectangles), who,
                          np.float64)
