"""Building the ltl_envs vector environment that matches a corpus's domain."""

from __future__ import annotations

from typing import Any

from ltl_datagen.corpus import Corpus

from .errors import DomainMismatchError


def make_env(corpus: Corpus, split: str, num_envs: int, **kwargs: Any):
    """The native batched env (Symbol or Craft, read from the corpus) for ``split``."""
    import ltl_envs

    if split not in corpus.splits:
        raise DomainMismatchError(
            f"corpus {corpus.path} has no split {split!r} (it has: {', '.join(corpus.splits)})"
        )
    domain = corpus.domain if isinstance(corpus.domain, str) else corpus.domain.name
    if domain == "symbol":
        cls = ltl_envs.SymbolVectorEnv
    elif domain == "craft":
        cls = ltl_envs.CraftVectorEnv
    else:
        raise DomainMismatchError(f"corpus {corpus.path}: unknown domain {domain!r}")
    return cls(corpus, split, num_envs, **kwargs)
