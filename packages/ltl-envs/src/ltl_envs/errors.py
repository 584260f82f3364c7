"""Exception types for errors a user of the environments can cause.

All derive from :class:`LtlEnvsError` (a ``ValueError``), so callers can catch one type; the
messages name the offending input and what to do instead.
"""

from __future__ import annotations


class LtlEnvsError(ValueError):
    """Base class of user-facing environment errors."""


class CorpusDomainError(LtlEnvsError):
    """The corpus belongs to another domain than the environment (a Symbol corpus for Craft)."""


class SelectionError(LtlEnvsError):
    """No formula is left to draw (empty split after a curriculum limit, bad selection option)."""


class ActionError(LtlEnvsError):
    """An action batch has the wrong shape or a value outside the action space."""


class FormulaTransformError(LtlEnvsError):
    """A formula uses an operator that gives its operands no polarity (closer-until)."""
