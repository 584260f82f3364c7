"""Building the ltl_envs vector environment that matches a corpus's domain."""

from __future__ import annotations

from typing import Any

from ltl_datagen.corpus import Corpus

from .errors import DomainMismatchError


def corpus_domain(corpus: Corpus) -> str:
    return corpus.domain if isinstance(corpus.domain, str) else corpus.domain.name


def check_corpus(corpus: Corpus, domain: str | None = None) -> None:
    """Fail early and clearly when a corpus is of another domain than the model.

    Operators need no check here: the environment serves every formula rewritten into the
    operators the networks have (``ltl_envs.formulas.run_form``), and refuses, naming it, one
    that has no such form.
    """
    found = corpus_domain(corpus)
    if domain is not None and found != domain:
        raise DomainMismatchError(
            f"corpus {corpus.path} is of the {found!r} domain but the model was trained on "
            f"{domain!r}; use a {domain} corpus"
        )


def formula_view(model: str) -> str:
    """What the env's formula arrays show a model: the progression agent reads the formula
    progressed through the episode (LTL2Action), every other model the formula as given."""
    return "progressed" if model == "progression" else "static"


def make_env(
    corpus: Corpus, split: str, num_envs: int, *, model: str = "ours", spec: Any = None,
    **kwargs: Any,
):
    """The native batched env (Symbol or Craft, read from the corpus) for ``split``, showing the
    formula as ``model`` reads it (:func:`formula_view`). ``spec``: the EnvSpec of the agent that
    will act, whose observation keys the env then shows (a Craft agent trained without the
    ``lookahead``, ``valuation`` or ``revisits`` observation gets none; one trained with the
    ``clock`` gets it)."""
    import ltl_envs

    if spec is not None:
        kwargs.setdefault("clock", "clock" in spec.obs)
    domain = corpus_domain(corpus)
    if domain == "symbol":
        cls = ltl_envs.SymbolVectorEnv
    elif domain == "craft":
        cls = ltl_envs.CraftVectorEnv
        if spec is not None:
            kwargs.setdefault("lookahead", "lookahead" in spec.obs)
            kwargs.setdefault("valuation", "valuation" in spec.obs)
            kwargs.setdefault("revisits", "revisits" in spec.obs)
    else:
        raise DomainMismatchError(f"corpus {corpus.path}: unknown domain {domain!r}")
    return cls(corpus, split, num_envs, formula_view=formula_view(model), **kwargs)
