"""Headless OpenGL for MuJoCo: pick the backend before MuJoCo loads, and refuse to render
in a process forked after a GL context existed.

MuJoCo reads ``MUJOCO_GL`` once, at import. With no display (CI, servers) the only backend
that works is EGL (Mesa's llvmpipe on CPU machines). A value the user set is always
honoured.

A process forked after its parent created an EGL context inherits the driver's state but
not its threads: the child's first render hangs forever. That is what
``gym.make_vec(..., vectorization_mode="async")`` does by default on Linux (it forks) once
any env has rendered in the process, so such a child fails at once, naming the fix.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
if os.environ.get("MUJOCO_GL") == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

_context_created = False
_forked_after_context = False


def _after_fork_in_child() -> None:
    global _forked_after_context
    _forked_after_context = _forked_after_context or _context_created


os.register_at_fork(after_in_child=_after_fork_in_child)


def renderer_allowed() -> None:
    """Raise if this process cannot create a GL context (see the module docstring); else note
    that one is about to exist."""
    global _context_created
    if _forked_after_context:
        raise RuntimeError(
            "this process was forked after its parent had created an OpenGL context, so it "
            "cannot render (EGL would hang). Start worker processes with the 'spawn' "
            "context, e.g. gym.make_vec(id, n, vectorization_mode='async', "
            "vector_kwargs={'context': 'spawn'})")
    _context_created = True
