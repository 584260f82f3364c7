"""The two task domains: which propositions and operators their formulas use.

A domain fixes the alphabet of valuations (bit ``i`` of a valuation is proposition ``i``) so that
counts, corpora and environments agree on one encoding.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import LtlDatagenError

#: Operators the generator draws, by arity (paper section IV-A; DESIGN.md section 1).
UNARY_OPS: tuple[str, ...] = ("!", "X", "F", "G")
BINARY_OPS: tuple[str, ...] = ("&", "|", "U")


@dataclass(frozen=True)
class Domain:
    """A named alphabet plus the operators random formulas may use."""

    name: str
    propositions: tuple[str, ...]
    unary_ops: tuple[str, ...]
    binary_ops: tuple[str, ...]

    @property
    def k(self) -> int:
        """Number of propositions; a step has ``2**k`` valuations."""
        return len(self.propositions)

    def index(self, proposition: str) -> int:
        """Bit position of ``proposition`` in a valuation of this domain."""
        try:
            return self.propositions.index(proposition)
        except ValueError:
            raise LtlDatagenError(
                f"proposition {proposition!r} is not in domain {self.name!r} "
                f"(its propositions are {', '.join(self.propositions)})"
            ) from None


SYMBOL = Domain("symbol", ("a", "b", "c", "d", "e"), UNARY_OPS, BINARY_OPS)

#: Craft (DESIGN.md section 5): adjacency to each unmovable object and the bin, and holding each
#: resource. Formulas have no ``X`` (as in the authors' code): one grid step per time step.
CRAFT = Domain(
    "craft",
    ("tree", "toolshed", "workbench", "factory", "bin", "gold", "grass", "silver", "gem"),
    ("!", "F", "G"),
    BINARY_OPS,
)

DOMAINS: dict[str, Domain] = {d.name: d for d in (SYMBOL, CRAFT)}


def get_domain(name: str) -> Domain:
    """Look a domain up by name, with an error that lists the known ones."""
    try:
        return DOMAINS[name]
    except KeyError:
        raise LtlDatagenError(
            f"unknown domain {name!r}; choose one of: {', '.join(DOMAINS)}"
        ) from None
