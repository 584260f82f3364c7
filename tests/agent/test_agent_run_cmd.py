"""``ltl-agent run``: a typed formula executed zero-shot; the printed trace is checked against the
formula's own DFA (recompiled with ltl-datagen), and each user error is one line with exit 1."""

from __future__ import annotations

import re

import pytest
from click.testing import CliRunner

from ltl_agent.cli import main
from ltl_agent.config import A2CConfig
from ltl_agent.train import train
from ltl_datagen import CRAFT, SYMBOL, compile_formula, parse
from ltl_datagen.automaton import domain_propositions
from ltl_envs.craft.world import ALPHABET

_SYMBOL_STEP = re.compile(r"^\s*(\d+)\s+(\d+)\s+([+-]\d+\.\d+)\s+\{(.*)\}$")
_CRAFT_STEP = re.compile(
    r"^\s*(\d+)\s+(up|down|left|right|use)\s+\((\d),(\d)\)\s+(\S+)\s+(\d+)\s+([+-]\d+\.\d+)"
    r"\s+\{(.*)\}$"
)


def _invoke(*args: str):
    return CliRunner().invoke(main, ["run", *map(str, args)])


def _steps(lines: list[str], pattern: re.Pattern) -> list[re.Match]:
    return [m for m in map(pattern.match, lines) if m]


def _sets(text: str) -> set[str]:
    return {p for p in text.split(", ") if p}


@pytest.mark.parametrize("text", [
    "G(a -> X b) & F c", "F a | F !a", "a R b", "X[!] a & (b <-> c)", "!a W (b xor c)",
])
def test_printed_trace_is_what_the_formulas_dfa_reads(symbol_run, text):
    r = _invoke(symbol_run, text, "--horizon", "6")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    steps = _steps(lines, _SYMBOL_STEP)
    assert steps and [int(m[1]) for m in steps] == list(range(1, len(steps) + 1))
    f = parse(text, SYMBOL)
    dfa = compile_formula(f, domain_propositions(f, SYMBOL))  # the env's (the corpus's) DFA
    state = 0
    for m in steps:  # the printed DFA states are the original formula's, step by step
        state = int(dfa.table[state, dfa.encode(_sets(m[4]))])
        assert int(m[2]) == state
    verdict = lines[-1]
    trace = [_sets(m[4]) for m in steps]
    assert verdict.startswith("accepted: ")
    assert (verdict == "accepted: yes") == dfa.accepts(trace)
    if verdict == "accepted: yes":
        assert len(steps) == 6  # success is judged at the horizon
    if not f.operators() <= {"!", "&", "|", "X", "F", "G", "U"}:
        assert f"network reads: {f.to_core()}" in lines
    ratio = float(re.search(r"acceptance ratio: (\S+) at T=6", r.output)[1])
    assert 0 < ratio <= 1


def test_a_formula_any_trace_satisfies_is_accepted(symbol_run):
    r = _invoke(symbol_run, "F a | F !a")
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[-1] == "accepted: yes"
    assert len(_steps(r.output.splitlines(), _SYMBOL_STEP)) == 15  # the run's horizon


def test_craft_run_prints_the_map_and_positions(craft_run):
    r = _invoke(craft_run, "F(gem -> tree) & F silver", "--map-seed", "3", "--seed", "1")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    at = lines.index(next(line for line in lines if line.startswith("map (")))
    grid = [row.strip() for row in lines[at + 1 : at + 8]]
    assert grid[0] == "#######" and sum(row.count(c) for row in grid for c in "^v<>") == 1
    steps = _steps(lines, _CRAFT_STEP)
    assert steps and all(1 <= int(m[3]) <= 5 and 1 <= int(m[4]) <= 5 for m in steps)
    served = parse(next(line for line in lines if line.startswith("network reads: "))[15:])
    used = served.propositions()
    dfa = compile_formula(served, tuple(p for p in ALPHABET if p in used))
    trace = [_sets(m[8]) for m in steps]
    assert (lines[-1] == "accepted: yes") == dfa.accepts(trace)
    assert set().union(*trace) <= set(CRAFT.propositions) | used


