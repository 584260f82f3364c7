"""Every test process gets its own empty DFA cache (ltl_datagen.dfa_cache), so that no test reads
DFAs another run left on this machine and none writes into the user's ~/.cache.

``LTL_DFA_CACHE=off`` in the environment is kept: mutation testing (scripts/mutation.py) runs
every mutant's tests in one pytest session, and a cache filled under one mutant (DFAs, Craft map
pools) would serve its results to the next, whose source hash is the same (mutmut's trampolines
hold every mutant in one file)."""

from __future__ import annotations

import os
import shutil
import tempfile

_CACHE: list[str] = []


def pytest_configure(config) -> None:
    if os.environ.get("LTL_DFA_CACHE", "").strip().lower() == "off":
        return
    _CACHE.append(tempfile.mkdtemp(prefix="ltl-dfa-cache-"))
    os.environ["LTL_DFA_CACHE"] = _CACHE[0]


def pytest_unconfigure(config) -> None:
    for folder in _CACHE:
        shutil.rmtree(folder, ignore_errors=True)
