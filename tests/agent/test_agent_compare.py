"""ltl-agent compare: a screen's periodic evaluations beside reference runs' at equal env steps."""

from __future__ import annotations

import csv

import pytest
from click.testing import CliRunner

from ltl_agent.cli import main
from ltl_agent.compare import compare, markdown
from ltl_agent.errors import MetricsError

FIELDS = ["update", "env_steps", "split", "seed", "formulas", "success", "ci_low", "ci_high",
          "mean_steps", "optimality_gap"]


def _run(folder, points):
    """A run folder whose eval.csv holds ``points``: (env_steps, split, success[, seed])."""
    folder.mkdir()
    with (folder / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        for p in points:
            steps, split, success, seed = (*p, 0) if len(p) == 3 else p
            w.writerow({"update": steps // 100, "env_steps": steps, "split": split,
                        "seed": seed, "formulas": 512, "success": success, "ci_low": 0,
                        "ci_high": 1, "mean_steps": 3, "optimality_gap": ""})
    return folder


def test_compare_keeps_shared_steps_and_counts_above_and_below(tmp_path):
    screen = _run(tmp_path / "screen", [(100, "a", 0.5), (100, "b", 0.1), (200, "a", 0.2),
                                        (200, "b", 0.9), (300, "a", 0.9), (300, "b", 0.9),
                                        (400, "a", 0.9), (400, "b", 0.9)])
    r1 = _run(tmp_path / "r1", [(100, "a", 0.3), (100, "b", 0.2), (200, "a", 0.3),
                                (200, "b", 0.3), (300, "a", 0.3), (300, "b", 0.3)])
    # two evaluation seeds at one step: averaged
    r2 = _run(tmp_path / "r2", [(100, "a", 0.4), (100, "b", 0.3), (200, "a", 0.1, 0),
                                (200, "a", 0.5, 1), (200, "b", 0.3), (300, "a", 0.95),
                                (300, "b", 0.3)])
    c = compare(screen, [r1, r2])
    assert c.splits == ["a", "b"] and c.steps == [100, 200, 300]  # 400: no reference there
    assert c.references[200, "a"] == [0.3, pytest.approx(0.3)]
    assert c.tally("a") == (1, 1)  # above both at 100, below both at 200, between at 300
    assert c.tally("b") == (2, 1)
    text = markdown(c)
    assert "| 0.0M | 0.500 (0.300-0.400) | 0.100 (0.200-0.300) |" in text
    assert "| above / below all | 1 / 1 of 3 | 2 / 1 of 3 |" in text
    assert compare(screen, [r1], max_steps=200).steps == [100, 200]
    assert compare(screen, [r1], ["b"]).splits == ["b"]


def test_compare_errors_are_one_line(tmp_path):
    screen = _run(tmp_path / "screen", [(100, "a", 0.5)])
    other = _run(tmp_path / "other", [(150, "a", 0.5)])
    (tmp_path / "empty").mkdir()
    with pytest.raises(MetricsError, match="no evaluation at equal env steps"):
        compare(screen, [other])
    with pytest.raises(MetricsError, match=r"no eval\.csv"):
        compare(tmp_path / "empty", [other])
    for args, message in [
        ([str(screen), "--against", str(other)], "no evaluation at equal env steps"),
        ([str(tmp_path / "empty"), "--against", str(other)], "no eval.csv"),
    ]:
        result = CliRunner().invoke(main, ["compare", *args])
        assert result.exit_code == 1 and message in result.output, result.output
        assert "Traceback" not in result.output
    result = CliRunner().invoke(main, ["compare", str(screen), "--against", str(screen)])
    assert result.exit_code == 0 and "0 / 0 of 1" in result.output
