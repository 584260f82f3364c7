"""Hand-written formula families: the shapes their sources define, seeded, and a readable corpus."""

from __future__ import annotations

import re

import pytest
from click.testing import CliRunner

from ltl_datagen import SYMBOL, parse, read_corpus
from ltl_datagen.cli import main
from ltl_datagen.errors import LtlDatagenError
from ltl_datagen.families import FAMILIES, family_formulas

SHAPES = {  # the family's definition, as a pattern over its text
    "sequence": r"^(F\(\w & )+F \w\)+$",
    "absence": r"^G !\w$",
    "universality": r"^G \w$",
    "existence": r"^F \w$",
    "response": r"^G\(\w -> F \w\)$",
    "precedence": r"^!\w W \w$",
    "recurrence": r"^G F \w$",
    "eventually-avoid": r"^F \w & G !\w$",
}


@pytest.mark.parametrize("name", list(FAMILIES))
def test_each_family_is_distinct_parsable_formulas_over_distinct_propositions(name):
    formulas = family_formulas(name, SYMBOL, 60, seed=3)
    assert formulas and len(set(formulas)) == len(formulas)
    assert formulas == family_formulas(name, SYMBOL, 60, seed=3)  # seeded
    for text in formulas:
        props = re.findall(r"\b[a-e]\b", text)
        assert len(props) == len(set(props)), text  # no proposition twice within one formula
        parse(text, SYMBOL)
        if name in SHAPES:
            assert re.match(SHAPES[name], text), text


def test_sequences_have_two_to_four_steps_and_safety_adds_one_global_constraint():
    lengths = {t.count("F") for t in family_formulas("sequence", SYMBOL, 200, seed=0)}
    assert lengths == {2, 3, 4}
    for text in family_formulas("sequence-safety", SYMBOL, 50, seed=0):
        seq, safe = text.rsplit(" & G !", 1)
        assert re.match(SHAPES["sequence"], seq) and safe not in seq


def test_small_families_run_out_instead_of_repeating():
    assert sorted(family_formulas("absence", SYMBOL, 100, seed=0)) == [
        f"G !{p}" for p in "abcde"]
    assert len(family_formulas("response", SYMBOL, 100, seed=0)) == 20  # 5 x 4 ordered pairs


def test_unknown_family_is_an_error_naming_the_known_ones():
    with pytest.raises(LtlDatagenError, match="unknown family 'nope'; known: sequence"):
        family_formulas("nope", SYMBOL, 5, seed=0)


def test_cli_writes_one_split_per_family_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "fam.parquet"
    args = ["families", "-o", str(out), "--n", "20", "--family", "sequence",
            "--family", "absence"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    corpus = read_corpus(out)
    assert set(corpus.splits) == {"sequence", "absence"}
    assert len(corpus.split_indices("sequence")) == 20 and len(corpus.split_indices("absence")) == 5
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 1 and "exists; pass --force" in again.output
    bad = CliRunner().invoke(main, ["families", "-o", str(out), "--force", "--family", "x"])
    assert bad.exit_code == 1 and "unknown family 'x'" in bad.output
