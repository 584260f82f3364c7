"""A2C training, CleanRL-style: one loop that reads top to bottom (DESIGN.md section 6).

Each update runs ``num_envs`` environments for ``rollout_steps`` (= 15 = the horizon) steps with
the stochastic policy and back-propagates through the whole rollout: hidden states are never
detached inside an episode. Every update starts from ``env.reset(seed=...)``, like the authors'
code, so every episode lies inside one rollout and gets full BPTT; an episode that a violation
ends early is followed by a fresh one that the rollout's end truncates and bootstraps. The reset
seed is derived from (config seed, update number), which also makes ``--resume`` exact without
storing env internals.

Loss per update (standard A2C with GAE, as the authors' ``a2c.py``)::

    loss = -(A.detach() * log pi).mean() + value_coef * (R - V)^2.mean() - entropy_coef * H.mean()
"""

from __future__ import annotations

import dataclasses
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ltl_datagen.corpus import read_corpus, with_extra_training

from .checkpoint import LOCK, hold_run, load_checkpoint, restore_optimizer, save_checkpoint
from .config import A2CConfig
from .curriculum import Curriculum
from .envs import check_corpus, corpus_domain, make_env
from .errors import CheckpointError, ConfigError
from .evaluate import _to_env, evaluate
from .metrics import MetricsLog
from .models import Agent, EnvSpec, build_agent

RESET_SEED_STRIDE = 1_000_003  # reset seed of update u: seed * stride + u * num_envs


def gae(
    rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, next_value: torch.Tensor,
    gamma: float, lam: float,
) -> torch.Tensor:
    """Generalised advantage estimates (T, N); ``dones[t]`` ends the episode after step t."""
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    steps = rewards.shape[0]
    for t in reversed(range(steps)):
        nv = next_value if t == steps - 1 else values[t + 1]
        nonterminal = 1.0 - dones[t]
        delta = rewards[t] + gamma * nv * nonterminal - values[t]
        last = delta + gamma * lam * nonterminal * last
        adv[t] = last
    return adv


def rollout_and_loss(
    agent: Agent, env: Any, config: A2CConfig, reset_seed: int
) -> tuple[torch.Tensor, dict[str, float]]:
    """Run one rollout with the stochastic policy; return the A2C loss and its statistics."""
    obs, _ = env.reset(seed=reset_seed)
    n = env.num_envs
    state = None
    start = np.ones(n, dtype=bool)
    values, logps, ents, rewards, dones = [], [], [], [], []
    aux = config.violation_aux > 0
    fatal: list[torch.Tensor] = []  # violation_aux: predicted log-odds, then the env's labels
    labels: list[torch.Tensor] = []
    ep_return = np.zeros(n)
    returns, successes = [], []
    for _ in range(config.rollout_steps):
        logits, value, state = agent(obs, state, start)
        if aux:
            fatal.append(agent.violation_logits)
            labels.append(torch.as_tensor(env.action_violations(), dtype=torch.float32))
        dist = agent.distribution(logits)
        action = dist.sample()
        logps.append(dist.log_prob(action))
        ents.append(dist.entropy())
        values.append(value)
        obs, reward, term, trunc, info = env.step(_to_env(action, agent.spec))
        done = np.asarray(term) | np.asarray(trunc)
        rewards.append(torch.as_tensor(reward, dtype=torch.float32))
        dones.append(torch.as_tensor(done, dtype=torch.float32))
        ep_return += reward
        if done.any():
            returns.extend(ep_return[done].tolist())
            successes.extend(np.asarray(info["success"])[done].tolist())
            ep_return[done] = 0.0
        start = done
    with torch.no_grad():
        _, next_value, _ = agent(obs, state, start)
    values_t = torch.stack(values)
    rewards_t, dones_t = torch.stack(rewards), torch.stack(dones)
    adv = gae(rewards_t, values_t.detach(), dones_t, next_value, config.gamma, config.gae_lambda)
    target = adv + values_t.detach()
    policy_loss = -(adv * torch.stack(logps)).mean()
    value_loss = (target - values_t).pow(2).mean()
    entropy = torch.stack(ents).mean()
    loss = policy_loss + config.value_coef * value_loss - config.entropy_coef * entropy
    stats = {
        "policy_loss": policy_loss.item(), "value_loss": value_loss.item(),
        "entropy": entropy.item(), "episodes": len(returns),
        "successes": int(sum(successes)), "return_sum": float(sum(returns)),
    }
    if aux:
        violation_loss = F.binary_cross_entropy_with_logits(torch.stack(fatal), torch.stack(labels))
        loss = loss + config.violation_aux * violation_loss
        stats["violation_loss"] = violation_loss.item()
    return loss, stats


