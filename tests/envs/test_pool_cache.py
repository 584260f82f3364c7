"""Craft map pools kept on disk: a second process reads them instead of searching, and a damaged,
foreign or stale file is never served."""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import parse
from ltl_envs.craft import maps as maps_module
from ltl_envs.craft.closer import closer_until
from ltl_envs.craft.env import compile_craft
from ltl_envs.craft.maps import MapBank

FORMULAS = {11: "F (gold & F workbench)", 12: "F gem & G !tree", 13: "G !gem & F gem"}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LTL_DFA_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "pools"


def _dfas():
    return {k: compile_craft(closer_until(parse(f, CRAFT))) for k, f in FORMULAS.items()}


def _bank(**kw) -> MapBank:
    return MapBank(15, **{"bank_size": 32, "pool_size": 4, "max_tries": 16, **kw})


def _same(a, b) -> None:
    np.testing.assert_array_equal(a.maps, b.maps)
    np.testing.assert_array_equal(a.shortest, b.shortest)
    np.testing.assert_array_equal(a.plans, b.plans)
    assert a.tries == b.tries


def test_a_second_bank_reads_the_pools_without_searching(cache, monkeypatch):
    dfas = _dfas()
    first = _bank()
    pools = {k: first.pool(k, d) for k, d in dfas.items()}
    assert first.searches > 0 and len(list(cache.glob("*.npz"))) == len(dfas)
    # the unsolvable formula is reported by the reader as by the searcher
    assert set(first.unsolvable) == {13} and not pools[13].solvable
    monkeypatch.setattr(maps_module.planner, "solve_graph",
                        lambda *a: pytest.fail("searched again"))
    second = _bank()
    for k, d in dfas.items():
        _same(second.pool(k, d), pools[k])
    assert second.searches == 0 and second.unsolvable == first.unsolvable


def test_other_settings_or_another_formula_id_miss_the_cache(cache):
    dfa = _dfas()[11]
    base = _bank().pool(11, dfa)
    for bank, key in ((_bank(pool_size=3), 11), (_bank(map_seed=1), 11),
                      (_bank(novel=True), 11), (_bank(), 21)):
        before = bank.searches
        bank.pool(key, dfa)
        assert bank.searches > before
    assert len(list(cache.glob("*.npz"))) == 5
    _same(_bank().pool(11, dfa), base)


def test_damaged_or_foreign_files_are_recomputed_with_a_warning(cache):
    dfas = _dfas()
    bank = _bank()
    good = {k: bank.pool(k, d) for k, d in dfas.items()}
    files = {k: cache / f"{bank._identity(k, d)[:32]}.npz" for k, d in dfas.items()}
    files[11].write_bytes(b"not an npz file")
    files[12].write_bytes(files[13].read_bytes())  # another formula's pool under this name
    for k, why in ((11, "cannot be read"), (12, "holds something else")):
        again = _bank()
        with pytest.warns(UserWarning, match=why):
            pool = again.pool(k, dfas[k])
        _same(pool, good[k])
        assert again.searches > 0
    # both were replaced by good files: a third bank reads them silently
    third = _bank()
    for k in (11, 12):
        _same(third.pool(k, dfas[k]), good[k])
    assert third.searches == 0


def test_a_pool_file_out_of_range_for_the_bank_is_not_served(cache):
    dfa = _dfas()[11]
    bank = _bank()
    good = bank.pool(11, dfa)
    identity = bank._identity(11, dfa)
    from ltl_datagen.dfa_cache import store_arrays

    store_arrays(cache / f"{identity[:32]}.npz", {
        "identity": np.array(identity), "maps": good.maps + 1000, "shortest": good.shortest,
        "plans": good.plans, "tries": np.array(good.tries)})
    with pytest.warns(UserWarning, match="not a map pool of this bank"):
        _same(_bank().pool(11, dfa), good)


def test_the_cache_can_be_switched_off(tmp_path, monkeypatch):
    monkeypatch.setenv("LTL_DFA_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    bank = _bank()
    bank.pool(11, _dfas()[11])
    assert bank.searches > 0 and not list(tmp_path.rglob("*.npz"))
