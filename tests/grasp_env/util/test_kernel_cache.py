"""numba's kernel cache has a folder wherever the package is installed."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from grasp_env.util import kernel_cache

KERNEL = "import numba\n\n@numba.njit(cache=True)\ndef plus_one(x):\n    return x + 1\n"


def _package(root: Path, with_cache_module: bool) -> None:
    """A project laid out as this one is (agents beside grasp_env), whose kernel packages'
    __pycache__ folders cannot be made (a file holds each name: even root cannot write
    there)."""
    for package in kernel_cache.KERNEL_PACKAGES:
        folder = root.joinpath(*package.split("."))
        folder.mkdir(parents=True)
        (folder / "__init__.py").write_text("")
        (folder / "__pycache__").write_text("not a folder")
    (root / "agents" / "perception" / "kern.py").write_text(KERNEL)
    util = root / "grasp_env" / "util"
    util.mkdir(parents=True)
    for folder in (util.parent, util):
        (folder / "__init__.py").write_text("")
    shutil.copy(kernel_cache.__file__, util / "kernel_cache.py")
    (root / "agents" / "__init__.py").write_text(
        "from grasp_env.util import kernel_cache  # noqa: F401\n" if with_cache_module else "")


def _run(root: Path):
    blocked = root / "home-cache"
    blocked.write_text("a file where the user's cache folder would be")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(blocked), HOME=str(blocked), TMPDIR=str(root / "tmp"),
               PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    (root / "tmp").mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-c", "import agents.perception.kern as k; "
                           "print(k.plus_one(1))"], cwd=root, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow
def test_without_writable_folders_numba_refuses_and_the_fallback_caches(tmp_path):
    bare = tmp_path / "bare"
    _package(bare, with_cache_module=False)
    refused = _run(bare)
    assert refused.returncode != 0 and "no locator available" in refused.stderr

    fixed = tmp_path / "fixed"
    _package(fixed, with_cache_module=True)
    done = _run(fixed)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "2"
    cached = list((fixed / "tmp").rglob("*.nbi"))  # the kernel's index, in the fallback
    assert cached and all("pyramid-grasp-numba-" in str(p) for p in cached)


def test_configure_keeps_numba_choice_when_a_folder_is_writable(monkeypatch):
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    assert kernel_cache.configure() is None  # this checkout's __pycache__ is writable
    assert numba.config.CACHE_DIR == ""
    monkeypatch.setattr(numba.config, "CACHE_DIR", "/somewhere/set")
    monkeypatch.setattr(kernel_cache, "writable", lambda folder: False)
    assert kernel_cache.configure() is None  # NUMBA_CACHE_DIR wins
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    assert kernel_cache.configure() == kernel_cache.fallback_folder()
    assert numba.config.CACHE_DIR == str(kernel_cache.fallback_folder())
