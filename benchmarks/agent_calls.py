"""Calling an agent inside a benchmark: built, loaded, reset and searched under guard, the
search timed by the benchmark, its answer checked against the :class:`SearchResult` contract.

A plug-in that raises (in ``__init__``, ``load``, ``reset`` or ``search``) or answers
something that breaks the contract (not a :class:`SearchResult`, a rectangle that is not 5
numbers, a non-finite one with ``found=True``, a centre outside the image, a width or height
the env refuses, NaN or negative ``seconds`` or ``evaluations``) fails *that run* only: it is
recorded with ``failure: "agent_error"`` and the message, counted as a failed grasp, and the
benchmark goes on with its other runs.

A search that does not return within the timeout (``--search-timeout``) is recorded as
``failure: "agent_timeout"``. Python cannot stop a running thread, so the search runs in a
daemon thread the benchmark waits on with a deadline; on a timeout that thread is abandoned
and would keep a core busy, skewing every later time measured in the process. So a timeout
also *stops the command* (:class:`SearchTimedOut`): the runs recorded so far, the timed-out
one included, are saved, and a rerun resumes with the next scene.

``seconds`` is the benchmark's own wall clock around ``search()``; the agent's own figure is
kept beside it as ``agent_seconds``.
"""

from __future__ import annotations

import math
import threading
import time
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from agents.search.base import SearchResult
from agents.search.registry import hand_agent
from grasp_env.util.threads import single_threaded_torch

DEFAULT_SEARCH_TIMEOUT_S = 600.0
"""A search's deadline unless ``--search-timeout`` says otherwise: far above any shipped
agent's slowest search (global search on a full frame takes seconds)."""
AGENT_ERROR = "agent_error"
AGENT_TIMEOUT = "agent_timeout"
AGENT_FAILURES = (AGENT_ERROR, AGENT_TIMEOUT)
_MESSAGE_CHARS = 300


class AgentError(Exception):
    """An agent broke its contract; the message says how (one line)."""


@dataclass
class Call:
    """One guarded search: the checked result (None on a failure), the benchmark's wall-clock
    seconds, and the failure (:data:`AGENT_ERROR` or :data:`AGENT_TIMEOUT`) with its message."""

    result: SearchResult | None
    seconds: float
    failure: str | None = None
    error: str | None = None

    @property
    def agent_seconds(self) -> float | None:
        return None if self.result is None else float(self.result.seconds)


class SearchTimedOut(Exception):
    """A search passed its deadline: the command stops (see the module docstring); ``call``
    is the timed-out run's :class:`Call`, for the caller to record first."""

    def __init__(self, call: Call):
        super().__init__(call.error)
        self.call = call


def describe(error: BaseException) -> str:
    """An exception as one short line: its type and message."""
    text = " ".join(str(error).split()) or "(no message)"
    if len(text) > _MESSAGE_CHARS:
        text = text[:_MESSAGE_CHARS - 3] + "..."
    return f"{type(error).__name__}: {text}" if not isinstance(error, AgentError) else text


def build(specs, evaluator: str | None, timeout: float | None = None) -> dict:
    """``{spec: agent}`` for every spec that builds and loads, ``{spec: AgentError}`` for one
    that raises doing so (a plug-in failing in ``__init__`` or ``load`` on some scene). If a
    ``load()`` (a warm-up search) passes ``timeout``, only that agent, whose first search
    then times out at once: the others would run beside its abandoned thread."""
    from benchmarks.agent_specs import build_agents

    agents: dict = {}
    for spec in specs:
        try:
            agent = build_agents([spec], evaluator)[spec]
        except Exception as error:  # noqa: BLE001 (a plug-in's failure is a run's record)
            agents[spec] = AgentError(f"building the agent: {describe(error)}")
            continue
        done = _with_deadline(agent.load, timeout)  # before any clock starts
        if done is None:  # its thread lives on: load and run nothing more (see stalled())
            agents = {spec: _LoadTimedOut(f"load() (a warm-up search) did not return within "
                                          f"{timeout:g} s (--search-timeout)")}
            break
        if "error" in done:
            agent = AgentError(f"load() (a warm-up search): {describe(done['error'])}")
        agents[spec] = agent
    return agents


class _LoadTimedOut(AgentError):
    """An agent whose ``load()`` passed the deadline: its first search times out at once."""


def _with_deadline(function, timeout: float | None, torch_single: bool = False) -> dict | None:
    """Run ``function()`` in a daemon thread and wait at most ``timeout`` seconds: None if it
    is still running (it is abandoned), else ``{"value" or "error": ..., "seconds": the wall
    clock around the call}``. An interrupt inside it is raised here."""
    box: dict = {}

    def target():
        with single_threaded_torch() if torch_single else nullcontext():
            start = time.perf_counter()
            try:
                box["value"] = function()
            except BaseException as error:  # noqa: BLE001 (handed to the caller)
                box["error"] = error
            box["seconds"] = time.perf_counter() - start

    worker = threading.Thread(target=target, name="agent-call", daemon=True)
    worker.start()
    worker.join(timeout)
    if worker.is_alive():
        return None
    if isinstance(box.get("error"), KeyboardInterrupt):
        raise box["error"]
    return box


