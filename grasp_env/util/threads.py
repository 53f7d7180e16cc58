"""The threads a search runs on: one pool of sleeping workers, whoever imported torch first.

A search's compiled kernels (the patch features, the finger-clearance check) and its
evaluator network share :data:`SCORING_WORKERS` Python threads that sleep on a queue between
batches (:func:`run_parts`): a large batch is split into parts, all but the last handed to
the workers, the last run on the calling thread; small batches run on the calling thread
alone. A kernel runs its one serial build, with the GIL released, on its part; the network
runs torch on the part's thread alone (:func:`single_threaded_torch`, :func:`score_rows`).
Every item of a batch is computed by the same serial code however the batch is split (the
rows of a matrix product do not depend on each other; the split points of the network's
rows are aligned, :data:`ROW_ALIGNMENT`), so the scores equal one single-threaded call bit
for bit.

Why not the OpenMP pools. torch's intra-op pool and numba's kernels are OpenMP (numba's even
run on torch's copy of libgomp once torch is loaded), and an OpenMP runtime reads its wait
policy once, when it loads. An earlier version set ``OMP_WAIT_POLICY=PASSIVE`` when
``agents`` was imported: imported after torch (as stable-baselines3, Lightning or a user's
own model import it), that came too late, and the same searches ran 0.8x to 3x as fast as
with agents first. Nothing here chooses a wait policy. Until round 5 the kernels still ran on
numba's OpenMP team, whose threads spin for a while after every parallel loop (libgomp's
default): the network that followed shared the two cores with them, and a pyramid's top
layer took about 1.5x its time. Sleeping workers for both leave nothing spinning. (numba's
team still runs the reference feature path, :func:`agents.perception.patch_kernel.
finish_grid`, which no search uses.) The benchmarks time whole searches inside
:func:`single_threaded_torch`, which holds plug-in agents with their own torch networks to
the same rule. Measured with ``python -m benchmarks.import_order`` (both orders, alternating
child processes): the per-agent times agree within this machine's noise, torch first or
agents first.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

TORCH_LOADED_FIRST = "torch" in sys.modules
"""Whether torch was imported before agents (recorded; it does not change search times)."""

SCORING_TORCH_THREADS = 1
"""torch intra-op threads while a search scores (see the module docstring)."""
SCORING_WORKERS = max(1, min(os.cpu_count() or 1, 4))
"""Threads a large batch of feature rows is split over (each scores on one torch thread)."""
PARALLEL_MIN_ROWS = 64
"""Batches smaller than twice this are scored on the calling thread alone. A row of the
paper-size SAE costs 13-25 us, so a pyramid's top layer (a few hundred rows) is worth
splitting: handing a part to a worker costs about 0.1 ms."""
ROW_ALIGNMENT = 64
"""Split points are multiples of this, so every part but the last fills whole register
blocks of the matrix product and the last one ends with the batch's own remainder rows:
the only way the split's scores equal one call's bit for bit (measured: 750-row halves of
1500 rows differed in their last rows by 2e-7). The last part is never short: a few rows
take another kernel (131 rows split 128 + 3 differed)."""
_POOL = None
_POOL_LOCK = threading.Lock()


@contextlib.contextmanager
def single_threaded_torch():
    """Run torch on the calling thread inside the block (no-op if torch is not loaded).

    The previous thread count is restored afterwards; setting it wakes no thread.
    """
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    if before != SCORING_TORCH_THREADS:
        torch.set_num_threads(SCORING_TORCH_THREADS)
    try:
        yield
    finally:
        if before != SCORING_TORCH_THREADS:
            torch.set_num_threads(before)


_WORKER = threading.local()


def in_worker() -> bool:
    """Whether the calling thread runs its batches' parts in turn: one of the scoring
    workers (a part of a split batch), or inside :func:`calling_thread_only`."""
    return getattr(_WORKER, "active", False)


@contextlib.contextmanager
def calling_thread_only():
    """Run every batch split inside the block on the calling thread, part after part (a
    process that is one of several workers on the cores, e.g. a dataset's, gains nothing by
    splitting); the values are the same."""
    before = in_worker()
    _WORKER.active = True
    try:
        yield
    finally:
        _WORKER.active = before


def _start_worker(torch_threads: int) -> None:
    _WORKER.active = True
    import torch

    torch.set_num_threads(torch_threads)


def part_bounds(count: int, parts: int, alignment: int = 1) -> list[int]:
    """``parts + 1`` increasing bounds splitting ``range(count)`` into contiguous parts: every
    part but the last a multiple of ``alignment`` long, the last one the rest (never
    shorter than the others' length less ``alignment``)."""
    parts = max(1, min(int(parts), count // max(int(alignment), 1) or 1))
    step = count // parts // alignment * alignment
    return [i * step for i in range(parts)] + [count]


def run_parts(call, bounds) -> list:
    """``[call(a, b) for a, b in consecutive bounds]``, the parts at once: all but the last
    on the scoring workers (:data:`SCORING_WORKERS` sleeping threads), the last on the
    calling thread. ``call`` must release the GIL for the parts to overlap (numba kernels
    compiled with ``nogil=True``, torch). A call from a worker itself runs its parts in
    turn (no worker waits on another). Exceptions propagate, after every part finished."""
    pairs = list(zip(bounds, bounds[1:], strict=False))
    if len(pairs) < 2 or in_worker():
        return [call(a, b) for a, b in pairs]
    futures = [_pool().submit(call, a, b) for a, b in pairs[:-1]]
    try:
        last = call(*pairs[-1])
    finally:
        wait(futures)  # no part outlives the call, even when one raised
    return [f.result() for f in futures] + [last]


def run_range(call, count: int, split: bool = True) -> list:
    """``call(start, stop)`` over ``range(count)``: in :data:`SCORING_WORKERS` contiguous
    parts at once (:func:`run_parts`) when ``split``, else in one call on this thread."""
    return run_parts(call, part_bounds(count, SCORING_WORKERS if split else 1))


def score_rows(evaluator, features, min_rows: int = PARALLEL_MIN_ROWS,
               alignment: int = ROW_ALIGNMENT) -> np.ndarray:
    """``evaluator.score(features)`` with the rows split over :data:`SCORING_WORKERS` threads,
    as a flat float32 array; batches smaller than twice ``min_rows`` run on the calling thread
    (an evaluator dear per row, the CNN, splits smaller batches than the SAE). The split
    points are multiples of ``alignment`` (:data:`ROW_ALIGNMENT` for a matrix product; the
    CNN, which pads its own passes, splits at its finer rounding).

    The workers wait on a queue (they sleep, they never spin) and run torch on their own
    thread; the rows of a matrix product do not depend on each other, so the scores are
    those of one call (checked bit for bit in the tests). The evaluator is therefore called
    from several threads at once, on disjoint rows (torch modules in inference mode are
    safe so). Searches run one at a time: torch's thread count is a process setting.
    """
    rows = len(features)
    alignment = int(alignment)
    parts = min(SCORING_WORKERS, rows // max(int(min_rows), alignment))
    with single_threaded_torch():
        if parts < 2:
            return np.asarray(evaluator.score(features), dtype=np.float32).reshape(-1)
        # Whole blocks for all parts but the last, which gets the rest: at least
        # rows / parts >= alignment rows.
        scored = run_parts(lambda a, b: evaluator.score(features[a:b]),
                           part_bounds(rows, parts, alignment))
    return np.concatenate([np.asarray(s, dtype=np.float32).reshape(-1) for s in scored])


def _pool():
    """The scoring workers, all started at once (so each sets its own torch thread count
    while the caller holds :func:`single_threaded_torch`, never after it restored the
    process's count); made again in a forked child, where the parent's threads are gone."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            pool = ThreadPoolExecutor(SCORING_WORKERS, thread_name_prefix="scoring",
                                      initializer=_start_worker,
                                      initargs=(SCORING_TORCH_THREADS,))
            started = threading.Barrier(SCORING_WORKERS + 1)
            for _ in range(SCORING_WORKERS):
                pool.submit(started.wait)
            started.wait()
            _POOL = pool
        return _POOL


def _forget_pool_in_child() -> None:
    global _POOL, _POOL_LOCK
    _POOL, _POOL_LOCK = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_pool_in_child)


def thread_settings() -> dict:
    """The thread settings in effect, for results files and speed reports."""
    import cv2
    import numba

    settings = {
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
        "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
        "torch_loaded_before_agents": TORCH_LOADED_FIRST,
        "torch_threads_while_scoring": SCORING_TORCH_THREADS,
        "scoring_workers": SCORING_WORKERS,
        "numba_threads": numba.get_num_threads(),
        "numba_threading_layer": _numba_layer(numba),
        "opencv_threads": cv2.getNumThreads(),
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        settings["torch_threads"] = torch.get_num_threads()
        settings["torch_interop_threads"] = torch.get_num_interop_threads()
    return settings


def _numba_layer(numba) -> str:
    try:
        return numba.threading_layer()  # known once a parallel kernel has run
    except ValueError:
        return f"{numba.config.THREADING_LAYER} (none started yet)"
