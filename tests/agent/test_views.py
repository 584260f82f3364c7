"""Evaluation on a view ensemble (ltl-agent eval --views K): one view is the standard protocol
exactly, all views of a formula live one episode (Craft: on one map, renamed with the formula),
and runs that cannot have views are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.cli import main
from ltl_agent.config import A2CConfig
from ltl_agent.errors import LtlAgentError
from ltl_agent.evaluate import evaluate_split
from ltl_agent.train import train
from ltl_agent.views import evaluate_views
from ltl_datagen import read_corpus
from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import SYMBOL

FORMULAS = ["F a & G (b | X c)", "(a U b) | (F c & X d)", "G !e & (F (a & F b) | X c)",
            "F (a & X b) & G !c", "(b U c) | X (d & e)", "G (a | b) & F !a", "!a U (b & X c)"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("views")
    corpus = tmp / "andor.parquet"
    write_formula_list(corpus, {"train": FORMULAS, "test-1-10": FORMULAS[::-1]}, SYMBOL,
                       horizon=15)
    runs = {}
    for name, kw in {"both": {"rename": True, "commute": True}, "plain": {}}.items():
        cfg = A2CConfig(num_envs=32, total_env_steps=32 * 15 * 4, eval_interval=0,
                        checkpoint_interval=4, lr=3e-3, **kw)
        runs[name] = train(corpus, tmp / name, cfg, progress=False, log=lambda m: None)
    return read_corpus(corpus), runs


def _agent(run):
    agent = load_checkpoint(run).agent()
    agent.eval()
    return agent


def test_one_view_is_the_standard_evaluation(trained):
    corpus, runs = trained
    agent = _agent(runs["both"])
    for split in ("train", "test-1-10"):
        ref = evaluate_split(agent, corpus, split, num_envs=3)
        got = evaluate_views(agent, corpus, split, 1, num_envs=3)
        np.testing.assert_array_equal(got.episodes.success, ref.episodes.success)
        np.testing.assert_array_equal(got.episodes.steps, ref.episodes.steps)
        np.testing.assert_array_equal(got.episodes.ids, ref.episodes.ids)
        assert (got.successes, got.formulas) == (ref.successes, ref.formulas)


def test_the_views_of_a_formula_live_one_episode(trained, monkeypatch):
    """Every step, each view env of a formula is in the plain env's DFA state on the same
    formula, until the episode ends, and the views differ in their pictures."""
    import ltl_envs

    corpus, runs = trained
    agent = _agent(runs["both"])
    events = []  # in call order: ("reset", n, kinds) and ("step", n, dfa state, id, term)
    step, reset = ltl_envs.SymbolVectorEnv.step, ltl_envs.SymbolVectorEnv.reset

    def recording_step(self, actions):
        out = step(self, actions)
        events.append(("step", self.num_envs, out[4]["dfa_state"].copy(),
                       out[4]["formula_id"].copy(), out[2].copy()))
        return out

    def recording_reset(self, **kw):
        out = reset(self, **kw)
        events.append(("reset", self.num_envs, out[0]["formula_kinds"].copy()))
        return out

    monkeypatch.setattr(ltl_envs.SymbolVectorEnv, "step", recording_step)
    monkeypatch.setattr(ltl_envs.SymbolVectorEnv, "reset", recording_reset)
    views, chunk = 4, 3
    result = evaluate_views(agent, corpus, "test-1-10", views, num_envs=chunk)
    assert result.formulas == len(FORMULAS)
    steps = [e for e in events if e[0] == "step"]
    resets = [e for e in events if e[0] == "reset"]
    assert len(resets) == 2 * 3  # plain and view env, once per chunk of 3 formulas (7 formulas)
    checked = 0
    live = np.ones(chunk, dtype=bool)
    for (_, n0, q0, id0, term0), (_, n1, q1, id1, _) in zip(steps[::2], steps[1::2]):
        assert (n0, n1) == (chunk, chunk * (views - 1))
        for v in range(views - 1):
            rows = slice(v * chunk, (v + 1) * chunk)
            np.testing.assert_array_equal(id1[rows][live], id0[live])
            np.testing.assert_array_equal(q1[rows][live], q0[live])
        checked += int(live.sum())
        live = live & ~term0
        if not live.any():
            live = np.ones(chunk, dtype=bool)  # the next chunk starts
    assert checked >= 7 * 5
    pictures = [e[2] for e in resets]
    # renamed views show other proposition kinds than the plain picture of the same formula
    assert any(not np.array_equal(np.tile(p, (views - 1, 1)), q)
               for p, q in zip(pictures[::2], pictures[1::2]))


def test_views_need_a_run_trained_on_views_and_the_cli_records_them(trained, tmp_path):
    corpus, runs = trained
    with pytest.raises(LtlAgentError, match="trained with neither"):
        evaluate_views(_agent(runs["plain"]), corpus, "test-1-10", 4)
    result = CliRunner().invoke(main, ["eval", str(runs["plain"]), str(corpus.path),
                                       "--views", "4"])
    assert result.exit_code != 0 and "trained with neither" in result.output
    assert "Traceback" not in result.output
    out = tmp_path / "views.json"
    result = CliRunner().invoke(main, ["eval", str(runs["both"]), str(corpus.path), "--views",
                                       "4", "--json-out", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert data["views"] == 4 and data["results"][0]["formulas"] == len(FORMULAS)
    # the table gives a view-ensemble evaluation its own row
    (runs["both"] / "views.json").write_text(out.read_text())
    table = CliRunner().invoke(main, ["table", str(runs["both"]), "--results", "views.json"])
    assert table.exit_code == 0, table.output
    assert ", 4 views" in table.output


CRAFT_FORMULAS = ["F (gem & F tree)", "F gold & G !factory", "(!tree U workbench) & F silver",
                  "F (grass & F toolshed)", "G !gem & F (workbench | factory)"]


@pytest.fixture(scope="module")
def craft_trained(tmp_path_factory):
    from ltl_datagen.domains import CRAFT

    tmp = tmp_path_factory.mktemp("craft_views")
    corpus = tmp / "craft.parquet"
    write_formula_list(corpus, {"train": CRAFT_FORMULAS, "test-1-10": CRAFT_FORMULAS[::-1]},
                       CRAFT)
    cfg = A2CConfig(num_envs=4, total_env_steps=4 * 15 * 2, eval_interval=0, rename=True,
                    commute=True)
    run = train(corpus, tmp / "run", cfg, progress=False, log=lambda m: None)
    return read_corpus(corpus), run


def test_one_craft_view_is_the_standard_evaluation(craft_trained):
    corpus, run = craft_trained
    agent = _agent(run)
    for seed in (0, 3):
        ref = evaluate_split(agent, corpus, "test-1-10", seed, num_envs=2)
        got = evaluate_views(agent, corpus, "test-1-10", 1, seed, num_envs=2)
        for field in ("ids", "success", "steps", "shortest", "violation", "length"):
            np.testing.assert_array_equal(getattr(got.episodes, field),
                                          getattr(ref.episodes, field))
        assert (got.successes, got.optimality_gap) == (ref.successes, ref.optimality_gap)
        assert (got.episodes.shortest > 0).all()  # every formula got a solvable map


def test_craft_views_live_one_episode_on_one_map_renamed(craft_trained, monkeypatch):
    """Each view of a Craft formula starts on the plain env's map with its objects renamed by
    the view's permutation, and stays at the plain robot's cell and DFA state every step."""
    import ltl_envs

    corpus, run = craft_trained
    agent = _agent(run)
    events = []
    step, reset = ltl_envs.CraftVectorEnv.step, ltl_envs.CraftVectorEnv.reset

    def recording_step(self, actions):
        out = step(self, actions)
        events.append(("step", self.num_envs, self.pos.copy(), out[4]["dfa_state"].copy(),
                       out[2].copy()))
        return out

    def recording_reset(self, **kw):
        out = reset(self, **kw)
        events.append(("reset", self.num_envs, self.objects.copy(), self.perm.copy(),
                       out[0]["formula_children"].copy()))
        return out

    monkeypatch.setattr(ltl_envs.CraftVectorEnv, "step", recording_step)
    monkeypatch.setattr(ltl_envs.CraftVectorEnv, "reset", recording_reset)
    views, chunk = 4, len(CRAFT_FORMULAS)
    result = evaluate_views(agent, corpus, "test-1-10", views, num_envs=chunk)
    assert result.formulas == chunk
    (_, _, objects0, _, children0), (_, n1, objects1, perm1, children1) = (
        e for e in events if e[0] == "reset" and e[1] in (chunk, chunk * (views - 1)))
    assert n1 == chunk * (views - 1)
    renamed = 0
    for v in range(views - 1):
        for i in range(chunk):
            row, perm = v * chunk + i, perm1[v * chunk + i]
            # the object named perm[o] stands where object o stands on the plain map
            np.testing.assert_array_equal(objects1[row][perm], objects0[i])
            renamed += int((perm != np.arange(len(perm))).any())
    assert renamed > 0
    # and the operands of & / | in another order in some view
    assert any(not np.array_equal(children1[v * chunk:(v + 1) * chunk], children0)
               for v in range(views - 1))
    steps = [e for e in events if e[0] == "step"]
    live = np.ones(chunk, dtype=bool)
    for (_, _, pos0, q0, term0), (_, _, pos1, q1, _) in zip(steps[::2], steps[1::2]):
        for v in range(views - 1):
            rows = slice(v * chunk, (v + 1) * chunk)
            np.testing.assert_array_equal(pos1[rows][live], pos0[live])
            np.testing.assert_array_equal(q1[rows][live], q0[live])
        live &= ~term0
        if not live.any():
            break
    assert len(steps) >= 2


def test_views_refuse_training_maps(craft_trained):
    from ltl_agent.evaluate import evaluate

    corpus, run = craft_trained
    with pytest.raises(LtlAgentError, match="single-view"):
        evaluate(_agent(run), corpus, ["test-1-10"], views=2, training_maps=True)


class _Mentions:
    """A stand-in policy that emits exactly the propositions its picture of the formula names,
    read off the shown node kinds: equivariant under renaming, so every view, mapped back to
    the formula's own propositions, asks for the same action, which only a correct mapping
    back can see."""

    training = False

    def __init__(self, real) -> None:
        self.spec, self.config = real.spec, real.config
        props = ("a", "b", "c", "d", "e")
        self.kind_of = np.array([real.spec.vocabulary[p] for p in props])

    def eval(self):
        return self

    def train(self, mode=True):
        return self

    def __call__(self, obs, state, start):
        import torch

        kinds = np.asarray(obs["formula_kinds"])
        named = (kinds[:, :, None] == self.kind_of[None, None, :]).any(1)
        logits = torch.as_tensor(np.where(named, 1.0, -1.0), dtype=torch.float32)
        return logits, torch.zeros(len(kinds)), state


def test_each_views_logits_are_mapped_back_to_the_formulas_own_propositions(trained,
                                                                           monkeypatch):
    import ltl_envs

    corpus, runs = trained
    stub = _Mentions(_agent(runs["both"]))
    played = []
    step = ltl_envs.SymbolVectorEnv.step

    def recording(self, actions):
        out = step(self, actions)
        if not self.rename_propositions:
            played.append((out[4]["formula_id"].copy(), out[4]["valuation"].copy()))
        return out

    monkeypatch.setattr(ltl_envs.SymbolVectorEnv, "step", recording)
    evaluate_views(stub, corpus, "test-1-10", 8, num_envs=len(FORMULAS))
    by_id = {r.id: r.formula for r in corpus.records("test-1-10")}
    ids, valuation = played[0]  # the first step: every episode is live
    for rid, v in zip(ids.tolist(), valuation.tolist()):
        want = sum(1 << i for i, p in enumerate("abcde") if p in by_id[rid].propositions())
        assert v == want, by_id[rid]