@pytest.mark.parametrize("which,text,extra,message", [
    ("symbol", "F z", [], "names 'z', not propositions of the symbol domain"),
    ("symbol", "G(a ->", [], "malformed formula 'G(a ->' at column"),
    ("symbol", "a & X[!] !a & X[!] a", [], "accepts no trace of 15 steps"),
    ("symbol", "true", [], "names no proposition"),
    ("symbol", "F a", ["--map-seed", "1"], "map seed is for Craft runs"),
    ("craft", "F a & G b", [], "is a craft run, but 'F a & G b' is a symbol formula"),
])
def test_errors_are_one_line_with_exit_1(symbol_run, craft_run, which, text, extra, message):
    run = symbol_run if which == "symbol" else craft_run
    r = _invoke(run, text, *extra)
    assert r.exit_code == 1, r.output
    assert message in r.output and "Traceback" not in r.output
    assert r.output.count("\n") == 1 and r.output.startswith("Error: ")


def test_missing_run_is_a_one_line_error_and_a_bad_horizon_a_usage_error(symbol_run, tmp_path):
    r = _invoke(tmp_path / "nothing", "F a")
    assert r.exit_code == 1 and r.output.startswith("Error: no checkpoint at")
    assert r.output.count("\n") == 1
    r = _invoke(symbol_run, "F a", "--horizon", "0")
    assert r.exit_code == 2 and "--horizon" in r.output and "Traceback" not in r.output


def test_a_progression_run_prints_what_remains_after_each_step(symbol_corpus, tmp_path):
    """The remaining formula printed after each step is the progression of the typed formula
    along the printed valuations (checked by exact counting against the formula's DFA)."""
    from ltl_datagen.counting import count_table
    from ltl_datagen.progression import progress, simplify

    config = A2CConfig(model="progression", num_envs=16, total_env_steps=16 * 15,
                       eval_interval=0, log_interval=1, threads=1)
    run = train(symbol_corpus, tmp_path / "progression", config, progress=False,
                log=lambda m: None)
    text = "G(a -> X b) & F c"
    result = _invoke(run, text, "--seed", "0")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    rows = [re.match(r"^\s*(\d+)\s+(\d+)\s+([+-]\d+\.\d+)\s+\{(.*)\}  remaining: (.+)$", x)
            for x in lines]
    rows = [m for m in rows if m]
    assert rows and len(rows) == sum(1 for x in lines if re.match(r"^\s+\d+\s+\d+\s", x))
    f = parse(text).to_core()
    props = domain_propositions(f, SYMBOL)
    horizon = 15
    expected = simplify(f)
    for m in rows:
        t = int(m.group(1))
        expected = progress(expected, frozenset(_sets(m.group(4))))
        shown = parse(m.group(5))
        if t < horizon and shown.op not in ("true", "false"):
            left = horizon - t
            mine = count_table(compile_formula(expected, props), left, len(props))[left][0]
            theirs = count_table(compile_formula(shown, props), left, len(props))[left][0]
            assert mine == theirs, (t, expected, shown)


