"""Compile every numba kernel of the package into numba's disk cache: ``python -m
agents.warm_up`` (setup.sh runs it).

A fresh clone has no compiled kernels: the first search of each kind compiles them (tens of
seconds on 2 cores), so a benchmark's first scene would cost many times a later one. This
runs what a first run would, once, at set-up; later processes load the kernels from the
cache (numba's ``__pycache__`` beside the sources, see :mod:`grasp_env.util.kernel_cache`).
"""

from __future__ import annotations

import time

from agents.search.warm_up import warm_up_observation

# The agents whose searches, between them, reach every compiled kernel of the package: the
# grid searches on the SAE (with and without the finger-clearance check), the CNN's grasp
# crops and the dense network's channel maps.
KERNEL_AGENTS = (
    ("global", {}),
    ("global", {"clearance": False}),
    ("cascade", {}),
    ("pyramid-3", {}),
    ("pyramid-3", {"evaluator": "cnn"}),
    ("dense", {}),
)


def compile_kernels() -> list[str]:
    """Compile every numba kernel of the package into numba's disk cache, as a first run
    would: :meth:`~agents.search.base.SearchAgent.load` and one search of
    :func:`warm_up_observation` for each of :data:`KERNEL_AGENTS`. A later process then
    loads the kernels (milliseconds) instead of compiling them (tens of seconds). Returns
    the qualified names of the kernels compiled (none where the cache was already full)."""
    from numba.core import event

    from agents.search.registry import make

    compiled: list[str] = []

    class _Recorder(event.Listener):
        def on_start(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)

        def on_end(self, ev):
            pass

    with event.install_listener("numba:compile", _Recorder()):
        for name, kwargs in KERNEL_AGENTS:
            agent = make(name, **kwargs)
            agent.load()
            agent.search(warm_up_observation())  # load() skips a class it has warmed
    return compiled


def main() -> None:
    """``python -m agents.warm_up``: :func:`compile_kernels` (setup.sh runs it)."""
    t0 = time.perf_counter()
    compiled = compile_kernels()
    print(f"warm-up: {len(compiled)} numba kernels compiled into the cache in "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
