"""agents.stages: the public hook that times a search's stages."""

import threading
import time

import numpy as np
import pytest

from agents.search import make
from agents.stages import STAGES, StageTimes, recording, timed
from tests.agents.search.synthetic import observation


def test_each_call_counts_once():
    times = StageTimes()

    def inner():
        time.sleep(0.02)

    def outer():
        time.sleep(0.01)
        times.timed("clearance", inner)

    started = time.perf_counter()
    times.timed("candidates", outer)
    elapsed = time.perf_counter() - started
    # Each call's own time: the inner sleep is the clearance stage's, not also the outer's.
    assert times.seconds["candidates"] >= 0.01 and times.seconds["clearance"] >= 0.02
    assert times.total() <= elapsed
    times.reset()
    assert times.total() == 0


def test_unknown_stage_is_refused():
    with pytest.raises(ValueError, match="unknown search stage 'sorting'"):
        StageTimes().timed("sorting", int)


def test_nothing_is_recorded_outside_a_recording_or_on_another_thread():
    assert timed("network", lambda x: x + 1, 1) == 2  # no recording: a plain call
    with recording() as times:
        worker = threading.Thread(target=timed, args=("network", time.sleep, 0.02))
        worker.start()
        worker.join()
        assert times.total() == 0  # the worker thread records nothing
        assert timed("features", sum, [1, 2]) == 3
    assert times.seconds["features"] > 0
    timed("features", time.sleep, 0.01)  # after the block: not recorded
    assert times.seconds["features"] < 0.01


@pytest.mark.parametrize("spec, evaluator", [
    ("global", None), ("pyramid-3", None), ("cascade", None),
    pytest.param("pyramid-3", "cnn", marks=pytest.mark.slow)])
def test_a_recorded_search_reports_every_stage_and_finds_the_same(spec, evaluator):
    agent = make(spec, evaluator=evaluator)
    agent.load()
    obs = observation()
    plain = agent.search(obs)
    with recording() as times:
        recorded = agent.search(obs)
    np.testing.assert_array_equal(recorded.rectangle, plain.rectangle)
    assert recorded.score == plain.score and recorded.evaluations == plain.evaluations
    assert set(times.seconds) == set(STAGES)
    # The CNN reads no channel map: its crops are its features.
    unused = {"channel maps"} if evaluator == "cnn" else set()
    for stage in STAGES:
        assert (times.seconds[stage] > 0) == (stage not in unused), stage
    assert times.total() <= recorded.seconds