def test_show_writes_the_agent_beside_the_planner_on_one_novel_map(craft_run, craft_corpus,
                                                                    symbol_run, symbol_corpus,
                                                                    tmp_path):
    """ltl-agent show: both episodes start on the same map (identical left and right halves of
    the first frame below the captions), the planner's succeeds in exactly the shortest number of
    steps, the GIF has one frame per step of the longer episode; errors are one line."""
    import numpy as np
    from PIL import Image

    from ltl_agent.show import CAPTION, GAP, side_by_side
    from ltl_datagen import read_corpus

    corpus = read_corpus(craft_corpus)
    fid = int(corpus.record(corpus.split_indices("test-in")[0]).id)
    shown = side_by_side(craft_run, craft_corpus, fid, seed=4)
    assert shown.split == "test-in" and shown.formula == "F gold"
    assert shown.planner is not None and shown.planner.result == "success"
    assert shown.planner.steps == shown.shortest > 0
    assert len(shown.frames) == max(shown.agent.steps, shown.planner.steps) + 1
    first = shown.frames[0]
    w = (first.shape[1] - GAP) // 2
    np.testing.assert_array_equal(first[CAPTION:, :w], first[CAPTION:, w + GAP:])
    other = side_by_side(craft_run, craft_corpus, fid, seed=5)
    assert not np.array_equal(other.frames[0][CAPTION:, :w], first[CAPTION:, :w])  # new map
    # the episode `ltl-agent eval --seeds 4` counted for each formula: same map, same outcome
    from ltl_agent.checkpoint import load_checkpoint
    from ltl_agent.evaluate import evaluate_split

    agent = load_checkpoint(craft_run).agent()
    ev = evaluate_split(agent, corpus, "test-in", seed=4, num_envs=3).episodes
    for k, row in enumerate(ev.ids.tolist()):
        got = side_by_side(craft_run, craft_corpus, int(row), seed=4)
        assert got.shortest == ev.shortest[k]
        assert (got.agent.result == "success") == ev.success[k]
        assert (got.agent.result == "violation") == ev.violation[k]
        assert got.agent.steps == (ev.steps[k] if ev.success[k] else ev.length[k]), row

    out = tmp_path / "episode.gif"
    args = ["show", str(craft_run), str(craft_corpus), "--formula", str(fid), "--seed", "4",
            "--out", str(out)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert f"formula {fid} (test-in): F gold" in result.output
    assert f"planner success in {shown.shortest} step" in result.output
    with Image.open(out) as gif:
        assert gif.n_frames == len(shown.frames)
    again = CliRunner().invoke(main, args)
    assert again.exit_code != 0 and "exists; pass --force" in again.output
    for bad, message in [
        (["show", str(symbol_run), str(symbol_corpus), "--formula", "0", "--out",
          str(tmp_path / "s.gif")], "show draws Craft episodes"),
        (["show", str(craft_run), str(craft_corpus), "--formula", "999", "--out",
          str(tmp_path / "n.gif")], "has no row with id 999"),
    ]:
        result = CliRunner().invoke(main, bad)
        assert result.exit_code == 1 and message in result.output, result.output
        assert "Traceback" not in result.output


def test_views_act_on_the_ensemble_and_need_a_run_trained_on_views(symbol_corpus, symbol_run,
                                                                   tmp_path):
    """--views K: the printed trace is still what the formula's DFA reads, and it is the
    ensemble's: the same as the first episode of ``evaluate_views`` on a one-formula corpus.
    A run trained without views refuses, in one line."""
    import numpy as np

    from ltl_agent.checkpoint import load_checkpoint
    from ltl_agent.views import ViewEnsemble
    from ltl_datagen.corpus import read_corpus, write_formula_list
    from ltl_envs import SymbolVectorEnv

    config = A2CConfig(num_envs=16, total_env_steps=16 * 15 * 2, eval_interval=0, threads=1,
                       rename=True, commute=True)
    run = train(symbol_corpus, tmp_path / "views", config, progress=False, log=lambda m: None)
    text = "(a U b) & F (c | d)"
    r = _invoke(run, text, "--views", "8")
    assert r.exit_code == 0, r.output
    printed = [_sets(m[4]) for m in _steps(r.output.splitlines(), _SYMBOL_STEP)]
    # the same episode, driven through ViewEnsemble directly
    path = tmp_path / "one.parquet"
    write_formula_list(path, {"run": [text]}, SYMBOL, 15)
    corpus = read_corpus(path)
    agent = load_checkpoint(run).agent()
    agent.eval()
    env = SymbolVectorEnv(corpus, "run", 1, autoreset=False, seed=0)
    obs, _ = env.reset(seed=0)
    ensemble = ViewEnsemble(agent, corpus, "run", 8, 1, 0)
    ensemble.reset(np.array([corpus.record(0).id]), seed=1, episode_seed=0)
    played = []
    for _ in range(len(printed)):
        action = ensemble.act(obs)
        obs, *_ = env.step(action)
        ensemble.advance()
        played.append({p for p, b in zip("abcde", action[0]) if b})
    assert played == printed
    r = _invoke(symbol_run, "F a", "--views", "4")
    assert r.exit_code == 1 and "trained with neither" in r.output
    assert len(r.output.strip().splitlines()) == 1
