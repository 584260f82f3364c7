"""Training learns, checkpoints round-trip in a new process, resume continues the same curve,
and bad inputs fail with clear errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.config import MODELS, A2CConfig
from ltl_agent.envs import make_env
from ltl_agent.errors import (
    CheckpointError,
    ConfigError,
    DomainMismatchError,
)
from ltl_agent.evaluate import evaluate, wilson_interval
from ltl_agent.train import train
from ltl_datagen import read_corpus


def _config(**kw) -> A2CConfig:
    base = dict(num_envs=64, total_env_steps=64 * 15 * 6, eval_interval=0, log_interval=1,
                checkpoint_interval=2, lr=3e-3, lr_decay_at=1.0)
    base.update(kw)
    return A2CConfig(**base)


def _rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_time", "sps")}
                for r in csv.DictReader(f)]


def test_resume_continues_exactly_the_same_curve(symbol_corpus, tmp_path):
    straight = train(symbol_corpus, tmp_path / "a", _config(), progress=False, log=lambda m: None)
    part = train(symbol_corpus, tmp_path / "b", _config(), progress=False, log=lambda m: None,
                 stop_after=3)
    assert load_checkpoint(part).counters["update"] == 3
    with (part / "train.csv").open("a") as f:
        f.write("4,30")  # a row cut short by a crash mid-write
    said = []
    train(symbol_corpus, part, resume=True, progress=False, log=said.append)
    assert any("dropped 1 malformed row" in m for m in said)
    assert _rows(straight / "train.csv") == _rows(part / "train.csv")
    a, b = load_checkpoint(straight), load_checkpoint(part)
    assert a.counters["curriculum"] == b.counters["curriculum"]
    for k, v in a.model.items():
        torch.testing.assert_close(v, b.model[k], rtol=0, atol=0)
    for k, v in a.optimizer.items():
        torch.testing.assert_close(v, b.optimizer[k], rtol=0, atol=0)


def _outputs(agent, corpus, steps: int = 3):
    """Logits and values of ``agent`` along a fixed 3-step episode of 8 train envs."""
    from ltl_agent.envs import make_env

    env = make_env(corpus, "train", 8, seed=0, model=agent.config.model)
    obs, _ = env.reset(seed=0)
    start, state, out = np.ones(8, dtype=bool), None, []
    rng = np.random.default_rng(0)
    with torch.no_grad():
        for _ in range(steps):
            logits, value, state = agent(obs, state, start)
            out += [logits.clone(), value.clone()]
            obs, *_ = env.step(rng.integers(0, 2, (8, 5)).astype(np.int8))
            start = np.zeros(8, dtype=bool)
    return out


@pytest.mark.parametrize("model", MODELS)
def test_every_model_trains_checkpoints_and_reloads(symbol_corpus, tmp_path, model, monkeypatch):
    import ltl_agent.train as train_module

    corpus = read_corpus(symbol_corpus)
    saved = []
    real_save = train_module.save_checkpoint

    def save_and_remember(run, agent, optimizer, counters):
        saved.append(_outputs(agent, corpus))  # the trained agent itself, as it is saved
        return real_save(run, agent, optimizer, counters)

    monkeypatch.setattr(train_module, "save_checkpoint", save_and_remember)
    run = train(symbol_corpus, tmp_path / model, _config(model=model, total_env_steps=64 * 15 * 2),
                progress=False, log=lambda m: None)
    ckpt = load_checkpoint(run)
    assert ckpt.config.model == model and ckpt.counters["update"] == 2
    agent = ckpt.agent()
    for trained, reloaded in zip(saved[-1], _outputs(agent, corpus), strict=True):
        assert torch.equal(trained, reloaded)
    results = evaluate(agent, corpus, ["test-in"])
    assert results[0].formulas == 10


@pytest.mark.slow
def test_structured_model_learns_and_formula_blind_baseline_cannot(symbol_corpus, tmp_path):
    """On G p / G !p (opposite actions) the tree model reaches >= 90% deterministic success in
    ~100k env steps; a formula-blind agent cannot beat 50%. The saved model evaluates to the same
    success in a fresh process."""
    steps = 128 * 15 * 80
    cfg = dict(num_envs=128, total_env_steps=steps, eval_interval=40, checkpoint_interval=40)
    ours = train(symbol_corpus, tmp_path / "ours", _config(**cfg), progress=False,
                 log=lambda m: None)
    blind = train(symbol_corpus, tmp_path / "blind", _config(model="no-language", **cfg),
                  progress=False, log=lambda m: None)
    corpus = read_corpus(symbol_corpus)
    s_ours = evaluate(load_checkpoint(ours).agent(), corpus, ["test-in"])[0].success
    s_blind = evaluate(load_checkpoint(blind).agent(), corpus, ["test-in"])[0].success
    assert s_ours >= 0.9, s_ours
    assert s_blind <= 0.5, s_blind

    out = tmp_path / "eval.json"
    subprocess.run(
        [sys.executable, "-m", "ltl_agent.cli", "eval", str(ours), str(symbol_corpus),
         "--split", "test-in", "--json-out", str(out)],
        check=True, capture_output=True, text=True,
    )
    assert json.loads(out.read_text())["results"][0]["success"] == s_ours


@pytest.mark.slow
def test_the_progression_agent_learns_what_the_formula_asks(symbol_corpus, tmp_path):
    """LTL2Action's agent on G p / G !p: the progressed tree alone tells it which valuation to
    hold, so it reaches >= 90% deterministic success where a formula-blind agent gets <= 50%."""
    steps = 128 * 15 * 80
    cfg = dict(num_envs=128, total_env_steps=steps, eval_interval=40, checkpoint_interval=40)
    run = train(symbol_corpus, tmp_path / "progression", _config(model="progression", **cfg),
                progress=False, log=lambda m: None)
    corpus = read_corpus(symbol_corpus)
    success = evaluate(load_checkpoint(run).agent(), corpus, ["test-in"])[0].success
    assert success >= 0.9, success


def test_missing_and_corrupt_checkpoints_are_clear_errors(symbol_corpus, tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "nowhere")
    run = train(symbol_corpus, tmp_path / "r", _config(total_env_steps=64 * 15),
                progress=False, log=lambda m: None)
    path = run / "checkpoint.safetensors"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(run)
    path.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError):
        load_checkpoint(run)
    path.write_bytes(data)
    with safe_open(str(path), framework="pt") as f:
        meta, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    config = json.loads(meta["config"])
    for key, value in [("hidden", True), ("hidden", 2.5), ("lr", "fast"), ("extra", [])]:
        edited = {**meta, "config": json.dumps({**config, key: value})}
        save_file(tensors, str(path), metadata=edited)
        with pytest.raises(CheckpointError, match=f"corrupt metadata \\({key} must be"):
            load_checkpoint(run)


@pytest.mark.parametrize("key, value, message", [
    ("hidden", True, "hidden must be an integer"), ("num_envs", 8.0, "num_envs must be an integer"),
    ("lr", float("nan"), "lr must be a finite number"), ("model", 3, "model must be a string"),
    ("curriculum", 1, "curriculum must be true or false"), ("seed", -1, "seed must lie in"),
])
def test_config_values_of_the_wrong_type_are_refused(key, value, message):
    with pytest.raises(ConfigError, match=message):
        A2CConfig.from_dict({key: value})
    assert A2CConfig.from_dict({"lr": 1, "threads": 0}).lr == 1  # an int is a fine float


def test_refuses_to_overwrite_an_existing_run(symbol_corpus, tmp_path):
    run = train(symbol_corpus, tmp_path / "r", _config(total_env_steps=64 * 15),
                progress=False, log=lambda m: None)
    with pytest.raises(CheckpointError, match="already holds a run"):
        train(symbol_corpus, run, _config(), progress=False, log=lambda m: None)


def test_corpus_of_the_wrong_domain_is_a_clear_error(symbol_corpus, craft_corpus, tmp_path):
    run = train(symbol_corpus, tmp_path / "r", _config(total_env_steps=64 * 15),
                progress=False, log=lambda m: None)
    agent = load_checkpoint(run).agent()
    with pytest.raises(DomainMismatchError, match=r"'craft' domain.*trained on 'symbol'"):
        evaluate(agent, read_corpus(craft_corpus))


def test_a_corpus_with_release_trains_through_the_core_rewrite(release_corpus, tmp_path):
    # 'a R b' has no sub-network of its own; the env serves it as !(!a U !b) (Formula.to_core).
    run = train(release_corpus, tmp_path / "r", _config(), progress=False, log=lambda m: None)
    assert (run / "checkpoint.safetensors").exists()


def test_wilson_interval_is_inside_unit_range_and_brackets_rate():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and 0.2 < hi < 0.35
    lo, hi = wilson_interval(50, 100)
    assert lo < 0.5 < hi and abs((0.5 - lo) - (hi - 0.5)) < 1e-9


def test_craft_agent_uses_a_cnn_and_two_gru_layers(craft_corpus, tmp_path, monkeypatch):
    run = train(craft_corpus, tmp_path / "c", _config(num_envs=16, total_env_steps=16 * 15),
                progress=False, log=lambda m: None)
    ckpt = load_checkpoint(run)
    agent = ckpt.agent()
    assert ckpt.config.layers == 2 and agent.encoder.cnn is not None
    assert any(n.startswith("closer_") for n in agent.tree.module_names)
    grus = [n for n in agent.tree._net_list if hasattr(n, "cells")]
    assert agent.tree.layers == 2 and grus and all(len(n.cells) == 2 for n in grus)
    corpus = read_corpus(craft_corpus)
    (result,) = evaluate(agent, corpus, ["test-in"], num_envs=4)
    assert result.formulas == 1 and result.successes in (0, 1)
    assert result.success == result.successes and result.seed == 0
    assert (result.ci_low, result.ci_high) == wilson_interval(result.successes, 1)
    assert (result.optimality_gap is None) == (result.successes == 0)  # Craft reports the gap
    assert np.isnan(result.mean_steps) == (result.successes == 0)
    again = evaluate(agent, corpus, ["test-in"], num_envs=4)  # the deterministic policy
    assert repr(again) == repr([result])
    # evaluation runs on novel maps (never a training map), a set per evaluation seed
    import ltl_agent.evaluate as ev

    made = []

    def spy(*args, **kwargs):
        made.append(kwargs)
        return make_env(*args, **kwargs)

    from ltl_agent.envs import make_env

    monkeypatch.setattr(ev, "make_env", spy)
    evaluate(agent, corpus, ["test-in"], seeds=(0, 7), num_envs=4)
    assert made and all(k["novel_maps"] is True and k["map_pool"] == 1 for k in made)
    assert {k["map_seed"] for k in made} == {0, 7}
    # the CNN sees the grid: blanking it changes the policy
    env = make_env(corpus, "train", 2, seed=0)
    obs, _ = env.reset(seed=0)
    start = np.ones(2, dtype=bool)
    with torch.no_grad():
        logits, _, _ = agent(obs, None, start)
        blank, _, _ = agent({**obs, "grid": np.zeros_like(obs["grid"])}, None, start)
    assert not torch.allclose(logits, blank)


def test_a_training_mix_adds_train_formulas_and_keeps_the_test_splits(symbol_corpus, craft_corpus,
                                                                      tmp_path):
    """train_mix: the extra corpus's train formulas join training; one that is in a held-out
    test split (by skeleton) or already in train is dropped, and evaluation is unchanged."""
    from ltl_datagen import SYMBOL
    from ltl_datagen.corpus import with_extra_training, write_formula_list

    extra = tmp_path / "extra.parquet"
    write_formula_list(extra, {"train": ["F a", "G a", "G(b & !c)", "X X d"]}, SYMBOL, horizon=15)
    main = read_corpus(symbol_corpus)
    mixed, counts = with_extra_training(main, read_corpus(extra))
    # "G a" is in train; "G(b & !c)" has the skeleton of test-1-10's "G(a & !b)"
    assert counts == {"added": 2, "dropped_in_train": 1, "dropped_held_out": 1}
    train_rows = mixed.split_indices("train")
    assert len(train_rows) == len(main.split_indices("train")) + 2
    assert len(set(mixed.column("id"))) == len(mixed)
    for split in ("test-in", "test-1-10"):
        assert [mixed.record(i).formula for i in mixed.split_indices(split)] == [
            main.record(i).formula for i in main.split_indices(split)]
    lines = []
    run = train(symbol_corpus, tmp_path / "mix", _config(train_mix=str(extra)), progress=False,
                log=lines.append)
    assert any("2 formulas added to train" in line for line in lines)
    assert load_checkpoint(run).config.train_mix == str(extra)
    from ltl_datagen.errors import CorpusError

    with pytest.raises(CorpusError, match="does not exist"):
        train(symbol_corpus, tmp_path / "mix2", _config(train_mix=str(tmp_path / "nope.parquet")),
              progress=False, log=lambda m: None)
    with pytest.raises(CorpusError, match=r"training mix .* a craft corpus"):
        with_extra_training(main, read_corpus(craft_corpus))


def test_rename_trains_on_renamed_episodes_in_both_domains(symbol_corpus, craft_corpus,
                                                             tmp_path, monkeypatch):
    """rename=True: the training env renames propositions per episode (a different stream of
    episodes than without it), periodic evaluation does not; Craft renames too."""
    import ltl_agent.train as tr
    from ltl_agent.envs import make_env

    made = []

    def spy(*args, **kwargs):
        env = make_env(*args, **kwargs)
        made.append((args[1], getattr(env, "rename_propositions", None)))
        return env

    monkeypatch.setattr(tr, "make_env", spy)
    cfg = dict(total_env_steps=64 * 15 * 2, checkpoint_interval=2)
    plain = train(symbol_corpus, tmp_path / "plain", _config(**cfg), progress=False,
                  log=lambda m: None)
    renamed = train(symbol_corpus, tmp_path / "renamed", _config(rename=True, **cfg),
                    progress=False, log=lambda m: None)
    assert made == [("train", False), ("train", True)]
    assert load_checkpoint(renamed).config.rename is True
    assert _rows(plain / "train.csv") != _rows(renamed / "train.csv")
    # Craft renames too (workshops and resources within their groups, the map with them)
    train(craft_corpus, tmp_path / "craft", _config(rename=True, total_env_steps=64 * 15),
          progress=False, log=lambda m: None)
    assert made[-1] == ("train", True)


def test_a_run_trains_in_one_process_at_a_time(symbol_corpus, tmp_path):
    """A second training of a run directory (new or --resume) is refused while one holds it, with
    the holder's pid; once it lets go the run resumes; a refused new run leaves no folder."""
    import os

    from ltl_agent.checkpoint import hold_run

    run = train(symbol_corpus, tmp_path / "run", _config(), progress=False, log=lambda m: None,
                stop_after=2)
    (run / ".lock").write_text("99999999999999\n")  # a longer pid left by an earlier holder
    with hold_run(run):
        with pytest.raises(CheckpointError, match=rf"another process \(pid {os.getpid()}\)"):
            train(symbol_corpus, run, resume=True, progress=False, log=lambda m: None)
        assert load_checkpoint(run).counters["update"] == 2
    train(symbol_corpus, run, resume=True, progress=False, log=lambda m: None, stop_after=1)
    assert load_checkpoint(run).counters["update"] == 3
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    # two new runs started into one folder at once
    with hold_run(fresh), pytest.raises(CheckpointError, match="another process"):
        train(symbol_corpus, fresh, _config(), progress=False, log=lambda m: None)
    with pytest.raises(ConfigError):
        train(symbol_corpus, tmp_path / "bad", _config(model="nope"), progress=False,
              log=lambda m: None)
    assert not (tmp_path / "bad").exists()
    # the lock file a finished training leaves does not make its folder "not empty"
    train(symbol_corpus, fresh, _config(), progress=False, log=lambda m: None, stop_after=1)


