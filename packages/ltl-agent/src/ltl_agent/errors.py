"""Exception types for errors a user can cause.

Every error the CLI reports as a one-line message derives from :class:`LtlAgentError`; anything
else escaping is a bug in this package.
"""

from __future__ import annotations


class LtlAgentError(Exception):
    """Base class of user-facing errors of the agent package."""


class CheckpointError(LtlAgentError):
    """A run directory or checkpoint is missing, incomplete, corrupt, or of another version."""


class DomainMismatchError(LtlAgentError):
    """A corpus or environment does not match the domain/vocabulary a model was built for."""


class UnsupportedOperatorError(LtlAgentError, ValueError):
    """A formula uses an operator or proposition for which the model has no sub-network."""


class ConfigError(LtlAgentError, ValueError):
    """A configuration value is invalid (unknown model name, bad size, ...)."""


class MetricsError(LtlAgentError):
    """A run's ``train.csv`` or ``eval.csv`` is unreadable or malformed."""
