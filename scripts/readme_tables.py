"""Rewrite README's results tables from the run folders, so README and files cannot disagree.

    python scripts/readme_tables.py [--check] [README.md ...]

Each generated table sits between two HTML comments that carry the command printing it::

    <!-- table: ltl-agent table results/symbol/{ours-s1,ours-s2} --results families.json -->
    | model | ... |
    <!-- /table -->

The command is run (only ``ltl-agent table``, with ``{a,b}`` expanded as a shell would) and its
output replaces what is between the comments. ``--check`` rewrites nothing and exits 1 naming
each table that is out of date, which is what the test suite runs. Every marked command must
also appear verbatim in the README's text (a reader copies it from there), or it is an error.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from itertools import product
from pathlib import Path

from ltl_datagen.files import atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
MARK = re.compile(r"<!-- table: (?P<cmd>.+?) -->\n(?P<body>.*?)<!-- /table -->", re.S)
BRACES = re.compile(r"\{([^{}]*,[^{}]*)\}")


def expand_braces(word: str) -> list[str]:
    """``a/{x,y}/b`` -> ``[a/x/b, a/y/b]``, as bash expands it (no nesting, no ranges)."""
    parts = BRACES.split(word)
    # split() alternates literal text and the inside of a brace pair
    choices = [[p] if i % 2 == 0 else p.split(",") for i, p in enumerate(parts)]
    return ["".join(c) for c in product(*choices)]


def table_output(cmd: str, root: Path = ROOT) -> str:
    """What ``cmd`` (an ``ltl-agent table`` command line) prints, run from ``root``."""
    words = shlex.split(cmd)
    if words[:2] != ["ltl-agent", "table"]:
        raise SystemExit(f"readme_tables: only 'ltl-agent table' commands are run, not {cmd!r}")
    args = [w for word in words[2:] for w in expand_braces(word)]
    done = subprocess.run([sys.executable, "-m", "ltl_agent.cli", "table", *args], cwd=root,
                          capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"readme_tables: {cmd!r} failed:\n{done.stderr.strip()}")
    return done.stdout


def refresh(text: str, root: Path = ROOT) -> tuple[str, list[str]]:
    """(``text`` with every marked table regenerated, the commands whose table changed)."""
    changed: list[str] = []
    unmarked = MARK.sub("", text)
    for m in MARK.finditer(text):
        if m["cmd"] not in unmarked:
            raise SystemExit(f"readme_tables: the marked command {m['cmd']!r} is not shown in "
                             "the README's text")

    def one(m: re.Match) -> str:
        body = table_output(m["cmd"], root)
        if body != m["body"]:
            changed.append(m["cmd"])
        return f"<!-- table: {m['cmd']} -->\n{body}<!-- /table -->"

    return MARK.sub(one, text), changed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", type=Path, default=[ROOT / "README.md"])
    ap.add_argument("--check", action="store_true", help="report stale tables, rewrite nothing")
    args = ap.parse_args()
    stale = []
    for path in args.files:
        text = path.read_text()
        new, changed = refresh(text)
        stale += [f"{path.name}: {c}" for c in changed]
        if changed and not args.check:
            atomic_write_text(path, new)
    for s in stale:
        print(("stale: " if args.check else "rewrote: ") + s)
    if args.check and stale:
        sys.exit(1)


if __name__ == "__main__":
    main()
