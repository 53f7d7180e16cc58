"""The training skeleton every model shares (the SAE, the CNN, the dense network): the
options checked before any work (:func:`check_output`, :func:`check_scenes`), the data split
by scene (:func:`split_by_scene`, :func:`split_by_object`) with the training scenes that
steer early stopping and calibrate the threshold (:func:`split_for_stopping`), early
stopping on their ROC AUC within a time budget (:class:`EarlyStopping`), the report's
per-kind figures (:func:`kinds_of_scene`) and its JSON (:func:`json_ready`). The figures
and the threshold are :mod:`agents.learning.metrics`.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from agents.learning.metrics import group_ids

MIN_SCENES = 10
"""Fewest scenes a dataset needs to train on: fewer leave no training scene to steer early
stopping by and calibrate on, nor held-out scenes to report."""
FEW_HELD_OUT_SCENES = 5
"""Below this many held-out scenes a training warns that its held-out figures are noise."""


class EarlyStopping:
    """Early stopping on a validation ROC AUC, within a time budget: the best epoch's weights
    are kept; training stops once ``patience`` epochs in a row brought no better AUC, or
    after the epoch that passes ``minutes`` (None: no budget) from ``started``. Every trainer
    ends an epoch with :meth:`after_epoch` (a resumable loop asks :meth:`should_stop` before
    one).

    Attributes:
        best_auc, best_epoch: The best validation AUC so far and its epoch (None before any).
        best_state: A copy of the model's state at the best epoch.
        stopped_by_time: The time budget ended the training.
    """

    def __init__(self, patience: int, minutes: float | None = None,
                 started: float | None = None):
        self.patience, self.minutes = int(patience), minutes
        self.started = time.perf_counter() if started is None else started
        self.best_auc, self.best_epoch, self.best_state = -math.inf, None, None
        self.waited = 0
        self.stopped_by_time = False

    def update(self, epoch: int, auc: float, model) -> None:
        """Record the validation ``auc`` of ``epoch``; keep ``model``'s state when it is the
        best so far (a NaN is never the best)."""
        if auc > self.best_auc:
            self.best_auc, self.best_epoch, self.waited = auc, epoch, 0
            self.best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            self.waited += 1

    @property
    def patience_spent(self) -> bool:
        """The latest epoch, and ``patience`` in a row, brought no better AUC."""
        return self.waited > 0 and self.waited >= self.patience

    def record(self) -> dict:
        """The best epoch as a checkpoint keeps it: ``auc``, ``epoch`` (-1: none), ``state``."""
        epoch = -1 if self.best_epoch is None else self.best_epoch
        return {"auc": self.best_auc, "epoch": epoch, "state": self.best_state}

    def restore(self, record: dict, last_epoch: int) -> None:
        """Go on from a checkpoint's :meth:`record` written after epoch ``last_epoch``."""
        self.best_auc, self.best_state = record["auc"], record["state"]
        self.best_epoch = None if record["epoch"] < 0 else record["epoch"]
        self.waited = 0 if self.best_epoch is None else last_epoch - self.best_epoch

    def out_of_time(self) -> bool:
        """The time budget is spent (then :attr:`stopped_by_time` is set)."""
        if self.minutes is not None and time.perf_counter() - self.started > 60 * self.minutes:
            self.stopped_by_time = True
        return self.stopped_by_time

    def should_stop(self) -> bool:
        """Training ends here: :attr:`patience_spent`, or the time budget is spent (checked
        only when patience is not: :attr:`stopped_by_time` says the budget ended it)."""
        return self.patience_spent or self.out_of_time()

    def after_epoch(self, epoch: int, auc: float | None, model) -> bool:
        """End ``epoch``: :meth:`update` with its validation ``auc`` (None: no validation
        rows, so only the time budget can end the training), then :meth:`should_stop`."""
        if auc is not None:
            self.update(epoch, auc, model)
        return self.should_stop()


def check_numbers(config, positive=(), not_negative=()) -> None:
    """ValueError naming the command-line flag (``--batch-size``) of the first of
    ``config``'s fields ``positive`` that is not > 0, or ``not_negative`` that is < 0 (a
    field holding None is left out: its default applies)."""
    for names, bad, rule in ((positive, lambda v: v <= 0, "> 0"),
                             (not_negative, lambda v: v < 0, ">= 0")):
        for name in names:
            value = getattr(config, name)
            if value is not None and (isinstance(value, bool) or bad(value)):
                raise ValueError(f"--{name.replace('_', '-')} must be {rule}, got {value!r}")


def scene_count(data: dict[str, np.ndarray]) -> int:
    """Distinct ``(scene_seed, scene_index)`` scenes of the rows of ``data``."""
    if not len(data["scene_seed"]):
        return 0
    return int(group_ids(data["scene_seed"], data["scene_index"]).max()) + 1