def search(agent, obs: dict, action_space, timeout: float | None, seed: int | None = None,
           reset: bool = True, hand=None) -> Call:
    """Reset ``agent`` with ``seed`` (unless not ``reset``: a clutter round resets it once),
    hand it the env's ``hand`` (``info["hand"]``: agents grasp with it, see
    :func:`agents.search.registry.hand_agent`) and search ``obs``, guarded (see the module
    docstring); ``agent``: one of :func:`build`'s; ``action_space``: the env's, which the
    answer must fit. Raises :class:`SearchTimedOut` on a timeout (its ``call`` is the run
    to record)."""
    if isinstance(agent, _LoadTimedOut):
        raise SearchTimedOut(Call(None, float(timeout), AGENT_TIMEOUT, str(agent)))
    if isinstance(agent, AgentError):
        return Call(None, 0.0, AGENT_ERROR, str(agent))
    # A plug-in's set_hand() and reset() are under the same deadline as its search().
    steps = [("set_hand()", lambda: hand_agent(agent, hand))]
    if reset:
        steps.append(("reset()", lambda: agent.reset(seed=seed)))
    for what, step in steps:
        done = _with_deadline(step, timeout)
        if done is None:
            raise SearchTimedOut(Call(None, float(timeout), AGENT_TIMEOUT, f"{what} did not "
                                      f"return within {timeout:g} s (--search-timeout)"))
        if "error" in done:
            return Call(None, 0.0, AGENT_ERROR, f"{what}: {describe(done['error'])}")
    # torch on the search's own thread: plug-ins' torch too (see grasp_env.util.threads)
    done = _with_deadline(lambda: agent.search(obs), timeout, torch_single=True)
    if done is None:
        raise SearchTimedOut(Call(None, float(timeout), AGENT_TIMEOUT, f"search() did not "
                                  f"return within {timeout:g} s (--search-timeout)"))
    if "error" in done:
        return Call(None, done["seconds"], AGENT_ERROR, f"search(): {describe(done['error'])}")
    try:
        return Call(checked(done["value"], action_space), done["seconds"])
    except AgentError as error:
        return Call(None, done["seconds"], AGENT_ERROR, f"search() answered {error}")


def checked(result, action_space) -> SearchResult:
    """``result`` if it keeps the :class:`SearchResult` contract on an env with
    ``action_space``; else :class:`AgentError` saying what breaks it."""
    if not isinstance(result, SearchResult):
        raise AgentError(f"a {type(result).__name__}, not a SearchResult")
    if not isinstance(result.found, bool | np.bool_):
        raise AgentError(f"found={result.found!r}, not true or false")
    evaluations = result.evaluations
    if (isinstance(evaluations, bool) or not isinstance(evaluations, int | np.integer)
            or evaluations < 0):
        raise AgentError(f"evaluations={evaluations!r}, not an integer >= 0")
    seconds = _real(result.seconds, "seconds")
    if not math.isfinite(seconds) or seconds < 0:
        raise AgentError(f"seconds={result.seconds!r}, not a finite number >= 0")
    _real(result.score, "score")  # NaN is allowed: an unscored answer
    if not result.found:
        return result
    rect = np.asarray(result.rectangle)
    if rect.dtype.kind not in "iuf" or rect.shape != (5,):
        raise AgentError(f"a rectangle of shape {rect.shape} ({rect.dtype}), not 5 numbers "
                         "[cx, cy, angle, width, height]")
    rect = rect.astype(np.float32)  # what the benchmark executes
    if not np.all(np.isfinite(rect)):
        raise AgentError(f"found=True with a non-finite rectangle {rect.tolist()}")
    low, high = action_space.low, action_space.high
    cx, cy, _, width, height = (float(v) for v in rect)
    if not (low[0] <= cx <= high[0] and low[1] <= cy <= high[1]):
        raise AgentError(f"a rectangle centred at ({cx:.1f}, {cy:.1f}), outside the "
                         f"{high[0] + 1:.0f}x{high[1] + 1:.0f} image")
    if not (low[3] <= width <= high[3] and low[4] <= height <= high[4]):
        raise AgentError(f"a rectangle {width:g} x {height:g} px, outside [{low[3]:g}, "
                         f"{high[3]:g}] x [{low[4]:g}, {high[4]:g}]")
    return result


def _real(value, name: str) -> float:
    if isinstance(value, bool | str | bytes):
        raise AgentError(f"{name}={value!r}, not a number")
    try:
        return float(value)  # numpy and torch scalars too
    except (TypeError, ValueError):
        raise AgentError(f"{name}={value!r}, not a number") from None
