"""Atomic file writes, shared by every package of the project.

A corpus, a generation shard, a checkpoint, a results file or a figure is written to a temporary
file in the target's folder and renamed over the target (``os.replace`` is atomic on POSIX and
Windows), so an interrupted job leaves either the old file or the new one, never a torn one.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file next to ``path``, then move it into place.

    The temporary name keeps ``path``'s suffix, for writers that pick a format from it
    (matplotlib's ``savefig``, Pillow's ``save``). The file gets the permissions a plain ``open``
    would give it (``mkstemp`` makes it owner-only), or those of the file it replaces. On any
    error the temporary file is removed and the target is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, _mode_for(path))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _read_umask() -> int:
    # os.umask can only be read by setting it; done once, at import, before any worker threads
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


_UMASK = _read_umask()


def _mode_for(path: Path) -> int:
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_UMASK
