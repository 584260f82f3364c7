"""``ltl-agent``: train, evaluate and plot compositional LTL agents."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import click

from .config import MODELS, A2CConfig, field_help


def _user_errors() -> tuple[type[BaseException], ...]:
    from ltl_datagen.errors import LtlDatagenError

    from .errors import LtlAgentError

    errors: list[type[BaseException]] = [LtlAgentError, LtlDatagenError]
    try:
        from ltl_envs.errors import LtlEnvsError

        errors.append(LtlEnvsError)
    except ImportError:  # pragma: no cover
        pass
    return tuple(errors)


def _run(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except _user_errors() as exc:
        raise click.ClickException(str(exc)) from None
    except OSError as exc:  # a path the user gave that cannot be read or written
        where = f": {exc.filename}" if exc.filename else ""
        raise click.ClickException(f"{exc.strerror or exc}{where}") from None


#: Config fields that ``train`` has its own option for (``--set`` refuses them: one way each).
OWN_OPTIONS = {
    "model": "--model", "seed": "--seed", "num_envs": "--num-envs",
    "total_env_steps": "--total-env-steps", "lr": "--lr", "curriculum": "--no-curriculum",
    "eval_interval": "--eval-interval",
}


def parse_set(values: tuple[str, ...]) -> dict:
    """``--set KEY=VALUE`` items -> A2CConfig overrides, each value read as its field's type;
    :class:`click.BadParameter` for an unknown key, a key with its own option, or a bad value
    (scripts/craft_probe.py reads its ``--set`` with it too)."""
    fields = {f.name: f for f in dataclasses.fields(A2CConfig)}
    out = {}
    for item in values:
        key, _, raw = item.partition("=")
        key = key.strip().replace("-", "_")
        if key not in fields or not _:
            raise click.BadParameter(
                f"{item!r}: expected KEY=VALUE with KEY one of {sorted(fields)}", param_hint="--set"
            )
        if key in OWN_OPTIONS:
            raise click.BadParameter(
                f"{item!r}: use {OWN_OPTIONS[key]} for {key}", param_hint="--set"
            )
        default = getattr(A2CConfig(), key)
        try:
            if isinstance(default, bool):
                out[key] = raw.lower() in ("1", "true", "yes", "on")
            elif isinstance(default, int):
                value = float(raw)
                if not value.is_integer():
                    raise ValueError
                out[key] = int(value)
            elif isinstance(default, float):
                out[key] = float(raw)
            elif isinstance(default, str):
                out[key] = raw
            else:
                raise click.BadParameter(f"{key} cannot be set from the command line",
                                         param_hint="--set")
        except ValueError:
            kind = "an integer" if isinstance(default, int) else "a number"
            raise click.BadParameter(f"{item!r}: {key} takes {kind}", param_hint="--set") from None
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ltl-agent")
def main() -> None:
    """Train, evaluate and plot agents that execute LTLf formulas zero-shot."""


@main.command()
@click.argument("corpus", type=click.Path(dir_okay=False), required=False)
@click.option("--model", type=click.Choice(MODELS), default="ours", show_default=True,
              help="ours | no-structure | no-language (paper: no structure, no language) | no-time"
                   " | progression (LTL2Action)")
@click.option("--out", type=click.Path(file_okay=False), help="Run directory to create.")
@click.option("--resume", "resume", type=click.Path(file_okay=False),
              help="Continue the run in this directory exactly where its checkpoint left off.")
@click.option("--seed", type=int, default=1, show_default=True)
@click.option("--num-envs", type=int, default=256, show_default=True)
@click.option("--total-env-steps", type=float, default=5e6, show_default=True)
@click.option("--lr", type=float, default=1e-3, show_default=True)
@click.option("--no-curriculum", is_flag=True, help="Sample all train formulas from the start.")
@click.option("--eval-interval", type=int, default=200, show_default=True,
              help="Updates between evaluations on the test splits (0: never).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Any other A2CConfig field, e.g. --set entropy_coef=0.05 (repeatable).")
@click.option("--no-progress", is_flag=True, help="Log lines instead of a progress bar.")
@click.option("--stop-after", type=click.IntRange(min=1), default=None,
              help="Checkpoint and stop after this many updates (continue with --resume).")
def train(corpus, model, out, resume, seed, num_envs, total_env_steps, lr, no_curriculum,
          eval_interval, overrides, no_progress, stop_after) -> None:
    """Train MODEL on CORPUS's train split (the domain is read from the corpus).

    With --resume RUN the run continues with its saved settings; only --total-env-steps (to
    extend it), --stop-after, --no-progress and CORPUS (if the file moved) may be given.
    """
    from .train import train as run_train

    if not math.isfinite(total_env_steps) or not float(total_env_steps).is_integer():
        raise click.BadParameter(f"{total_env_steps}: expected a whole number (e.g. 5e6)",
                                 param_hint="--total-env-steps")
    ctx = click.get_current_context()
    if resume:
        from .checkpoint import load_checkpoint

        fixed = [flag for name, flag in RESUME_FIXED.items()
                 if ctx.get_parameter_source(name) is not click.core.ParameterSource.DEFAULT]
        if fixed:
            raise click.UsageError(
                f"{', '.join(fixed)}: a resumed run keeps the settings it was started with "
                "(start a new --out to change them)"
            )
        ckpt = _run(load_checkpoint, resume)
        saved = ckpt.config.extra.get("corpus")
        corpus = corpus or saved
        if not corpus:
            raise click.UsageError("give the CORPUS to resume on")
        if corpus == saved and not Path(saved).is_file():
            raise click.UsageError(f"the corpus this run was trained on, {saved} (as saved in "
                                   "its checkpoint), is gone; give its new path as CORPUS")
        extend = (int(total_env_steps) if ctx.get_parameter_source("total_env_steps")
                  is not click.core.ParameterSource.DEFAULT else None)
        _interruptible(run_train, corpus, resume, resume=True, progress=not no_progress,
                       log=click.echo, stop_after=stop_after, total_env_steps=extend)
        return
    if not corpus or not out:
        raise click.UsageError("train needs CORPUS and --out (or --resume RUN)")
    config = A2CConfig(
        model=model, seed=seed, num_envs=num_envs, total_env_steps=int(total_env_steps), lr=lr,
        curriculum=not no_curriculum, eval_interval=eval_interval,
        **parse_set(overrides),
    )
    _run(config.validate)
    _interruptible(run_train, corpus, out, config, progress=not no_progress, log=click.echo,
                   stop_after=stop_after)


#: train options a resumed run cannot change (it continues with its checkpoint's settings).
RESUME_FIXED = {
    "model": "--model", "out": "--out", "seed": "--seed", "num_envs": "--num-envs", "lr": "--lr",
    "no_curriculum": "--no-curriculum", "eval_interval": "--eval-interval", "overrides": "--set",
}


def _interruptible(fn, *args, **kwargs) -> None:
    """Run training; after a Ctrl-C (the checkpoint is saved by then) exit with the shell's 130."""
    try:
        _run(fn, *args, **kwargs)
    except KeyboardInterrupt:
        sys.exit(130)


