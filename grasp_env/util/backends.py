"""One task per scene, on this machine's processes or on a Ray cluster, results as they finish.

The dataset command and the comparison both split their work into independent tasks (a
shard of scenes, an (object, seed) scene) whose output depends only on the task's own
arguments (explicit seeds), and both write every file in the driver. This module runs those
tasks and hands each result back to the driver once, in the order the tasks finish:

* ``local``: one worker, in this process; more, a ``ProcessPoolExecutor`` with the *spawn*
  context (a process forked after a GL context exists cannot render and hangs);
* ``ray``: Ray tasks (``pip install ".[ray]"``), on a local instance or the cluster at
  ``address``; a worker that dies is replaced and its task run again (``max_retries``), and
  workers render headless (``MUJOCO_GL=egl``) whatever their node's environment says.

``workers`` is the number of tasks running at once on either backend; on a cluster, pass the
number of CPUs it has. A worker process keeps what the task function caches between tasks
(the envs it built), which is sound because every task resets its scene from its seed.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import multiprocessing
import os
import re
import socket
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

BACKENDS = ("local", "ray")
RAY_MISSING = '--backend ray needs Ray: pip install ".[ray]"'
MAX_RETRIES = 3
"""Times a task is run again after its worker died (Ray), or a broken local pool restarted."""
WORKER_ENV = {"MUJOCO_GL": "egl"}
"""Set in every Ray worker: cluster nodes have no display."""
KILL_HOOK_ENV = "PYRAMID_GRASP_KILL_FIRST_ATTEMPT"
"""Test hook, off unless set: a path; the first task attempt in a worker process that finds
no file there creates it and exits at once, as a worker lost mid-task does. The tests use it
to check that the retry loses and duplicates nothing. Never applied in the driver process
(``--backend local --workers 1``), which it would kill."""


def check_backend(backend: str, address: str | None) -> None:
    """Raise ValueError, in one line, on a backend that cannot run (before any work starts).

    A Ray ``address`` must be ``auto`` or ``HOST:PORT`` (optionally ``ray://HOST:PORT``), and
    the host must answer on that port within :data:`CONNECT_TIMEOUT_S`: Ray itself retries a
    dead address for minutes.
    """
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "ray":
        _import_ray()
        if address is not None:
            _check_ray_address(address)
    elif address is not None:
        raise ValueError("--address names a Ray cluster: it needs --backend ray")


CONNECT_TIMEOUT_S = 5.0
"""How long a Ray head may take to accept a TCP connection before the address is refused."""
_HOST = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?)$")


def _check_ray_address(address: str) -> None:
    """Refuse, in one line, an address that is malformed or where nothing listens."""
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"--address must be 'auto' or HOST:PORT, got {address!r}")
    if address == "auto":
        return  # Ray looks the running cluster up itself, and says so at once if there is none
    target = address.removeprefix("ray://")
    host, sep, port_text = target.rpartition(":")
    if not sep or not _HOST.match(host) or not port_text.isdigit():
        raise ValueError(f"--address must be 'auto' or HOST:PORT, got {address!r}")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise ValueError(f"--address {address!r}: port {port} is not in 1-65535")
    try:
        with socket.create_connection((host.strip("[]"), port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as error:
        raise ValueError(f"--address {address!r}: no Ray head answers there "
                         f"({error.strerror or error}); start one with "
                         f"'ray start --head --port={port}' or check the address") from None


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError(RAY_MISSING) from None
    if not callable(getattr(ray, "init", None)):
        # A folder named ray/ (Ray's own session folder, say) on sys.path shadows the package.
        where = list(getattr(ray, "__path__", [])) or getattr(ray, "__file__", "?")
        raise ValueError(f"{RAY_MISSING} ('import ray' found only the folder {where}, "
                         "not the Ray package)") from None
    return ray


def run_tasks(
    function: Callable[[Any], Any],
    payloads: Sequence[Any],
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
) -> Iterator[tuple[int, Any]]:
    """Run ``function(payload)`` for every payload; yield ``(index, result)`` as each finishes.

    Every index is yielded exactly once. ``function`` must be a module-level function the
    workers can import (one in a script run as ``__main__`` is imported under its package
    name, e.g. ``benchmarks.compare_search``). An exception raised by a task propagates
    (tasks are not retried on errors, only on lost workers). Use the iterator inside
    ``contextlib.closing``: closing it (or an interrupt) cancels the tasks not yet finished
    and stops the workers it started.
    """
    check_backend(backend, address)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if (workers == 1 and backend == "local") or not payloads:
        return _run_in_process(function, payloads)
    reference = task_reference(function)
    if backend == "ray":
        return _run_on_ray(reference, payloads, workers, address)
    return _run_on_pool(reference, payloads, workers)


def task_reference(function: Callable) -> tuple[str, str]:
    """``(module, name)`` by which a worker imports ``function``.

    A function of the script being run (module ``__main__``) is looked up under the module
    name that file has inside its package, so that workers (which have another ``__main__``)
    find it; raises ValueError if it has none.
    """
    module, name = function.__module__, function.__qualname__
    if "<" in name:  # a lambda or a function defined inside another
        raise ValueError(f"{name} cannot run in a worker: define it at a module's top level")
    if module != "__main__":
        return module, name
    main = sys.modules["__main__"]
    spec = getattr(main, "__spec__", None)
    if spec is not None and spec.name:  # python -m package.module
        return spec.name, name
    path = Path(main.__file__).resolve()
    parts = [path.stem]
    folder = path.parent
    while (folder / "__init__.py").is_file():
        parts.insert(0, folder.name)
        folder = folder.parent
    dotted = ".".join(parts)
    found = importlib.util.find_spec(dotted) if len(parts) > 1 else None
    if found is None or not found.origin or Path(found.origin).resolve() != path:
        raise ValueError(f"{path} is not an importable module, so workers cannot run "
                         f"{name}: install the project (pip install -e .) or use python -m")
    return dotted, name


def run_in_worker(reference: tuple[str, str], payload: Any) -> Any:
    """A worker's entry point: import the task function by ``reference`` and run it."""
    _kill_hook()
    module, name = reference
    function = importlib.import_module(module)
    for attribute in name.split("."):
        function = getattr(function, attribute)
    return function(payload)


def _kill_hook() -> None:
    marker = os.environ.get(KILL_HOOK_ENV)
    if not marker:
        return
    try:  # O_EXCL: of two workers starting at once, exactly one dies
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    except FileExistsError:
        return
    os._exit(1)


def _run_in_process(function, payloads) -> Iterator[tuple[int, Any]]:
    for index, payload in enumerate(payloads):
        yield index, function(payload)


def _run_on_pool(reference, payloads, workers: int) -> Iterator[tuple[int, Any]]:
    """A spawn-context process pool; a pool broken by a dead worker is replaced (at most
    :data:`MAX_RETRIES` times) and the tasks it had not finished are submitted again."""
    context = multiprocessing.get_context("spawn")
    remaining = set(range(len(payloads)))
    restarts = 0
    while remaining:
        pool = ProcessPoolExecutor(workers, mp_context=context)
        broken = False
        try:
            futures = {pool.submit(run_in_worker, reference, payloads[i]): i
                       for i in sorted(remaining)}
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in sorted(finished, key=futures.get):
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    remaining.discard(futures[future])
                    yield futures[future], result
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if broken:
            restarts += 1
            if restarts > MAX_RETRIES:
                raise RuntimeError(f"local worker processes died {restarts} time(s); giving up "
                                   f"with {len(remaining)} task(s) not done")


def _run_on_ray(reference, payloads, workers: int, address) -> Iterator[tuple[int, Any]]:
    """Ray tasks, at most ``workers`` in flight; connects to (or starts) Ray if the caller has
    not, and shuts down only what it started."""
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, include_dashboard=False, logging_level=logging.WARNING)
        except ConnectionError as error:  # address="auto" with no cluster running, say
            raise ValueError(f"--backend ray: cannot connect to Ray at {address!r}: "
                             f"{str(error).splitlines()[0]}") from None
    env = dict(WORKER_ENV)
    if os.environ.get(KILL_HOOK_ENV):  # the test hook reaches workers on every node
        env[KILL_HOOK_ENV] = os.environ[KILL_HOOK_ENV]
    task = ray.remote(run_in_worker).options(
        num_cpus=1, max_retries=MAX_RETRIES, runtime_env={"env_vars": env})
    queue = iter(range(len(payloads)))
    in_flight: dict = {}
    try:
        for i in queue:
            in_flight[task.remote(reference, payloads[i])] = i
            if len(in_flight) >= workers:
                break
        while in_flight:
            finished, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in finished:
                index = in_flight.pop(ref)
                result = ray.get(ref)
                following = next(queue, None)  # keep the workers busy before handing over
                if following is not None:
                    in_flight[task.remote(reference, payloads[following])] = following
                yield index, result
    finally:
        for ref in in_flight:
            ray.cancel(ref)
        if started:
            ray.shutdown()
