"""Run metrics: CSV files always (``train.csv``, ``eval.csv``), TensorBoard when installed."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

TRAIN_FIELDS = [
    "update", "env_steps", "wall_time", "sps", "episodes", "reward", "train_success",
    "max_elements", "lr", "policy_loss", "value_loss", "entropy", "grad_norm",
]
EVAL_FIELDS = [
    "update", "env_steps", "split", "seed", "formulas", "success", "ci_low", "ci_high",
    "mean_steps", "optimality_gap",
]


class MetricsLog:
    """Append-only CSV logs. On resume, rows past the checkpoint are dropped first, so the resumed
    run continues the same curve without duplicates."""

    def __init__(self, run: Path, resume_update: int | None = None) -> None:
        self.run = run
        self.files = {"train": run / "train.csv", "eval": run / "eval.csv"}
        self.fields = {"train": TRAIN_FIELDS, "eval": EVAL_FIELDS}
        for name, path in self.files.items():
            if resume_update is None or not path.exists():
                with path.open("w", newline="") as f:
                    csv.DictWriter(f, self.fields[name]).writeheader()
            else:
                with path.open(newline="") as f:
                    rows = [r for r in csv.DictReader(f) if int(r["update"]) <= resume_update]
                with path.open("w", newline="") as f:
                    w = csv.DictWriter(f, self.fields[name])
                    w.writeheader()
                    w.writerows(rows)
        self.tb: Any = None
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(run / "tb"))
        except Exception:  # tensorboard is optional
            self.tb = None

    def write(self, name: str, row: dict[str, Any]) -> None:
        with self.files[name].open("a", newline="") as f:
            fields = self.fields[name]
            csv.DictWriter(f, fields).writerow({k: row.get(k, "") for k in fields})
        if self.tb is not None:
            step = int(row["env_steps"])
            prefix = f"eval/{row['split']}/" if name == "eval" else "train/"
            for k, v in row.items():
                if isinstance(v, (int, float)) and k not in ("update", "env_steps", "seed"):
                    self.tb.add_scalar(prefix + k, v, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
