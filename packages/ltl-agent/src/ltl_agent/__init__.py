"""ltl-agent: compositional A2C agents for zero-shot execution of LTLf formulas.

* :mod:`ltl_agent.tree` -- the batched tree of per-operator GRUs and its per-node reference;
* :mod:`ltl_agent.models` -- the four agents (ours, no-structure, no-language, no-time);
* :mod:`ltl_agent.train` -- the A2C loop; :mod:`ltl_agent.evaluate` -- success with 95% CIs;
* :mod:`ltl_agent.checkpoint` -- safetensors checkpoints that resume exactly.
"""

from .config import MODELS, A2CConfig
from .errors import (
    CheckpointError,
    ConfigError,
    DomainMismatchError,
    LtlAgentError,
    UnsupportedOperatorError,
)

__version__ = "0.1.0"

__all__ = [
    "MODELS", "A2CConfig", "CheckpointError", "ConfigError", "DomainMismatchError",
    "LtlAgentError", "UnsupportedOperatorError",
]
