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
import warnings

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
if os.environ.get("MUJOCO_GL") == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

# MuJoCo refuses a MUJOCO_GL it does not know at import ("invalid value"), deep in any
# module's imports. Such a value is kept (children see what the user set) but MuJoCo is
# imported with rendering off, so that physics works and the first renderer says the fix.
BACKENDS = ("egl", "glfw", "osmesa", "glx")
_unknown_backend = None
if os.environ.get("MUJOCO_GL", "").lower().strip() not in (*BACKENDS, "", "enable", "enabled",
                                                           "on", "true", "1", "disable",
                                                           "disabled", "off", "false", "0"):
    _unknown_backend = os.environ["MUJOCO_GL"]
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401  (read MUJOCO_GL once, now)
    finally:
        os.environ["MUJOCO_GL"] = _unknown_backend

_context_created = False
_forked_after_context = False
_renderer_worked = False  # check_renderer() made one in this process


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


class RendererUnavailable(ValueError):
    """MuJoCo cannot render with this process's ``MUJOCO_GL`` (a bad setting, so a
    ValueError: the command lines print it as their one ``error:`` line)."""


def make_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer`` of ``model``, or :class:`RendererUnavailable` saying in one line
    which backend failed and what to set (the backends fail deep inside MuJoCo or PyOpenGL,
    with messages that do not name the variable)."""
    import mujoco

    renderer_allowed()
    if _unknown_backend is not None:
        raise RendererUnavailable(f"MUJOCO_GL={_unknown_backend!r} is not a MuJoCo backend "
                                  f"({', '.join(BACKENDS)}); set MUJOCO_GL=egl (headless "
                                  "rendering, with or without a GPU)")
    try:
        with warnings.catch_warnings():  # GLFW warns of its own failure too: say it once
            warnings.filterwarnings("ignore", module="glfw")
            return mujoco.Renderer(model, height, width)
    except Exception as error:  # FatalError, RuntimeError, PyOpenGL's NullFunctionError...
        backend = os.environ.get("MUJOCO_GL")
        cause = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        fix = ("set MUJOCO_GL=egl (headless rendering, with or without a GPU)"
               if backend != "egl" else "check that EGL (libEGL, Mesa) is installed")
        raise RendererUnavailable(f"MuJoCo cannot render with MUJOCO_GL={backend!r} "
                                  f"({cause}); {fix}") from None


def check_renderer() -> None:
    """Raise :class:`RendererUnavailable` now if this process cannot render: a command line
    that renders in its workers calls it before any work, so that a bad ``MUJOCO_GL`` is
    its one ``error:`` line rather than a worker's traceback. Once one renderer was made,
    the backend is known to work (MuJoCo read ``MUJOCO_GL`` at import): later calls only
    check for a fork (a context costs about 0.2 s, and tests run many commands a process)."""
    global _renderer_worked
    if _renderer_worked:
        renderer_allowed()
        return
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    make_renderer(model, 1, 1).close()
    _renderer_worked = True
