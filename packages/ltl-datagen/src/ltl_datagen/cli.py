"""``ltl-datagen``: make corpora, print their statistics, inspect one formula."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
from click.core import ParameterSource

from .errors import LtlDatagenError


def _size_range(text: str) -> tuple[int, int]:
    try:
        lo, hi = (int(x) for x in text.split("-"))
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a size range like 1-10") from None
    return lo, hi


def _blind_cap(text: str, domain: str) -> float | None:
    """``--blind-cap``: a share in (0, 1], ``none``, or ``auto`` (the domain's default)."""
    from .config import DEFAULT_BLIND_CAP

    word = text.strip().lower()
    if word == "auto":
        return DEFAULT_BLIND_CAP[domain]
    if word == "none":
        return None
    try:
        share = float(word)
    except ValueError:
        share = float("nan")
    if not 0 < share <= 1:
        raise click.BadParameter(
            f"{text!r} is not a share in (0, 1], 'none' or 'auto'", param_hint="--blind-cap"
        )
    return share


def _run(fn, *args, **kwargs):
    """Call ``fn``; this package's errors become click's one-line ``Error: ...`` and exit 1."""
    try:
        return fn(*args, **kwargs)
    except LtlDatagenError as exc:
        raise click.ClickException(str(exc)) from None


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="ltl-datagen")
def main() -> None:
    """Hard, diverse corpora of random LTLf formulas (Kuo, Katz & Barbu 2020, section IV-A)."""


