"""README's results tables are what ``ltl-agent table`` prints from the committed run folders
(scripts/readme_tables.py): the tables are current, a stale one is found, bad markers refused."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "readme_tables.py"


@pytest.fixture(scope="module")
def tables():
    spec = importlib.util.spec_from_file_location("readme_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module


def test_braces_expand_as_bash_does(tables):
    assert tables.expand_braces("r/{a,b}/x{1,2}") == ["r/a/x1", "r/a/x2", "r/b/x1", "r/b/x2"]
    assert tables.expand_braces("plain") == ["plain"]


def test_readme_tables_match_the_run_folders(tables):
    text = (ROOT / "README.md").read_text()
    assert tables.MARK.search(text), "README has no generated table"
    _, changed = tables.refresh(text)
    assert changed == [], "stale README tables; run python scripts/readme_tables.py"


def test_a_stale_table_is_rewritten_and_reported(tables):
    run = next(p for p in sorted((ROOT / "results" / "symbol").iterdir())
               if (p / "eval.json").exists())
    cmd = f"ltl-agent table results/symbol/{run.name}"
    text = f"Run `{cmd}`:\n\n<!-- table: {cmd} -->\n| old |\n<!-- /table -->\nafter\n"
    new, changed = tables.refresh(text)
    assert changed == [cmd]
    assert "| old |" not in new and f"| {run.name.split('-')[0]}" in new
    assert new.endswith("<!-- /table -->\nafter\n")
    assert tables.refresh(new)[1] == []


def test_bad_markers_are_refused(tables):
    hidden = "<!-- table: ltl-agent table results/symbol/x -->\n<!-- /table -->\n"
    with pytest.raises(SystemExit, match="not shown"):
        tables.refresh(hidden)
    other = "`rm -rf x`\n<!-- table: rm -rf x -->\n<!-- /table -->\n"
    with pytest.raises(SystemExit, match="only 'ltl-agent table'"):
        tables.refresh(other)
    missing = "`ltl-agent table results/symbol/no-such-run`\n" \
              "<!-- table: ltl-agent table results/symbol/no-such-run -->\n<!-- /table -->\n"
    with pytest.raises(SystemExit, match="failed"):
        tables.refresh(missing)