def test_commute_trains_on_commuted_operands_in_either_domain(tmp_path, monkeypatch):
    """commute=True reaches the training env (and only it) and changes what is learned; the
    formulas hold & and |, which the shared fixture corpus lacks."""
    import ltl_agent.train as tr
    from ltl_agent.envs import make_env
    from ltl_datagen.corpus import write_formula_list
    from ltl_datagen.domains import SYMBOL

    corpus = tmp_path / "andor.parquet"
    write_formula_list(corpus, {"train": ["F a & G (b | X c)", "(a U b) | (F c & X d)",
                                          "G !e & (F (a & F b) | X c)"],
                                "test-1-10": ["F b & F (c | d)"]}, SYMBOL, horizon=15)
    made = []

    def spy(*args, **kwargs):
        env = make_env(*args, **kwargs)
        made.append((args[1], env.commute_operands))
        return env

    monkeypatch.setattr(tr, "make_env", spy)
    cfg = dict(total_env_steps=64 * 15 * 2, checkpoint_interval=2)
    plain = train(corpus, tmp_path / "plain", _config(**cfg), progress=False, log=lambda m: None)
    commuted = train(corpus, tmp_path / "commuted", _config(commute=True, **cfg), progress=False,
                     log=lambda m: None)
    assert made == [("train", False), ("train", True)]
    assert load_checkpoint(commuted).config.commute is True
    a, b = load_checkpoint(plain).model, load_checkpoint(commuted).model
    assert any(not torch.equal(a[k], b[k]) for k in a)


