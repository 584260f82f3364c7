"""The on-the-fly DFA reads every word as the full minimal DFA does, and keeps to its state cap."""

import numpy as np
import pytest

from ltl_datagen.automaton import compile_formula
from ltl_datagen.domains import CRAFT
from ltl_datagen.errors import AutomatonTooLarge, LtlDatagenError
from ltl_datagen.formula import parse
from ltl_datagen.lazy_dfa import DEAD, LazyDFA


def _agree_on_random_words(f, props, rng, words: int = 40, length: int = 16) -> int:
    """Step both automata through random words in lockstep; return the prefixes compared."""
    full = compile_formula(f, props)
    lazy = LazyDFA(f, props)
    assert (lazy.initial == DEAD) == bool(full.dead[0]), f
    if lazy.initial == DEAD:
        return 1
    q_full = np.zeros(words, dtype=np.int64)
    q_lazy = np.full(words, lazy.initial, dtype=np.int64)
    live = np.ones(words, dtype=bool)
    compared = 0
    for _ in range(length):
        letters = rng.integers(0, 1 << len(props), words)
        q_full = full.table[q_full, letters]
        q_lazy[live] = lazy.step(q_lazy[live], letters[live])
        dead = q_lazy == DEAD
        # the empty set of Büchi states is exactly the full DFA's dead states
        assert np.array_equal(dead[live], full.dead[q_full][live]), f
        live &= ~dead
        if live.any():
            assert np.array_equal(lazy.accepting(q_lazy[live]), full.accepting[q_full[live]]), f
            # sink is a sufficient test: a sink accepts, and every letter keeps it accepting
            sink = lazy.sink(q_lazy[live])
            assert full.accepting[q_full[live][sink]].all(), f
        compared += int(live.sum())
    return compared


def test_lazy_dfa_reads_random_words_as_the_full_dfa(random_formulas):
    rng = np.random.default_rng(0)
    compared = 0
    for f in random_formulas(200, (1, 14), seed=5):
        compared += _agree_on_random_words(f, tuple(sorted(f.propositions())), rng)
    assert compared > 20_000


def test_lazy_dfa_reads_closer_until_formulas_as_the_full_dfa(random_formulas):
    """Craft's closer-until transforms (up to 18 propositions), what the solvability check reads;
    words biased to hold few propositions, as the world's valuations do."""
    from ltl_envs.craft.closer import closer_until
    from ltl_envs.craft.env import craft_propositions

    rng = np.random.default_rng(1)
    compared = 0
    for f in random_formulas(60, (3, 10), seed=2, domain=CRAFT):
        t = closer_until(f.to_core())
        compared += _agree_on_random_words(t, craft_propositions(t), rng, words=30, length=12)
    assert compared > 2_000


def test_states_are_built_only_when_read_and_reused():
    f = parse("F (a & X F (b & X F c))")
    lazy = LazyDFA(f, ("a", "b", "c"))
    assert lazy.n_states == 1
    q = lazy.step(np.array([0, 0, 0]), np.array([1, 1, 1]))  # one pair read three times
    built = lazy.n_states
    assert len(set(q.tolist())) == 1 and built <= 2
    assert lazy.step(np.array([0]), np.array([1]))[0] == q[0] and lazy.n_states == built
    s = np.array([0])
    for v in (1, 2, 4):  # a, then b, then c: accepted, and nothing can undo it
        s = lazy.step(s, np.array([v]))
    assert lazy.accepting(s)[0] and lazy.sink(s)[0]
    assert not lazy.accepting(np.array([0]))[0] and not lazy.sink(np.array([0]))[0]


def test_an_unsatisfiable_formula_starts_dead():
    assert LazyDFA(parse("a & !a"), ("a",)).initial == DEAD
    assert LazyDFA(parse("G a & F !a"), ("a",)).initial == DEAD
    assert LazyDFA(parse("F a"), ("a",)).initial == 0


def test_the_state_cap_is_an_automaton_too_large_error():
    f = parse("F (a & X F (b & X F c))")
    lazy = LazyDFA(f, ("a", "b", "c"), max_states=2)
    lazy.step(np.array([0]), np.array([1]))  # the second state: at the cap, allowed
    with pytest.raises(AutomatonTooLarge, match="subset-construction states") as exc:
        lazy.step(np.array([1]), np.array([2]))
    assert exc.value.size == 3 and exc.value.cap == 2 and exc.value.formula == str(f)


def test_propositions_must_cover_the_formula():
    with pytest.raises(LtlDatagenError, match=r"names \['b'\] outside \['a'\]"):
        LazyDFA(parse("F (a & b)"), ("a",))
