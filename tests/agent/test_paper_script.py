"""scripts/paper.py, the results pipeline: the commands it derives from a plan, and its scheduler
(finished runs evaluated in their slot before the next training; unknown names refused)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from ltl_agent.config import A2CConfig
from ltl_agent.train import train

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "paper.py"


@pytest.fixture
def paper(tmp_path, monkeypatch, symbol_corpus):
    spec = importlib.util.spec_from_file_location("paper_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # its dataclasses look themselves up
    spec.loader.exec_module(module)
    corpora = tmp_path / "corpora"
    corpora.mkdir()
    (corpora / "tiny.parquet").write_bytes(Path(symbol_corpus).read_bytes())
    monkeypatch.setattr(module, "ROOT", tmp_path)
    monkeypatch.setattr(module, "CORPORA", corpora)
    monkeypatch.setattr(module, "LOGS", tmp_path / "logs")
    monkeypatch.setattr(module, "FAMILIES", corpora / "tiny.parquet")  # stands in for families
    monkeypatch.setitem(module.CORPUS_ARGS, "tiny", ["--domain", "symbol"])
    return module


def _finished_run(paper, name: str, steps: int) -> None:
    cfg = A2CConfig(num_envs=16, total_env_steps=steps, eval_interval=0, checkpoint_interval=1)
    train(paper.CORPORA / "tiny.parquet", paper.ROOT / "results" / "symbol" / name, cfg,
          progress=False, log=lambda m: None)


def test_a_runs_recipe_becomes_its_training_settings(paper):
    run = paper.Run("x", "tiny", "ours", 3, 1000, mix="tiny", clock=True, settings=("hidden=8",),
                    **paper.HEADLINE)
    cmd = paper.train_command(run)
    assert cmd[:3] == ["ltl-agent", "train", str(paper.CORPORA / "tiny.parquet")]
    pairs = {cmd[i + 1] for i, a in enumerate(cmd) if a == "--set"}
    assert pairs == {"threads=1", "train_mix=corpora/tiny.parquet", "rename=true",
                     "commute=true", "clock=true", "hidden=8"}
    assert cmd[cmd.index("--seed") + 1] == "3" and cmd[cmd.index("--model") + 1] == "ours"
    _finished_run(paper, "x", 16 * 15)
    assert paper.train_command(run)[3:5] == ["--resume", str(run.out)]


def test_finished_runs_are_evaluated_first_and_a_fresh_training_is_evaluated_at_once(
        paper, monkeypatch, capsys):
    done = paper.Run("done", "tiny", "ours", 1, 16 * 15)
    fresh = paper.Run("fresh", "tiny", "ours", 2, 16 * 15)
    later = paper.Run("later", "tiny", "ours", 3, 16 * 15)
    _finished_run(paper, "done", 16 * 15)
    monkeypatch.setitem(paper.RUNS, "symbol", [done, fresh, later])
    monkeypatch.setattr(sys, "argv", ["paper.py", "symbol", "--jobs", "1", "--dry-run"])
    paper.main()
    printed = [line for line in capsys.readouterr().out.splitlines() if line.startswith("$")]
    # the finished run's two evaluations come before any training
    assert [" eval " in p and "/done" in p for p in printed[:2]] == [True, True]
    assert [p.split()[2] for p in printed[2:]] == ["train", "train"]
    # for real: each training is followed by its own evaluations before the next training
    monkeypatch.setattr(sys, "argv", ["paper.py", "symbol", "--jobs", "1", "--only", "fresh",
                                      "later"])
    monkeypatch.setattr(paper.time, "sleep", lambda s: None)
    paper.main()
    order = []
    for line in capsys.readouterr().out.splitlines():
        tokens = line.split()
        if tokens[:2] != ["$", "ltl-agent"]:
            continue
        if tokens[2] == "train":
            flag = "--out" if "--out" in tokens else "--resume"
            order.append(f"train:{Path(tokens[tokens.index(flag) + 1]).name}")
        else:
            order.append(f"{tokens[2]}:{Path(tokens[3]).name}")
    assert order == ["train:fresh", "eval:fresh", "eval:fresh",
                     "train:later", "eval:later", "eval:later"]
    for run in (fresh, later):
        result = json.loads((run.out / "eval.json").read_text())
        state = paper.run_state(run)
        assert state[0] == state[1] == result["env_steps"]  # trained to the end, evaluated there
    assert not (paper.ROOT / "results" / "symbol" / "done" / "eval.json").exists()  # not asked


def test_unknown_run_names_are_refused(paper, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["paper.py", "symbol", "--only", "nope", "--dry-run"])
    with pytest.raises(SystemExit, match="unknown run"):
        paper.main()


def test_runs_trained_on_views_are_also_evaluated_on_a_view_ensemble(paper):
    def names(run):
        return [e[0] for e in paper.evaluations("symbol", run)]

    plain = paper.Run("p", "tiny", "ours", 1, 1000)
    headline = paper.Run("h", "tiny", "ours", 1, 1000, **paper.HEADLINE)
    progression = paper.Run("g", "tiny", "progression", 1, 1000, **paper.HEADLINE)
    views = f"eval-views{paper.VIEWS}.json"
    assert names(plain) == names(progression) == ["eval.json", "families.json"]
    assert names(headline) == ["eval.json", "families.json", views]
    craft = paper.evaluations("craft", headline)
    assert [e[0] for e in craft] == ["eval.json", "families.json", "eval-fresh7.json"]
    assert [e[1] for e in craft[1:]] == [paper.CRAFT_FAMILIES, paper.corpus_path("craft-fresh7")]
    assert paper.eval_jobs(headline, "symbol") == []  # nothing to evaluate before training
