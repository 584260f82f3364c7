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


def test_a_filtered_family_keeps_the_first_solvable_formulas_in_draw_order():
    """The check sees each candidate with make's per-formula map seed; unsolvable ones and ones
    over the check's memory cap are dropped, and drawing stops once ``n`` are kept."""
    from ltl_datagen.domains import CRAFT
    from ltl_datagen.errors import AutomatonTooLarge
    from ltl_datagen.families import solvable_family_formulas
    from ltl_datagen.generate import stable_seed

    calls = []

    def check(f, *, horizon, n_maps, seed):
        calls.append((str(f), horizon, n_maps, seed))
        if "gold" in str(f):
            raise AutomatonTooLarge(str(f), "states", 2, 1)
        return "gem" not in str(f)

    drawn = family_formulas("sequence", CRAFT, 40, seed=2)
    kept, tried = solvable_family_formulas("sequence", CRAFT, 5, 2, check, horizon=9, n_maps=3)
    want = [t for t in drawn if "gold" not in t and "gem" not in t][:5]
    assert kept == want and tried == drawn.index(want[-1]) + 1 == len(calls)
    for text, (seen, horizon, n_maps, seed) in zip(drawn, calls):
        canonical = str(parse(text, CRAFT).canonicalize())
        assert (horizon, n_maps, seed) == (9, 3, stable_seed(2, canonical)) and seen == str(
            parse(text, CRAFT))


def test_cli_writes_craft_families_of_solvable_formulas(tmp_path):
    from ltl_datagen.generate import solvability_check, stable_seed

    if solvability_check("craft") is None:
        pytest.skip("ltl-envs (the Craft solvability check) is not installed")
    out = tmp_path / "craft-fam.parquet"
    result = CliRunner().invoke(main, ["families", "--domain", "craft", "-o", str(out), "--n",
                                       "4", "--family", "until", "--family", "existence"])
    assert result.exit_code == 0, result.output
    assert "(solvable: 4 of " in result.output
    corpus = read_corpus(out)
    assert corpus.domain.name == "craft" and set(corpus.splits) == {"until", "existence"}
    check = solvability_check("craft")
    for record in corpus.records():  # each solvable on the maps make would check it on
        seed = stable_seed(0, record.canonical)
        assert check(record.formula, horizon=corpus.horizon, n_maps=4, seed=seed), record.canonical


def test_craft_families_without_a_solvability_check_is_a_one_line_error(tmp_path, monkeypatch):
    from ltl_datagen import generate

    monkeypatch.setattr(generate, "solvability_check", lambda domain: None)
    out = tmp_path / "none.parquet"
    result = CliRunner().invoke(main, ["families", "--domain", "craft", "-o", str(out)])
    assert result.exit_code == 1 and "pip install ltl-envs" in result.output
    assert not out.exists()


def test_an_unwritable_output_is_a_one_line_error_before_and_at_the_write(tmp_path, monkeypatch):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    r = CliRunner().invoke(main, ["families", "-o", str(afile / "f.parquet"), "--n", "2"])
    assert r.exit_code == 1 and "Error: cannot write" in r.output and "Traceback" not in r.output

    from ltl_datagen import corpus

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(corpus, "write_corpus", refuse)
    out = tmp_path / "f.parquet"
    r = CliRunner().invoke(main, ["families", "-o", str(out), "--n", "2", "--family", "absence"])
    assert r.exit_code == 1 and f"cannot write {out}: Permission denied" in r.output
    assert not out.exists()
