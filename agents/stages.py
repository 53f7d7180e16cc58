"""Where a search's time goes: the stages the grid agents and evaluators report, and the
public hook that records them.

The search code runs each stage through :func:`timed`, which calls straight through unless a
:class:`StageTimes` is being recorded (:func:`recording`) on the calling thread: then the
call's own wall time (less that of the timed calls it makes) is added to its stage. Worker
threads (the scoring pool, numba's) are not recorded; their work shows in the stage of the
call that waits for them. Nothing about the search changes when it is recorded::

    from agents.stages import StageTimes, recording

    with recording() as times:
        result = agent.search(obs)
    times.seconds            # {"area fit": ..., "features": ..., "network": ..., ...}
"""

from __future__ import annotations

import contextlib
import contextvars
import time

STAGES = ("area fit", "pyramid images", "channel maps", "top view", "candidates", "clearance",
          "features", "network")
"""The stages, in the order a grid search runs them: the search area and its table plane;
the patch image and its pyramid layers (and a refinement's window of one); the feature
channels of a layer; the clearance check's top view; candidate generation; the clearance
check itself; the evaluator's input (patch features, crops); the evaluator's network."""

_RECORDING: contextvars.ContextVar[StageTimes | None] = contextvars.ContextVar(
    "search_stage_times", default=None)


class StageTimes:
    """Wall seconds per stage (:data:`STAGES`), each call's own time only: the time of the
    timed calls it makes belongs to their stages."""

    def __init__(self):
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self._nested: list[float] = []

    def reset(self) -> None:
        """Zero every stage."""
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self._nested.clear()

    def total(self) -> float:
        """Seconds over all stages."""
        return sum(self.seconds.values())

    def timed(self, stage: str, call, *args, **kwargs):
        """``call(*args, **kwargs)``, its own time added to ``stage``."""
        if stage not in self.seconds:
            raise ValueError(f"unknown search stage {stage!r}; the stages are {STAGES}")
        started = time.perf_counter()
        self._nested.append(0.0)
        try:
            return call(*args, **kwargs)
        finally:
            elapsed = time.perf_counter() - started
            self.seconds[stage] += elapsed - self._nested.pop()
            if self._nested:
                self._nested[-1] += elapsed


def timed(stage: str, call, *args, **kwargs):
    """``call(*args, **kwargs)``, timed as ``stage`` when this thread records stages."""
    times = _RECORDING.get()
    if times is None:
        return call(*args, **kwargs)
    return times.timed(stage, call, *args, **kwargs)


@contextlib.contextmanager
def recording(times: StageTimes | None = None):
    """Record the stages of the searches run on this thread inside the block into ``times``
    (a new :class:`StageTimes` if None), which the block receives."""
    times = StageTimes() if times is None else times
    token = _RECORDING.set(times)
    try:
        yield times
    finally:
        _RECORDING.reset(token)
