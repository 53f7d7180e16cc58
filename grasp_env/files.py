"""Writing files so that a reader (or an interrupted run) never sees half of one."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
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

