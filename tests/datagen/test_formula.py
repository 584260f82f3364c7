import pytest
import spot

from ltl_datagen.domains import SYMBOL
from ltl_datagen.errors import FormulaSyntaxError, UnknownPropositionError, UnsupportedFormulaError
from ltl_datagen.formula import Formula, ap, node, node_vocabulary, parse


def test_printed_formula_parses_back_to_the_same_tree(random_formulas):
    for f in random_formulas(300, (1, 20), seed=1):
        canon = f.canonicalize()
        assert parse(str(canon)) == canon
        assert parse(str(f)).canonical == f.canonical


def test_tree_is_spots_parse_and_rebuilds_the_identical_spot_formula(random_formulas):
    for f in random_formulas(300, (1, 20), seed=2):
        g = spot.formula(str(f))
        tree = Formula.from_spot(g)
        assert tree.to_spot() == g  # Spot formulas are hash-consed: same object, same formula
        assert tree.canonical == str(tree)
        assert spot.formula(tree.canonical) == g


def test_nary_and_or_become_left_deep_chains_with_sorted_operands():
    t = parse("c & (b & a)")
    assert t == parse("a & b & c")
    assert t == node("&", node("&", ap("a"), ap("b")), ap("c"))
    assert parse("a U b U c") == node("U", ap("a"), node("U", ap("b"), ap("c")))


def test_precedence_follows_spot_not_left_to_right():
    # the authors' nltk parse grouped this as &(|(a,b),c); Spot binds & tighter than |
    assert parse("a | b & c") == node("|", ap("a"), node("&", ap("b"), ap("c")))


def test_size_depth_and_propositions():
    f = parse("G(a -> X b) & F c")
    assert (f.size, f.depth, len(f.propositions())) == (8, 4, 3)
    assert parse("a").depth == 0


def test_skeleton_ignores_proposition_names_and_operand_order():
    assert parse("a & F b").skeleton() == parse("F c & d").skeleton()
    assert parse("(a & b) & F c").skeleton() == parse("F a & (b & c)").skeleton()
    assert parse("a U F b").skeleton() != parse("F a U b").skeleton()


def test_tree_arrays_are_preorder_with_children_after_parents():
    vocab = node_vocabulary(SYMBOL)
    f = parse("G(a -> X b) & F c")
    kinds, children = f.tree_arrays(vocab)
    assert kinds[0] == vocab["&"]
    names = {v: k for k, v in vocab.items()}
    assert [names[k] for k in kinds] == ["&", "F", "c", "G", "->", "a", "X", "b"]
    assert children.tolist()[0] == [1, 3]
    assert all(c == -1 or c > i for i, row in enumerate(children.tolist()) for c in row)


def test_tree_arrays_count_shared_subtrees_once_per_occurrence():
    shared = node("U", ap("z"), ap("a"))
    f = parse("a & F a").replace_ap({"a": shared})
    vocab = node_vocabulary(SYMBOL, extra=("z",))
    kinds, children = f.tree_arrays(vocab)
    assert len(kinds) == 8  # F(z U a) & (z U a): both copies of the shared subtree
    assert children.tolist()[0] == [1, 5]


@pytest.mark.parametrize(
    ("text", "column"), [("G(a -> ) & F c", 8), ("a U", 4), ("G(a", 2), ("a & & b", 5)]
)
def test_malformed_formula_error_names_the_column(text, column):
    with pytest.raises(FormulaSyntaxError) as err:
        parse(text)
    assert err.value.column == column
    assert f"column {column}" in str(err.value)
    assert "\n" not in str(err.value)


def test_empty_formula_and_unknown_proposition_and_sere_are_clear_errors():
    with pytest.raises(FormulaSyntaxError, match="empty"):
        parse("   ")
    with pytest.raises(UnknownPropositionError, match=r"'z'.*symbol domain"):
        parse("F z", SYMBOL)
    with pytest.raises(UnsupportedFormulaError, match="SERE"):
        parse("{a;b}[]-> c")


def test_canonical_form_does_not_depend_on_formula_creation_order():
    # Spot sorts n-ary operands by creation order inside the process; ours must not.
    first = parse("G c & (c | G X (a & !a))").canonical
    spot.formula("c | G X (a & !a)")
    assert parse("(c | G X(a & !a)) & G c").canonical == first


@pytest.mark.parametrize("text", ['"a b" & c', '"a-b" U c', 'G "x.y"', '"Fa" | F a'])
def test_names_that_need_quotes_print_quoted_and_parse_back(text):
    f = parse(text)
    assert parse(str(f)) == f
    assert spot.formula(f.canonical) == spot.formula(text)


def test_strong_next_converts_to_spot():
    f = parse("G(a -> X[!] b)")
    assert f.to_spot() == spot.formula("G(a -> X[!] b)")
    assert "X[!]" in f.operators() and parse(str(f)) == f


def test_operator_names_as_propositions_and_deep_nesting_are_refused():
    with pytest.raises(UnsupportedFormulaError, match="name of an operator"):
        parse('"F" & a')
    with pytest.raises(UnsupportedFormulaError, match="250 levels deep"):
        parse("X " * 250 + "a")
    with pytest.raises(UnsupportedFormulaError, match="299 levels deep"):
        parse(" & ".join(f"p{i}" for i in range(300)))
    assert parse("X " * 200 + "a").depth == 200


def _reference_from_spot(f) -> Formula:
    """The conversion spelled out without memo or shared printing: operands of n-ary ``&``/``|``
    sorted by ``str`` of each converted operand, left-deep chains."""
    kind = f.kindstr()
    if kind == "ap":
        return ap(f.ap_name())
    if kind in ("tt", "ff"):
        return Formula("true" if kind == "tt" else "false")
    op = {"Not": "!", "And": "&", "Or": "|", "strong_X": "X[!]", "Implies": "->",
          "Equiv": "<->", "Xor": "xor"}.get(kind, kind)
    kids = [_reference_from_spot(c) for c in f]
    if op in ("&", "|"):
        kids.sort(key=str)
        tree = kids[0]
        for k in kids[1:]:
            tree = Formula(op, (tree, k))
        return tree
    return Formula(op, tuple(kids))


@pytest.mark.parametrize("limit", [100_000, 7])
def test_canonical_pair_is_the_constructor_round_trip_and_its_print(
    random_formulas, monkeypatch, limit
):
    # canonical_pair parses the printed tree and converts back through a memo (cleared whole at
    # its limit); it must equal building the Spot formula node by node and converting plainly
    from ltl_datagen import formula as module
    from ltl_datagen.domains import CRAFT

    monkeypatch.setattr(module, "_FROM_SPOT_LIMIT", limit)
    monkeypatch.setattr(module, "_FROM_SPOT", {})
    texts = ['G(a -> X[!] b)', '(a W b) M (c R !d)', 'a xor (b <-> c)', 'F(a & true) | false',
             'X(a | b | (c & d & a))', '"a b" & !"Fa"', 'X false']
    formulas = [*random_formulas(400, (1, 20), seed=5), *map(parse, texts),
                *random_formulas(200, (1, 20), seed=6, domain=CRAFT)]
    for f in formulas:
        tree, text = f.canonical_pair()
        reference = _reference_from_spot(f.to_spot())
        assert tree == reference
        assert text == str(reference)
        assert f.canonicalize() == reference
