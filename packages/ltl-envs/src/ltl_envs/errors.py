"""Exception types for errors a user of the environments can cause.

All derive from :class:`LtlEnvsError` (a ``ValueError``), so callers can catch one type; the
messages name the offending input and what to do instead. A corpus that cannot be opened or has no
such split is a :class:`CorpusError`, which is *also* ltl-datagen's ``CorpusError``: code written
against either package (``except LtlEnvsError``, ``except ltl_datagen.errors.CorpusError`` or
``except LtlDatagenError``) sees it, and the message is ltl-datagen's, unchanged.
"""

from __future__ import annotations

from ltl_datagen.errors import CorpusError as DatagenCorpusError


class LtlEnvsError(ValueError):
    """Base class of user-facing environment errors."""


class ArgumentError(LtlEnvsError):
    """A constructor or ``reset`` argument has the wrong type or is out of range (a negative seed,
    ``max_nodes`` beyond the int16 tree arrays, an empty map pool)."""


class CorpusError(LtlEnvsError, DatagenCorpusError):
    """The corpus file is missing or unreadable, is empty, or lacks the requested split."""


class CorpusDomainError(CorpusError):
    """The corpus belongs to another domain than the environment (a Symbol corpus for Craft)."""


class SelectionError(LtlEnvsError):
    """No formula is left to draw (empty split after a curriculum limit, bad selection option)."""


class ActionError(LtlEnvsError):
    """An action batch has the wrong shape or a value outside the action space."""


class FormulaTransformError(LtlEnvsError):
    """A formula has no form the environment can serve: it folds to ``true``/``false`` (no form in
    ``! & | X F G U``), or, given to closer-until directly, uses an operator that gives its
    operands no polarity."""
