"""ltl-envs: batched Gymnasium environments that serve LTLf formulas from ltl-datagen corpora.

Importing the package registers ``ltl_envs/Symbol-v0`` and ``ltl_envs/Craft-v0`` (with a
``vector_entry_point``, so ``gymnasium.make_vec`` returns the native batched env). Without an
import, use the id ``"ltl_envs:ltl_envs/Symbol-v0"``: Gymnasium imports the module first.
"""

from __future__ import annotations

from .errors import (
    ActionError,
    ArgumentError,
    CorpusDomainError,
    CorpusError,
    LtlEnvsError,
    SelectionError,
)
from .symbol import SymbolEnv, SymbolVectorEnv

__version__ = "0.1.0"


def __getattr__(name: str):
    # Craft pulls in the planner and renderer; load it on first use.
    if name in ("CraftEnv", "CraftVectorEnv"):
        from .craft import env as craft_env

        return getattr(craft_env, name)
    raise AttributeError(name)


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    import gymnasium

    for name in ("Symbol", "Craft"):
        env_id = f"ltl_envs/{name}-v0"
        if env_id in gymnasium.registry:
            continue
        module = "ltl_envs.symbol" if name == "Symbol" else "ltl_envs.craft.env"
        gymnasium.register(
            id=env_id,
            entry_point=f"{module}:{name}Env",
            vector_entry_point=f"{module}:{name}VectorEnv",
            disable_env_checker=False,
        )


register_envs()

__all__ = [
    "ActionError", "ArgumentError", "CorpusDomainError", "CorpusError", "CraftEnv",
    "CraftVectorEnv", "LtlEnvsError", "SelectionError", "SymbolEnv", "SymbolVectorEnv",
    "register_envs",
]
