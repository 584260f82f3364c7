"""The DFA agrees with the independent textbook evaluator and with MONA (ltlf2dfa)."""

import itertools
import re
import shutil
import subprocess

import numpy as np
import pytest

from ltl_datagen.automaton import DFA, compile_formula, minimize
from ltl_datagen.counting import accepted_count
from ltl_datagen.formula import Formula, parse
from ltl_datagen.semantics import holds


def _all_traces(props, max_len):
    vals = [
        frozenset(p for i, p in enumerate(props) if (v >> i) & 1) for v in range(1 << len(props))
    ]
    for n in range(1, max_len + 1):
        yield from itertools.product(vals, repeat=n)


def test_dfa_agrees_with_direct_semantics_on_all_short_and_random_long_traces(random_formulas):
    rng = np.random.default_rng(0)
    checked = 0
    for f in random_formulas(300, (1, 12), seed=3):
        props = sorted(f.propositions())
        dfa = compile_formula(f)
        max_len = 3 if len(props) <= 2 else 2
        for trace in _all_traces(props, max_len):
            assert dfa.accepts(trace) == holds(f, trace), (f, trace)
            checked += 1
        for _ in range(20):
            n = int(rng.integers(1, 25))
            vals = rng.integers(0, 1 << len(props), n)
            trace = [frozenset(p for i, p in enumerate(props) if (v >> i) & 1) for v in vals]
            assert dfa.accepts(trace) == holds(f, trace), (f, trace)
            checked += 1
    assert checked > 10_000


def test_exact_counts_equal_brute_force_enumeration(random_formulas):
    props = ("a", "b", "c")
    for f in random_formulas(150, (1, 10), seed=4):
        f = f.replace_ap({"d": Formula("ap", (), "a"), "e": Formula("ap", (), "b")})
        dfa = compile_formula(f, tuple(p for p in props if p in f.propositions()))
        for horizon in (1, 2, 3):
            brute = sum(holds(f, t) for t in _all_traces(props, horizon) if len(t) == horizon)
            assert accepted_count(dfa, horizon, 3) == brute, (f, horizon)


def test_tables_are_complete_minimal_and_canonical():
    a = compile_formula(parse("!F a"))
    b = compile_formula(parse("G !a"))
    assert a == b  # equivalent formulas, identical tables (BFS numbering, state 0 initial)
    for text in ("G(a -> X b) & F c", "a U (b U c)", "F(a & X(b & X c))", "X false"):
        d = compile_formula(parse(text))
        t, _ = minimize(d.table, d.accepting)
        assert t.shape == d.table.shape and np.array_equal(t, d.table)
        assert d.table.min() >= 0 and d.table.max() < d.n_states


def test_weak_and_strong_next_and_last_position():
    k = 2
    assert [accepted_count(compile_formula("X a", ("a", "b")), n, k) for n in (1, 2, 3)] == [
        4,
        8,
        32,
    ]
    assert [accepted_count(compile_formula("X[!] a", ("a", "b")), n, k) for n in (1, 2)] == [0, 8]
    assert [accepted_count(compile_formula("X false", ("a", "b")), n, k) for n in (1, 2)] == [4, 0]
    assert [accepted_count(compile_formula("G(a -> X b)"), n, k) for n in (1, 2, 3, 4)] == [
        4,
        12,
        36,
        108,
    ]


def test_dead_states_are_exactly_those_that_cannot_accept():
    d = compile_formula(parse("a U b"))
    assert d.dead.tolist() == [False, True, False]
    assert not compile_formula(parse("F a")).dead.any()


def test_dfa_rejects_inconsistent_tables():
    from ltl_datagen.errors import LtlDatagenError

    with pytest.raises(LtlDatagenError, match="shape"):
        DFA(("a",), np.zeros((2, 4), dtype=np.int32), np.zeros(2, dtype=bool))
    with pytest.raises(LtlDatagenError, match="does not exist"):
        DFA(("a",), np.full((1, 2), 3, dtype=np.int32), np.zeros(1, dtype=bool))


