"""The on-disk DFA cache: a second process reads what the first compiled, and a damaged, foreign
or unwritable cache never gives a wrong DFA (it is recompiled, with a warning)."""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen import automaton, dfa_cache
from ltl_datagen.formula import parse

PROPS = ("a", "b", "c")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LTL_DFA_CACHE", str(tmp_path / "dfa"))
    dfa_cache._compile.cache_clear()
    yield tmp_path / "dfa"
    dfa_cache._compile.cache_clear()


def _fresh_process(monkeypatch):
    """Forget every in-memory result and forbid compiling: what a new process reading the cache
    would see."""
    dfa_cache._compile.cache_clear()

    def refuse(*args, **kwargs):
        raise AssertionError("compiled instead of reading the cache")

    monkeypatch.setattr(dfa_cache, "compile_formula", refuse)


def _same(x, y):
    return (x.propositions == y.propositions and np.array_equal(x.table, y.table)
            and np.array_equal(x.accepting, y.accepting))


def test_a_compiled_dfa_is_read_back_by_the_next_process(cache, monkeypatch):
    f = parse("G(a -> F b) & (c U b)")
    want = automaton.compile_formula(f, PROPS)
    first = dfa_cache.compile_cached(f, PROPS)
    assert _same(first, want)
    assert len(list(cache.glob("*.npz"))) == 1
    _fresh_process(monkeypatch)
    assert _same(dfa_cache.compile_cached(f, PROPS), want)
    # another proposition order is another DFA, another file
    monkeypatch.setattr(dfa_cache, "compile_formula", automaton.compile_formula)
    other = dfa_cache.compile_cached(f, ("c", "b", "a"))
    assert len(list(cache.glob("*.npz"))) == 2 and not _same(other, want)


def test_damaged_or_foreign_files_are_recompiled_and_replaced(cache, monkeypatch):
    f, g = parse("F(a & X b)"), parse("G !a")
    want = automaton.compile_formula(f, PROPS)
    dfa_cache.compile_cached(f, PROPS)
    (file,) = cache.glob("*.npz")
    file.write_bytes(b"not a zip file")
    dfa_cache._compile.cache_clear()
    with pytest.warns(UserWarning, match="cannot be read.*recompiling"):
        assert _same(dfa_cache.compile_cached(f, PROPS), want)
    _fresh_process(monkeypatch)
    assert _same(dfa_cache.compile_cached(f, PROPS), want)  # the file was replaced
    # a file holding g's DFA under f's name (a hash collision, or a copied file)
    monkeypatch.setattr(dfa_cache, "compile_formula", automaton.compile_formula)
    dfa_cache.compile_cached(g, PROPS)
    (g_file,) = set(cache.glob("*.npz")) - {file}
    file.write_bytes(g_file.read_bytes())
    dfa_cache._compile.cache_clear()
    with pytest.warns(UserWarning, match="holds another formula's DFA"):
        assert _same(dfa_cache.compile_cached(f, PROPS), want)


def test_off_and_unwritable_caches_still_compile(tmp_path, monkeypatch):
    f = parse("a U (b & c)")
    want = automaton.compile_formula(f, PROPS)
    monkeypatch.setenv("LTL_DFA_CACHE", "off")
    dfa_cache._compile.cache_clear()
    assert dfa_cache.cache_dir() is None and _same(dfa_cache.compile_cached(f, PROPS), want)
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would go")
    monkeypatch.setenv("LTL_DFA_CACHE", str(blocker / "dfa"))
    with pytest.warns(UserWarning, match="cannot write"):
        assert _same(dfa_cache.compile_cached(f, PROPS), want)
    dfa_cache._compile.cache_clear()
    monkeypatch.delenv("LTL_DFA_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert dfa_cache.cache_dir() == tmp_path / "xdg" / "ltl-zero-shot" / "dfa"