@main.command("eval")
@click.argument("run", type=click.Path())
@click.argument("corpus", type=click.Path(dir_okay=False))
@click.option("--seeds", default="0", show_default=True,
              help="Comma-separated evaluation seeds (env seeds; Craft maps differ per seed).")
@click.option("--split", "splits", multiple=True, help="Splits to evaluate (default: all test).")
@click.option("--num-envs", type=click.IntRange(min=1), default=256, show_default=True)
@click.option("--max-formulas", type=click.IntRange(min=0), default=0,
              help="Per split; 0 = every formula.")
@click.option("--json-out", type=click.Path(dir_okay=False),
              help="Where to write the results, replacing what is there (default: eval.json "
                   "next to the checkpoint, which is not replaced by an evaluation that covers "
                   "less of the same protocol or another one).")
@click.option("--per-formula", type=click.Path(dir_okay=False), default=None,
              help="Also write one CSV row per episode: split, seed, formula_id, success, steps "
                   "(to the first accepting state, -1 if never), shortest (Craft's plan), "
                   "violation (1: ended in a dead DFA state), length (the step it ended at).")
@click.option("--views", type=click.IntRange(min=1), default=1, show_default=True,
              help="Act on this many equivalent views of each formula at once (renamed "
                   "and/or commuted, as the run trained; Craft: on the same map, renamed with "
                   "the formula), action scores averaged; 1 is the standard protocol.")
@click.option("--training-maps", is_flag=True,
              help="Craft diagnostic, not the protocol: maps from the pools training drew from "
                   "instead of novel ones (how much of the success is memorised maps).")
