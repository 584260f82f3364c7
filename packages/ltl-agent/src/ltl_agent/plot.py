"""Learning curves: deterministic-policy success per test split against env steps, several runs."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from ltl_datagen.files import atomic_write

from .errors import CheckpointError
from .metrics import read_csv


def plot_runs(
    runs: list[Path], out: Path, splits: list[str] | None = None, title: str = ""
) -> Path:
    """One panel per split, one line per run (label: the run directory's name)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict[str, dict[str, tuple[list[float], list[float]]]] = defaultdict(dict)
    for run in runs:
        path = Path(run) / "eval.csv"
        if not path.exists():
            raise CheckpointError(f"{run}: no eval.csv (is it a training run directory?)")
        per: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
        for row in read_csv(path):
            if splits and row["split"] not in splits:
                continue
            xs, ys = per[row["split"]]
            xs.append(float(row["env_steps"]))
            ys.append(float(row["success"]))
        for split, xy in per.items():
            curves[split][Path(run).name] = xy
    if not curves:
        raise CheckpointError("no evaluation rows to plot in " + ", ".join(map(str, runs)))
    names = sorted(curves, key=lambda s: (s != "test-in", s))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), squeeze=False,
                             sharey=True)
    for ax, split in zip(axes[0], names):
        for label, (xs, ys) in sorted(curves[split].items()):
            ax.plot(xs, ys, label=label, lw=1.6)
        ax.set_title(split)
        ax.set_xlabel("env steps")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success (deterministic policy)")
    axes[0][-1].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=120))
    plt.close(fig)
    return out
