"""Output paths: refuse one that cannot be written before spending minutes on what goes in it."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import LtlAgentError


def check_writable(path: Path) -> None:
    """:class:`LtlAgentError` unless ``path`` can be created (or replaced) as a file."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise LtlAgentError(f"{path} is a directory; give a file name")
    if not parent.is_dir():
        raise LtlAgentError(f"cannot write {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise LtlAgentError(f"cannot write {path}: the directory {parent} is not writable")
