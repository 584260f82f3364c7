"""The automaton memory caps hold on a real formula that used to take gigabytes.

Its closer-until form (Craft) made the old compiler build a (states x 2^18 valuations) table of
Python integers: a worker reached 12.4 GB during `make --domain craft`. Now the subset
construction stops at ``MAX_DFA_SUBSETS`` with :class:`AutomatonTooLarge`, in bounded memory.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = "((F (gold & grass) | (tree U workbench)) & factory) U (!toolshed & (G gem U toolshed))"

SCRIPT = f"""
import resource
from ltl_datagen import CRAFT, parse
from ltl_datagen.automaton import compile_formula
from ltl_datagen.errors import AutomatonTooLarge
from ltl_envs.craft.closer import closer_until
f = closer_until(parse({HEAVY!r}, CRAFT))
try:
    compile_formula(f)
    print("built")
except AutomatonTooLarge as e:
    print("capped:", e)
print("peak_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


@pytest.mark.slow
def test_a_formula_that_needed_gigabytes_is_rejected_at_the_cap_in_bounded_memory():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=600, check=True).stdout
    assert "capped: automaton of" in out and "subset-construction states" in out
    peak_mb = int(out.split("peak_kb")[1]) / 1024
    assert peak_mb < 1500, f"peak memory {peak_mb:.0f} MB"
