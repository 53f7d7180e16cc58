"""What every network weight file of the project checks first: that it is a readable torch
file holding a dict of the expected format, version and keys. The SAE, the CNN and the dense
network each check their own contents after this; errors name the file."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

SAE_FORMAT = "pyramid-grasp/sae-evaluator"
CNN_FORMAT = "pyramid-grasp/cnn-evaluator"
DENSE_FORMAT = "pyramid-grasp/dense-grasp-net"
FORMATS = {SAE_FORMAT: "sae", CNN_FORMAT: "cnn", DENSE_FORMAT: "dense"}
"""What each network weight file says it holds (its ``format``): the kind of network."""


class EvaluatorFileError(ValueError):
    """A network weight file is missing, unreadable, or does not match what is expected."""


def read_torch_file(path: Path, kind: str, error: type[Exception]) -> Any:
    """The object a torch weight file holds; ``error`` (naming ``path`` and ``kind``, e.g.
    "evaluator weight file") for a directory, a missing, empty or unreadable file."""
    if path.is_dir():
        raise error(f"{path}: is a directory, not an {kind}" if kind[0] in "aeiou"
                    else f"{path}: is a directory, not a {kind}")
    if not path.is_file():
        raise error(f"{path}: {kind} not found")
    if path.stat().st_size == 0:
        raise error(f"{path}: the {kind} is empty")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as failure:  # torch raises many types for corrupt/truncated files
        raise error(f"{path}: not a readable torch file (corrupt or truncated?): "
                    f"{failure}") from None


def check_header(payload: Any, path: Path, form: str, version: int, required: Sequence[str],
                 error: type[Exception]) -> dict:
    """``payload`` if it is a dict with every ``required`` key and ``form``/``version`` as its
    ``format``/``format_version``; ``error`` naming ``path`` otherwise."""
    if not isinstance(payload, dict):
        raise error(f"{path}: expected a dict, got {type(payload).__name__}")
    missing = [key for key in required if key not in payload]
    if missing:
        raise error(f"{path}: missing keys {missing}")
    if payload["format"] != form or payload["format_version"] != version:
        raise error(f"{path}: format {payload['format']!r} version "
                    f"{payload['format_version']!r}, expected {form!r} version {version}")
    return payload


def file_kind(path: Path) -> str | None:
    """The kind of network (:data:`FORMATS`: ``"sae"``, ``"cnn"`` or ``"dense"``) the weight
    file at ``path`` says it holds; None when it names none of them (its own loader's
    checks then say what is wrong).

    Raises:
        EvaluatorFileError: Not a readable torch file.
    """
    payload = read_torch_file(path, "evaluator weight file", EvaluatorFileError)
    form = payload.get("format") if isinstance(payload, dict) else None
    return FORMATS.get(form) if isinstance(form, str) else None