def test_clock_reaches_training_and_evaluation_and_the_encoder_reads_it(symbol_corpus, tmp_path):
    """clock=True: the agent trains on envs showing the clock, its checkpoint's spec says so, the
    observation encoder is wider by the clock, and evaluation builds envs that show it (an agent
    trained without it evaluates without it)."""
    from ltl_agent.envs import make_env

    cfg = dict(total_env_steps=64 * 15 * 2, checkpoint_interval=2)
    run = train(symbol_corpus, tmp_path / "clock", _config(clock=True, **cfg), progress=False,
                log=lambda m: None)
    plain = train(symbol_corpus, tmp_path / "plain", _config(**cfg), progress=False,
                  log=lambda m: None)
    ckpt, base = load_checkpoint(run), load_checkpoint(plain)
    assert ckpt.config.clock is True and ckpt.spec.obs["clock"] == [16]
    assert "clock" not in base.spec.obs
    agent = ckpt.agent()
    assert agent.encoder.size == base.agent().encoder.size + 16
    corpus = read_corpus(symbol_corpus)
    assert make_env(corpus, "test-1-10", 2, spec=ckpt.spec).clock is True
    assert make_env(corpus, "test-1-10", 2, spec=base.spec).clock is False
    (result,) = evaluate(agent, corpus, splits=["test-1-10"])
    assert result.formulas == len(corpus.split_indices("test-1-10"))