def eval_cmd(run, corpus, seeds, splits, num_envs, max_formulas, json_out, per_formula,
             views, training_maps) -> None:
    """Success rate (95% Wilson CI) per split of the deterministic policy of RUN on CORPUS."""

    from ltl_datagen.corpus import read_corpus
    from ltl_datagen.files import atomic_write_text

    from .checkpoint import checkpoint_path, load_checkpoint
    from .evaluate import check_evaluation, default_splits, evaluate
    from .files import check_default_results, check_writable

    path = Path(json_out) if json_out else checkpoint_path(run).parent / "eval.json"
    ckpt = _run(load_checkpoint, run)
    _run(check_writable, path)  # before minutes of evaluation, not after
    if per_formula:
        _run(check_writable, Path(per_formula))
    ckpt.config.configure_torch()
    agent = _run(ckpt.agent)
    data = _run(read_corpus, corpus)
    if not splits and not [s for s in data.splits if s != "train"]:
        click.echo(f"note: {corpus} has no test splits; evaluating on train", err=True)
    try:
        seed_list = tuple(int(s) for s in seeds.split(",") if s.strip())
        if any(not 0 <= s < 2**32 for s in seed_list):
            raise ValueError
    except ValueError:
        raise click.BadParameter(f"{seeds!r}: expected comma-separated integers in [0, 2^32)",
                                 param_hint="--seeds") from None
    if not seed_list:
        raise click.BadParameter("give at least one seed", param_hint="--seeds")
    split_list = list(splits) or default_splits(data)
    counts = {}
    for s in split_list:
        n = _run(data.split_indices, s).size
        counts[s] = min(n, max_formulas) if max_formulas else n
    _run(check_evaluation, agent, data, seed_list, num_envs, max_formulas, views, training_maps)
    if not json_out:
        _run(check_default_results, path, {
            "corpus": Path(corpus).name, "seeds": sorted(set(seed_list)), "formulas": counts,
            "views": views, "maps": "training" if training_maps else "novel"})
    results = _run(evaluate, agent, data, split_list, seed_list, num_envs, max_formulas,
                   views=views, training_maps=training_maps)
    click.echo(f"{'split':<12} {'seed':>4} {'n':>6} {'success':>8} {'95% CI':>17} "
               f"{'steps':>6} {'gap':>6}")
    for r in results:
        gap = "" if r.optimality_gap is None else f"{r.optimality_gap:6.2f}"
        click.echo(f"{r.split:<12} {r.seed:>4} {r.formulas:>6} {r.success:8.3f} "
                   f"[{r.ci_low:.3f}, {r.ci_high:.3f}] {r.mean_steps:6.2f} {gap:>6}")
    payload = {"run": str(run), "corpus": str(corpus), "model": ckpt.config.model,
               "update": ckpt.counters.get("update"), "env_steps": ckpt.counters.get("env_steps"),
               **({"views": views} if views > 1 else {}),
               **({"maps": "training"} if training_maps else {}),
               "results": [r.to_dict() for r in results]}
    _run(atomic_write_text, path, json.dumps(payload, indent=2) + "\n")
    click.echo(f"wrote {path}")
    if per_formula:
        lines = ["split,seed,formula_id,success,steps,shortest,violation,length"]
        for r in results:
            e = r.episodes
            lines += [f"{r.split},{r.seed},{i},{int(ok)},{st},{sh},{int(v)},{n}"
                      for i, ok, st, sh, v, n in
                      zip(e.ids.tolist(), e.success.tolist(), e.steps.tolist(),
                          e.shortest.tolist(), e.violation.tolist(), e.length.tolist())]
        _run(atomic_write_text, Path(per_formula), "\n".join(lines) + "\n")
        click.echo(f"wrote {per_formula}")


