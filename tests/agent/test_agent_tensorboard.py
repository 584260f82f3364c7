"""TensorBoard event files mirror train.csv / eval.csv (optional extra), also across a resume."""

from __future__ import annotations

import sys

import pytest

from ltl_agent.config import A2CConfig
from ltl_agent.metrics import EVAL_FIELDS, TB_DIR, TRAIN_FIELDS, read_metrics
from ltl_agent.train import train

_QUIET = dict(progress=False, log=lambda m: None)
_TIMING = ("wall_time", "sps")  # differ between two runs of the same curve


def _config() -> A2CConfig:
    return A2CConfig(num_envs=16, total_env_steps=16 * 15 * 6, eval_interval=3, log_interval=1,
                     checkpoint_interval=2, threads=1)


def _scalars(run) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / TB_DIR))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_train_writes_event_files_that_mirror_the_csvs_and_survive_a_resume(
    symbol_corpus, tmp_path
):
    pytest.importorskip("tensorboard")
    from torch.utils.tensorboard import SummaryWriter

    straight = train(symbol_corpus, tmp_path / "a", _config(), **_QUIET)
    tb = _scalars(straight)
    train_tags = {f"train/{k}" for k in TRAIN_FIELDS if k not in ("update", "env_steps")}
    eval_tags = {f"eval/{s}/{k}" for s in ("test-in", "test-1-10") for k in EVAL_FIELDS
                 if k not in ("update", "env_steps", "split", "seed")}
    always = {t for t in eval_tags if t.endswith(("/formulas", "/success", "/ci_low", "/ci_high"))}
    # mean steps and the (Craft) optimality gap have no value without a success
    assert train_tags | always <= set(tb) <= train_tags | eval_tags
    rows, _ = read_metrics(straight / "train.csv")
    assert tb["train/reward"] == [(int(r["env_steps"]), pytest.approx(float(r["reward"])))
                                  for r in rows]
    evals, _ = read_metrics(straight / "eval.csv")
    assert [s for s, _ in tb["eval/test-in/success"]] == [
        int(r["env_steps"]) for r in evals if r["split"] == "test-in"
    ]

    part = train(symbol_corpus, tmp_path / "b", _config(), stop_after=3, **_QUIET)
    crashed = SummaryWriter(str(part / TB_DIR))  # a run that logged past its checkpoint, then died
    crashed.add_scalar("train/reward", 999.0, 16 * 15 * 4)
    crashed.close()
    train(symbol_corpus, part, resume=True, **_QUIET)
    resumed = _scalars(part)
    assert set(resumed) == set(tb)
    for tag, points in tb.items():
        if not tag.endswith(_TIMING):
            assert resumed[tag] == points, tag  # each step once, the crash's 999 gone


def test_without_tensorboard_train_writes_the_csvs_and_nothing_else(
    symbol_corpus, tmp_path, monkeypatch
):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import raises ImportError
    run = train(symbol_corpus, tmp_path / "r", _config(), stop_after=1, **_QUIET)
    assert not (run / TB_DIR).exists()
    assert len(read_metrics(run / "train.csv")[0]) == 1
