"""Results tables printed from run directories, so a README and its runs cannot disagree.

Each run directory holds ``config.json`` (model, seed), ``eval.json`` (written by ``ltl-agent
eval``: every formula of every test split), ``eval.csv`` and ``train.csv`` (the periodic
evaluation and the training log). Runs of one model on one corpus are one row: per split the mean
success over training seeds with its min-max, or, for a single seed, its 95% Wilson interval. A
run evaluated with several evaluation seeds (Craft: each seed on its own novel maps) pools them:
its success is over all its episodes of the split, and so is its interval. The sample-efficiency
column reads the periodic evaluation: the env steps and wall time at which the run's success on a
chosen split (test-1-10) first reached a threshold, or its best if it never did.

``gap=True`` (``ltl-agent table --gap``, Craft) tabulates instead, per split, how many steps a
successful episode took beyond the exact planner's shortest solution on the same map, with the
mean steps beside the mean shortest.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import A2CConfig
from .errors import CheckpointError, MetricsError
from .evaluate import wilson_interval
from .metrics import read_metrics

#: Learning settings that make a run a different recipe when changed from A2CConfig's defaults
#: (its own table row, labelled ``name=value``); seeds, threads, logging and paths do not.
RECIPE_FIELDS = (
    "hidden", "message", "embedding", "num_envs", "rollout_steps", "lr", "lr_decay_at",
    "lr_decay", "gamma", "gae_lambda", "entropy_coef", "value_coef", "max_grad_norm",
    "curriculum", "curriculum_start", "map_bank", "violation_aux", "plan_bias",
)
#: The split the sample-efficiency column follows, and the success it waits for.
EFFICIENCY_SPLIT = "test-1-10"
EFFICIENCY_TARGET = 0.9


@dataclass
class RunResult:
    """What one run directory says about itself."""

    path: Path
    model: str
    seed: int
    corpus: str
    env_steps: int
    wall_time: float
    success: dict[str, float]
    formulas: dict[str, int]
    ci: dict[str, tuple[float, float]]
    reached: tuple[int, float, float] | None = None
    """(env steps, wall time, success) where the periodic test-1-10 success first reached the
    target; None if it never did."""
    best: tuple[int, float, float] | None = None
    """The same at the periodic evaluation's best test-1-10 success."""
    eval_seeds: int = 1
    """Evaluation seeds pooled into ``success`` and ``ci``."""
    steps: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Per split, over successful episodes with a planner solution (Craft): (mean steps to the
    first accepting state, mean of the planner's shortest)."""


@dataclass
class Row:
    model: str
    corpus: str
    runs: list[RunResult] = field(default_factory=list)


def read_run(path: Path, results_file: str = "eval.json") -> RunResult:
    """Read a run directory; a missing or malformed file is a :class:`CheckpointError` naming it.

    ``results_file`` is the evaluation to tabulate (``ltl-agent eval --json-out``), e.g. the
    hand-written families' ``families.json`` beside the corpus splits' ``eval.json``.
    """
    path = Path(path)
    config = read_config(path)
    results = _json(path / results_file, hint="run `ltl-agent eval RUN CORPUS` first")
    try:
        success, formulas, ci, gap_steps, seeds = _pool_seeds(results["results"])
        model, corpus = model_and_corpus(config, results)
        seed = int(config["seed"])
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise CheckpointError(f"{path}: config.json or {results_file} lacks {e}") from None
    wall = _wall_times(path / "train.csv")
    reached = best = None
    eval_csv = path / "eval.csv"
    if eval_csv.is_file():
        points = []
        for row in read_metrics(eval_csv)[0]:
            if row["split"] != EFFICIENCY_SPLIT:
                continue
            try:
                update, steps, s = int(row["update"]), int(row["env_steps"]), float(row["success"])
            except (KeyError, ValueError):
                raise MetricsError(f"{eval_csv}: a row without numeric update/success") from None
            points.append((steps, wall.get(update, float("nan")), s))
        hits = [p for p in points if p[2] >= EFFICIENCY_TARGET]
        reached = hits[0] if hits else None
        best = max(points, key=lambda p: p[2]) if points else None
    steps = results.get("env_steps")
    return RunResult(
        path=path, model=model, seed=seed, corpus=corpus,
        env_steps=int(steps) if steps is not None else 0,
        wall_time=max(wall.values()) if wall else float("nan"),
        success=success, formulas=formulas, ci=ci, reached=reached, best=best,
        eval_seeds=seeds, steps=gap_steps,
    )


def _pool_seeds(rows: list[dict[str, Any]]):
    """Per split, the evaluation seeds' episodes pooled: success, episodes, Wilson interval,
    (mean steps, mean shortest) of the successes with a planner solution; and the seed count."""
    by_split: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_split.setdefault(str(r["split"]), []).append(r)
    success, formulas, ci, steps = {}, {}, {}, {}
    for split, rs in by_split.items():
        if len(rs) == 1:  # one evaluation seed: the file's own figures
            (r,) = rs
            success[split], formulas[split] = float(r["success"]), int(r["formulas"])
            ci[split] = (float(r["ci_low"]), float(r["ci_high"]))
        else:
            k = sum(int(r["successes"]) for r in rs)
            n = sum(int(r["formulas"]) for r in rs)
            success[split], formulas[split], ci[split] = k / n, n, wilson_interval(k, n)
        # the gap is a mean over each seed's successes (in Craft a success always has a plan)
        gapped = [r for r in rs if r.get("optimality_gap") is not None and int(r["successes"])]
        if gapped:
            w = sum(int(r["successes"]) for r in gapped)
            mean = sum(float(r["mean_steps"]) * int(r["successes"]) for r in gapped) / w
            gap = sum(float(r["optimality_gap"]) * int(r["successes"]) for r in gapped) / w
            steps[split] = (mean, mean - gap)
    seeds = len({r["seed"] for r in rows})
    return success, formulas, ci, steps, seeds


def model_and_corpus(
    config: dict[str, Any], results: dict[str, Any] | None = None
) -> tuple[str, str]:
    """A run's model and corpus file name, from its config.json (and its eval.json: runs of
    other tools, such as scripts/sb3_baseline.py, name their model only there)."""
    results = results or {}
    model = str(config["model"] if "model" in config else results["model"])
    corpus = Path(str(config.get("extra", {}).get("corpus") or config.get("corpus")
                      or results.get("corpus", "?"))).name
    if config.get("train_mix"):  # trained on more formulas: its own row
        corpus = f"{corpus} + {Path(str(config['train_mix'])).name}"
    if config.get("rename"):  # trained on renamed episodes: its own row
        corpus = f"{corpus}, renamed"
    if config.get("commute"):  # trained on commuted operands: its own row
        corpus = f"{corpus}, commuted"
    if config.get("clock"):  # observed the step number: its own row
        corpus = f"{corpus}, clock"
    if config.get("valuation"):  # Craft, observed the last step's valuation: its own row
        corpus = f"{corpus}, valuation"
    if config.get("revisits"):  # Craft, observed each action's revisit count: its own row
        corpus = f"{corpus}, revisits"
    if results.get("views"):  # evaluated on a view ensemble (ltl-agent eval --views): its own row
        corpus = f"{corpus}, {int(results['views'])} views"
    if results.get("maps") == "training":  # a diagnostic on training maps: its own row
        corpus = f"{corpus}, training maps"
    defaults = A2CConfig()
    for name in RECIPE_FIELDS:  # another learning setting: its own row, named by the change
        if name in config and config[name] != getattr(defaults, name):
            corpus = f"{corpus}, {name}={config[name]}"
    return model, corpus


def read_config(path: Path) -> dict[str, Any]:
    """A run's config.json; :class:`CheckpointError` naming the file if missing or malformed."""
    return _json(Path(path) / "config.json")


def group_runs(runs: list[RunResult]) -> list[Row]:
    """One row per (corpus, model), in the order first seen; seeds sorted within a row."""
    rows: dict[tuple[str, str], Row] = {}
    for r in runs:
        rows.setdefault((r.corpus, r.model), Row(r.model, r.corpus)).runs.append(r)
    for row in rows.values():
        row.runs.sort(key=lambda r: r.seed)
    return list(rows.values())


def markdown_table(runs: list[RunResult], splits: list[str] | None = None,
                   gap: bool = False) -> str:
    """The results table as GitHub markdown (``gap``: the optimality-gap table instead)."""
    if not runs:
        raise CheckpointError("no runs given")
    if splits is None:
        seen: dict[str, None] = {}
        for r in runs:
            seen.update(dict.fromkeys(s for s in r.success if s != "train"))
        splits = list(seen)
    if gap:
        return _gap_table(runs, splits)
    head = ["model", "corpus", "seeds", "env steps", *splits,
            f"first {EFFICIENCY_TARGET:g} on {EFFICIENCY_SPLIT} (steps, wall)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in group_runs(runs):
        cells = _row_label(row)
        for split in splits:
            have = [r for r in row.runs if split in r.success]
            if not have:
                cells.append("")
            elif len(have) == 1:
                lo, hi = have[0].ci[split]
                cells.append(f"{have[0].success[split]:.3f} [{lo:.2f}, {hi:.2f}]")
            else:
                vals = [r.success[split] for r in have]
                cells.append(f"{sum(vals) / len(vals):.3f} ({min(vals):.2f}-{max(vals):.2f})")
        cells.append(_efficiency(row.runs))
        lines.append("| " + " | ".join(cells) + " |")
    notes = ("Single seed: success [95% Wilson interval over the split's formulas]; several "
             "seeds: mean (min-max over training seeds). Every formula of each split, "
             "deterministic policy.")
    eval_seeds = max(r.eval_seeds for r in runs)
    if eval_seeds > 1:
        notes += (f" Each formula once per evaluation seed ({eval_seeds}, each on its own novel "
                  "maps): a run's success and interval are over all its episodes.")
    return "\n".join(lines) + "\n\n" + notes + "\n"


def _row_label(row: Row) -> list[str]:
    lo_steps, hi_steps = (f(r.env_steps for r in row.runs) for f in (min, max))
    steps = _steps(lo_steps)
    if hi_steps != lo_steps:  # seeds stopped at different points: say so
        steps += f"-{_steps(hi_steps)}"
    return [row.model, row.corpus, ",".join(str(r.seed) for r in row.runs), steps]


def _gap_table(runs: list[RunResult], splits: list[str]) -> str:
    if not any(r.steps for r in runs):
        raise CheckpointError("no run's evaluation has an optimality gap (a Craft evaluation "
                              "records one: the planner's shortest solution of each episode)")
    head = ["model", "corpus", "seeds", "env steps", *splits]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in group_runs(runs):
        cells = _row_label(row)
        for split in splits:
            have = [r.steps[split] for r in row.runs if split in r.steps]
            if not have:
                cells.append("")
                continue
            mean, shortest = (sum(v) / len(have) for v in zip(*have))
            gaps = [m - s for m, s in have]
            band = f", {min(gaps):+.2f} to {max(gaps):+.2f}" if len(have) > 1 else ""
            cells.append(f"{mean - shortest:+.2f} ({mean:.2f} vs {shortest:.2f}{band})")
        lines.append("| " + " | ".join(cells) + " |")
    notes = ("Steps a successful episode took beyond the exact planner's shortest solution on "
             "its map: mean extra steps (mean steps to the first accepting state vs the "
             "planner's mean over the same episodes; several training seeds: their mean, and the "
             "range of their gaps). Every formula of each split, every evaluation seed.")
    return "\n".join(lines) + "\n\n" + notes + "\n"


def _efficiency(runs: list[RunResult]) -> str:
    parts = []
    for r in runs:
        if r.reached is not None:
            parts.append(f"{_steps(r.reached[0])}, {_wall(r.reached[1])}")
        elif r.best is not None:
            parts.append(f"never (best {r.best[2]:.2f} at {_steps(r.best[0])}, {_wall(r.best[1])})")
        else:
            parts.append("no periodic evaluation")
    return "; ".join(parts)


def _steps(n: int) -> str:
    return f"{n / 1e6:.1f}M" if n >= 100_000 else str(n)


def _wall(seconds: float) -> str:
    if seconds != seconds:  # nan: no train.csv row at that update
        return "?"
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def _wall_times(path: Path) -> dict[int, float]:
    if not path.is_file():
        return {}
    out = {}
    for row in read_metrics(path)[0]:
        try:
            out[int(row["update"])] = float(row["wall_time"])
        except (KeyError, ValueError):
            raise MetricsError(f"{path}: a row without numeric update/wall_time") from None
    return out


def _json(path: Path, hint: str = "") -> dict[str, Any]:
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist" + (f"; {hint}" if hint else ""))
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{path} is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{path} does not hold a JSON object")
    return data
