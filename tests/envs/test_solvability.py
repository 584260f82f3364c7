"""The Craft solvability check: the one-pass search decides what the planner decides, and a search
over its memory cap is its own outcome."""

from __future__ import annotations

import numpy as np
import pytest

from ltl_datagen.bitparallel import batch_constant_accepted
from ltl_datagen.domains import CRAFT
from ltl_datagen.errors import AutomatonTooLarge
from ltl_datagen.formula import parse
from ltl_datagen.trees import sample_trees
from ltl_envs.craft import planner
from ltl_envs.craft.closer import closer_until
from ltl_envs.craft.env import compile_craft
from ltl_envs.solvability import candidate_maps, craft_solvable


def _craft_formulas(n: int, sizes: tuple[int, int], seed: int, hard_only: bool):
    """Random Craft formulas; ``hard_only`` keeps those no constant sequence satisfies (the ones
    that reach the check in a corpus run)."""
    rng = np.random.default_rng(seed)
    count = 60 * n if hard_only else n  # about 2% of random trees pass the constant filter
    batch = sample_trees(rng.integers(sizes[0], sizes[1] + 1, count), CRAFT, rng)
    keep = np.arange(len(batch))
    if hard_only:
        keep = np.flatnonzero(~batch_constant_accepted(batch, CRAFT, 15))
    return [batch.to_formula(int(i), CRAFT).canonicalize() for i in keep[:n]]


def _old_check(f, seed: int, n_maps: int = 4) -> bool:
    """The check as it was: a full optimal plan per map, maps in order, until one works."""
    dfa = compile_craft(closer_until(f))
    if dfa.dead[0]:
        return False
    return any(planner.solve(m, dfa, 15) is not None for m in candidate_maps(n_maps, seed))


def test_new_check_decides_what_the_planner_decides_on_random_formulas():
    formulas = _craft_formulas(70, (3, 16), seed=0, hard_only=True)
    formulas += _craft_formulas(30, (1, 8), seed=1, hard_only=False)
    answers = []
    for k, f in enumerate(formulas):
        new = craft_solvable(f, horizon=15, n_maps=4, seed=k)
        assert new == _old_check(f, seed=k), f
        assert craft_solvable(str(f), horizon=15, n_maps=4, seed=k) == new  # deterministic
        answers.append(new)
    assert 20 < sum(answers) < len(answers) - 20  # both outcomes well represented


def test_one_map_search_matches_solve_on_each_map():
    maps = candidate_maps(6, seed=3)
    for text in ("F (gold & F workbench)", "G !tree & F (gem & F bin)", "(!bin U silver) & F G bin",
                 "G gem", "F tree & G !factory"):
        dfa = compile_craft(closer_until(parse(text, CRAFT)))
        for m in maps:
            assert planner.solvable([m], dfa, 15) == (planner.solve(m, dfa, 15) is not None)


def test_search_cap_rejects_with_its_own_message(monkeypatch):
    monkeypatch.setattr(planner, "MAX_SEARCH_STATES", 3)
    with pytest.raises(AutomatonTooLarge, match="search layer") as exc:
        craft_solvable("F (gold & F workbench)", horizon=15, n_maps=4, seed=0)
    # the generator's log names the formula the search gave up on
    assert exc.value.formula == str(parse("F (gold & F workbench)", CRAFT))
    assert exc.value.formula in str(exc.value)


def test_a_proposition_outside_craft_is_named_with_the_domains_own():
    from ltl_datagen.errors import UnknownPropositionError

    with pytest.raises(UnknownPropositionError, match=r"names 'a'.*craft domain \(tree, "):
        craft_solvable("F a & F gem", horizon=15, n_maps=2, seed=0)


def test_search_cap_holds_at_its_boundary(monkeypatch):
    """A layer of exactly MAX_SEARCH_STATES states is searched, one more is refused, and the
    error names the layer's size, the cap and, when the caller names no formula, "the formula"."""
    dfa = compile_craft(closer_until(parse("F (gold & F workbench)", CRAFT)))
    maps = candidate_maps(4, seed=0)
    cap, raised = 1, []
    while True:  # raise the cap to each refused layer's size until the search passes
        monkeypatch.setattr(planner, "MAX_SEARCH_STATES", cap)
        try:
            assert planner.solvable(maps, dfa, 15) is True
            break
        except AutomatonTooLarge as e:
            assert e.size > cap and e.cap == cap
            raised.append(e.size)
            cap = e.size
    largest = cap  # the largest layer the search holds, now exactly at the cap
    assert len(raised) >= 2 and largest > 100
    monkeypatch.setattr(planner, "MAX_SEARCH_STATES", largest - 1)
    with pytest.raises(AutomatonTooLarge) as exc:
        planner.solvable(maps, dfa, 15)
    assert exc.value.size == largest and exc.value.cap == largest - 1
    assert exc.value.what == "search layer (map, world, DFA state) states"
    assert exc.value.formula == "the formula"


def test_closer_until_only_weakens_so_a_plan_as_written_is_a_plan_for_the_transform():
    """The check's shortcut: a formula solvable as written is solvable after closer-until (a
    positive p becomes closer_p U p, which p implies). Both answers, full DFAs, on random maps."""
    from ltl_datagen.automaton import compile_formula
    from ltl_envs.craft.env import craft_propositions

    both = written_only = 0
    for k, f in enumerate(_craft_formulas(60, (3, 12), seed=4, hard_only=True)):
        core = f.to_core()
        maps = candidate_maps(2, seed=k)
        as_written = planner.solvable(maps, compile_formula(core, craft_propositions(core)), 15)
        transformed = planner.solvable(maps, compile_craft(closer_until(core)), 15)
        assert transformed or not as_written, f
        both += as_written
        written_only += transformed and not as_written
    # the shortcut answers some formulas, and the transform solves some it cannot
    assert both > 5 and written_only > 5


def test_a_solvable_formula_whose_whole_dfa_is_over_the_cap_is_refused(monkeypatch):
    """The search reads a lazy DFA, but the environments run the whole one: a formula the search
    solves is refused when its whole DFA cannot be built, not let into a corpus."""
    from ltl_datagen import automaton

    text = "F (gold & F workbench)"
    assert craft_solvable(text, horizon=15, n_maps=4, seed=0)
    automaton._compile_cached.cache_clear()
    monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", 2)
    try:
        with pytest.raises(AutomatonTooLarge, match="subset-construction states"):
            craft_solvable(text, horizon=15, n_maps=4, seed=0)
    finally:
        automaton._compile_cached.cache_clear()
