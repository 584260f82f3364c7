"""Run directories and their files under misuse: nothing a user has is overwritten, damaged logs
and bad output paths are one-line errors, resume keeps its settings, Ctrl-C exits with 130."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from ltl_agent.checkpoint import load_checkpoint
from ltl_agent.cli import main

SMALL = ["--num-envs", "16", "--eval-interval", "0", "--no-progress"]


@pytest.fixture(scope="module")
def run(symbol_corpus, tmp_path_factory):
    """A finished 2-update run with an eval.csv (evaluated once at the end)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    r = CliRunner().invoke(main, ["train", str(symbol_corpus), "--out", str(out),
                                  "--num-envs", "16", "--total-env-steps", str(16 * 15 * 2),
                                  "--eval-interval", "2", "--no-progress"])
    assert r.exit_code == 0, r.output
    return out


def _fails(args, message):
    r = CliRunner().invoke(main, args)
    assert r.exit_code != 0, r.output
    assert isinstance(r.exception, SystemExit), repr(r.exception)
    assert message in r.output, r.output
    return r


def test_train_never_writes_into_a_folder_that_is_not_a_fresh_run(symbol_corpus, run, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "train.csv").write_text("my data\n")
    _fails(["train", str(symbol_corpus), "--out", str(mine), *SMALL], "is not empty")
    assert (mine / "train.csv").read_text() == "my data\n"
    assert sorted(p.name for p in mine.iterdir()) == ["train.csv"]
    _fails(["train", str(symbol_corpus), "--out", str(run), *SMALL], "already holds a run")
    _fails(["train", str(symbol_corpus), "--out", str(mine / "train.csv"), *SMALL], "is a file")


def test_resume_keeps_the_run_settings_and_can_extend_it(symbol_corpus, run, tmp_path):
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(run), str(copy)], check=True)
    for args in (["--model", "no-time"], ["--lr", "0.1"], ["--set", "hidden=8"],
                 ["--out", str(tmp_path / "elsewhere")]):
        _fails(["train", "--resume", str(copy), *args], "keeps the settings")
    _fails(["train", "--resume", str(copy), "--total-env-steps", "16"], "would undo them")
    r = CliRunner().invoke(main, ["train", "--resume", str(copy), "--no-progress",
                                  "--total-env-steps", str(16 * 15 * 3)])
    assert r.exit_code == 0, r.output
    ckpt = load_checkpoint(copy)
    assert ckpt.counters["update"] == 3 and ckpt.config.total_env_steps == 16 * 15 * 3
    assert os.path.isabs(ckpt.config.extra["corpus"])


def test_resume_names_the_saved_corpus_when_it_is_gone(symbol_corpus, tmp_path):
    moved = tmp_path / "s.parquet"
    moved.write_bytes(symbol_corpus.read_bytes())
    out = tmp_path / "r"
    r = CliRunner().invoke(main, ["train", str(moved), "--out", str(out), "--stop-after", "1",
                                  "--total-env-steps", str(16 * 15 * 3), *SMALL])
    assert r.exit_code == 0, r.output
    moved.unlink()
    _fails(["train", "--resume", str(out)], "as saved in its checkpoint")
    r = CliRunner().invoke(main, ["train", str(symbol_corpus), "--resume", str(out),
                                  "--no-progress"])
    assert r.exit_code == 0, r.output


def test_eval_of_a_checkpoint_file_and_bad_json_paths(symbol_corpus, run, tmp_path):
    target = run / "eval.json"
    target.unlink(missing_ok=True)
    r = CliRunner().invoke(main, ["eval", str(run / "checkpoint.safetensors"), str(symbol_corpus),
                                  "--max-formulas", "2"])
    assert r.exit_code == 0, r.output
    assert json.loads(target.read_text())["model"] == "ours"
    _fails(["eval", str(run), str(symbol_corpus), "--json-out", str(tmp_path / "no" / "x.json")],
           "does not exist")


def test_plot_errors_are_one_line_and_a_cut_last_row_is_skipped(run, tmp_path):
    out = tmp_path / "c.png"
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    text = (run / "eval.csv").read_text()
    (damaged / "eval.csv").write_text(text + "3,48,test-in")  # a run killed mid-append
    r = CliRunner().invoke(main, ["plot", str(damaged), "--out", str(out)])
    assert r.exit_code == 0, r.output
    lines = text.splitlines()
    (damaged / "eval.csv").write_text("\n".join([lines[0], "x,y,z", *lines[1:]]) + "\n")
    _fails(["plot", str(damaged), "--out", str(out)], "eval.csv, line 2: malformed row")
    (damaged / "eval.csv").write_bytes(b"\xff\xfe\x00garbage")
    _fails(["plot", str(damaged), "--out", str(out)], "is not a CSV metrics file")
    _fails(["plot", str(run), "--out", str(tmp_path / "c.xyz")], "give a file name ending in")
    _fails(["plot", str(run), "--out", str(tmp_path / "noext")], "give a file name ending in")
    _fails(["plot", str(run), "--out", str(tmp_path / "no" / "c.png")], "does not exist")
    _fails(["plot", str(run), "--split", "nosuch", "--out", str(out)], "they have: test-1-10")
    _fails(["plot", str(run), str(run), "--out", str(out)], "is given twice")


def test_ctrl_c_saves_a_checkpoint_and_exits_130(symbol_corpus, tmp_path):
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ltl_agent.cli", "train", str(symbol_corpus), "--out", str(out),
         "--total-env-steps", "1e9", "--set", "log_interval=1", *SMALL],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    deadline = time.monotonic() + 120
    for line in proc.stdout:  # wait until it is really training
        if line.startswith("update 1 ") or time.monotonic() > deadline:
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.communicate(timeout=120)[0]
    assert proc.returncode == 130, rest
    assert "saved checkpoint at update" in rest
    assert load_checkpoint(out).counters["update"] >= 1