def test_craft_valuation_reaches_training_resume_and_evaluation(symbol_corpus, craft_corpus,
                                                                tmp_path):
    """valuation=True: Craft training shows the env's ``valuation`` (18 bits), the checkpoint's
    spec and config say so, a resume keeps it, and evaluation builds envs that show it; a run
    without it (as Craft runs trained before it) resumes and evaluates without it. Symbol always
    shows its valuation: True there is a one-line error."""
    from ltl_agent.envs import make_env

    cfg = dict(num_envs=8, total_env_steps=8 * 15 * 2, checkpoint_interval=1)
    run = train(craft_corpus, tmp_path / "val", _config(valuation=True, **cfg), progress=False,
                log=lambda m: None)
    plain = train(craft_corpus, tmp_path / "plain", _config(**cfg), progress=False,
                  log=lambda m: None)
    ckpt, base = load_checkpoint(run), load_checkpoint(plain)
    assert ckpt.config.valuation is True and ckpt.spec.obs["valuation"] == [18]
    assert base.config.valuation is False and "valuation" not in base.spec.obs
    assert ckpt.agent().encoder.proj[0].in_features == base.agent().encoder.proj[0].in_features + 18
    corpus = read_corpus(craft_corpus)
    assert make_env(corpus, "test-in", 2, spec=ckpt.spec).valuation is True
    assert make_env(corpus, "test-in", 2, spec=base.spec).valuation is False
    for out in (run, plain):
        train(craft_corpus, out, resume=True, total_env_steps=8 * 15 * 3, progress=False,
              log=lambda m: None)
    assert load_checkpoint(run).spec.obs["valuation"] == [18]
    assert "valuation" not in load_checkpoint(plain).spec.obs
    (result,) = evaluate(load_checkpoint(run).agent(), corpus, splits=["test-in"], num_envs=4)
    assert result.formulas == len(corpus.split_indices("test-in"))
    with pytest.raises(ConfigError, match="valuation is a Craft setting"):
        train(symbol_corpus, tmp_path / "symbol", _config(valuation=True), progress=False,
              log=lambda m: None)


