"""Every test process gets its own empty DFA cache (ltl_datagen.dfa_cache), so that no test reads
DFAs another run left on this machine and none writes into the user's ~/.cache."""

from __future__ import annotations

import os
import shutil
import tempfile

_CACHE: list[str] = []


def pytest_configure(config) -> None:
    _CACHE.append(tempfile.mkdtemp(prefix="ltl-dfa-cache-"))
    os.environ["LTL_DFA_CACHE"] = _CACHE[0]


def pytest_unconfigure(config) -> None:
    for folder in _CACHE:
        shutil.rmtree(folder, ignore_errors=True)
