"""Off-the-shelf baseline: Stable-Baselines3 PPO (``MultiInputPolicy``) on an ltl_envs corpus.

Why: the results tables compare our structured agent with what a user gets from an RL library
without writing a model: SB3's PPO with its default hyper-parameters and its default Dict-space
policy (an MLP over the flattened observation), trained for the same env-step budget as
``ltl-agent train`` (:class:`ltl_agent.config.A2CConfig`'s ``total_env_steps``) and evaluated by
the same protocol as ``ltl-agent eval``: :func:`ltl_agent.evaluate.evaluate_split`, i.e. the
deterministic policy for one episode on every formula of every test split (sequential
selection), Wilson 95% intervals, the same ``eval.json`` layout.

    python scripts/sb3_baseline.py symbol.parquet --out results/symbol/sb3-ppo --seed 0

The run folder (``--out``, new or empty) receives ``config.json``, SB3's ``progress.csv``,
``model.zip`` and ``eval.json``. Training steps the native batched env through
:class:`NativeVecEnv` (SB3's ``VecEnv`` API over a Gymnasium ``VectorEnv`` with same-step
autoreset), not ``DummyVecEnv`` over single envs: one numpy step for all environments.

**No pickle from users.** ``model.zip`` is SB3's own format, which holds pickled objects; loading
one runs code from whoever made it. The project's rule is no pickle for anything a user hands us,
so this script never loads a model: it evaluates the model it has just trained, in the same
process. ``model.zip`` is kept so that its maker can inspect it with SB3; it is not an input of
any tool in this repository.

Stable-Baselines3 is a test dependency of this workspace (``noxfile.py``), not of the packages.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from ltl_agent.config import A2CConfig
from ltl_agent.envs import make_env
from ltl_agent.evaluate import SplitResult, default_splits, evaluate_split
from ltl_agent.models import EnvSpec
from ltl_datagen.corpus import Corpus, read_corpus
from ltl_datagen.files import atomic_write_text


def _knob(default: Any, help: str) -> Any:
    return field(default=default, metadata={"help": help})


@dataclass
class BaselineConfig:
    """Every knob of the baseline, with its help; PPO's own hyper-parameters are SB3's defaults,
    on purpose (an off-the-shelf baseline is one nobody tuned)."""

    total_env_steps: int = _knob(
        A2CConfig.total_env_steps,
        "Env steps of training (ltl-agent's default budget: the table compares like with like).")
    seed: int = _knob(0, "PPO's seed and the env's base seed (environment i gets seed + i).")
    num_envs: int = _knob(16, "Environments stepped together.")
    n_steps: int = _knob(
        128, "Steps per environment per rollout (16 x 128 = 2048, SB3's default rollout size).")
    device: str = _knob("cpu", "Torch device (SB3 advises CPU for MLP policies).")
    eval_seed: int = _knob(0, "Env seed of the evaluation (ltl-agent eval's default).")
    eval_num_envs: int = _knob(256, "Environments of the evaluation (ltl-agent eval's default).")


class NativeVecEnv(VecEnv):
    """SB3's ``VecEnv`` API over a Gymnasium ``VectorEnv`` with ``SAME_STEP`` autoreset.

    SB3 resets finished environments inside ``step`` and passes the last observation in
    ``info["terminal_observation"]``, which is what same-step autoreset does already; this class
    only reshapes the return values (per-env ``info`` dicts, ``reset`` without ``info``). Episode
    ends carry ``is_success`` (SB3 logs ``rollout/success_rate`` from it) and ``formula_id``.
    ``steps`` counts env steps taken.
    """

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"NativeVecEnv needs a SAME_STEP autoreset vector env, got "
                f"{venv.metadata.get('autoreset_mode')}"
            )
        self.venv = venv
        self.steps = 0
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> dict[str, np.ndarray]:
        seeds = None if self._seeds[0] is None else [int(s) for s in self._seeds]
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict]]:
        obs, reward, term, trunc, info = self.venv.step(self._actions)
        self.steps += self.num_envs
        done = np.asarray(term) | np.asarray(trunc)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):  # SB3's API is a list of dicts: one per finished episode
            infos[i] = {
                "terminal_observation": {k: v[i] for k, v in info["final_obs"].items()},
                "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                "is_success": bool(info["success"][i]),
                "formula_id": int(info["formula_id"][i]),
            }
        return obs, np.asarray(reward, dtype=np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)  # one env object holds every environment

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any):
        return [getattr(self.venv, method_name)(*args, **kwargs)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if getattr(self.venv, "render_mode", None) != "rgb_array":
            return [None] * self.num_envs
        return [self.venv.render_env(i) for i in range(self.num_envs)]


class DeterministicSB3(torch.nn.Module):
    """An SB3 model in the shape :func:`ltl_agent.evaluate.evaluate_split` drives an ``Agent``.

    The evaluation loop calls ``agent(obs, state, start)`` and ``agent.distribution(out).mode()``;
    here the call already returns the deterministic action (``model.predict(...,
    deterministic=True)``: the Bernoulli or categorical mode) and ``mode`` hands it back, so the
    SB3 policy runs through ltl-agent's own loop rather than a copy of it.
    """

    def __init__(self, model: PPO, spec: EnvSpec) -> None:
        super().__init__()
        self.model = model
        self.spec = spec

    def forward(self, obs: dict[str, np.ndarray], state: Any, start: np.ndarray):
        action, _ = self.model.predict(obs, deterministic=True)
        return torch.as_tensor(np.asarray(action)), None, None

    def distribution(self, action: torch.Tensor) -> _Chosen:
        return _Chosen(action)


@dataclass
class _Chosen:
    action: torch.Tensor

    def mode(self) -> torch.Tensor:
        return self.action


def train(corpus: Corpus, config: BaselineConfig, out: Path, verbose: bool = True) -> PPO:
    """PPO on ``corpus``'s train split for ``config.total_env_steps``; logs go to ``out``."""
    venv = make_env(corpus, "train", config.num_envs, seed=config.seed)
    env = VecMonitor(NativeVecEnv(venv))
    model = PPO("MultiInputPolicy", env, n_steps=config.n_steps, seed=config.seed,
                device=config.device, verbose=0)
    model.set_logger(configure(str(out), ["stdout", "csv"] if verbose else ["csv"]))
    model.learn(total_timesteps=config.total_env_steps)
    return model


