"""The closer-until transformation (paper section IV-B).

Every **positive** occurrence of a proposition ``p`` (under an even number of negations) becomes
``closer_p U p``: the robot must get closer to ``p`` until it reaches it, which gives it the time
to walk there. Negative occurrences (``!p``: "do not be next to / do not hold p") are left alone,
since rewriting them would change what they forbid. The rewrite does not count towards a formula's
size (the corpus's ``elements`` stay the raw formula's). Under ``!``, ``&``, ``|``, ``F``, ``G``,
``X`` and ``U`` the polarity of an operand is its parent's (``!`` flips it); operators whose
operands have no single polarity (``->``, ``<->``, ``xor``, ...) are refused.
"""

from __future__ import annotations

from ltl_datagen.formula import Formula, ap

from ..errors import FormulaTransformError

_MONOTONE = frozenset({"&", "|", "F", "G", "X", "X[!]", "U", "R", "W", "M"})


def closer_name(p: str) -> str:
    return f"closer_{p}"


def closer_until(formula: Formula) -> Formula:
    """``formula`` with each positive occurrence of ``p`` replaced by ``closer_p U p``."""
    return _rewrite(formula, True, formula)


def _rewrite(f: Formula, positive: bool, whole: Formula) -> Formula:
    if f.is_ap:
        if positive:
            return Formula("U", (ap(closer_name(f.name)), f))  # type: ignore[arg-type]
        return f
    if f.op in ("true", "false"):
        return f
    if f.op == "!":
        return Formula("!", (_rewrite(f.children[0], not positive, whole),))
    if f.op in _MONOTONE:
        return Formula(f.op, tuple(_rewrite(c, positive, whole) for c in f.children))
    raise FormulaTransformError(
        f"closer-until cannot rewrite {str(whole)!r}: operator {f.op!r} gives its operands no "
        "single polarity (Craft formulas use ! & | F G U)"
    )
