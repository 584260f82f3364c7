"""Exception types for errors a user can cause.

Every error the CLI reports as a one-line message derives from :class:`LtlDatagenError`; anything
else escaping is a bug in this package.
"""

from __future__ import annotations


class LtlDatagenError(Exception):
    """Base class of user-facing errors (bad formula, bad corpus, bad option)."""


class FormulaSyntaxError(LtlDatagenError, ValueError):
    """A formula string is malformed; the message names the column and what was expected."""

    def __init__(self, text: str, column: int | None, reason: str) -> None:
        self.text = text
        self.column = column
        self.reason = reason
        where = f" at column {column}" if column is not None else ""
        super().__init__(f"malformed formula {text!r}{where}: {reason}")


class UnsupportedFormulaError(LtlDatagenError, ValueError):
    """A formula parses but uses something outside LTLf over propositions (e.g. PSL/SERE)."""


class UnknownPropositionError(LtlDatagenError, ValueError):
    """A formula mentions a proposition the domain does not have."""


class CorpusError(LtlDatagenError):
    """A corpus file is missing, corrupt, foreign, or of an unsupported schema version."""


class GenerationError(LtlDatagenError):
    """The generation options cannot produce the corpus asked for.

    Raised before any work for settings that are provably impossible (e.g. a horizon of 1 with the
    constant-sequence filter), and during generation when a split finds no formula at all after
    far more candidates than a working setting ever needs, so that a hopeless run stops in seconds
    instead of running for an hour and writing an empty corpus.
    """


class AutomatonTooLarge(LtlDatagenError):
    """Compiling a formula (or searching its product with a world) would pass a memory cap.

    Raised *before* the structure is allocated, from the sizes already known, so that one bad
    candidate costs a rejection instead of gigabytes. The generator counts it under its own
    reason (``rejected: automaton over memory cap``), never as "unsolvable" or "too easy". Raised
    by the compilation to a DFA (``ltl_datagen.automaton.MAX_NBA_STATES``, ``MAX_DFA_SUBSETS``,
    ``MAX_MASK_BYTES``) and by the Craft solvability search
    (``ltl_envs.craft.planner.MAX_SEARCH_STATES``).
    """

    def __init__(self, formula: str, what: str, size: int, cap: int) -> None:
        self.formula = formula
        self.what = what
        self.size = size
        self.cap = cap
        super().__init__(
            f"automaton of {formula!r} is over the memory cap: {what} would be {size:,} "
            f"(cap {cap:,}); the formula is rejected"
        )


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (library messages can run to many lines), for
    the one-line errors this package reports; the type's name when there is no message."""
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
