"""Which surviving mutants of ``ltl_datagen.automaton`` still compile every formula to the same DFA.

Mutation testing (``scripts/mutation.py datagen.automaton``) leaves mutants that no fast test
kills. Many of them only touch what the compilation does on the way (a hash that is verified
exactly, a chunk size, a cache, a dtype that is converted back) and give the same DFA for every
formula. This script measures that for each named mutant: in a fresh process with the mutant
active (mutmut's trampoline reads ``MUTANT_UNDER_TEST``), it compiles random Symbol and Craft
formulas through both the Python and the numpy construction (``PYTHON_LIMIT`` 4096 and 0) and
hashes every minimal DFA; ``SAME`` means the hash equals the original code's.

``SAME`` on thousands of formulas is evidence for listing a mutant as equivalent in
``tests/mutation-equivalent.toml``, not proof: say in its reason what the mutant changes and
that this workload did not tell it apart. ``DIFF`` (or a crash) means a test is missing.

    python scripts/automaton_mutants.py [--formulas 1000] MUTANT...   # names as mutmut prints them
    python scripts/automaton_mutants.py --surviving                    # every survivor of the
                                                                       # last run in build/
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from mutation import TARGETS, WORK, meta_file, results  # scripts/mutation.py, beside this file

TARGET = TARGETS["datagen.automaton"]
WORKSPACE = WORK / "datagen.automaton"

#: The workload, run in a child process whose ``sys.path`` starts with the mutated sources.
CHILD = r"""
import hashlib, sys
import numpy as np
import spot
sys.path.insert(0, sys.argv[1])
from ltl_datagen import automaton
from ltl_datagen.domains import CRAFT, SYMBOL
from ltl_datagen.trees import sample_trees

n = int(sys.argv[2])
digest, errors = hashlib.sha256(), 0
for domain, (lo, hi), seed, k in ((SYMBOL, (2, 16), 1, n), (CRAFT, (6, 18), 2, n // 4),
                                  (SYMBOL, (12, 20), 3, n // 4)):
    rng = np.random.default_rng(seed)
    batch = sample_trees(rng.integers(lo, hi + 1, k), domain, rng)
    for i in range(k):
        f = batch.to_formula(i, domain).canonicalize()
        props = tuple(sorted(f.propositions()))
        for limit in (4096, 0):
            automaton.PYTHON_LIMIT = limit
            try:
                table, accepting = automaton._spot_to_dfa(spot.formula(str(f)), props)
                dfa = automaton.DFA(props, table, accepting)
            except Exception as exc:
                errors += 1
                digest.update(type(exc).__name__.encode())
                continue
            digest.update(np.ascontiguousarray(dfa.table, np.int64).tobytes() + b"|"
                          + dfa.accepting.astype(np.uint8).tobytes() + b"#")
print(digest.hexdigest(), errors)
"""


def fingerprint(mutant: str | None, formulas: int) -> str:
    """The workload's digest with ``mutant`` active (None: the original code)."""
    env = dict(os.environ, LTL_DFA_CACHE="off", MUTANT_UNDER_TEST=mutant or "none")
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(WORKSPACE / "mutants" / "src"), str(formulas)],
        capture_output=True, text=True, env=env, timeout=1800,
    )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [""])[-1]
        return f"crash (exit {proc.returncode}) {last}"
    return proc.stdout.strip()


def surviving() -> list[str]:
    meta = meta_file(WORKSPACE, TARGET)
    if not meta.exists():
        raise SystemExit(f"{meta} not found: run scripts/mutation.py datagen.automaton first")
    return sorted(k for k, v in results(WORKSPACE, TARGET).items() if v == 0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mutants", nargs="*")
    p.add_argument("--surviving", action="store_true", help="every survivor of the last run")
    p.add_argument("--formulas", type=int, default=1000,
                   help="Symbol formulas of 2-16 elements (plus a quarter as many Craft ones of "
                        "6-18 and Symbol ones of 12-20), each through both constructions")
    args = p.parse_args(argv)
    names = args.mutants + (surviving() if args.surviving else [])
    if not names:
        p.error("name mutants, or --surviving")
    if not (WORKSPACE / "mutants").exists():
        raise SystemExit(f"{WORKSPACE} has no mutants: run scripts/mutation.py datagen.automaton")
    base = fingerprint(None, args.formulas)
    if base.startswith("crash"):
        raise SystemExit(f"the original code's workload failed: {base}")
    print(f"original {base}", flush=True)
    for name in names:
        out = fingerprint(name, args.formulas)
        print(f"{'SAME' if out == base else 'DIFF'} {name}" + ("" if out == base else f"  {out}"),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