@main.command("run")
@click.argument("run", type=click.Path())
@click.argument("formula")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Episode seed (Craft: which map of the formula's pool).")
@click.option("--horizon", type=click.IntRange(min=1), default=None,
              help="Steps of the episode (default: the run's horizon).")
@click.option("--map-seed", type=click.IntRange(min=0), default=None,
              help="Craft: the random novel maps (never a training map) to draw from "
                   "(default 0).")
@click.option("--views", type=click.IntRange(min=1), default=1, show_default=True,
              help="Act on this many equivalent views of the formula at once (as "
                   "`ltl-agent eval --views`).")
def run_cmd(run, formula, seed, horizon, map_seed, views) -> None:
    """Execute a typed FORMULA zero-shot with RUN's deterministic policy, step by step.

    FORMULA is in Spot's syntax, for example "G(a -> X b) & F c". Prints each step's valuation,
    DFA state and reward, whether the trace is accepted, and the formula's acceptance ratio.
    """
    from .execute import execute, report

    ex = _run(execute, run, formula, seed=seed, horizon=horizon, map_seed=map_seed, views=views)
    for line in report(ex):
        click.echo(line)


@main.command()
@click.argument("run", type=click.Path())
@click.argument("corpus", type=click.Path(dir_okay=False))
@click.option("--formula", "formula_id", type=int, required=True, help="Corpus row id.")
@click.option("--split", default=None, help="Split holding the formula (default: found by id).")
@click.option("--seed", type=click.IntRange(0, 2**64 - 1), default=0, show_default=True,
              help="Evaluation seed: the novel map (never a training map) `ltl-agent eval "
                   "--seeds SEED` gives the formula, so the episode is the one it counted.")
@click.option("--out", required=True, metavar="PATH",
              help="A .gif file, or a folder for one PNG per step (a path ending in '/' or "
                   "without a suffix).")
@click.option("--force", is_flag=True, help="Replace an existing --out (as ltl-envs show).")
def show(run, corpus, formula_id, split, seed, out, force) -> None:
    """Craft: RUN's episode of formula ID beside the exact planner's, on the same novel map."""
    from PIL import Image

    from ltl_envs.frames import output_target, write_images

    from .show import side_by_side

    target, as_gif = output_target(out, force)
    shown = _run(side_by_side, run, corpus, formula_id, split=split, seed=seed)
    _run(write_images, target, as_gif, [Image.fromarray(f) for f in shown.frames])
    planner = (f"planner {shown.planner}" if shown.planner is not None
               else "planner: no tried map solves it")
    click.echo(f"formula {formula_id} ({shown.split}): {shown.formula}")
    click.echo(f"agent {shown.agent}; {planner}; {len(shown.frames)} frames -> {target}")


@main.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", type=click.Path(dir_okay=False), default="curves.png", show_default=True)
@click.option("--split", "splits", multiple=True, help="Only these splits.")
@click.option("--title", default="")
@click.option("--by-model", is_flag=True,
              help="One line per model and corpus: mean over its runs (seeds), min-max band.")
def plot(runs, out, splits, title, by_model) -> None:
    """Learning curves (success per split vs env steps) of several runs on one figure."""
    from .plot import plot_runs

    path = _run(plot_runs, [Path(r) for r in runs], Path(out), list(splits) or None, title,
                by_model)
    click.echo(f"wrote {path}")


@main.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--split", "splits", multiple=True, help="Columns (default: every test split).")
@click.option("--results", "results_file", default="eval.json", show_default=True,
              help="The evaluation file in each run folder to tabulate (see eval --json-out).")
@click.option("--gap", is_flag=True,
              help="Craft: the optimality-gap table (steps of successful episodes beyond the "
                   "exact planner's shortest) instead of success.")
def table(runs, splits, results_file, gap) -> None:
    """Results table (markdown) of RUNS: one row per model and corpus, mean and min-max over
    seeds (one seed: its 95% Wilson interval), read from each run's eval.json."""
    from .table import markdown_table, read_run

    results = [_run(read_run, Path(r), results_file) for r in runs]
    click.echo(_run(markdown_table, results, list(splits) or None, gap), nl=False)


@main.command()
@click.argument("screen", type=click.Path(file_okay=False))
@click.option("--against", "references", multiple=True, required=True,
              type=click.Path(file_okay=False),
              help="A reference run (repeat: e.g. the recipe's training seeds).")
@click.option("--split", "splits", multiple=True, help="Columns (default: every split the "
              "screen evaluates).")
@click.option("--max-steps", type=click.IntRange(min=1), default=None,
              help="Only evaluations up to this many env steps.")
def compare(screen, references, splits, max_steps) -> None:
    """A screen run's periodic evaluations against reference runs' at equal env steps
    (markdown): its success, the references' range, and how often it is above / below all."""
    from .compare import compare as compare_runs
    from .compare import markdown

    result = _run(compare_runs, Path(screen), [Path(r) for r in references],
                  list(splits) or None, max_steps)
    click.echo(markdown(result), nl=False)


@main.command("config")
def show_config() -> None:
    """Print every configuration field with its default and help."""
    helps = field_help()
    for f in dataclasses.fields(A2CConfig):
        default = getattr(A2CConfig(), f.name)
        click.echo(f"{f.name:<22} {default!r:<12} {helps.get(f.name, '')}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
