"""Writing files so that a reader (or an interrupted run) never sees half of one, and output
folders that two runs cannot share by accident."""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


def write_atomically(path: str | os.PathLike, content: bytes | str | Callable[[BinaryIO], object]
                     ) -> Path:
    """Write ``content`` to ``path`` through a temporary file beside it, then rename it over.

    ``content`` is bytes, text (UTF-8) or a function that writes into the binary file it is
    given (``lambda f: np.savez(f, ...)``). The file is flushed to disk before the rename,
    so ``path`` holds the old content or the new, never a part; the temporary file is
    removed on any error (Ctrl-C included). Missing parent directories are created; the file
    is readable by all (mkstemp's are private, and results and assets are for sharing).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            if callable(content):
                content(file)
            else:
                file.write(content.encode() if isinstance(content, str) else content)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


class DirectoryInUse(ValueError):
    """Another process holds the lock of an output directory (see :func:`exclusive_lock`)."""


def check_output_dir(path: str | os.PathLike, option: str = "--out") -> None:
    """Raise ValueError, naming ``option``, unless ``path`` is or can become a writable folder.

    Checked before a command starts its work, so that a path that is a file, lies under a
    file or in a folder it may not write says so in one line instead of failing later.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise ValueError(f"{option} {path} is a file, not a directory")
        parent = path
        while not parent.exists():  # the nearest existing folder is where it gets created
            if parent.is_symlink():
                raise ValueError(f"{option} {path}: {parent} is a dangling symbolic link")
            parent = parent.parent
    except OSError as error:  # e.g. a permission error on a folder on the way
        raise ValueError(f"{option} {path} cannot be used: {error}") from None
    if not parent.is_dir():
        raise ValueError(f"{option} {path} cannot be made: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: {parent} is not writable")


@contextmanager
def exclusive_lock(path: str | os.PathLike, what: str = "another run") -> Iterator[Path]:
    """Hold an exclusive lock on the file ``path`` (created if missing) while inside.

    Raises :class:`DirectoryInUse` at once if another process holds it. It is an
    ``flock``, which the kernel releases when its holder exits however it ends, so a lock
    file left by a killed run blocks nothing; the file is kept (deleting it would let a
    third process lock a new file while a second still holds the old one).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
        raise ValueError(f"cannot create the lock file {path}: {error}") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(handle, 64, 0).decode(errors="replace").strip()
            raise DirectoryInUse(
                f"{path.parent} is in use by {what} (pid {holder or '?'} holds {path}); "
                "wait for it to finish or use another directory"
            ) from None
        os.ftruncate(handle, 0)  # the holder's pid, for the message above
        os.pwrite(handle, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(handle)  # releases the lock
