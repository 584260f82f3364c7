"""Learning curves: deterministic-policy success per test split against env steps, several runs."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from ltl_datagen.files import atomic_write

from .errors import CheckpointError
from .files import check_writable
from .metrics import periodic_success


def plot_runs(
    runs: list[Path], out: Path, splits: list[str] | None = None, title: str = "",
    by_model: bool = False,
) -> Path:
    """One panel per split, one line per run (label: the shortest path suffix that tells the runs
    apart, so ``a/run`` and ``b/run`` stay two lines).

    ``by_model``: one line per (model, corpus) of the runs' config.json instead, the mean over
    its runs (training seeds) with their min-max as a band, at the evaluation points all of them
    reached.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fmt = _output_format(out)
    labels = run_labels([Path(r) for r in runs])
    curves: dict[str, dict[str, tuple[list[float], list[float]]]] = defaultdict(dict)
    seen: set[str] = set()
    for run, label in zip(runs, labels):
        per: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
        for split, steps, success in periodic_success(Path(run)):
            seen.add(split)
            if splits and split not in splits:
                continue
            xs, ys = per[split]
            xs.append(float(steps))
            ys.append(success)
        for split, xy in per.items():
            curves[split][label] = xy
    if not curves:
        wanted = f" for split(s) {', '.join(splits)}" if splits else ""
        have = f" (they have: {', '.join(sorted(seen))})" if seen else ""
        raise CheckpointError(
            f"no evaluation rows{wanted} to plot in {', '.join(map(str, runs))}{have}"
        )
    names = sorted(curves, key=lambda s: (s != "test-in", s))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), squeeze=False,
                             sharey=True, layout="constrained")
    groups = _model_groups(runs, labels) if by_model else {label: [label] for label in labels}
    for ax, split in zip(axes[0], names):
        for name, members in groups.items():
            have = [curves[split][m] for m in members if m in curves[split]]
            xs, mean, lo, hi = seed_band(have)
            if not xs:
                continue
            line = ax.plot(xs, mean, label=name, lw=1.6)[0]
            if len(have) > 1:
                ax.fill_between(xs, lo, hi, alpha=0.2, color=line.get_color(), lw=0)
        ax.set_title(split)
        ax.set_xlabel("env steps")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success (deterministic policy)")
    # one legend below the panels: inside one it hides curves once there are many lines
    handles: dict[str, object] = {}
    for ax in axes[0]:
        for handle, name in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(name, handle)
    fig.legend(list(handles.values()), list(handles), fontsize=8, loc="outside lower center",
               ncol=min(len(handles), 3), frameon=False)
    if title:
        fig.suptitle(title)
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=120, format=fmt))
    plt.close(fig)
    return out


def seed_band(
    curves: list[tuple[list[float], list[float]]],
) -> tuple[list[float], np.ndarray, np.ndarray, np.ndarray]:
    """Mean, min and max over several runs' (xs, ys) curves at the xs all of them have."""
    if not curves:
        return [], np.empty(0), np.empty(0), np.empty(0)
    common = sorted(set.intersection(*(set(xs) for xs, _ in curves)))
    if not common:
        return [], np.empty(0), np.empty(0), np.empty(0)
    ys = np.array([[dict(zip(xs, vals))[x] for x in common] for xs, vals in curves])
    return common, ys.mean(axis=0), ys.min(axis=0), ys.max(axis=0)


def _model_groups(runs: list[Path], labels: list[str]) -> dict[str, list[str]]:
    """Run labels grouped by (model, corpus) from each run's config.json, legend names with the
    number of seeds."""
    from .table import model_and_corpus, read_config

    keys = []
    for run in runs:
        try:
            keys.append(model_and_corpus(read_config(run)))
        except (KeyError, TypeError) as e:
            raise CheckpointError(f"{Path(run) / 'config.json'}: no model ({e})") from None
    corpora = {c for _, c in keys}
    groups: dict[str, list[str]] = {}
    members: dict[tuple[str, str], list[str]] = defaultdict(list)
    for key, label in zip(keys, labels):
        members[key].append(label)
    for (model, corpus), labs in members.items():
        name = model if len(corpora) == 1 else f"{model}, {corpus}"
        groups[f"{name} ({len(labs)} seed{'s' if len(labs) > 1 else ''})"] = labs
    return groups


def run_labels(runs: list[Path]) -> list[str]:
    """The shortest trailing path of each run that no other run shares; a run given twice is an
    error (its two lines would be one)."""
    resolved = [r.resolve() for r in runs]
    for i, r in enumerate(resolved):
        if r in resolved[:i]:
            raise CheckpointError(f"{runs[i]} is given twice")
    parts = [r.parts for r in resolved]
    depth = 1
    while depth < max(len(p) for p in parts):
        tails = [p[-depth:] for p in parts]
        if len(set(tails)) == len(tails):
            break
        depth += 1
    return ["/".join(p[-depth:]) for p in parts]


def _output_format(out: Path) -> str:
    """The image format ``out``'s suffix names; refuse, before any work, one matplotlib cannot
    write or a path that cannot be created."""
    from matplotlib.backend_bases import FigureCanvasBase

    supported = FigureCanvasBase.get_supported_filetypes()
    fmt = out.suffix[1:].lower()
    if fmt not in supported:
        raise CheckpointError(
            f"--out {out}: give a file name ending in one of "
            f"{', '.join('.' + k for k in sorted(supported))} (the suffix picks the format)"
        )
    check_writable(out)
    return fmt