def test_evaluation_environments_kept_by_the_caller_replay_exactly(craft_corpus, tmp_path,
                                                                    monkeypatch):
    """evaluate(envs=...) builds each environment once and gives the results a fresh one gives
    (training's periodic evaluations rely on it: a Craft env holds minutes of planner work)."""
    import ltl_agent.evaluate as ev
    from ltl_agent.envs import make_env

    run = train(craft_corpus, tmp_path / "c", _config(num_envs=8, total_env_steps=8 * 15),
                progress=False, log=lambda m: None)
    agent = load_checkpoint(run).agent()
    corpus = read_corpus(craft_corpus)
    made = []

    def spy(*args, **kwargs):
        made.append(args[1])
        return make_env(*args, **kwargs)

    monkeypatch.setattr(ev, "make_env", spy)
    fresh = evaluate(agent, corpus, seeds=(0, 3), num_envs=4)
    built = len(made)
    kept: dict = {}
    first = evaluate(agent, corpus, seeds=(0, 3), num_envs=4, envs=kept)
    assert len(made) == 2 * built
    again = evaluate(agent, corpus, seeds=(0, 3), num_envs=4, envs=kept)
    assert len(made) == 2 * built  # nothing new built
    assert repr(first) == repr(again) == repr(fresh)


def test_map_bank_reaches_the_craft_env_and_is_refused_for_symbol(symbol_corpus, craft_corpus,
                                                                   tmp_path, monkeypatch):
    """map_bank sets how many candidate maps Craft training draws its pools from (the run's
    config keeps it); Symbol has no maps, so another value there is a one-line error."""
    import ltl_agent.train as tr
    from ltl_agent.envs import make_env

    banks = []

    def spy(*args, **kwargs):
        env = make_env(*args, **kwargs)
        banks.append(env.maps.bank_size)
        return env

    monkeypatch.setattr(tr, "make_env", spy)
    run = train(craft_corpus, tmp_path / "craft", _config(map_bank=512, total_env_steps=64 * 15),
                progress=False, log=lambda m: None)
    assert banks == [512] and load_checkpoint(run).config.map_bank == 512
    with pytest.raises(ConfigError, match="map_bank is a Craft setting"):
        train(symbol_corpus, tmp_path / "symbol", _config(map_bank=512), progress=False,
              log=lambda m: None)
    with pytest.raises(ConfigError, match="map_bank must be positive"):
        train(craft_corpus, tmp_path / "zero", _config(map_bank=0), progress=False,
              log=lambda m: None)


