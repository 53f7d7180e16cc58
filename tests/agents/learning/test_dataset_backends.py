"""python -m agents.dataset on a real local Ray instance: the local backend's files, byte for
byte, and an interrupted Ray run resumed on either backend without losing or redoing a shard."""

import os
import signal
import threading
import time
from dataclasses import replace

import pytest

from agents.learning import shards
from agents.learning.dataset import generate
from tests.agents.learning.backend_checks import assert_same_dataset

pytestmark = pytest.mark.slow  # every test here takes seconds: the slow tier (-m slow)


def test_ray_writes_the_local_backends_dataset(local_ray, local_reference, tmp_path):
    config = replace(local_reference, scenes=2, out=tmp_path / "ray", backend="ray", workers=2)
    stats = generate(config)
    assert stats["new_trials"] == 16
    # A shard depends on its scenes' seeds only, so these are the reference's first two.
    assert_same_dataset(config.out, local_reference.out, scenes=2)


def interrupt_when(path, timeout: float = 120.0) -> threading.Thread:
    """Press Ctrl-C (a real SIGINT to this process, as a terminal sends it: unlike
    ``_thread.interrupt_main`` it also breaks a blocking wait) as soon as ``path`` exists."""
    def watch():
        deadline = time.monotonic() + timeout
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    return watcher


@pytest.mark.parametrize("resume_on", ["local", "ray"])
def test_an_interrupted_ray_run_resumes_on_either_backend(local_ray, local_reference, tmp_path,
                                                          resume_on):
    # One shard at a time: the interrupt comes while the second is labelled, the third queued.
    config = replace(local_reference, out=tmp_path / "run", backend="ray", workers=1)
    # Python's own Ctrl-C handler, as in a fresh `python -m agents.dataset` (ray.init in the
    # fixture may have installed its own in this process).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        watcher = interrupt_when(shards.shard_path(config.out, 0))
        with pytest.raises(KeyboardInterrupt):
            generate(config)
            time.sleep(30)  # an interrupt arriving after the run ended lands here, not elsewhere
        watcher.join()
    finally:
        signal.signal(signal.SIGINT, previous)
    written = shards.finished_shards(config.out)
    assert 0 in written and 2 not in written
    assert not list(config.out.rglob("*.tmp"))  # only whole files
    stats = generate(replace(config, backend=resume_on, workers=2))
    assert stats["new_trials"] == 8 * (3 - len(written))
    assert_same_dataset(config.out, local_reference.out, scenes=3)
