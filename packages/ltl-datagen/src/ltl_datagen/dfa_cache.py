"""Compiled DFAs kept on disk between processes, for the compiles a corpus does not store.

Why: a corpus stores each formula's own DFA, but Craft runs its formulas in closer-until form,
compiled when an environment first serves them. At 16-20 elements that compile takes 2 s on
average (some minimal DFAs have over 1,000 states over 4,096 letters), so every process that
evaluates a Craft run, and every ``--resume`` of one, used to spend its first 10-20 minutes
recompiling the same formulas. The minimal DFA of a formula is canonical (a function of the
formula text and the proposition order), so a cached one never goes stale.

Where: ``$LTL_DFA_CACHE`` if set (``off`` disables the cache), else ``$XDG_CACHE_HOME`` or
``~/.cache``, under ``ltl-zero-shot/dfa/``. One ``.npz`` file per (formula, propositions), named by
a hash of both, written atomically; it is read with ``allow_pickle=False`` (plain arrays only) and
checked: a file that cannot be read or that holds another formula's DFA is recompiled and replaced,
with a warning.

:func:`load_arrays` and :func:`store_arrays` are that discipline for any other derived arrays kept
in the same folder (ltl-envs keeps the Craft map pools there, under ``pools/``).
"""

from __future__ import annotations

import hashlib
import io
import os
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from .automaton import DFA, compile_formula
from .files import atomic_write
from .formula import Formula

#: Bumped if the file layout changes (the DFAs themselves are canonical).
VERSION = 1


def cache_dir() -> Path | None:
    """The cache folder, or None when ``LTL_DFA_CACHE=off``."""
    chosen = os.environ.get("LTL_DFA_CACHE")
    if chosen is not None:
        return None if chosen.strip().lower() == "off" else Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "ltl-zero-shot" / "dfa"


def _key(text: str, props: tuple[str, ...]) -> str:
    return hashlib.sha256(f"v{VERSION}\n{text}\n{','.join(props)}".encode()).hexdigest()[:32]


def compile_cached(formula: Formula, propositions: tuple[str, ...]) -> DFA:
    """:func:`~ltl_datagen.automaton.compile_formula`, read from / written to the disk cache
    (and kept in memory, as compile_formula's results are)."""
    folder = cache_dir()
    if folder is None:
        return compile_formula(formula, propositions)
    return _compile(str(formula), tuple(propositions), folder)


@lru_cache(maxsize=65536)
def _compile(text: str, propositions: tuple[str, ...], folder: Path) -> DFA:
    path = folder / f"{_key(text, propositions)}.npz"
    if path.exists():
        dfa = _read(path, text, propositions)
        if dfa is not None:
            return dfa
    dfa = compile_formula(text, propositions)
    store_arrays(path, {"formula": np.array(text),
                        "propositions": np.array(dfa.propositions, dtype=str),
                        "table": dfa.table, "accepting": dfa.accepting})
    return dfa


def store_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as one compressed ``.npz`` atomically. A cache that cannot be written (a
    read-only or full disk) only costs the recomputation next time: warn, don't fail."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    try:
        atomic_write(path, lambda tmp: tmp.write_bytes(buf.getvalue()))
    except OSError as exc:
        warnings.warn(f"cache {path.parent}: cannot write ({exc.strerror or exc}); "
                      "set LTL_DFA_CACHE to another folder or to 'off'", stacklevel=3)


def load_arrays(path: Path, identity: str) -> dict[str, np.ndarray] | None:
    """The arrays of a file :func:`store_arrays` wrote with ``identity`` in its ``identity``
    entry, or None (with a warning) when it cannot be read or describes something else: a
    cache file is checked, never trusted. Read without pickle."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        if str(arrays.get("identity", "")) == identity:
            return arrays
        why = "it holds something else"
    except Exception as exc:  # any unreadable file is recomputed, never trusted
        why = f"it cannot be read ({type(exc).__name__}: {exc})"
    warnings.warn(f"cache file {path}: {why}; recomputing and replacing it", stacklevel=3)
    return None


def _read(path: Path, text: str, props: tuple[str, ...]) -> DFA | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            same = str(z["formula"]) == text and tuple(z["propositions"].tolist()) == props
            if same:
                return DFA(props, z["table"], z["accepting"])
        why = "it holds another formula's DFA"
    except Exception as exc:  # any unreadable file is recompiled, never trusted
        why = f"it cannot be read ({type(exc).__name__}: {exc})"
    warnings.warn(f"DFA cache file {path}: {why}; recompiling and replacing it", stacklevel=3)
    return None