def lr_at(config: A2CConfig, update: int) -> float:
    """The learning-rate schedule: one drop by ``lr_decay`` at ``lr_decay_at`` of training."""
    return config.lr * (config.lr_decay if update >= config.lr_decay_at * config.updates else 1.0)


def train(
    corpus_path: str | Path,
    out: str | Path,
    config: A2CConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    log: Any = print,
    stop_after: int | None = None,
    total_env_steps: int | None = None,
) -> Path:
    """Train (or with ``resume`` continue) the run in ``out``; returns its directory.

    ``stop_after`` ends this call after that many updates with a checkpoint, as a Ctrl-C does
    (for time-boxed sessions and the resume tests). A Ctrl-C finishes the update, saves a
    checkpoint and then raises ``KeyboardInterrupt``. ``total_env_steps`` with ``resume`` extends
    (or shortens) the run; the learning-rate drop moves with it, since it sits at a fraction of
    training. One process at a time trains a run directory (:func:`~.checkpoint.hold_run`).
    """
    out = Path(out)
    created = False
    if not resume:
        _check_new_run_dir(out)
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
    elif not out.is_dir():
        load_checkpoint(out)  # its error: no such run
    try:
        with hold_run(out):
            return _train(corpus_path, out, config, resume, progress, log, stop_after,
                          total_env_steps)
    except BaseException:
        # a new run refused before it wrote anything (bad config, corpus, ...) leaves no folder
        if created and [p.name for p in out.iterdir()] == [LOCK]:
            (out / LOCK).unlink()
            out.rmdir()
        raise


