"""Building the ltl_envs vector environment that matches a corpus's domain."""

from __future__ import annotations

from typing import Any

from ltl_datagen.corpus import Corpus

from .errors import DomainMismatchError, UnsupportedOperatorError


def corpus_domain(corpus: Corpus) -> str:
    return corpus.domain if isinstance(corpus.domain, str) else corpus.domain.name


def check_corpus(
    corpus: Corpus, domain: str | None = None, splits: list[str] | None = None
) -> None:
    """Fail early and clearly: wrong domain for a model, or an operator without a sub-network."""
    from .tree import OPERATOR_ARITY

    found = corpus_domain(corpus)
    if domain is not None and found != domain:
        raise DomainMismatchError(
            f"corpus {corpus.path} is of the {found!r} domain but the model was trained on "
            f"{domain!r}; use a {domain} corpus"
        )
    props = set(corpus.domain.propositions) if not isinstance(corpus.domain, str) else set()
    wanted = set(splits) if splits else None
    for split, ops, text in zip(corpus.column("split"), corpus.column("tree_ops"),
                                corpus.column("formula")):
        if wanted is not None and split not in wanted:
            continue
        bad = [o for o in ops if o not in OPERATOR_ARITY and o not in props]
        if bad:
            raise UnsupportedOperatorError(
                f"corpus {corpus.path}, split {split!r}: formula {text!r} uses {bad[0]!r}, for "
                "which the model has no sub-network (supported: ! & | X F G U and the domain's "
                "propositions)"
            )


def make_env(corpus: Corpus, split: str, num_envs: int, **kwargs: Any):
    """The native batched env (Symbol or Craft, read from the corpus) for ``split``."""
    import ltl_envs

    domain = corpus_domain(corpus)
    if domain == "symbol":
        cls = ltl_envs.SymbolVectorEnv
    elif domain == "craft":
        cls = ltl_envs.CraftVectorEnv
    else:
        raise DomainMismatchError(f"corpus {corpus.path}: unknown domain {domain!r}")
    return cls(corpus, split, num_envs, **kwargs)
