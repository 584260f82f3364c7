"""Run metrics: CSV files always (``train.csv``, ``eval.csv``), TensorBoard when installed.

The CSVs are the source of truth (plots, README tables and resume read them). TensorBoard event
files under ``RUN/tb/`` mirror them for people used to CleanRL and SB3 (``pip install
'ltl-agent[tensorboard]'``; without the package nothing is written and nothing is said): one scalar
per numeric column, ``train/<column>`` and ``eval/<split>/<column>``, at global step = env steps.
They are rebuilt from the CSVs each time a run starts or resumes, so after a resume they hold
exactly the CSV's rows: none of the rows a crash left past the checkpoint, and the whole curve
even when the run was started without TensorBoard.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ltl_datagen.files import atomic_write_text

from .errors import MetricsError

TRAIN_FIELDS = [
    "update", "env_steps", "wall_time", "sps", "episodes", "reward", "train_success",
    "max_elements", "lr", "policy_loss", "value_loss", "entropy", "grad_norm",
]
EVAL_FIELDS = [
    "update", "env_steps", "split", "seed", "formulas", "success", "ci_low", "ci_high",
    "mean_steps", "optimality_gap",
]
#: Folder of a run's TensorBoard event files.
TB_DIR = "tb"
#: Columns that are not plotted: the step counters (the x axis) and the evaluation seed.
_NOT_SCALARS = frozenset({"update", "env_steps", "split", "seed"})


class MetricsLog:
    """Append-only CSV logs. On resume, rows past the checkpoint are dropped first (atomically), so
    the resumed run continues the same curve without duplicates."""

    def __init__(self, run: Path, resume_update: int | None = None, log: Any = None,
                 extra_train: tuple[str, ...] = ()) -> None:
        """``extra_train``: columns after :data:`TRAIN_FIELDS` that this run's settings log
        (``violation_loss``), the same on every start and resume of the run."""
        self.run = run
        self.files = {"train": run / "train.csv", "eval": run / "eval.csv"}
        self.fields = {"train": [*TRAIN_FIELDS, *extra_train], "eval": EVAL_FIELDS}
        kept: dict[str, list[dict[str, str]]] = {}
        for name, path in self.files.items():
            rows: list[dict[str, str]] = []
            if resume_update is not None and path.exists():
                rows, dropped = read_metrics(path, lenient=True)
                if dropped and log is not None:
                    log(f"{path}: dropped {dropped} malformed row(s) (left by a crash mid-write)")
                rows = [r for r in rows if int(r["update"]) <= resume_update]
            fields = self.fields[name]
            atomic_write_text(path, _csv_text(fields, rows))
            kept[name] = rows
        self.tb: Any = _tensorboard_writer(run / TB_DIR)
        if self.tb is not None:
            for name, rows in kept.items():
                for row in rows:
                    self._add_scalars(name, row)

    def write(self, name: str, row: dict[str, Any]) -> None:
        # One write call per row, so a crash leaves at most one partial last line (which
        # read_metrics drops on resume).
        line = _csv_text(self.fields[name], [row], header=False)
        with self.files[name].open("a", newline="") as f:
            f.write(line)
        if self.tb is not None:
            self._add_scalars(name, row)

    def _add_scalars(self, name: str, row: dict[str, Any]) -> None:
        """A row's CSV columns (as written, or as read back) as TensorBoard scalars."""
        step = int(row["env_steps"])
        prefix = f"eval/{row['split']}/" if name == "eval" else "train/"
        for k in self.fields[name]:
            if k in _NOT_SCALARS:
                continue
            try:
                value = float(row.get(k))  # type: ignore[arg-type]
            except (TypeError, ValueError):  # None / "": no optimality gap without successes
                continue
            if math.isfinite(value):  # NaN mean steps without successes: no point, as above
                self.tb.add_scalar(prefix + k, value, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _tensorboard_writer(folder: Path) -> Any:
    """A fresh TensorBoard writer in ``folder`` (earlier event files removed: the caller replays
    the CSVs), or None when the optional ``tensorboard`` package is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    for old in folder.glob("events.out.tfevents.*"):
        old.unlink()
    return SummaryWriter(str(folder))


def _csv_text(fields: list[str], rows: list[dict[str, Any]], header: bool = True) -> str:
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fields)
    if header:
        w.writeheader()
    w.writerows({k: r.get(k, "") for k in fields} for r in rows)
    return buf.getvalue()


def read_metrics(path: Path, lenient: bool = False) -> tuple[list[dict[str, str]], int]:
    """The rows of a run's ``train.csv`` or ``eval.csv`` and how many malformed ones were dropped.

    A row is well-formed when it has every column and integer ``update`` and ``env_steps``. The
    last row may be cut short by a crash (or be in flight while a run is training), so it is
    dropped quietly; any other malformed row raises :class:`MetricsError` with its line number,
    unless ``lenient`` (resume: keep what can be kept, and say how much was dropped).
    """
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            fields = reader.fieldnames or []
    except (UnicodeDecodeError, csv.Error) as exc:
        raise MetricsError(f"{path} is not a CSV metrics file ({exc})") from None
    except OSError as exc:
        raise MetricsError(f"cannot read {path}: {exc.strerror or exc}") from None
    missing = [k for k in ("update", "env_steps") if k not in fields]
    if missing:
        raise MetricsError(f"{path} is not an ltl-agent metrics file (no column {missing[0]!r})")
    good: list[dict[str, str]] = []
    dropped = 0
    for i, row in enumerate(rows):
        if _well_formed(row, fields):
            good.append(row)
            continue
        dropped += 1
        if not lenient and i != len(rows) - 1:
            raise MetricsError(f"{path}, line {i + 2}: malformed row {_shown(row)}; fix or "
                               "delete that line")
    return good, dropped


def periodic_success(run: Path) -> list[tuple[str, int, float]]:
    """(split, env steps, success) of each periodic evaluation in ``run``'s ``eval.csv``, in
    file order: what learning curves and screens (``ltl-agent plot`` / ``compare``) read."""
    path = Path(run) / "eval.csv"
    if not path.is_file():
        raise MetricsError(f"{run}: no eval.csv (is it a training run directory, trained with "
                           "periodic evaluations?)")
    out = []
    for line, row in enumerate(read_metrics(path)[0], start=2):
        try:
            out.append((row["split"], int(row["env_steps"]), float(row["success"])))
        except (KeyError, ValueError):
            raise MetricsError(f"{path}, row {line}: no split or numeric success") from None
    return out


def _well_formed(row: dict[str, Any], fields: list[str]) -> bool:
    if None in row or any(row.get(k) is None for k in fields):  # too many / too few columns
        return False
    try:
        int(row["update"])
        int(row["env_steps"])
    except ValueError:
        return False
    return True


def _shown(row: dict[str, Any]) -> str:
    text = ",".join(str(v) for k, v in row.items() if k is not None and v is not None)
    return repr(text[:60])