@main.command()
@click.option(
    "--domain", type=click.Choice(["symbol", "craft"]), default="symbol", show_default=True
)
@click.option(
    "--n",
    "n_train",
    type=click.IntRange(min=0),
    default=10_000,
    show_default=True,
    help="Training formulas (generated in diversity pairs).",
)
@click.option(
    "--n-test",
    type=click.IntRange(min=0),
    default=1_000,
    show_default=True,
    help="Formulas in each test split (test-in is drawn from train).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Corpus file, ending in .parquet [default: DOMAIN.parquet].",
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option(
    "--horizon",
    type=click.IntRange(1, 31),
    default=15,
    show_default=True,
    help="Trace length T at which acceptance is counted.",
)
@click.option(
    "--train-sizes",
    default="1-10",
    show_default=True,
    help="Element range (operators + propositions) of training formulas.",
)
@click.option(
    "--test-sizes",
    multiple=True,
    default=["1-10,11-15,16-20"],
    show_default=True,
    help="Comma-separated element ranges of the out-of-domain test splits (repeat the option to "
    "add more; ranges may not overlap).",
)
@click.option(
    "--size-prior",
    type=click.Choice(["uniform", "trees"]),
    default="uniform",
    show_default=True,
    help="Size distribution: uniform over sizes, or over all trees.",
)
@click.option(
    "--max-accept-ratio",
    type=click.FloatRange(0, 1),
    default=1e-3,
    show_default=True,
    help="Reject formulas accepting more than this share of traces (paper: 1e-6).",
)
@click.option(
    "--reject-constant/--allow-constant",
    default=True,
    show_default=True,
    help="Reject formulas that some constant sequence satisfies.",
)
@click.option(
    "--reject-two-piece/--allow-two-piece",
    default=False,
    show_default=True,
    help="Also reject formulas satisfied by one valuation followed by another held to the end "
    "(formula-blind agents then score far lower; generation is slower).",
)
@click.option(
    "--blind-cap",
    default="auto",
    show_default=True,
    metavar="SHARE|none|auto",
    help="Refuse a formula if, with it, one two-piece trace u^i v^(T-i) would solve more than "
    "this share of its split (no formula-blind shortcut; 'auto': 0.1 for symbol, none for "
    "craft).",
)
@click.option(
    "--train-per-skeleton",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="At most this many training formulas per skeleton (propositions blanked); 0: no limit.",
)
@click.option(
    "--diversity-samples",
    type=click.IntRange(min=1),
    default=100,
    show_default=True,
    help="Uniform accepted traces of A checked against its mutant B.",
)
@click.option(
    "--max-overlap",
    type=click.FloatRange(0, 1),
    default=0.1,
    show_default=True,
    help="Reject B if it accepts more than this share of A's sampled traces.",
)
@click.option(
    "--mutation-tries",
    type=click.IntRange(min=1),
    default=30,
    show_default=True,
    help="Mutants tried per A before restarting from a new A.",
)
@click.option(
    "--batch-size",
    type=click.IntRange(min=1),
    default=8192,
    show_default=True,
    help="Candidates per task (the unit of parallel work and of resuming).",
)
@click.option(
    "--craft-maps",
    type=click.IntRange(min=1),
    default=4,
    show_default=True,
    help="Craft: random maps on which a formula must be solvable (one suffices).",
)
@click.option(
    "-j",
    "--jobs",
    type=int,
    default=-1,
    show_default=True,
    help="Parallel workers, or -1 for all cores (loky backend). Output does not depend on it.",
)
@click.option("--backend", type=click.Choice(["loky", "dask"]), default="loky", show_default=True)
@click.option("--scheduler", default=None, help="Dask scheduler address for --backend dask.")
@click.option(
    "--resume", is_flag=True, help="Continue an interrupted run from its shards (OUTPUT.parts)."
)
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.pass_context
def make(
    ctx: click.Context,
    domain,
    n_train,
    n_test,
    output,
    seed,
    horizon,
    train_sizes,
    test_sizes,
    size_prior,
    max_accept_ratio,
    reject_constant,
    reject_two_piece,
    blind_cap,
    train_per_skeleton,
    diversity_samples,
    max_overlap,
    mutation_tries,
    batch_size,
    craft_maps,
    jobs,
    backend,
    scheduler,
    resume,
    force,
) -> None:
    """Generate a corpus: train, test-in, and out-of-domain test splits in one Parquet file."""
    from tqdm import tqdm

    from .config import GenerationConfig
    from .generate import find_solvability, make_corpus, parts_folder
    from .hardness import HardnessConfig
    from .mutation import DiversityConfig

    output = output or Path(f"{domain}.parquet")
    _check_make_options(ctx, output, domain, backend, resume, force)
    solvability = find_solvability(domain) if domain == "craft" else None
    if domain == "craft" and solvability is None:
        click.echo(
            "warning: no Craft solvability check is installed (ltl-envs); the corpus is "
            "generated without it and its metadata says so",
            err=True,
        )
    config = _run(
        GenerationConfig,
        domain=domain,
        n_train=n_train,
        n_test=n_test,
        seed=seed,
        train_sizes=_size_range(train_sizes),
        test_sizes=tuple(
            _size_range(t) for text in test_sizes for t in text.split(",") if t.strip()
        ),
        size_prior=size_prior,
        hardness=HardnessConfig(
            horizon=horizon,
            max_accept_ratio=max_accept_ratio,
            reject_constant=reject_constant,
            reject_two_piece=reject_two_piece,
        ),
        diversity=DiversityConfig(
            samples=diversity_samples, max_overlap=max_overlap, tries=mutation_tries
        ),
        batch_size=batch_size,
        craft_maps=craft_maps,
        solvability=solvability,
        blind_cap=_blind_cap(blind_cap, domain),
        train_per_skeleton=train_per_skeleton,
    )
    if n_train % 2:
        click.echo(
            f"warning: --n {n_train} is odd: training formulas come in diversity pairs, so the "
            "last one has no mutated partner",
            err=True,
        )
    progress = lambda **kw: tqdm(unit="formula", dynamic_ncols=True, **kw)
    try:
        stats = _run(
            make_corpus,
            config,
            output,
            jobs=jobs,
            backend=backend,
            scheduler=scheduler,
            resume=resume,
            progress=progress,
        )
    except KeyboardInterrupt:
        if parts_folder(output).exists():
            click.echo(
                f"\ninterrupted: finished tasks are kept in {parts_folder(output)}; rerun the same "
                "command with --resume to continue",
                err=True,
            )
        else:
            click.echo("\ninterrupted before any task finished; nothing was kept", err=True)
        sys.exit(130)
    total = sum(s["formulas"] for s in stats["splits"].values())
    parts = ", ".join(f"{k} {v['formulas']}" for k, v in stats["splits"].items())
    click.echo(f"wrote {output}: {total} generated formulas in {stats['wall_s']:.1f} s ({parts})")
    for name, s in stats["splits"].items():
        if s.get("shortfall"):
            click.echo(
                f"warning: split {name} is short: {s['formulas']} formulas after {s['tasks']} "
                "tasks, the most one split may take",
                err=True,
            )
    train = stats["splits"]["train"]["formulas"]
    if train < n_test:
        click.echo(
            f"warning: split test-in has {train} formulas, not {n_test}: it is drawn from the "
            f"{train} training formulas",
            err=True,
        )


def _check_output(output: Path, force: bool) -> None:
    """A corpus is written to a .parquet file, and never over one unless ``--force``."""
    if output.suffix.lower() != ".parquet":
        raise click.ClickException(
            f"output {output} does not end in .parquet; a corpus is a Parquet file"
        )
    if output.exists() and not force:
        raise click.ClickException(f"{output} exists; pass --force to overwrite it")


def _make_output_folder(output: Path) -> None:
    """Create ``output``'s folder before any work, so that one which cannot be made fails at
    once rather than after the formulas are drawn and checked (``make`` checks this through its
    shard folder)."""
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise click.ClickException(
            f"cannot write {output}: {exc.strerror or exc} ({output.parent})"
        ) from None


def _check_make_options(
    ctx: click.Context, output: Path, domain: str, backend: str, resume: bool, force: bool
) -> None:
    """Refuse what ``make`` would silently ignore or destroy, before any work starts."""
    from .generate import parts_folder

    given = lambda name: ctx.get_parameter_source(name) not in (None, ParameterSource.DEFAULT)
    parts = parts_folder(output)
    if output.exists() and not force and resume and not parts.exists():
        raise click.ClickException(
            f"nothing to resume: there is no {parts}, and {output} is already there; "
            "pass --force to regenerate it"
        )
    _check_output(output, force)
    if resume and not parts.exists():
        click.echo(f"note: there is no {parts} to resume from; starting a new run", err=True)
    if domain != "craft" and given("craft_maps"):
        raise click.ClickException("--craft-maps applies to --domain craft only")
    if backend == "dask" and given("jobs"):
        raise click.ClickException(
            "-j/--jobs applies to --backend loky only (a dask cluster runs a task per worker)"
        )


@main.command()
@click.argument("corpus", type=click.Path(path_type=Path))
@click.option(
    "--probe-formulas",
    type=click.IntRange(min=0),
    default=500,
    show_default=True,
    help="Formulas per split whose sampled traces probe the best blind agent.",
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of tables.")
def stats(corpus, probe_formulas, seed, as_json) -> None:
    """Print the paper's statistics table and hardness figures of a corpus."""
    from dataclasses import asdict

    from .corpus import read_corpus
    from .stats import format_table, split_stats

    c = _run(read_corpus, corpus)
    rows = _run(lambda: [split_stats(c, s, probe_formulas, seed) for s in c.splits])
    if as_json:
        click.echo(json.dumps({"corpus": str(corpus), "splits": [asdict(r) for r in rows]}))
        return
    params = c.meta.get("params", {})
    hard = params.get("hardness", {})
    click.echo(
        f"{corpus}: domain {c.domain.name}, horizon {c.horizon}, {len(c)} rows; "
        f"max accept ratio {hard.get('max_accept_ratio', '?')}, reject constant "
        f"{hard.get('reject_constant', '?')}, solvability "
        f"{c.meta.get('stats', {}).get('solvability', 'n/a')}"
    )
    click.echo(format_table(rows, c.domain.propositions) if rows else "no formulas to tabulate")


@main.command()
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("families.parquet"), show_default=True)
@click.option("--domain", "domain_name", type=click.Choice(["symbol", "craft"]), default="symbol",
              show_default=True,
              help="Propositions to write the formulas over; craft keeps only formulas solvable "
              "on one of --craft-maps random maps, as make does.")
@click.option("--n", type=click.IntRange(min=1), default=200, show_default=True,
              help="Formulas per family (fewer where a family has fewer distinct ones).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--horizon", type=click.IntRange(1, 31), default=15, show_default=True)
@click.option("--craft-maps", type=click.IntRange(min=1), default=4, show_default=True,
              help="Craft: random maps on which a formula must be solvable (one suffices).")
@click.option("--family", "names", multiple=True,
              help="Only these families (repeatable; default: all of them).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def families(output, domain_name, n, seed, horizon, craft_maps, names, force) -> None:
    """Write a corpus of hand-written formula families, one split per family (LTL2Action's task
    samplers, Dwyer's patterns), for `ltl-agent eval`."""
    from .corpus import write_formula_list
    from .domains import get_domain
    from .families import FAMILIES, family_formulas, solvable_family_formulas
    from .generate import solvability_check

    _check_output(output, force)
    _make_output_folder(output)
    domain = get_domain(domain_name)
    check = solvability_check(domain_name) if domain_name == "craft" else None
    if domain_name == "craft" and check is None:
        raise click.ClickException(
            "Craft families keep only solvable formulas, which needs the Craft solvability "
            "check of ltl-envs: pip install ltl-envs"
        )
    chosen = list(names) or list(FAMILIES)
    splits, tried = {}, {}
    for name in chosen:
        if check is None:
            splits[name] = _run(family_formulas, name, domain, n, seed)
        else:
            splits[name], tried[name] = _run(
                solvable_family_formulas, name, domain, n, seed, check, horizon, craft_maps
            )
    _run(write_formula_list, output, splits, domain, horizon)
    for name, formulas in splits.items():
        note = f" (solvable: {len(formulas)} of {tried[name]} tried)" if name in tried else ""
        click.echo(f"{name:<18} {len(formulas):>5}  {FAMILIES[name][1]}{note}")
    click.echo(f"wrote {output}")


@main.command()
@click.argument("formula")
@click.option(
    "--corpus",
    type=click.Path(path_type=Path),
    default=None,
    help="Read FORMULA as a row id of this corpus.",
)
@click.option(
    "--domain",
    type=click.Choice(["symbol", "craft"]),
    default=None,
    help="Count over this domain's alphabet [default: the corpus's domain; else symbol or craft "
    "if the formula's propositions all belong to it, else the formula's own propositions].",
)
@click.option(
    "--horizon",
    type=click.IntRange(1, 200),
    default=None,
    help="Trace length of the count [default: the corpus's horizon, else 15].",
)
def show(formula, corpus, domain, horizon) -> None:
    """Print a formula's parse tree, canonical form, DFA and exact accepted count."""
    from .show import describe

    click.echo(_run(describe, formula, corpus, domain, horizon))


if __name__ == "__main__":  # pragma: no cover
    main()
