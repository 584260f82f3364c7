"""The ltl-agent command line: train, eval (JSON), plot, resume, and one-line errors."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from click.testing import CliRunner

from ltl_agent.cli import main
from ltl_agent.errors import LtlAgentError
from ltl_agent.files import check_default_results
from ltl_agent.plot import run_labels


def test_seed_band_is_mean_min_max_at_the_points_all_runs_reached():
    from ltl_agent.plot import seed_band

    xs, mean, lo, hi = seed_band([([1, 2, 3], [0.1, 0.2, 0.3]), ([1, 2], [0.3, 0.6])])
    assert xs == [1, 2]
    assert mean.tolist() == pytest.approx([0.2, 0.4])
    assert lo.tolist() == [0.1, 0.2] and hi.tolist() == [0.3, 0.6]
    assert seed_band([])[0] == [] and seed_band([([1], [0.5]), ([2], [0.5])])[0] == []


def test_train_eval_plot_round_trip(symbol_corpus, tmp_path):
    run = tmp_path / "run"
    r = CliRunner().invoke(main, [
        "train", str(symbol_corpus), "--model", "no-time", "--out", str(run), "--num-envs", "32",
        "--total-env-steps", str(32 * 15 * 4), "--eval-interval", "2", "--no-progress",
        "--set", "log_interval=2", "--set", "checkpoint_interval=2",
    ])
    assert r.exit_code == 0, r.output
    assert "SPS" in r.output and "train success" in r.output and "eval update 2" in r.output
    per = tmp_path / "episodes.csv"
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--seeds", "0,1",
                                  "--per-formula", str(per)])
    assert r.exit_code == 0, r.output
    payload = json.loads((run / "eval.json").read_text())
    assert payload["model"] == "no-time"
    assert {(x["split"], x["seed"]) for x in payload["results"]} == {
        (s, seed) for s in ("test-in", "test-1-10") for seed in (0, 1)
    }
    assert all("episodes" not in x for x in payload["results"])
    # one row per episode, in split order, agreeing with the aggregate
    from ltl_datagen import read_corpus

    corpus = read_corpus(symbol_corpus)
    with per.open() as f:
        rows = list(csv.DictReader(f))
    for x in payload["results"]:
        mine = [row for row in rows if (row["split"], int(row["seed"])) == (x["split"], x["seed"])]
        ids = [int(corpus.record(i).id) for i in corpus.split_indices(x["split"])]
        assert [int(row["formula_id"]) for row in mine] == ids
        assert sum(int(row["success"]) for row in mine) == x["successes"]
        assert all(int(row["steps"]) >= 1 for row in mine if row["success"] == "1")
        # an episode ends in a violation before the horizon, or runs all of it
        assert all(1 <= int(row["length"]) <= 15 for row in mine)
        assert all(int(row["length"]) == 15 for row in mine if row["violation"] == "0")
        assert not any(row["violation"] == row["success"] == "1" for row in mine)
    out = tmp_path / "curves.png"
    twin = tmp_path / "other" / "run"  # same folder name: both lines must stay
    shutil.copytree(run, twin)
    r = CliRunner().invoke(main, ["plot", str(run), str(twin), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert run_labels([run, twin]) == [f"{tmp_path.name}/run", "other/run"]
    r = CliRunner().invoke(main, ["plot", str(run), str(twin), "--by-model", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:4] == b"\x89PNG"
    for seeds in ("a,b", ","):
        r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--seeds", seeds])
        assert r.exit_code == 2 and "--seeds" in r.output and "Traceback" not in r.output


def test_resume_of_a_finished_run_says_so(symbol_corpus, tmp_path):
    run = tmp_path / "run"
    args = ["train", str(symbol_corpus), "--out", str(run), "--num-envs", "16",
            "--total-env-steps", str(16 * 15), "--eval-interval", "0", "--no-progress"]
    assert CliRunner().invoke(main, args).exit_code == 0
    r = CliRunner().invoke(main, ["train", "--resume", str(run), "--no-progress"])
    assert r.exit_code == 0 and "nothing to do" in r.output


def test_errors_are_one_line_messages(symbol_corpus, tmp_path):
    r = CliRunner().invoke(main, ["eval", str(tmp_path / "missing"), str(symbol_corpus)])
    assert r.exit_code == 1 and "Error: no checkpoint at" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(main, ["train", str(symbol_corpus), "--out", str(tmp_path / "x"),
                                  "--set", "entropy_coef"])
    assert r.exit_code == 2


def test_bad_config_values_are_refused_before_training(symbol_corpus, tmp_path):
    out = tmp_path / "x"
    for setting, message in [("threads=-1", "threads must be >= 0"),
                             ("hidden=0", "hidden must be positive"),
                             ("hidden=abc", "hidden takes an integer"),
                             ("gamma=x", "gamma takes a number"),
                             ("num_envs=64", "use --num-envs for num_envs"),
                             ("extra=1", "cannot be set from the command line"),
                             ("lr_decay=2", "lr_decay must lie in [0, 1]"),
                             ("max_grad_norm=0", "max_grad_norm must be positive")]:
        r = CliRunner().invoke(main, ["train", str(symbol_corpus), "--out", str(out),
                                      "--set", setting])
        assert r.exit_code != 0 and message in r.output, r.output
        assert "Traceback" not in r.output
    assert not out.exists()

    for args, message in [(["--total-env-steps", "-5"], "total_env_steps must be positive"),
                          (["--total-env-steps", "inf"], "expected a whole number"),
                          (["--total-env-steps", "nan"], "expected a whole number"),
                          (["--total-env-steps", "1.5"], "expected a whole number"),
                          (["--lr", "nan"], "lr must be a finite number"),
                          (["--seed", "-1"], "seed must lie in [0, 2^32)"),
                          (["--seed", str(2**70)], "seed must lie in [0, 2^32)"),
                          (["--stop-after", "0"], "--stop-after")]:
        r = CliRunner().invoke(main, ["train", str(symbol_corpus), "--out", str(out), *args])
        _assert_clean_error(r, message)
    assert not out.exists()


def test_bad_eval_options_are_one_line_errors(symbol_corpus, tmp_path):
    run = tmp_path / "run"
    r = CliRunner().invoke(main, [
        "train", str(symbol_corpus), "--out", str(run), "--num-envs", "16",
        "--total-env-steps", str(16 * 15), "--eval-interval", "0", "--no-progress"])
    assert r.exit_code == 0, r.output
    for args, message in [(["--num-envs", "0"], "--num-envs"),
                          (["--max-formulas", "-1"], "--max-formulas"),
                          (["--seeds", "0,-1"], "comma-separated integers in [0, 2^32)"),
                          (["--seeds", str(2**70)], "comma-separated integers in [0, 2^32)"),
                          (["--split", "nope"], "has no split 'nope'"),
                          (["--training-maps"], "training maps are a Craft evaluation")]:
        r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), *args])
        _assert_clean_error(r, message)
    assert not (run / "eval.json").exists()


def test_eval_never_silently_replaces_another_evaluation(symbol_run, symbol_corpus, tmp_path):
    """Without --json-out, eval writes the run's eval.json, which the results tables read: an
    evaluation that does not cover it (fewer seeds or formulas, other views or corpus) is
    refused there before anything runs, the file unchanged; the same or a fuller one replaces
    it."""
    run = tmp_path / "run"
    shutil.copytree(symbol_run, run)
    target = run / "eval.json"
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--seeds", "0,1"])
    assert r.exit_code == 0, r.output
    full = target.read_bytes()
    other = tmp_path / "other.parquet"
    shutil.copy(symbol_corpus, other)
    for args, message in [(["--seeds", "0"], "seeds [0, 1] -> [0]"),
                          (["--seeds", "0,2"], "seeds [0, 1] -> [0, 2]"),
                          (["--seeds", "0,1", "--max-formulas", "1"], "formulas"),
                          (["--seeds", "0,1", "--split", "test-in"], "formulas")]:
        r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), *args])
        _assert_clean_error(r, message)
        assert "--json-out" in r.output and target.read_bytes() == full
    # (this run trained without renaming: a view ensemble of it is refused for that first)
    settings = {"corpus": "symbol.parquet", "seeds": [0, 1], "views": 2, "maps": "novel",
                "formulas": {"test-in": 10, "test-1-10": 2}}
    with pytest.raises(LtlAgentError, match="views 1 -> 2"):
        check_default_results(target, settings)
    with pytest.raises(LtlAgentError, match="maps novel -> training"):
        check_default_results(target, {**settings, "views": 1, "maps": "training"})
    check_default_results(target, {**settings, "views": 1})  # what it holds: allowed
    r = CliRunner().invoke(main, ["eval", str(run), str(other), "--seeds", "0,1"])
    _assert_clean_error(r, "corpus symbol.parquet -> other.parquet")
    side = tmp_path / "one-seed.json"
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--seeds", "0",
                                  "--json-out", str(side)])
    assert r.exit_code == 0, r.output
    assert {x["seed"] for x in json.loads(side.read_text())["results"]} == {0}
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--seeds", "1,0"])
    assert r.exit_code == 0, r.output  # the same evaluation (seed order aside) may replace it
    # a fuller one may replace a diagnostic: one seed on one split, then both seeds everywhere
    fresh = tmp_path / "fresh"
    shutil.copytree(symbol_run, fresh)
    for args in (["--seeds", "0", "--split", "test-in", "--max-formulas", "1"], ["--seeds", "0,1"]):
        r = CliRunner().invoke(main, ["eval", str(fresh), str(symbol_corpus), *args])
        assert r.exit_code == 0, r.output
    assert len(json.loads((fresh / "eval.json").read_text())["results"]) == 4
    # a command that cannot run says why, not where its results may go
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus), "--training-maps"])
    _assert_clean_error(r, "training maps are a Craft evaluation")
    target.write_text("{not json")
    r = CliRunner().invoke(main, ["eval", str(run), str(symbol_corpus)])
    _assert_clean_error(r, "not an evaluation this command can read")
    assert target.read_text() == "{not json"


def _assert_clean_error(result, message: str) -> None:
    """A non-zero exit through click with ``message``, not an exception escaping the command."""
    assert result.exit_code != 0, result.output
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert message in result.output, result.output



def test_training_maps_evaluate_on_the_pools_training_drew_from(craft_corpus, tmp_path,
                                                                monkeypatch):
    """eval --training-maps (a Craft diagnostic): the env draws from the run's training bank
    (map seed 0, the run's map_bank, pools of 16), not novel maps; eval.json says so and the
    table gives it its own row."""
    import ltl_agent.evaluate as ev

    run = tmp_path / "run"
    r = CliRunner().invoke(main, [
        "train", str(craft_corpus), "--out", str(run), "--num-envs", "16", "--set", "map_bank=64",
        "--total-env-steps", str(16 * 15), "--eval-interval", "0", "--no-progress"])
    assert r.exit_code == 0, r.output
    made = []
    real = ev.make_env

    def spy(*args, **kwargs):
        env = real(*args, **kwargs)
        made.append((env.maps.novel, env.maps.bank_size, env.maps.pool_size, env.maps.map_seed))
        return env

    monkeypatch.setattr(ev, "make_env", spy)
    out = tmp_path / "train-maps.json"
    r = CliRunner().invoke(main, ["eval", str(run), str(craft_corpus), "--split", "test-in",
                                  "--max-formulas", "8", "--training-maps", "--json-out", str(out)])
    assert r.exit_code == 0, r.output
    assert made and set(made) == {(False, 64, 16, 0)}
    assert json.loads(out.read_text())["maps"] == "training"
    made.clear()
    r = CliRunner().invoke(main, ["eval", str(run), str(craft_corpus), "--split", "test-in",
                                  "--max-formulas", "8", "--seeds", "3"])
    assert r.exit_code == 0, r.output
    assert set(made) == {(True, 256, 1, 3)}  # the protocol: novel maps of the evaluation seed
    shutil.copy(out, run / "eval-train-maps.json")
    r = CliRunner().invoke(main, ["table", str(run), "--results", "eval-train-maps.json"])
    assert r.exit_code == 0 and "training maps" in r.output, r.output