def test_violation_aux_learns_which_actions_are_fatal_and_resumes(symbol_corpus, craft_corpus,
                                                                  tmp_path):
    """violation_aux: the head's loss is logged and falls as it learns the env's labels, its
    prediction joins the policy's logits, the checkpoint reloads it and resumes; a run without
    it has no such head. Bad settings are one-line errors."""
    cfg = dict(num_envs=32, total_env_steps=32 * 15 * 40, log_interval=5, checkpoint_interval=20,
               lr=3e-3)
    run = train(craft_corpus, tmp_path / "aux", _config(violation_aux=1.0, **cfg), progress=False,
                log=lambda m: None)
    rows = _rows(run / "train.csv")
    losses = [float(r["violation_loss"]) for r in rows]
    assert losses[-1] < 0.6 * losses[0], losses
    agent = load_checkpoint(run).agent()
    assert agent.violation_query is not None
    corpus = read_corpus(craft_corpus)
    (result,) = evaluate(agent, corpus, splits=["test-in"], num_envs=4)
    assert result.formulas == len(corpus.split_indices("test-in"))
    assert agent.violation_logits is not None and agent.violation_logits.shape[1] == 5
    train(craft_corpus, run, resume=True, total_env_steps=32 * 15 * 41, progress=False,
          log=lambda m: None)
    assert "violation_loss" in _rows(run / "train.csv")[-1]
    plain = train(craft_corpus, tmp_path / "plain", _config(num_envs=8, total_env_steps=8 * 15),
                  progress=False, log=lambda m: None)
    assert load_checkpoint(plain).agent().violation_query is None
    assert "violation_loss" not in _rows(plain / "train.csv")[0]
    with pytest.raises(ConfigError, match="violation_aux is a Craft setting"):
        train(symbol_corpus, tmp_path / "symbol", _config(violation_aux=1.0), progress=False,
              log=lambda m: None)
    with pytest.raises(ConfigError, match="violation_aux must be >= 0"):
        _config(violation_aux=-1.0).validate()
    with pytest.raises(ConfigError, match="needs lookahead_head"):
        _config(violation_aux=1.0, lookahead_head=False).validate()


