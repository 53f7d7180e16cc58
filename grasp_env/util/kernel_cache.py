"""Where numba keeps the compiled kernels of the agents between processes.

Every kernel is ``numba.njit(cache=True)``: numba writes it beside its source (the
``__pycache__`` of a clone) or, where that is read-only (a system-wide install), into the
user's cache folder (``~/.cache/numba``). Where neither is writable (a read-only install
run by a user without a writable home, as in some containers) numba refuses to decorate a
cached function at all, and importing the package would fail; the kernels then go to a
folder under the system's temporary directory. ``NUMBA_CACHE_DIR``, when set, always wins
(numba reads it itself).
"""

from __future__ import annotations

import getpass
import os
import tempfile
from pathlib import Path

import numba
from numba.misc.appdirs import AppDirs

# The packages holding numba kernels (their __pycache__ is numba's first choice), beside
# grasp_env wherever the project is installed: grasp_env holds the hand's kernel
# (hand_kernel.py), which only agents import, after this module has run.
KERNEL_PACKAGES = ("agents.perception", "agents.search", "grasp_env")
PROJECT_ROOT = Path(__file__).resolve().parents[2]


def writable(folder: Path) -> bool:
    """Whether ``folder`` exists or can be made, and takes a new file (numba's own test)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def fallback_folder() -> Path:
    """The folder used when numba has none of its own: per user, under the temp directory."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):  # no name for this uid (containers)
        user = str(os.getuid()) if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"pyramid-grasp-numba-{user}"


def configure() -> Path | None:
    """Point numba at :func:`fallback_folder` when it has no writable cache folder of its
    own; returns the folder chosen then, None when numba's own choice stands."""
    if numba.config.CACHE_DIR:
        return None
    if all(writable(PROJECT_ROOT.joinpath(*package.split("."), "__pycache__"))
           for package in KERNEL_PACKAGES):
        return None
    if writable(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)):
        return None
    folder = fallback_folder()
    numba.config.CACHE_DIR = str(folder)
    return folder


# On import, before any kernel of the agents is decorated (agents/__init__.py imports this
# module first): a decorator without a cache folder raises.
CHOSEN = configure()