def check_scenes(scenes: int, source, test_fraction: float) -> None:
    """ValueError (naming ``source``) with fewer than :data:`MIN_SCENES` scenes; a warning on
    stderr when ``test_fraction`` of them holds out fewer than :data:`FEW_HELD_OUT_SCENES`."""
    if scenes < MIN_SCENES:
        raise ValueError(f"{source}: {scenes} scenes; training needs at least {MIN_SCENES} "
                         "(held-out scenes to report, training scenes to stop early and "
                         "calibrate on); make a larger dataset with --scenes")
    held_out = max(1, round(test_fraction * scenes))
    if held_out < FEW_HELD_OUT_SCENES:
        print(f"warning: {source}: {held_out} held-out scenes of {scenes}; the held-out "
              f"figures rest on fewer than {FEW_HELD_OUT_SCENES} scenes", file=sys.stderr)


def split_by_scene(
    data: dict[str, np.ndarray], test_fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (train, test), holding out ``test_fraction`` of the scenes."""
    scenes = group_ids(data["scene_seed"], data["scene_index"])
    n_scenes = int(scenes.max()) + 1
    if n_scenes < 2:
        raise ValueError("the dataset holds a single scene; a held-out-scene split needs >= 2")
    n_test = min(n_scenes - 1, max(1, round(test_fraction * n_scenes)))
    test_scenes = rng.choice(n_scenes, size=n_test, replace=False)
    is_test = np.isin(scenes, test_scenes)
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


def split_by_object(
    data: dict[str, np.ndarray], test_fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Row indices (train, test) and the held-out object names (>= 2 objects needed).

    Only single-object scenes take part: a clutter scene shows several objects in every
    trial's image, so it would put a held-out object into the training rows.
    """
    single = single_object_rows(data)
    objects = np.unique(data["object"][single])
    if objects.size < 2:
        raise ValueError(f"an object split needs >= 2 objects, got {objects.tolist()}")
    n_test = min(objects.size - 1, max(1, round(test_fraction * objects.size)))
    held_out = np.sort(rng.choice(objects, size=n_test, replace=False))
    is_test = np.isin(data["object"], held_out)
    return (np.flatnonzero(single & ~is_test), np.flatnonzero(single & is_test),
            held_out.tolist())


def single_object_rows(data: dict[str, np.ndarray]) -> np.ndarray:
    if "scene" not in data:  # a dataset of the Cornell layout or a test's: all single
        return np.ones(data["labels"].size, bool)
    return data["scene"] == "single"


def kinds_of_scene(data: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
    """``rows`` by scene kind (``single``, ``pile``, ``packed``) and by randomization
    (``plain``, ``light``, ``full``), for the per-kind figures of a report."""
    groups = {}
    for field, rename in (("scene", {}), ("randomize", {"none": "plain"})):
        if field not in data:
            continue
        values = data[field][rows]
        for value in np.unique(values):
            groups[rename.get(str(value), str(value))] = rows[values == value]
    return groups


STOPPING_FRACTION = 0.1  # of the training scenes, kept out of fitting for early stopping


def split_for_stopping(data: dict[str, np.ndarray], train_rows: np.ndarray,
                       seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``train_rows`` split by scene into rows to fit on and the
    :data:`STOPPING_FRACTION` of scenes fine-tuning stops on (none with fewer than 10
    scenes: too few to steer by). The held-out split never steers training."""
    scenes = group_ids(data["scene_seed"][train_rows], data["scene_index"][train_rows])
    n_scenes = int(scenes.max()) + 1 if len(scenes) else 0
    if n_scenes < 10:
        return train_rows, train_rows[:0]
    rng = np.random.default_rng([seed, 2])
    stop = rng.choice(n_scenes, size=max(1, round(STOPPING_FRACTION * n_scenes)), replace=False)
    held = np.isin(scenes, stop)
    return train_rows[~held], train_rows[held]


def check_output(path: Path, option: str, directory: bool = False) -> None:
    """ValueError (one line naming ``option``) unless ``path`` can be written as a file
    (``directory``: made as a folder), checked before any work: it is no existing directory
    (a file), no folder above it is a file, and the nearest existing folder takes a file."""
    path = Path(path)
    if not str(path).strip():
        raise ValueError(f"{option} must name a path, got {str(path)!r}")
    if directory and path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: exists and is not a directory")
    if not directory and path.is_dir():
        raise ValueError(f"{option} {path}: is a directory; name the weight file to write")
    for parent in ([path] if directory else []) + list(path.parents):
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{option} {path}: {parent} is a file, not a directory")
            try:  # what writing will do: a file in the nearest existing folder
                with tempfile.TemporaryFile(dir=parent):
                    pass
            except OSError as error:
                raise ValueError(f"{option} {path}: cannot write in {parent} "
                                 f"({error.strerror or error})") from None
            break


def json_ready(value):
    """NaN -> None so the JSON is standard."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