def test_revisits_reach_the_lookahead_head_and_evaluation_shows_them(symbol_corpus,
                                                                    craft_corpus, tmp_path):
    """revisits: the env's observation joins the spec, each action's lookahead row (so the
    action's logit moves with its own count), evaluation builds envs that show it; Symbol has
    no world to revisit."""
    run = train(craft_corpus, tmp_path / "rev",
                _config(revisits=True, violation_aux=1.0, num_envs=8, total_env_steps=8 * 15 * 2),
                progress=False, log=lambda m: None)
    agent = load_checkpoint(run).agent()
    assert agent.spec.obs["revisits"] == [5]
    assert agent.lookahead_key[0].in_features == agent.spec.obs["lookahead"][1] + 1
    corpus = read_corpus(craft_corpus)
    env = make_env(corpus, "test-in", 2, spec=agent.spec, seed=0)
    obs, _ = env.reset(seed=0)
    assert "revisits" in obs
    start = np.ones(2, dtype=bool)
    with torch.no_grad():
        base, _, _ = agent(obs, None, start)
        bumped = dict(obs, revisits=obs["revisits"].copy())
        bumped["revisits"][:, 2] = 1.0  # only action 2's successor now looks visited
        moved, _, _ = agent(bumped, None, start)
    delta = (moved - base).abs()
    assert delta[:, 2].min() > 0
    (result,) = evaluate(agent, corpus, splits=["test-in"], num_envs=4)
    assert result.formulas == len(corpus.split_indices("test-in"))
    with pytest.raises(ConfigError, match="revisits is a Craft setting"):
        train(symbol_corpus, tmp_path / "symbol", _config(revisits=True), progress=False,
              log=lambda m: None)


def test_plan_bias_reaches_the_training_env_only(symbol_corpus, craft_corpus, tmp_path,
                                                 monkeypatch):
    """plan_bias: the training env draws its pool maps biased (and again on --resume), the
    evaluation envs (novel maps, one per formula and seed) never; Symbol has no maps."""
    import ltl_agent.evaluate as ev
    import ltl_agent.train as tr

    built = []
    for module in (tr, ev):
        real = module.make_env

        def spy(*args, _real=real, _where=module.__name__, **kwargs):
            env = _real(*args, **kwargs)
            built.append((_where, env.plan_bias))
            return env

        monkeypatch.setattr(module, "make_env", spy)
    config = _config(plan_bias=2.0, num_envs=8, total_env_steps=8 * 15 * 2, eval_interval=1,
                     eval_max_formulas=2)
    run = train(craft_corpus, tmp_path / "bias", config, progress=False, log=lambda m: None)
    assert load_checkpoint(run).config.plan_bias == 2.0
    assert ("ltl_agent.train", 2.0) in built
    assert {b for where, b in built if where == "ltl_agent.evaluate"} == {0.0}
    built.clear()
    more = config.total_env_steps + 8 * 15
    train(craft_corpus, tmp_path / "bias", None, resume=True, total_env_steps=more,
          progress=False, log=lambda m: None)
    assert ("ltl_agent.train", 2.0) in built
    with pytest.raises(ConfigError, match="plan_bias is a Craft setting"):
        train(symbol_corpus, tmp_path / "symbol", _config(plan_bias=1.0), progress=False,
              log=lambda m: None)
    for bad, message in [(-1.0, "plan_bias must be >= 0"), (17.0, "at most 16")]:
        with pytest.raises(ConfigError, match=message):
            _config(plan_bias=bad).validate()
