"""Checkpoints: one safetensors file (tensors) whose metadata holds the JSON (config, counters).

No pickle anywhere: model weights, the optimiser's per-parameter state and the torch RNG state are
tensors; the config, the env spec, counters, curriculum position and optimiser hyper-parameters
are JSON. Writes go to a temporary file first and are moved into place with ``os.replace``, so a
crash mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import safe_open
from safetensors.torch import save_file

from ltl_datagen.files import atomic_write

from .config import A2CConfig
from .errors import CheckpointError
from .models import Agent, EnvSpec, build_agent

FORMAT = "ltl-agent-checkpoint/1"
CHECKPOINT = "checkpoint.safetensors"
#: The file a training holds locked in its run directory (see :func:`hold_run`).
LOCK = ".lock"


@contextlib.contextmanager
def hold_run(out: Path) -> Iterator[None]:
    """Hold ``out`` for one training at a time: a second ``train`` or ``--resume`` of the same
    run (a second shell, a second ``scripts/paper.py``) would interleave two processes'
    checkpoints and logs, so it is refused with the holder's pid instead.

    An advisory ``flock`` on ``out/.lock``: the kernel releases it when the holder exits, even by
    a crash or ``kill -9``, so a leftover file never blocks a later run.
    """
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise CheckpointError(
                f"{out} is being trained by another process (pid {holder}); wait for it or stop "
                "it (Ctrl-C checkpoints) before training this run again"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


@dataclass
class Checkpoint:
    """Everything needed to rebuild an agent, and to resume its training exactly."""

    config: A2CConfig
    spec: EnvSpec
    model: dict[str, torch.Tensor]
    optimizer: dict[str, torch.Tensor]
    counters: dict[str, Any]
    """update, env_steps, wall time, curriculum state, optimiser param_groups, ..."""
    rng: torch.Tensor | None = None

    def agent(self) -> Agent:
        agent = build_agent(self.spec, self.config)
        missing, unexpected = agent.load_state_dict(self.model, strict=False)
        if missing or unexpected:
            raise CheckpointError(
                f"checkpoint does not fit a {self.config.model!r} model: missing {missing[:3]}, "
                f"unexpected {unexpected[:3]}"
            )
        return agent


def checkpoint_path(run: str | Path) -> Path:
    p = Path(run)
    return p / CHECKPOINT if p.is_dir() or p.suffix != ".safetensors" else p


def save_checkpoint(
    run: str | Path,
    agent: Agent,
    optimizer: torch.optim.Optimizer | None,
    counters: dict[str, Any],
) -> Path:
    """Write ``run/checkpoint.safetensors`` atomically; returns its path."""
    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    tensors = {f"model.{k}": v.detach().contiguous() for k, v in agent.state_dict().items()}
    meta_counters = dict(counters)
    if optimizer is not None:
        index = {id(p): i for i, p in enumerate(agent.parameters())}
        for p, st in optimizer.state.items():
            for key, val in st.items():
                if torch.is_tensor(val):
                    tensors[f"optim.{index[id(p)]}.{key}"] = val.detach().contiguous()
        meta_counters["optimizer_groups"] = [
            {k: v for k, v in g.items() if k != "params"} for g in optimizer.param_groups
        ]
    tensors["rng.torch"] = torch.get_rng_state()
    meta = {
        "format": FORMAT,
        "config": json.dumps(agent.config.to_dict()),
        "spec": json.dumps(agent.spec.to_dict()),
        "counters": json.dumps(meta_counters),
    }
    path = atomic_write(run / CHECKPOINT, lambda tmp: save_file(tensors, str(tmp), metadata=meta))
    agent.config.save(run / "config.json")
    return path


def load_checkpoint(run: str | Path) -> Checkpoint:
    """Read a checkpoint; :class:`CheckpointError` with the reason if it is missing or corrupt."""
    path = checkpoint_path(run)
    if not path.exists():
        where = Path(run)
        hint = "" if where.exists() else f" (the directory {where} does not exist)"
        raise CheckpointError(
            f"no checkpoint at {path}{hint}; train one with `ltl-agent train ... --out {run}`"
        )
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open API)
    except Exception as exc:  # safetensors raises several internal types for corrupt files
        raise CheckpointError(f"{path} is not a readable checkpoint ({exc}); it may be truncated "
                              "or corrupt: restore it or retrain") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(
            f"{path} has format {meta.get('format')!r}, expected {FORMAT!r} (not an ltl-agent "
            "checkpoint, or from another version)"
        )
    try:
        config = A2CConfig.from_dict(json.loads(meta["config"]))
        spec = EnvSpec.from_dict(json.loads(meta["spec"]))
        counters = json.loads(meta["counters"])
    except (KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: corrupt metadata ({exc})") from None
    model = {k[6:]: v for k, v in tensors.items() if k.startswith("model.")}
    optim = {k[6:]: v for k, v in tensors.items() if k.startswith("optim.")}
    return Checkpoint(config, spec, model, optim, counters, tensors.get("rng.torch"))


def restore_optimizer(optimizer: torch.optim.Optimizer, agent: Agent, ckpt: Checkpoint) -> None:
    """Put the saved per-parameter state and hyper-parameters back into ``optimizer``."""
    params = list(agent.parameters())
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, val in ckpt.optimizer.items():
        i, name = key.split(".", 1)
        state.setdefault(int(i), {})[name] = val
    for i, st in state.items():
        optimizer.state[params[i]] = {k: v.clone() for k, v in st.items()}
    for group, saved in zip(optimizer.param_groups, ckpt.counters.get("optimizer_groups", [])):
        group.update(saved)
