"""scripts/craft_by_plan_length.py: Craft success per split by the planner's shortest plan."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "craft_by_plan_length.py"


def _run(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(path)], capture_output=True,
                          text=True)


def test_buckets_count_successes_over_solvable_episodes(tmp_path):
    rows = ["split,seed,formula_id,success,steps,shortest",
            "test-in,0,1,1,2,2", "test-in,0,2,0,-1,1", "test-in,0,3,1,4,3",
            "test-in,0,4,0,-1,7", "test-in,0,5,0,-1,12", "test-in,0,6,0,-1,-1",
            "test-1-10,0,7,1,6,5"]
    (tmp_path / "ep.csv").write_text("\n".join(rows) + "\n")
    done = _run(tmp_path / "ep.csv")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == ("| split | plan 1-2 steps | plan 3-4 steps | plan 5-6 steps "
                        "| plan 7+ steps |")
    # the unsolvable episode (shortest -1) is in no bucket
    assert lines[2] == "| test-in | 0.50 (1/2) | 1.00 (1/1) |  | 0.00 (0/2) |"
    assert lines[3] == "| test-1-10 |  |  | 1.00 (1/1) |  |"


def test_failures_by_how_they_end(tmp_path):
    rows = ["split,seed,formula_id,success,steps,shortest,violation,length",
            "test-in,0,1,1,2,2,0,15",   # success
            "test-in,0,2,0,-1,1,1,3",   # violation at step 3: early
            "test-in,0,3,0,-1,2,1,4",   # violation at step 4: later
            "test-in,0,4,0,-1,7,0,15",  # time-out
            "test-in,0,5,0,-1,-1,1,1"]  # no plan: in no bucket
    (tmp_path / "ep.csv").write_text("\n".join(rows) + "\n")
    done = _run(tmp_path / "ep.csv")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[2] == "| test-in | 0.33 (1/3) |  |  | 0.00 (0/1) |"
    assert lines[4] == "Failures: violations in steps 1-3 / later violations / time-outs"
    assert lines[-1] == "| test-in | 1 / 1 / 0 |  |  | 0 / 0 / 1 |"


def test_a_foreign_or_missing_file_is_a_one_line_error(tmp_path):
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    done = _run(tmp_path / "bad.csv")
    assert done.returncode != 0 and "not an `ltl-agent eval --per-formula` file" in done.stderr
    assert "Traceback" not in done.stderr
    done = _run(tmp_path / "none.csv")
    assert done.returncode != 0 and "does not exist" in done.stderr
