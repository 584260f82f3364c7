"""``ltl-agent table``: the README results table printed from run directories (real runs, then
their eval files edited to known values, so every printed figure can be checked by hand)."""

from __future__ import annotations

import csv
import json
import shutil

import pytest
from click.testing import CliRunner

from ltl_agent.cli import main
from ltl_agent.config import A2CConfig
from ltl_agent.train import train


@pytest.fixture(scope="module")
def base_run(symbol_corpus, tmp_path_factory):
    out = tmp_path_factory.mktemp("table") / "base"
    config = A2CConfig(num_envs=8, total_env_steps=8 * 15 * 2, eval_interval=1, log_interval=1,
                       threads=1, eval_max_formulas=0)
    train(symbol_corpus, out, config, progress=False, log=lambda m: None)
    result = CliRunner().invoke(main, ["eval", str(out), str(symbol_corpus)])
    assert result.exit_code == 0, result.output
    return out


def _variant(base, tmp_path, name, model, seed, success, curve=None):
    """A copy of the real run with its model/seed and per-split successes set to given values."""
    run = tmp_path / name
    shutil.copytree(base, run)
    config = json.loads((run / "config.json").read_text())
    config.update(model=model, seed=seed)
    (run / "config.json").write_text(json.dumps(config))
    ev = json.loads((run / "eval.json").read_text())
    for r in ev["results"]:
        r["success"] = success[r["split"]]
        r["ci_low"], r["ci_high"] = success[r["split"]] - 0.05, success[r["split"]] + 0.05
    (run / "eval.json").write_text(json.dumps(ev))
    if curve is not None:  # periodic test-1-10 successes per update
        with (run / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
        fields = list(rows[0])
        rows = []
        for update, s in curve:
            rows.append(dict.fromkeys(fields, "0") | {
                "update": update, "env_steps": update * 120, "split": "test-1-10",
                "success": s})
        with (run / "eval.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fields)
            w.writeheader()
            w.writerows(rows)
    return run


def test_rows_per_model_mean_and_range_over_seeds_and_ci_for_one_seed(base_run, tmp_path):
    ours1 = _variant(base_run, tmp_path, "o1", "ours", 1,
                     {"test-in": 0.9, "test-1-10": 0.8}, curve=[(1, 0.5), (2, 0.95)])
    ours2 = _variant(base_run, tmp_path, "o2", "ours", 2,
                     {"test-in": 0.7, "test-1-10": 0.6}, curve=[(1, 0.3), (2, 0.4)])
    blind = _variant(base_run, tmp_path, "b1", "no-language", 1,
                     {"test-in": 0.25, "test-1-10": 0.125})
    result = CliRunner().invoke(main, ["table", str(ours1), str(ours2), str(blind)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith("| model | corpus | seeds | env steps | test-in | test-1-10 |")
    ours = next(line for line in lines if line.startswith("| ours |"))
    cells = [c.strip() for c in ours.strip("|").split("|")]
    assert cells[2] == "1,2"
    assert cells[4] == "0.800 (0.70-0.90)" and cells[5] == "0.700 (0.60-0.80)"
    # seed 1 reached 0.9 on test-1-10 at update 2 (240 env steps); seed 2 never (best 0.40)
    assert cells[6].startswith("240, ") and "never (best 0.40 at 240" in cells[6]
    nl = next(line for line in lines if line.startswith("| no-language |"))
    cells = [c.strip() for c in nl.strip("|").split("|")]
    assert cells[4] == "0.250 [0.20, 0.30]" and cells[5] == "0.125 [0.07, 0.17]"


def test_split_option_picks_columns(base_run, tmp_path):
    run = _variant(base_run, tmp_path, "o1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.25})
    result = CliRunner().invoke(main, ["table", str(run), "--split", "test-1-10"])
    assert result.exit_code == 0, result.output
    header = result.output.splitlines()[0]
    assert "test-1-10" in header and "test-in" not in header


def test_results_option_tabulates_another_evaluation_file(base_run, tmp_path):
    run = _variant(base_run, tmp_path, "o1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.25})
    ev = json.loads((run / "eval.json").read_text())
    for r in ev["results"]:
        r["split"] = "family-" + r["split"]
    (run / "families.json").write_text(json.dumps(ev))
    result = CliRunner().invoke(main, ["table", str(run), "--results", "families.json"])
    assert result.exit_code == 0, result.output
    assert "| family-test-in | family-test-1-10 |" in result.output.splitlines()[0]


def test_a_run_without_eval_json_or_with_a_corrupt_one_is_a_one_line_error(base_run, tmp_path):
    run = tmp_path / "r"
    shutil.copytree(base_run, run)
    (run / "eval.json").unlink()
    result = CliRunner().invoke(main, ["table", str(run)])
    assert result.exit_code == 1
    assert "eval.json does not exist; run `ltl-agent eval RUN CORPUS` first" in result.output
    (run / "eval.json").write_text("{not json")
    result = CliRunner().invoke(main, ["table", str(run)])
    assert result.exit_code == 1 and "is not valid JSON" in result.output
    assert "Traceback" not in result.output


def test_a_run_with_a_training_mix_gets_its_own_row(base_run, tmp_path):
    plain = _variant(base_run, tmp_path, "o1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.25})
    mixed = _variant(base_run, tmp_path, "m1", "ours", 1, {"test-in": 0.75, "test-1-10": 0.5})
    config = json.loads((mixed / "config.json").read_text())
    (mixed / "config.json").write_text(json.dumps({**config, "train_mix": "c/easy.parquet"}))
    result = CliRunner().invoke(main, ["table", str(plain), str(mixed)])
    assert result.exit_code == 0, result.output
    rows = [line for line in result.output.splitlines() if line.startswith("| ours |")]
    assert len(rows) == 2 and "+ easy.parquet" in rows[1] and "0.750" in rows[1]
    renamed = _variant(base_run, tmp_path, "r1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.125})
    config = json.loads((renamed / "config.json").read_text())
    (renamed / "config.json").write_text(json.dumps({**config, "rename": True}))
    result = CliRunner().invoke(main, ["table", str(plain), str(renamed)])
    rows = [line for line in result.output.splitlines() if line.startswith("| ours |")]
    assert len(rows) == 2 and ", renamed" in rows[1] and "0.125" in rows[1]


def test_augmentations_and_changed_learning_settings_get_their_own_rows(base_run, tmp_path):
    """commute, clock, Craft's valuation and a changed learning setting (hidden=128) each make a
    recipe of their
    own, never another seed of the plain row; seeds, threads and the like do not."""
    plain = _variant(base_run, tmp_path, "p1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.25})
    other_seed = _variant(base_run, tmp_path, "p2", "ours", 2, {"test-in": 0.5, "test-1-10": 0.75})
    config = json.loads((other_seed / "config.json").read_text())
    (other_seed / "config.json").write_text(json.dumps({**config, "threads": 2}))
    changes = {"c1": {"rename": True, "commute": True}, "k1": {"clock": True},
               "h1": {"hidden": 128}, "e1": {"rename": True, "entropy_coef": 0.01},
               "v1": {"valuation": True}, "a1": {"violation_aux": 1.0, "curriculum_start": 7},
               "r1": {"revisits": True}, "b1": {"plan_bias": 2.0}}
    runs = [plain, other_seed]
    for name, change in changes.items():
        run = _variant(base_run, tmp_path, name, "ours", 1, {"test-in": 0.5, "test-1-10": 0.5})
        config = json.loads((run / "config.json").read_text())
        (run / "config.json").write_text(json.dumps({**config, **change}))
        runs.append(run)
    result = CliRunner().invoke(main, ["table", *map(str, runs)])
    assert result.exit_code == 0, result.output
    labels = [line.split("|")[2].strip() for line in result.output.splitlines()
              if line.startswith("| ours |")]
    # the fixture's runs use 8 envs, a learning setting of their own ("num_envs=8"): compare the
    # labels' parts beyond the plain row's
    base = set(labels[0].split(", "))
    assert [set(label.split(", ")) - base for label in labels] == [
        set(), {"renamed", "commuted"}, {"clock"}, {"hidden=128"},
        {"renamed", "entropy_coef=0.01"}, {"valuation"},
        {"violation_aux=1.0", "curriculum_start=7"}, {"revisits"}, {"plan_bias=2.0"}]
    assert "| 1,2 |" in result.output  # the two plain seeds share a row


def _craft_like(base, tmp_path, name, seed, per_seed):
    """A copy of the real run whose eval.json holds several evaluation seeds with optimality
    gaps: ``per_seed`` maps eval seed -> (successes of 100, mean steps, gap)."""
    run = _variant(base, tmp_path, name, "ours", seed, {"test-in": 0.0, "test-1-10": 0.0})
    ev = json.loads((run / "eval.json").read_text())
    rows = []
    for r in ev["results"]:
        for s, (k, steps, gap) in per_seed.items():
            rows.append(r | {"seed": s, "formulas": 100, "successes": k, "success": k / 100,
                             "ci_low": 0.0, "ci_high": 1.0, "mean_steps": steps,
                             "optimality_gap": gap})
    ev["results"] = rows
    (run / "eval.json").write_text(json.dumps(ev))
    return run


def test_several_evaluation_seeds_pool_and_the_gap_table_weights_by_successes(base_run,
                                                                             tmp_path):
    from ltl_agent.evaluate import wilson_interval

    a = _craft_like(base_run, tmp_path, "c1", 1, {0: (60, 5.0, 1.0), 1: (20, 7.0, 3.0)})
    b = _craft_like(base_run, tmp_path, "c2", 2, {0: (50, 4.0, 0.5), 1: (50, 4.0, 0.5)})
    out = CliRunner().invoke(main, ["table", str(a), "--split", "test-in"])
    assert out.exit_code == 0, out.output
    cells = [c.strip() for c in out.output.splitlines()[2].strip("|").split("|")]
    lo, hi = wilson_interval(80, 200)  # 80 successes over both seeds' 200 episodes
    assert cells[4] == f"0.400 [{lo:.2f}, {hi:.2f}]"
    assert "once per evaluation seed (2" in out.output
    out = CliRunner().invoke(main, ["table", str(a), str(b), "--split", "test-in", "--gap"])
    assert out.exit_code == 0, out.output
    cells = [c.strip() for c in out.output.splitlines()[2].strip("|").split("|")]
    # run a: steps (60*5 + 20*7)/80 = 5.5, gap (60*1 + 20*3)/80 = 1.5, shortest 4.0;
    # run b: steps 4.0, gap 0.5, shortest 3.5; the row: their means and the range of gaps
    assert cells[2] == "1,2" and cells[4] == "+1.00 (4.75 vs 3.75, +0.50 to +1.50)"
    out = CliRunner().invoke(main, ["table", str(a), "--split", "test-in", "--gap"])
    assert out.output.splitlines()[2].endswith("| +1.50 (5.50 vs 4.00) |")


def test_the_gap_table_of_runs_without_a_planner_is_a_one_line_error(base_run, tmp_path):
    run = _variant(base_run, tmp_path, "s1", "ours", 1, {"test-in": 0.5, "test-1-10": 0.25})
    out = CliRunner().invoke(main, ["table", str(run), "--gap"])
    assert out.exit_code != 0 and "no run's evaluation has an optimality gap" in out.output
    assert "Traceback" not in out.output
