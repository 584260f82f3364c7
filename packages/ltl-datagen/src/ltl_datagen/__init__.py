"""ltl-datagen: hard, diverse corpora of random LTLf formulas.

The public API other packages use:

* :mod:`ltl_datagen.formula` -- :class:`Formula`, :func:`parse`, tree arrays, canonical form;
* :mod:`ltl_datagen.automaton` -- :class:`DFA`, :func:`compile_formula`;
* :mod:`ltl_datagen.counting` -- exact counts, uniform sampling of accepted traces;
* :mod:`ltl_datagen.corpus` -- corpus schema, :func:`read_corpus`, :func:`write_corpus`;
* :mod:`ltl_datagen.domains` -- the Symbol and Craft alphabets.
"""

from .automaton import DFA, compile_formula
from .corpus import Corpus, FormulaRecord, read_corpus
from .domains import CRAFT, SYMBOL, Domain, get_domain
from .errors import CorpusError, FormulaSyntaxError, LtlDatagenError
from .formula import Formula, node_vocabulary, parse

__version__ = "0.1.0"

__all__ = [
    "CRAFT",
    "DFA",
    "SYMBOL",
    "Corpus",
    "CorpusError",
    "Domain",
    "Formula",
    "FormulaRecord",
    "FormulaSyntaxError",
    "LtlDatagenError",
    "compile_formula",
    "get_domain",
    "node_vocabulary",
    "parse",
    "read_corpus",
]