def evaluate_model(model: PPO, corpus: Corpus, config: BaselineConfig) -> list[SplitResult]:
    """``ltl-agent eval``'s protocol on every test split (train if there is none, as there).

    :func:`ltl_agent.evaluate.evaluate_split` per split rather than ``evaluate``, whose corpus
    check refuses operators the tree model has no sub-network for (``->``); an MLP has no such
    limit.
    """
    spec = EnvSpec.from_env(make_env(corpus, "train", 1))
    agent = DeterministicSB3(model, spec)
    return [
        evaluate_split(agent, corpus, s, config.eval_seed, config.eval_num_envs)  # type: ignore[arg-type]
        for s in default_splits(corpus)
    ]


def run(corpus_path: Path, out: Path, config: BaselineConfig, verbose: bool = True) -> dict:
    """Train, save, evaluate; returns the ``eval.json`` payload (also written to ``out``)."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SystemExit(f"error: --out {out} exists and is not an empty folder; give a new one")
    corpus = read_corpus(corpus_path)  # before creating out: a bad corpus leaves nothing behind
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.json", json.dumps({
        "corpus": str(corpus_path), "algorithm": "stable_baselines3.PPO",
        "policy": "MultiInputPolicy", **dataclasses.asdict(config),
        "versions": {"stable_baselines3": stable_baselines3.__version__,
                     "torch": torch.__version__, "gymnasium": gym.__version__},
    }, indent=2) + "\n")
    model = train(corpus, config, out, verbose)
    model.save(out / "model.zip")  # SB3's format (pickle inside); never read back, see above
    results = evaluate_model(model, corpus, config)
    rollout = config.num_envs * config.n_steps
    payload = {"run": str(out), "corpus": str(corpus_path), "model": "sb3-ppo",
               "update": int(model.num_timesteps // rollout),
               "env_steps": int(model.num_timesteps),
               "results": [r.to_dict() for r in results]}
    atomic_write_text(out / "eval.json", json.dumps(payload, indent=2) + "\n")
    for r in results:
        print(f"{r.split:<12} n={r.formulas:<6} success {r.success:.3f} "
              f"[{r.ci_low:.3f}, {r.ci_high:.3f}] steps {r.mean_steps:.2f}")
    print(f"wrote {out / 'eval.json'}")
    return payload


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", type=Path, help="Corpus (.parquet) with a train split.")
    parser.add_argument("--out", type=Path, required=True, help="Run folder (new or empty).")
    for f in dataclasses.fields(BaselineConfig):
        kind = str if f.type == "str" else (lambda s: int(float(s)))  # "5e6" as ltl-agent takes it
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=f.default,
                            help=f"{f.metadata['help']} Default: {f.default}.")
    parser.add_argument("--quiet", action="store_true", help="No SB3 log tables on stdout.")
    args = parser.parse_args(argv)
    config = BaselineConfig(**{f.name: getattr(args, f.name)
                               for f in dataclasses.fields(BaselineConfig)})
    run(args.corpus, args.out, config, verbose=not args.quiet)


if __name__ == "__main__":
    main(sys.argv[1:])