def _train(
    corpus_path: str | Path, out: Path, config: A2CConfig | None, resume: bool, progress: bool,
    log: Any, stop_after: int | None, total_env_steps: int | None,
) -> Path:
    ckpt = None
    if resume:
        ckpt = load_checkpoint(out)
        config = ckpt.config
        if total_env_steps is not None:
            done = int(ckpt.counters.get("env_steps", 0))
            if total_env_steps < done:
                raise ConfigError(f"{out} has already trained {done} env steps; "
                                  f"--total-env-steps {total_env_steps} would undo them")
            config = ckpt.config = dataclasses.replace(config, total_env_steps=total_env_steps)
    else:
        if config is None:
            config = A2CConfig()
        _check_new_run_dir(out)
    config.validate()
    config.configure_torch()
    corpus = read_corpus(corpus_path)
    check_corpus(corpus, ckpt.spec.domain if ckpt is not None else None)
    if config.train_mix:
        corpus, counts = with_extra_training(corpus, read_corpus(config.train_mix))
        log(f"training mix {config.train_mix}: {counts['added']} formulas added to train "
            f"({counts['dropped_in_train']} already there, {counts['dropped_held_out']} in a "
            "held-out test split)")
    extra_env: dict[str, Any] = {}
    if corpus_domain(corpus) == "craft":
        extra_env["map_bank"] = config.map_bank
        extra_env["valuation"] = config.valuation
        extra_env["revisits"] = config.revisits
        if config.plan_bias:  # left out at 0, so runs before it build the env they built
            extra_env["plan_bias"] = config.plan_bias
    elif config.map_bank != A2CConfig.map_bank:
        raise ConfigError(f"map_bank is a Craft setting (its maps); {corpus_path} is a "
                          f"{corpus_domain(corpus)} corpus")
    elif config.violation_aux:
        raise ConfigError(f"violation_aux is a Craft setting (its actions' lookahead); "
                          f"{corpus_path} is a {corpus_domain(corpus)} corpus")
    elif config.valuation:
        raise ConfigError(f"valuation is a Craft setting ({corpus_path} is a "
                          f"{corpus_domain(corpus)} corpus, whose observation always shows it)")
    elif config.revisits:
        raise ConfigError(f"revisits is a Craft setting (its world states); {corpus_path} is a "
                          f"{corpus_domain(corpus)} corpus")
    elif config.plan_bias:
        raise ConfigError(f"plan_bias is a Craft setting (its maps' plans); {corpus_path} is a "
                          f"{corpus_domain(corpus)} corpus")
    if config.rename:
        extra_env["rename_propositions"] = True
    if config.commute:
        extra_env["commute_operands"] = True
    if config.clock:
        extra_env["clock"] = True
    env = make_env(corpus, "train", config.num_envs, model=config.model, seed=config.seed,
                   selection=config.selection, spec=ckpt.spec if ckpt is not None else None,
                   **extra_env)
    spec = EnvSpec.from_env(env)
    config = config.resolved(spec.domain)
    config.extra.setdefault("corpus", str(Path(corpus_path).resolve()))
    if ckpt is not None:
        ckpt.spec.check_compatible(spec)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed % 2**32)
    agent = build_agent(spec, config)
    optimizer = torch.optim.RMSprop(
        agent.parameters(), lr=config.lr, alpha=config.rmsprop_alpha, eps=config.rmsprop_eps
    )
    elements = np.asarray(corpus.column("elements"))[corpus.split_indices("train")]
    curriculum = Curriculum(
        limit=config.curriculum_start or int(elements.min()), maximum=int(elements.max()),
        step=config.curriculum_step, threshold=config.curriculum_threshold,
        window=config.curriculum_window, patience=config.curriculum_patience,
        enabled=config.curriculum, sizes=sorted(int(x) for x in np.unique(elements)),
    )
    update, env_steps, wall = 0, 0, 0.0
    if ckpt is not None:
        agent = ckpt.agent()
        optimizer = torch.optim.RMSprop(
            agent.parameters(), lr=config.lr, alpha=config.rmsprop_alpha, eps=config.rmsprop_eps
        )
        restore_optimizer(optimizer, agent, ckpt)
        if ckpt.rng is not None:
            torch.set_rng_state(ckpt.rng)
        c = ckpt.counters
        update, env_steps, wall = int(c["update"]), int(c["env_steps"]), float(c["wall_time"])
        curriculum = Curriculum.from_dict(c["curriculum"])
        if update >= config.updates:
            log(f"{out}: already trained for {update} updates; nothing to do")
            return out
    out.mkdir(parents=True, exist_ok=True)
    config.save(out / "config.json")
    metrics = MetricsLog(out, resume_update=update if ckpt is not None else None, log=log,
                         extra_train=("violation_loss",) if config.violation_aux else ())
    eval_envs: dict = {}  # the periodic evaluations reuse their environments (evaluate_split)

    def counters() -> dict[str, Any]:
        return {"update": update, "env_steps": env_steps, "wall_time": wall,
                "curriculum": curriculum.to_dict()}

    stop = {"requested": False, "interrupted": False}

    def on_sigint(signum, frame):  # first Ctrl-C: finish the update, checkpoint, exit
        if stop["requested"]:
            raise KeyboardInterrupt
        stop["requested"] = stop["interrupted"] = True
        log("interrupt: finishing this update, then saving a checkpoint (Ctrl-C again to abort)")

    old_handler = signal.signal(signal.SIGINT, on_sigint)
    bar = tqdm(total=config.updates, initial=update, disable=not progress, unit="upd",
               dynamic_ncols=True)
    window: dict[str, float] = {"episodes": 0, "successes": 0, "return_sum": 0.0, "steps": 0,
                                "time": 0.0}
    first = update
    try:
        while update < config.updates and not stop["requested"]:
            if stop_after is not None and update - first >= stop_after:
                stop["requested"] = True
                break
            t0 = time.perf_counter()
            for group in optimizer.param_groups:
                group["lr"] = lr_at(config, update)
            env.set_max_elements(curriculum.max_elements)
            seed = config.seed * RESET_SEED_STRIDE + update * config.num_envs
            loss, stats = rollout_and_loss(agent, env, config, seed)
            optimizer.zero_grad()
            loss.backward()
            grad_norm = float(torch.nn.utils.clip_grad_norm_(agent.parameters(),
                                                             config.max_grad_norm))
            optimizer.step()
            curriculum.record(stats["successes"], stats["episodes"])
            update += 1
            steps = config.num_envs * config.rollout_steps
            env_steps += steps
            dt = time.perf_counter() - t0
            wall += dt
            for k in ("episodes", "successes", "return_sum"):
                window[k] += stats[k]
            window["steps"] += steps
            window["time"] += dt
            bar.update(1)
            if update % config.log_interval == 0 or update == config.updates:
                eps = max(1, window["episodes"])
                row = {
                    "update": update, "env_steps": env_steps, "wall_time": round(wall, 2),
                    "sps": round(window["steps"] / max(window["time"], 1e-9)),
                    "episodes": int(window["episodes"]),
                    "reward": round(window["return_sum"] / eps, 4),
                    "train_success": round(window["successes"] / eps, 4),
                    "max_elements": curriculum.max_elements or curriculum.maximum,
                    "lr": optimizer.param_groups[0]["lr"], "grad_norm": round(grad_norm, 4),
                    **{k: round(stats[k], 4) for k in ("policy_loss", "value_loss", "entropy")},
                    **({"violation_loss": round(stats["violation_loss"], 4)}
                       if "violation_loss" in stats else {}),
                }
                metrics.write("train", row)
                bar.set_postfix(sps=row["sps"], succ=row["train_success"], R=row["reward"],
                                k=row["max_elements"])
                msg = (f"update {update} | steps {env_steps} | SPS {row['sps']} | reward "
                       f"{row['reward']:.3f} | train success {row['train_success']:.3f} | "
                       f"max elements {row['max_elements']} | entropy {row['entropy']:.3f}")
                bar.write(msg) if progress else log(msg)
                window = dict.fromkeys(window, 0)
            if config.eval_interval and (update % config.eval_interval == 0
                                         or update == config.updates):
                te = time.perf_counter()
                for r in evaluate(agent, corpus, max_formulas=config.eval_max_formulas,
                                  seeds=(config.seed,), envs=eval_envs):
                    metrics.write("eval", {"update": update, "env_steps": env_steps,
                                           **r.to_dict()})
                    msg = (f"eval update {update} | {r.split}: success {r.success:.3f} "
                           f"[{r.ci_low:.3f}, {r.ci_high:.3f}] over {r.formulas}")
                    bar.write(msg) if progress else log(msg)
                wall += time.perf_counter() - te
            if update % config.checkpoint_interval == 0 or update == config.updates:
                save_checkpoint(out, agent, optimizer, counters())
    finally:
        bar.close()
        signal.signal(signal.SIGINT, old_handler)
        metrics.close()
    if stop["requested"]:
        save_checkpoint(out, agent, optimizer, counters())
        log(f"saved checkpoint at update {update}; continue with `ltl-agent train --resume {out}`")
        if stop["interrupted"]:
            raise KeyboardInterrupt
    return out


def _check_new_run_dir(out: Path) -> None:
    """A new run goes into a new or empty directory: never over another run or a user's files."""
    if out.exists() and not out.is_dir():
        raise CheckpointError(f"--out {out} is a file; give a directory for the run")
    if (out / "checkpoint.safetensors").exists():
        raise CheckpointError(f"{out} already holds a run; pass --resume {out} or pick a new --out")
    if out.is_dir() and any(p.name != LOCK for p in out.iterdir()):
        raise CheckpointError(
            f"{out} is not empty and holds no checkpoint to resume (a run that crashed before "
            "its first checkpoint, or other files); pick a new --out or empty it"
        )
