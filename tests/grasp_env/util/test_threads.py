"""grasp_env.util.threads: the same thread settings, and no warning, whoever imported torch
first."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]  # the checkout: "import agents" finds agents/

SEARCH = """
import json
{imports}
import numpy as np
from agents import make
from agents.evaluators import PatchFeatureEvaluator, load_default
from grasp_env.util.threads import thread_settings
from tests.agents.search.synthetic import observation


class Probe:
    # Records torch's thread count inside every evaluator call.
    def __init__(self):
        self.inner, self.seen = load_default("main"), set()
        self.input_dim = self.inner.input_dim

    def score(self, features):
        self.seen.add(torch.get_num_threads())
        return self.inner.score(features)


probe = Probe()
result = make("pyramid-3", evaluator=PatchFeatureEvaluator(probe)).search(observation())
assert result.evaluations > 0 and np.isfinite(result.score)
settings = thread_settings()
settings["torch_threads_seen_while_scoring"] = sorted(probe.seen)
print("SETTINGS " + json.dumps(settings))
"""

ORDERS = {"torch first": "import torch\nimport agents",
          "agents first": "import agents\nimport torch"}


def settings_after_a_search(imports: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-c",
                           SEARCH.format(imports=imports)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    line = next(x for x in done.stdout.splitlines() if x.startswith("SETTINGS "))
    return json.loads(line[len("SETTINGS "):])


@pytest.fixture(scope="module")
def settings():
    return {order: settings_after_a_search(code) for order, code in ORDERS.items()}


@pytest.mark.slow
def test_both_orders_search_with_the_same_thread_settings(settings):
    torch_first, agents_first = settings["torch first"], settings["agents first"]
    assert torch_first.pop("torch_loaded_before_agents") is True
    assert agents_first.pop("torch_loaded_before_agents") is False
    assert torch_first == agents_first
    assert torch_first["torch_threads_seen_while_scoring"] == [1]
    assert torch_first["OMP_WAIT_POLICY"] is None  # agents chooses no wait policy


def test_scoring_restores_the_users_torch_threads():
    import torch

    from grasp_env.util.threads import single_threaded_torch

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with single_threaded_torch():
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_split_scoring_gives_the_scores_of_one_call():
    import numpy as np
    import torch

    from agents.evaluators import load_default
    from grasp_env.util import threads

    evaluator = load_default("main")
    features = np.random.default_rng(0).normal(size=(1501, evaluator.input_dim)).astype(
        np.float32)
    with threads.single_threaded_torch():
        whole = evaluator.score(features)
    split = threads.score_rows(evaluator, features)
    assert min(threads.SCORING_WORKERS, len(features) // threads.PARALLEL_MIN_ROWS) >= 2 or \
        threads.SCORING_WORKERS == 1
    np.testing.assert_array_equal(split, whole)
    # The workers set their own torch thread count; the process keeps the caller's.
    import threading

    seen = []
    worker = threading.Thread(target=lambda: seen.append(torch.get_num_threads()))
    worker.start()
    worker.join()
    assert seen == [torch.get_num_threads()]
    with threads.single_threaded_torch():
        few = evaluator.score(features[:10])
    np.testing.assert_array_equal(threads.score_rows(evaluator, features[:10]), few)


def test_a_pyramid_layer_sized_batch_is_split_and_scores_as_one_call(monkeypatch):
    """A top layer's few hundred rows are split too, never with a last part of a few rows
    (which would take another kernel and other last bits)."""
    import numpy as np

    from agents.evaluators import load_default
    from grasp_env.util import threads

    evaluator = load_default("main")
    features = np.random.default_rng(1).normal(size=(700, evaluator.input_dim)).astype(
        np.float32)
    calls = []

    class Counted:
        def score(self, rows):
            calls.append(len(rows))
            return evaluator.score(rows)

    for workers in (2, 4):
        monkeypatch.setattr(threads, "SCORING_WORKERS", workers)
        monkeypatch.setattr(threads, "_POOL", None)
        for rows in (131, 177, 260, 700):
            calls.clear()
            with threads.single_threaded_torch():
                whole = evaluator.score(features[:rows])
            np.testing.assert_array_equal(threads.score_rows(Counted(), features[:rows]), whole)
            assert sum(calls) == rows and min(calls) >= threads.ROW_ALIGNMENT
            assert len(calls) == min(workers, rows // threads.ROW_ALIGNMENT)


def test_a_finer_alignment_splits_a_batch_evenly(monkeypatch):
    """An evaluator that pads its own passes (the CNN) splits at its finer rounding."""
    import numpy as np

    from grasp_env.util import threads

    monkeypatch.setattr(threads, "SCORING_WORKERS", 2)
    monkeypatch.setattr(threads, "_POOL", None)
    calls = []

    class Counted:
        def score(self, rows):
            calls.append(len(rows))
            return rows.astype(np.float32)

    for rows, parts in ((581, [288, 293]), (22, [8, 14]), (15, [15])):
        calls.clear()
        out = threads.score_rows(Counted(), np.arange(rows), min_rows=8, alignment=8)
        np.testing.assert_array_equal(out, np.arange(rows))
        assert sorted(calls) == parts  # (the parts run at once, in either order)
    calls.clear()
    threads.score_rows(Counted(), np.arange(581), min_rows=64)  # the default: 64-row blocks
    assert sorted(calls) == [256, 325]


def test_run_parts_runs_all_but_the_last_part_on_the_workers_at_once():
    import threading

    from grasp_env.util import threads

    barrier = threading.Barrier(2, timeout=30)  # both parts must be running at once
    seen = []

    def part(start, stop):
        seen.append((start, stop, threading.current_thread().name))
        barrier.wait()
        return list(range(start, stop))

    results = threads.run_parts(part, [0, 3, 7])
    assert results == [[0, 1, 2], [3, 4, 5, 6]]  # in order, whichever finished first
    by_part = {(a, b): name for a, b, name in seen}
    assert by_part[(0, 3)].startswith("scoring")
    assert by_part[(3, 7)] == threading.current_thread().name


def test_run_parts_in_a_worker_or_on_the_calling_thread_only_runs_the_parts_in_turn():
    import threading

    from grasp_env.util import threads

    names = []

    def part(start, stop):
        names.append(threading.current_thread().name)
        return stop - start

    with threads.calling_thread_only():
        assert threads.run_parts(part, [0, 2, 5, 9]) == [2, 3, 4]
    assert set(names) == {threading.current_thread().name}
    assert not threads.in_worker()
    # A part that splits again runs its own parts in turn (no worker waits on another).
    nested = threads.run_parts(lambda a, b: threads.run_parts(part, [a, a + 1, b]), [0, 4, 8])
    assert nested == [[1, 3], [1, 3]]


def test_a_part_that_raises_raises_after_every_part_finished():
    import time

    from grasp_env.util import threads

    finished = []

    def part(start, stop):
        if start == 4:  # the calling thread's part fails at once
            raise ValueError("bad part")
        time.sleep(0.2)
        finished.append(start)

    with pytest.raises(ValueError, match="bad part"):
        threads.run_parts(part, [0, 4, 8])
    assert finished == [0]


@pytest.mark.parametrize("count,parts,alignment", [(10, 2, 1), (9, 4, 1), (700, 2, 64),
                                                   (131, 4, 64), (1, 2, 1), (0, 2, 1)])
def test_part_bounds_cover_the_range_in_order(count, parts, alignment):
    from grasp_env.util.threads import part_bounds

    bounds = part_bounds(count, parts, alignment)
    assert bounds[0] == 0 and bounds[-1] == count
    assert all(a <= b for a, b in zip(bounds, bounds[1:], strict=False))
    lengths = [b - a for a, b in zip(bounds, bounds[1:], strict=False)]
    assert all(length % alignment == 0 for length in lengths[:-1])
    assert len(lengths) <= max(1, parts)