# ------------------------------------------------------------------ MONA oracle
def _to_ltlf2dfa(f: Formula) -> str:
    """Spot-LTLf syntax -> ltlf2dfa syntax: Spot's X is weak (WX), X[!] is strong (X)."""
    if f.is_ap:
        return f.name
    op = {"X": "WX", "X[!]": "X"}.get(f.op, f.op)
    kids = [_to_ltlf2dfa(c) for c in f.children]
    if len(kids) == 1:
        return f"{op}({kids[0]})"
    return f"({kids[0]} {op} {kids[1]})"


def _mona_counts(text: str, horizons, tmp_path) -> list[int]:
    from ltlf2dfa.base import MonaProgram
    from ltlf2dfa.parser.ltlf import LTLfParser

    formula = LTLfParser()(text)
    program = MonaProgram(formula).mona_program()
    path = tmp_path / "f.mona"
    path.write_text(program)
    out = subprocess.run(
        ["mona", "-q", "-u", "-w", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    free = re.search(r"free variables: (.*)", out)
    nvars = len(free.group(1).split()) if free else 0
    init = int(re.search(r"Initial state: (\d+)", out).group(1))
    accepting = {int(s) for s in re.search(r"Accepting states: (.*)", out).group(1).split()}
    edges: dict[int, list[tuple[int, int]]] = {}
    for src, guard, dst in re.findall(r"State (\d+): ([01X]*) -> state (\d+)", out):
        edges.setdefault(int(src), []).append((int(dst), 2 ** guard.count("X")))
    states = {init, *accepting, *edges}
    # MONA's state 0 is a dummy pre-initial state (any letter -> the real initial state).
    start = edges[init][0][0] if len(states) > 1 else init
    counts = []
    for n in horizons:
        vec = {s: int(s in accepting) for s in states | {d for e in edges.values() for d, _ in e}}
        for _ in range(n):
            vec = {s: sum(w * vec[d] for d, w in edges.get(s, [])) for s in vec}
        counts.append(vec[start] * (2 ** (n * 0)) if nvars else vec[start])
    return counts


@pytest.mark.skipif(shutil.which("mona") is None, reason="Debian's mona is not installed")
def test_counts_agree_with_mona_through_ltlf2dfa(random_formulas, tmp_path):
    pytest.importorskip("ltlf2dfa")
    checked = 0
    for f in random_formulas(60, (2, 12), seed=5):
        f = f.canonicalize()
        if f.op in ("true", "false") or any(n.op in ("true", "false") for n in f.walk()):
            continue
        props = tuple(sorted(f.propositions()))
        dfa = compile_formula(f, props)
        ours = [accepted_count(dfa, n, len(props)) for n in (1, 2, 3, 5, 8)]
        theirs = _mona_counts(_to_ltlf2dfa(f), (1, 2, 3, 5, 8), tmp_path)
        assert ours == theirs, f
        checked += 1
    assert checked >= 50


def test_wide_alphabets_compile_through_letter_classes():
    # 12 propositions: 4,096 valuations, but the automaton only distinguishes a few letters.
    f = parse("(c1 U a) & (c2 U b) & G(c3 U c) & F(c4 U d) & (c5 U e) & (c6 U g)")
    props = tuple(sorted(f.propositions()))
    dfa = compile_formula(f, props)
    assert dfa.table.shape[1] == 4096
    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(1, 8))
        vals = rng.integers(0, 4096, n)
        trace = [frozenset(p for i, p in enumerate(props) if (v >> i) & 1) for v in vals]
        assert dfa.accepts(trace) == holds(f, trace)


@pytest.mark.parametrize("text", ["a & !a", "F a & G !a", "X[!] X[!] false", "G(a & X[!] a)"])
def test_an_unsatisfiable_formula_is_the_one_rejecting_state(text):
    """Spot's automaton is empty: the shortcut returns the minimal DFA without edge tables."""
    from ltl_datagen.automaton import _spot_to_dfa

    dfa = compile_formula(text, ("a", "b"))
    assert dfa.n_states == 1 and not dfa.accepting.any() and (dfa.table == 0).all()
    assert dfa.table.shape == (1, 4)
    import spot

    assert _spot_to_dfa(spot.formula("a & !a"), ("a",))[0].shape == (1, 2)


def test_python_and_numpy_strategies_build_the_same_dfas(random_formulas, monkeypatch):
    """Subset construction and minimisation run in Python for small tables and in numpy for
    large ones; forcing either on the same formulas gives identical canonical DFAs."""
    import spot

    from ltl_datagen import automaton
    from ltl_datagen.domains import CRAFT

    formulas = random_formulas(120, (3, 16), 21) + random_formulas(40, (8, 18), 22, CRAFT)
    texts = [(str(f.canonicalize()), tuple(sorted(f.propositions()))) for f in formulas]
    built = {}
    for limit in (0, 10**9):
        monkeypatch.setattr(automaton, "PYTHON_LIMIT", limit)
        built[limit] = [automaton._spot_to_dfa(spot.formula(t), p) for t, p in texts]
    for (ta, aa), (tb, ab) in zip(built[0], built[10**9], strict=True):
        assert np.array_equal(ta, tb) and np.array_equal(aa, ab)
    assert any(t.shape[0] > 3 for t, _ in built[0])


def test_unique_rows_is_exact_even_when_every_hash_collides(monkeypatch):
    from ltl_datagen import automaton

    rng = np.random.default_rng(3)
    rows = rng.integers(0, 3, (500, 4)).astype(np.uint64)
    for mult in (automaton._HASH_MULT, np.zeros_like(automaton._HASH_MULT)):  # real / all collide
        monkeypatch.setattr(automaton, "_HASH_MULT", mult)
        first, inv = automaton._unique_rows(rows)
        assert np.array_equal(rows[first[inv]], rows)  # every row is its class's first row
        assert len(first) == len(np.unique(rows, axis=0))  # and distinct rows are distinct classes


def test_numpy_minimisation_is_exact_even_when_every_hash_collides(random_formulas, monkeypatch):
    """Moore refinement groups states by a hash of their signature and checks each group
    exactly; with every hash equal (or weak) the fallback must give the same minimal DFA."""
    import spot

    from ltl_datagen import automaton

    monkeypatch.setattr(automaton, "PYTHON_LIMIT", 0)  # the numpy minimisation for every size
    texts = [(str(f.canonicalize()), tuple(sorted(f.propositions())))
             for f in random_formulas(60, (4, 14), 31)]
    real = [automaton._spot_to_dfa(spot.formula(t), p) for t, p in texts]
    assert sum(t.shape[0] > 3 for t, _ in real) >= 10
    for mult in (np.zeros_like(automaton._HASH_MULT), np.ones_like(automaton._HASH_MULT)):
        monkeypatch.setattr(automaton, "_HASH_MULT", mult)
        for (t, p), (ta, aa) in zip(texts, real, strict=True):
            tb, ab = automaton._spot_to_dfa(spot.formula(t), p)
            assert np.array_equal(ta, tb) and np.array_equal(aa, ab), t


def test_refine_splits_exactly_the_states_with_different_signatures(monkeypatch):
    """One Moore round on a hand-made table: states end in one class iff their own class and
    the classes of their successors on every letter agree, whatever the hash does."""
    from ltl_datagen import automaton

    # 4 states, 2 letters; classes {0, 1} and {2, 3}: 0 and 1 differ on letter 1, 2 and 3 agree
    t = np.array([[0, 2], [0, 0], [3, 2], [2, 3]])
    cls = np.array([0, 0, 1, 1])
    for mult in (automaton._HASH_MULT, np.zeros_like(automaton._HASH_MULT)):
        monkeypatch.setattr(automaton, "_HASH_MULT", mult)
        new = automaton._refine(cls, t)
        assert len(np.unique(new)) == 3
        assert new[2] == new[3] and len({new[0], new[1], new[2]}) == 3


def test_dfas_compare_and_hash_by_propositions_table_and_acceptance():
    a = compile_formula(parse("a U b"))
    b = compile_formula(parse("a U b"))
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    other_props = DFA(("a", "c"), a.table, a.accepting)
    other_accepting = DFA(a.propositions, a.table, ~a.accepting)
    table = a.table.copy()
    table[0, 0] = (table[0, 0] + 1) % a.n_states
    other_table = DFA(a.propositions, table, a.accepting)
    for o in (other_props, other_accepting, other_table):
        assert a != o and o != a
    assert hash(other_props) != hash(a) and hash(other_accepting) != hash(a)
    assert a != "a U b" and a != (a.propositions, a.table, a.accepting)


def test_valuations_are_mapped_to_the_dfas_own_bits():
    from ltl_datagen.automaton import domain_propositions
    from ltl_datagen.domains import SYMBOL
    from ltl_datagen.errors import LtlDatagenError

    dfa = compile_formula(parse("F (b & X d)"))
    assert dfa.propositions == ("b", "d")
    assert dfa.gather_bits(SYMBOL.propositions).tolist() == [1, 3]
    assert dfa.gather_bits(("d", "x", "b")).tolist() == [2, 0]
    # global valuations over a..e (bit i = proposition i) -> local (bit 0 = b, bit 1 = d)
    v = np.array([[0b00010, 0b01000], [0b01010, 0b10101]])
    assert dfa.local_valuations(v, SYMBOL).tolist() == [[1, 2], [3, 0]]
    assert dfa.local_valuations(v, SYMBOL.propositions).tolist() == [[1, 2], [3, 0]]
    with pytest.raises(LtlDatagenError, match=r"\['d'\] are not in the alphabet \['a', 'b'\]"):
        dfa.gather_bits(("a", "b"))
    assert domain_propositions(parse("d U (a & X b)"), SYMBOL) == ("a", "b", "d")


def test_run_reads_batches_of_traces_as_accepts_reads_one():
    dfa = compile_formula(parse("(a U b) & F c"))
    rng = np.random.default_rng(4)
    traces = rng.integers(0, 8, (6, 5, 7))  # (batch, batch, T) local valuations
    finals = dfa.run(traces)
    assert finals.shape == (6, 5)
    names = dfa.propositions
    for i, j in itertools.product(range(6), range(5)):
        state = 0
        for v in traces[i, j]:
            state = int(dfa.table[state, v])
        assert finals[i, j] == state
        sets = [{p for k, p in enumerate(names) if (int(v) >> k) & 1} for v in traces[i, j]]
        assert dfa.accepts(sets) == bool(dfa.accepting[finals[i, j]])
    assert dfa.run(np.zeros((3, 0), dtype=np.int64)).tolist() == [0, 0, 0]


def test_a_dfa_holds_int32_and_bool_arrays_it_owns_read_only():
    """Tables arrive as int64, lists or Fortran order; a DFA keeps contiguous int32 / bool copies
    that nobody can write into (environments share them across episodes)."""
    table = np.asfortranarray(np.array([[0, 1], [1, 1]], dtype=np.int64))
    accepting = [0, 1]
    dfa = DFA(("a",), table, accepting)
    assert dfa.table.dtype == np.int32 and dfa.table.flags.c_contiguous
    assert dfa.accepting.dtype == np.bool_ and dfa.accepting.tolist() == [False, True]
    for arr in (dfa.table, dfa.accepting):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1
    table[0, 0] = 1  # the caller's array stays the caller's
    assert dfa.table[0, 0] == 0
    assert dfa.gather_bits(("b", "a")).dtype == np.int64


def test_dfa_errors_name_the_expected_shape_and_the_bad_part():
    from ltl_datagen.errors import LtlDatagenError

    with pytest.raises(LtlDatagenError, match=r"has shape \(2, 4\), expected \(states, 2\)$"):
        DFA(("a",), np.zeros((2, 4), dtype=np.int32), np.zeros(2, dtype=bool))
    with pytest.raises(LtlDatagenError,
                       match=r"^DFA accepting mask does not match the number of states$"):
        DFA(("a",), np.zeros((2, 2), dtype=np.int32), np.zeros(3, dtype=bool))
    # the largest state number is n - 1: n is refused, n - 1 is kept
    with pytest.raises(LtlDatagenError,
                       match=r"^DFA table refers to a state that does not exist$"):
        DFA(("a",), np.array([[0, 2], [1, 1]]), np.zeros(2, dtype=bool))
    with pytest.raises(LtlDatagenError, match="does not exist"):
        DFA(("a",), np.array([[0, -1], [1, 1]]), np.zeros(2, dtype=bool))
    assert DFA(("a",), np.array([[0, 1], [1, 1]]), np.zeros(2, dtype=bool)).n_states == 2
    with pytest.raises(ValueError, match=r"^LTLf traces are non-empty$"):
        compile_formula("F a").accepts([])


def test_compile_formula_names_what_is_wrong_with_its_propositions():
    from ltl_datagen.errors import LtlDatagenError

    with pytest.raises(LtlDatagenError,
                       match=r"^formula 'a & z' names \['z'\] outside \['a', 'b'\]$"):
        compile_formula("a & z", ["a", "b"])
    with pytest.raises(LtlDatagenError, match=r"^duplicate propositions in \['a', 'b', 'a'\]$"):
        compile_formula("a", ["a", "b", "a"])


def test_valuations_and_traces_of_other_integer_and_bool_dtypes_read_as_ints():
    """uint64 valuations (numpy refuses to shift them by int64 bit positions) and bool traces
    (which would index as masks) are read as the integers they hold."""
    from ltl_datagen.domains import SYMBOL

    dfa = compile_formula(parse("F (b & X d)"))
    v = np.array([0b00010, 0b01010, 0b10101])
    assert dfa.local_valuations(v.astype(np.uint64), SYMBOL).tolist() == [1, 3, 0]
    one = compile_formula(parse("a & X !a"))
    as_int = one.run(np.array([[1, 0], [1, 1], [0, 0]]))
    assert one.run(np.array([[True, False], [True, True], [False, False]])).tolist() == \
        as_int.tolist()
    assert one.accepting[as_int].tolist() == [True, False, False]


def _two_counter_nfa(rng, init, a_len=65, b_len=64):
    """A nondeterministic automaton as the subset constructions take it (edges with valuation
    masks, valuations 0..3): from the initial state, two counters run at once, one counting
    valuations with bit 0 modulo ``a_len``, the other those with bit 1 modulo ``b_len``; so its
    subsets are the reachable pairs of counter values. States are numbered at random with the
    initial one at ``init``; every state number from 0 to ``a_len + b_len`` is in use."""
    n = 1 + a_len + b_len
    width = 4
    v = np.arange(width)
    others = rng.permutation([s for s in range(n) if s != init])
    a_state, b_state = others[:a_len].tolist(), others[a_len:].tolist()
    edges = []
    for i, s in enumerate(a_state):
        for step in (0, 1):
            edges.append((s, a_state[(i + step) % a_len], (v & 1) == step))
    for j, s in enumerate(b_state):
        for step in (0, 1):
            edges.append((s, b_state[(j + step) % b_len], ((v >> 1) & 1) == step))
    for step in (0, 1):  # the initial state starts both counters
        edges.append((init, a_state[step], (v & 1) == step))
        edges.append((init, b_state[step], ((v >> 1) & 1) == step))
    acc = np.zeros(n, dtype=bool)
    acc[[a_state[3], b_state[5], n - 1]] = True  # n - 1: a state in the last 64-bit word
    return n, edges, acc


def _subset_simulation(edges, init, acc, word):
    """Whether the automaton accepts ``word`` (valuations), by simulating its set of states."""
    current = {init}
    for v in word:
        current = {d for s, d, mask in edges if s in current and mask[v]}
    return any(acc[s] for s in current)


@pytest.mark.parametrize("init", [77, 0, 129])
def test_both_subset_constructions_build_the_nfa_language_over_several_words(init):
    """130 states: sets span three 64-bit words in the numpy construction, the initial state
    may sit in any word, and an accepting state in the last. The Python and numpy constructions
    give the same minimal DFA, and it accepts exactly the words the automaton accepts."""
    from ltl_datagen import automaton

    rng = np.random.default_rng(init)
    n, edges, acc = _two_counter_nfa(rng, init)
    first = np.arange(4)
    built = []
    for build in (automaton._subsets_python, automaton._subsets_numpy):
        rows, accepting = build(n, edges, first, init, acc, "test")
        built.append(minimize(rows, accepting))
    (ta, aa), (tb, ab) = built
    assert np.array_equal(ta, tb) and np.array_equal(aa, ab)
    assert ta.shape[0] > 100
    for length in (1, 2, 3, 4, 6, 9, 70):
        for word in rng.integers(0, 4, (30, length)).tolist():
            state = 0
            for x in word:
                state = int(ta[state, x])
            assert bool(aa[state]) == _subset_simulation(edges, init, acc, word), word


def test_both_subset_constructions_stop_at_the_same_cap_with_the_formula_named(monkeypatch):
    from ltl_datagen import automaton
    from ltl_datagen.errors import AutomatonTooLarge

    n, edges, acc = _two_counter_nfa(np.random.default_rng(5), 3)
    first = np.arange(4)
    monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", 6)
    for build in (automaton._subsets_python, automaton._subsets_numpy):
        with pytest.raises(AutomatonTooLarge) as err:
            build(n, edges, first, 3, acc, "G (a U b)")
        assert (err.value.formula, err.value.what, err.value.size, err.value.cap) == (
            "G (a U b)", "subset-construction states", 7, 6)
    monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", 1 << 16)
    for build in (automaton._subsets_python, automaton._subsets_numpy):
        rows, _ = build(n, edges, first, 3, acc, "G (a U b)")  # under the cap: no error
        assert len(rows) == 1 + 65 * 64


def _same_partition(a, b):
    """Whether two class arrays group the same elements together (numbering aside)."""
    return len(set(zip(a.tolist(), b.tolist()))) == len(set(a.tolist())) == len(set(b.tolist()))


def test_unique_rows_hashes_without_falling_back_to_sorting_rows(monkeypatch):
    """The hash path answers alone when no two distinct rows collide (the point of hashing: the
    byte-string sort took most of a Craft subset construction). A hash that loses a column, or a
    check that compares the wrong rows, would fall back to the sort on every call."""
    from ltl_datagen import automaton

    real_unique = np.unique

    def no_byte_sort(a, *args, **kwargs):
        assert np.asarray(a).dtype.kind != "V", "fell back to sorting whole rows"
        return real_unique(a, *args, **kwargs)

    monkeypatch.setattr(np, "unique", no_byte_sort)
    rng = np.random.default_rng(8)
    for cols in (2, 3, 7, 64):
        rows = rng.integers(0, 3, (400, cols)).astype(np.uint64)
        rows[200:] = rows[:200]  # every row twice
        first, inv = automaton._unique_rows(rows)
        assert np.array_equal(rows[first[inv]], rows)
        assert len(first) == len(real_unique(rows, axis=0))
    # two columns: rows equal in the first column only are distinct (not one column's unique)
    rows = np.array([[1, 0], [1, 1], [1, 0], [0, 1]], dtype=np.uint64)
    first, inv = automaton._unique_rows(rows)
    assert len(first) == 3 and inv[0] == inv[2] and len({inv[0], inv[1], inv[3]}) == 3


def test_refine_hashes_own_class_and_every_letter_without_falling_back(monkeypatch):
    """Moore rounds on tables whose states differ in exactly one letter each, or only in their
    own class: the result is the exact partition (checked by grouping the signatures directly)
    and the hash alone got it, without the row-grouping fallback."""
    from ltl_datagen import automaton

    def no_fallback(*args, **kwargs):
        raise AssertionError("Moore round fell back to grouping whole signature rows")

    rng = np.random.default_rng(9)
    letters = 6
    tables = []
    base = rng.integers(0, 40, (40, letters))
    for k in range(letters):  # state 40 + k differs from state k in letter k only
        row = base[k].copy()
        row[k] = (row[k] + 1) % 40
        base = np.vstack([base, row])
    tables.append((base, rng.integers(0, 2, len(base))))
    twins = rng.integers(0, 30, (30, letters))
    tables.append((np.vstack([twins, twins]), np.r_[np.zeros(30, int), np.ones(30, int)]))
    tables.append((rng.integers(0, 300, (300, 40)), rng.integers(0, 4, 300)))
    monkeypatch.setattr(automaton, "_unique_rows", no_fallback)
    for t, cls in tables:
        new = automaton._refine(cls.astype(np.int64), t)
        signatures = [(int(c), *cls[row].tolist()) for c, row in zip(cls, t)]
        want = np.unique(np.array(signatures), axis=0, return_inverse=True)[1].reshape(-1)
        assert _same_partition(new, want)


def test_buchi_and_edge_table_caps_hold_at_their_boundaries(monkeypatch):
    """A Büchi automaton of exactly MAX_NBA_STATES states compiles, one more is refused; the
    edge-condition cap is refused with the size that passed it; both name the formula."""
    import spot

    from ltl_datagen import automaton
    from ltl_datagen.errors import AutomatonTooLarge

    text = "G (a -> X b) & F c"
    f = spot.formula(text)
    n = spot.translate(spot.from_ltlf(f, "alive"), "buchi", "sbacc", "low").num_states()
    props = ("a", "b", "c")
    monkeypatch.setattr(automaton, "MAX_NBA_STATES", n)
    automaton._spot_to_dfa(f, props)
    monkeypatch.setattr(automaton, "MAX_NBA_STATES", n - 1)
    with pytest.raises(AutomatonTooLarge) as err:
        automaton._spot_to_dfa(f, props)
    assert (err.value.formula, err.value.what, err.value.size, err.value.cap) == (
        str(f), "Büchi automaton states", n, n - 1)
    monkeypatch.setattr(automaton, "MAX_NBA_STATES", 1 << 12)
    monkeypatch.setattr(automaton, "MAX_MASK_BYTES", 0)
    with pytest.raises(AutomatonTooLarge) as err:
        automaton._spot_to_dfa(f, props)
    first = err.value.size
    assert (err.value.formula, err.value.what, err.value.cap) == (
        str(f), "bytes of edge-condition tables", 0)
    assert first > 0 and first % (2 << len(props)) == 0  # whole tables of 2 * 2**m valuations
    monkeypatch.setattr(automaton, "MAX_MASK_BYTES", first - 1)  # one byte under: refused
    with pytest.raises(AutomatonTooLarge) as err:
        automaton._spot_to_dfa(f, props)
    assert err.value.size == first
    monkeypatch.setattr(automaton, "MAX_MASK_BYTES", first)  # exactly at the cap: passes it
    try:
        automaton._spot_to_dfa(f, props)
    except AutomatonTooLarge as later:
        assert later.size > first


def test_a_proposition_named_alive_is_not_confused_with_the_end_marker():
    """from_ltlf marks the end of the word with a fresh proposition; a formula may itself use
    one called ``alive`` (or ``_alive``): its DFA is the renamed formula's."""
    import spot

    from ltl_datagen import automaton
    from ltl_datagen.errors import LtlDatagenError

    plain = compile_formula("a U (b & X c)", ("a", "b", "c"))
    for name in ("alive", "_alive"):
        other = compile_formula(f"{name} U (b & X c)", (name, "b", "c"))
        assert np.array_equal(plain.table, other.table)
        assert np.array_equal(plain.accepting, other.accepting)
    both = compile_formula("alive U _alive", ("alive", "_alive"))
    assert np.array_equal(both.table, compile_formula("a U b", ("a", "b")).table)
    with pytest.raises(LtlDatagenError,
                       match=r"^automaton proposition 'z' is not among \('a',\)$"):
        automaton._spot_to_dfa(spot.formula("a & z"), ("a",))


def test_unique_rows_checks_every_block_of_wide_rows(monkeypatch):
    """The exact check walks the rows in blocks of 16 MB; rows of 2**20 uint64 columns are two
    to a block, so a collision after the first blocks must still be found (every hash equal)."""
    from ltl_datagen import automaton

    rows = np.zeros((7, 1 << 20), dtype=np.uint64)
    rows[5:, 0] = 1  # rows 0-4 equal, rows 5-6 another class
    monkeypatch.setattr(automaton, "_HASH_MULT", np.zeros_like(automaton._HASH_MULT))
    first, inv = automaton._unique_rows(rows)
    assert len(first) == 2 and inv.tolist() == [inv[0]] * 5 + [inv[5]] * 2 and inv[0] != inv[5]


def test_the_subset_cap_names_the_formula_being_compiled(monkeypatch):
    import spot

    from ltl_datagen import automaton
    from ltl_datagen.errors import AutomatonTooLarge

    f = spot.formula("F (a & X (b & X c))")
    monkeypatch.setattr(automaton, "MAX_DFA_SUBSETS", 2)
    for limit in (0, 10**9):  # numpy and Python constructions
        monkeypatch.setattr(automaton, "PYTHON_LIMIT", limit)
        with pytest.raises(AutomatonTooLarge) as err:
            automaton._spot_to_dfa(f, ("a", "b", "c"))
        assert (err.value.formula, err.value.what) == (str(f), "subset-construction states")


@pytest.mark.parametrize("build", ["_subsets_python", "_subsets_numpy"])
def test_the_empty_set_is_its_own_state_when_the_initial_state_is_not_zero(build):
    """NFA 2 -1-> 0 -1-> 1 (accepting), nothing else: a 0 leads to the empty set, which must be
    a rejecting sink of its own, not confused with the initial set."""
    from ltl_datagen import automaton

    on_one = np.array([False, True])
    edges = [(2, 0, on_one), (0, 1, on_one)]
    acc = np.array([False, True, False])
    rows, accepting = getattr(automaton, build)(3, edges, np.arange(2), 2, acc, "t")
    table, final = minimize(rows, accepting)
    for word in ([1, 1], [0, 1, 1], [1, 0, 1, 1], [0], [1], [1, 1, 1]):
        state = 0
        for v in word:
            state = int(table[state, v])
        assert bool(final[state]) == _subset_simulation(edges, 2, acc, word), word


def test_refine_checks_the_first_letter_of_every_signature(monkeypatch):
    """With a hash blind to letter 0, states that differ only there collide; the exact check
    must still split them (it has to read letter 0 too)."""
    from ltl_datagen import automaton

    mult = np.ones_like(automaton._HASH_MULT)
    mult[1] = 0  # the multiplier of letter 0
    monkeypatch.setattr(automaton, "_HASH_MULT", mult)
    # states 0 and 1: class 0, successors' classes (1, 0) and (0, 0); states 2 and 3: class 1
    t = np.array([[2, 0], [0, 0], [2, 2], [3, 3]])
    cls = np.array([0, 0, 1, 1])
    new = automaton._refine(cls, t)
    assert new[0] != new[1] and new[2] == new[3] and len(np.unique(new)) == 3


def test_the_edge_table_cap_admits_exactly_its_size(monkeypatch):
    """The cap is inclusive: after every edge condition the cap is set to exactly the size the
    check is about to compute, and the compilation must go through."""
    import spot

    from ltl_datagen import automaton

    real, depth, checks = automaton._eval_bdd, [0], []

    def at_the_cap(cond, var_to_bit, bits, memo):
        depth[0] += 1
        try:
            return real(cond, var_to_bit, bits, memo)
        finally:
            depth[0] -= 1
            if depth[0] == 0:  # an edge's condition is done: the cap check comes next
                automaton.MAX_MASK_BYTES = len(memo) * bits.shape[1]
                checks.append(automaton.MAX_MASK_BYTES)

    monkeypatch.setattr(automaton, "MAX_MASK_BYTES", automaton.MAX_MASK_BYTES)
    monkeypatch.setattr(automaton, "_eval_bdd", at_the_cap)
    automaton._spot_to_dfa(spot.formula("G (a -> X b) & F c"), ("a", "b", "c"))
    assert len(checks) > 3


@pytest.mark.parametrize("kind", ["random", "indicator"])
@pytest.mark.parametrize("n_masks", [1, 5, 62, 63, 130])
def test_letters_are_the_classes_of_valuations_no_condition_tells_apart(n_masks, kind):
    """``_letters`` against its definition, by brute force over each valuation's bits.

    130 conditions take three refinement chunks of 62; repeated and complementary masks check
    that duplicates are merged and that a chunk's classes refine, not replace, the earlier ones.
    Each valuation belongs to one of 140 buckets and each mask is a function of the bucket, so
    letters group many valuations. "indicator" masks (bucket == j) are each the only one that
    tells bucket j apart, so a condition skipped at a chunk's edge changes the letters.
    """
    from ltl_datagen.automaton import _letters

    rng = np.random.default_rng(n_masks)
    width = 512
    bucket = rng.integers(0, 140, size=width)
    if kind == "random":
        masks = [rng.random(140)[bucket] < 0.5 for _ in range(n_masks)]
    else:
        masks = [bucket == j for j in range(n_masks)]
    masks += [masks[0].copy(), ~masks[-1]]
    letter_of, first = _letters(masks, width)

    signature = [tuple(bool(m[v]) for m in masks) for v in range(width)]
    by_signature: dict[tuple, int] = {}
    expected = np.array([by_signature.setdefault(s, len(by_signature)) for s in signature])
    assert np.array_equal(letter_of, expected)  # same classes, numbered by first valuation
    assert first.tolist() == [signature.index(s) for s in by_signature]
