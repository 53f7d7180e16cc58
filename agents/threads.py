"""The thread pools a search runs on: one policy, whoever imported torch first.

A search uses three pools on the same cores: torch's (the evaluator network), numba's (the
patch features and the channel map) and OpenCV's. torch's pool is an OpenMP runtime whose
wait policy is read once, when torch loads: imported before ``agents`` (as
stable-baselines3, Lightning or a user's own model import it), its workers spin for
milliseconds after every parallel region, on the cores the next numba kernel needs; imported
after, they sleep. Measured here (``python -m benchmarks.import_order``), that made the same
searches 0.8x to 3x as fast depending on the order and on what else ran on the machine.

So searches never enter torch's pool: the scorers run the network on the calling thread
(:func:`single_threaded_torch`), and the benchmarks time whole searches inside it, which
holds plug-in agents with torch networks to the same rule. The network's batches are
matrix products of a few thousand rows; on the calling thread they cost about what two
threads did (interleaved A/B in ``benchmarks.import_order``), and the parallel work of a
search is the numba kernels'. numba's and OpenCV's pools are unaffected by torch's import;
``OMP_WAIT_POLICY=PASSIVE`` is still the default here (unless the user chose one), for the
OpenMP runtime numba loads later.
"""

from __future__ import annotations

import contextlib
import os
import sys

TORCH_LOADED_FIRST = "torch" in sys.modules
"""Whether torch was imported before agents (recorded; it no longer changes search times)."""

if "OMP_WAIT_POLICY" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

SCORING_TORCH_THREADS = 1
"""torch intra-op threads while a search scores (see the module docstring)."""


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


def thread_settings() -> dict:
    """The thread settings in effect, for results files and speed reports."""
    import cv2
    import numba

    settings = {
        "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
        "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
        "torch_loaded_before_agents": TORCH_LOADED_FIRST,
        "torch_threads_while_scoring": SCORING_TORCH_THREADS,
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
