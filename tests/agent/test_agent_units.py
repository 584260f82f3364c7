"""The numbers results rest on, against hand-computed values: the curriculum's raise rule, GAE and
the sign of the A2C loss, the evaluation metrics, the CSV logs, checkpoints output for output, and
``ltl-agent config``."""

from __future__ import annotations

import dataclasses
import math
import platform
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from ltl_agent import evaluate as evaluate_module
from ltl_agent.checkpoint import load_checkpoint, restore_optimizer, save_checkpoint
from ltl_agent.cli import main
from ltl_agent.config import MODELS, A2CConfig, field_help
from ltl_agent.curriculum import Curriculum
from ltl_agent.envs import make_env
from ltl_agent.errors import MetricsError
from ltl_agent.evaluate import evaluate_split, wilson_interval
from ltl_agent.metrics import EVAL_FIELDS, TRAIN_FIELDS, MetricsLog, read_metrics
from ltl_agent.models import EnvSpec, build_agent
from ltl_agent.train import gae, lr_at, rollout_and_loss
from ltl_datagen import SYMBOL, read_corpus
from ltl_datagen.corpus import write_formula_list

# ---------------------------------------------------------------------------- curriculum


def _curriculum(**kw) -> Curriculum:
    base = dict(limit=1, maximum=7, threshold=0.6, window=3, patience=10, sizes=[1, 2, 4, 7])
    base.update(kw)
    return Curriculum(**base)


def test_curriculum_raises_once_the_window_reaches_the_threshold_exactly():
    c = _curriculum()
    assert c.max_elements == 1
    assert [c.record(3, 5) for _ in range(3)] == [False, False, True]  # 9/15 = 0.6, 3 updates
    assert c.limit == 2 and c.since == 0 and c.history == []
    # just below the threshold (8/15 < 0.6) never raises before patience
    assert not any(c.record(s, 5) for s in (3, 3, 2))
    assert c.limit == 2 and c.since == 3 and c.history == [(3, 5), (3, 5), (2, 5)]


def test_curriculum_window_slides_over_the_last_updates_only():
    c = _curriculum()
    assert [c.record(*r) for r in [(0, 10), (3, 5), (3, 5)]] == [False] * 3  # 6/20 = 0.3
    assert c.record(3, 5)  # the last three: 9/15 = 0.6
    assert c.limit == 2


def test_curriculum_skips_absent_sizes_and_stops_at_the_longest_formula():
    c = _curriculum(limit=2)
    for _ in range(3):
        c.record(5, 5)
    assert c.limit == 4 and c.max_elements == 4  # no formula of 3 elements: straight to 4
    for _ in range(3):
        c.record(5, 5)
    assert c.limit == 7 and c.max_elements is None  # finished: every formula
    assert not c.record(5, 5) and c.since == 0  # nothing is counted any more
    big = _curriculum(step=3, sizes=[])  # no sizes known: every integer is a level
    for _ in range(3):
        big.record(1, 1)
    assert big.limit == 4
    capped = _curriculum(limit=4, step=10, sizes=[])
    for _ in range(3):
        capped.record(1, 1)
    assert capped.limit == 7


def test_curriculum_patience_raises_whatever_the_success():
    c = _curriculum()
    assert [c.record(0, 4) for _ in range(10)] == [False] * 9 + [True]
    assert c.limit == 2
    c = _curriculum()
    assert not any(c.record(0, 0) for _ in range(9))  # no episode ended: no division by zero


def test_curriculum_disabled_serves_every_formula_and_round_trips():
    assert _curriculum(enabled=False).max_elements is None
    assert not _curriculum(enabled=False).record(5, 5)
    c = _curriculum()
    c.record(1, 4)
    again = Curriculum.from_dict(c.to_dict())
    assert again == c and again.history == [(1, 4)]
    assert isinstance(again.history[0], tuple)
    assert Curriculum.from_dict({"limit": 2, "maximum": 5}).history == []  # saved without one


def test_curriculum_counts_a_single_episode():
    c = _curriculum(window=1)
    assert c.record(1, 1) and c.limit == 2


# ---------------------------------------------------------------------------- A2C


def test_gae_by_hand():
    rewards = torch.tensor([[1.0, 0.0], [0.1, 0.0], [-1.0, 1.0]])
    values = torch.tensor([[0.5, 0.0], [0.2, 0.0], [0.1, 0.0]])
    dones = torch.tensor([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    next_value = torch.tensor([0.7, 2.0])
    adv = gae(rewards, values, dones, next_value, gamma=0.9, lam=0.5)
    # env 0 ends at step 2 (no bootstrap); env 1 ends at step 1, and step 2 bootstraps 2.0
    want = torch.tensor([[0.68 + 0.45 * -0.505, 0.0], [-0.505, 0.0], [-1.1, 1 + 0.9 * 2.0]])
    torch.testing.assert_close(adv, want)


def test_learning_rate_drops_once_at_its_fraction_of_training():
    cfg = A2CConfig(num_envs=10, rollout_steps=10, total_env_steps=100 * 40, lr=0.01,
                    lr_decay=0.5, lr_decay_at=0.75)
    assert cfg.updates == 40
    assert [lr_at(cfg, u) for u in (0, 29, 30, 39)] == [0.01, 0.01, 0.005, 0.005]


@pytest.fixture(scope="module")
def g_a_corpus(tmp_path_factory):
    path = tmp_path_factory.mktemp("ga") / "g_a.parquet"
    write_formula_list(path, {"train": ["G a"]}, SYMBOL, horizon=15)
    return read_corpus(path)


def _agent_and_env(corpus, **kw):
    torch.manual_seed(0)
    env = make_env(corpus, "train", 32, seed=0)
    cfg = A2CConfig(num_envs=32, **kw).validate().resolved("symbol")
    return build_agent(EnvSpec.from_env(env), cfg), env, cfg


def test_one_a2c_update_makes_the_rewarded_action_more_likely(g_a_corpus):
    """On "G a", keeping a true is +1 and making it false a violation (-1): the policy gradient
    alone (no value or entropy term) must raise P(a)."""
    agent, env, cfg = _agent_and_env(g_a_corpus, value_coef=0.0, entropy_coef=0.0)
    obs, _ = env.reset(seed=0)
    start = np.ones(32, dtype=bool)

    def p_a() -> float:
        with torch.no_grad():
            return torch.sigmoid(agent(obs, None, start)[0][:, 0]).mean().item()

    before = p_a()
    loss, stats = rollout_and_loss(agent, env, cfg, reset_seed=0)
    assert loss.item() == pytest.approx(stats["policy_loss"])
    optimizer = torch.optim.SGD(agent.parameters(), lr=0.05)
    loss.backward()
    optimizer.step()
    assert p_a() > before + 1e-3, (before, p_a())


def test_the_loss_is_policy_plus_weighted_value_minus_weighted_entropy(g_a_corpus):
    agent, env, cfg = _agent_and_env(g_a_corpus, value_coef=0.25, entropy_coef=0.5)
    loss, s = rollout_and_loss(agent, env, cfg, reset_seed=3)
    want = s["policy_loss"] + 0.25 * s["value_loss"] - 0.5 * s["entropy"]
    assert loss.item() == pytest.approx(want, rel=1e-5)
    assert s["value_loss"] > 0 and s["entropy"] > 0
    # every episode ends by a violation (-1) or at the horizon; returns are summed per episode
    assert s["episodes"] >= 32 and 0 <= s["successes"] <= s["episodes"]
    assert -1.0 * s["episodes"] <= s["return_sum"] <= 15.0 * s["episodes"]


def test_rollout_statistics_count_episodes_successes_and_returns(g_a_corpus):
    """An agent that always sets every proposition solves "G a": 32 episodes of 15 steps, each
    +1 per step (accepting), all successes."""
    agent, env, cfg = _agent_and_env(g_a_corpus)
    with torch.no_grad():
        agent.actor.weight.zero_()
        agent.actor.bias.fill_(50.0)  # P(bit) = 1 - 2e-22: the sample is all ones
    _, s = rollout_and_loss(agent, env, cfg, reset_seed=0)
    assert s["episodes"] == 32 and s["successes"] == 32
    assert s["return_sum"] == pytest.approx(32 * 15.0)


# ---------------------------------------------------------------------------- evaluation


def test_wilson_interval_by_hand():
    # published values of the 95% Wilson score interval
    lo, hi = wilson_interval(2, 3)
    assert lo == pytest.approx(0.2077, abs=1e-4) and hi == pytest.approx(0.9385, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == pytest.approx(1.0, abs=1e-12)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    z = 1.959964  # centre and half-width written out for 30 of 100
    centre = (0.3 + z * z / 200) / (1 + z * z / 100)
    half = z * math.sqrt(0.3 * 0.7 / 100 + z * z / 40000) / (1 + z * z / 100)
    assert wilson_interval(30, 100) == pytest.approx((centre - half, centre + half), abs=1e-12)


class _ScriptedEnv:
    """Replays scripted episodes, one per formula: (length, first accepting step or 0, success,
    the planner's shortest). Reward 1.0 from the first accepting step on, 0.1 before."""

    def __init__(self, episodes, num_envs):
        self.episodes = episodes
        self.num_envs = num_envs
        self.num_formulas = len(episodes)

    def reset(self, seed=None):
        self.which = np.arange(self.num_envs)
        self.next = self.num_envs
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        return {}, {}

    def step(self, action):
        self.t += 1
        reward = np.full(self.num_envs, 0.1, dtype=np.float32)
        done = np.zeros(self.num_envs, dtype=bool)
        success = np.zeros(self.num_envs, dtype=bool)
        shortest = np.zeros(self.num_envs, dtype=np.int64)
        violation = np.zeros(self.num_envs, dtype=bool)
        ids = self.which.copy()
        for i, k in enumerate(self.which):
            length, first_accept, ok, best = self.episodes[k % len(self.episodes)]
            if first_accept and self.t[i] >= first_accept:
                reward[i] = 1.0
            if self.t[i] == length:
                done[i], success[i], shortest[i] = True, ok, best
                violation[i] = not ok and length < 15  # a failure before the horizon
                self.which[i], self.next, self.t[i] = self.next, self.next + 1, 0
        info = {"success": success, "shortest": shortest, "formula_id": ids,
                "violation": violation}
        return {}, reward, done, np.zeros_like(done), info


class _FixedAgent:
    """Always action 0; what evaluate_split asks of an agent, nothing more."""

    spec = SimpleNamespace(check_compatible=lambda other: None, action="categorical",
                           domain="craft")
    training = True

    def eval(self) -> None:
        self.training = False

    def train(self, mode: bool) -> None:
        self.training = mode

    def __call__(self, obs, state, start):
        return torch.zeros(len(start), 5), None, None

    def distribution(self, logits):
        return SimpleNamespace(mode=lambda: logits.argmax(-1))


def test_mean_steps_and_optimality_gap_by_hand(monkeypatch):
    # (episode length, first accepting step, success, planner's shortest)
    episodes = [(15, 2, True, 1), (15, 4, True, 4), (3, 0, False, 2), (15, 9, True, 5)]
    made = []

    def make(corpus, split, n, **kw):
        made.append(kw)
        return _ScriptedEnv(episodes, n)

    monkeypatch.setattr(evaluate_module, "make_env", make)
    monkeypatch.setattr(evaluate_module.EnvSpec, "from_env", staticmethod(lambda env: None))
    corpus = SimpleNamespace(column=lambda name: np.arange(4), split_indices=lambda s: np.arange(4))
    for n in (1, 2, 4):
        r = evaluate_split(_FixedAgent(), corpus, "test-in", num_envs=n)
        assert (r.formulas, r.successes, r.success) == (4, 3, 0.75)
        assert r.mean_steps == pytest.approx((2 + 4 + 9) / 3)
        assert r.optimality_gap == pytest.approx(((2 - 1) + (4 - 4) + (9 - 5)) / 3)
        assert (r.ci_low, r.ci_high) == wilson_interval(3, 4)
        assert r.episodes.violation.tolist() == [False, False, True, False]
        assert r.episodes.length.tolist() == [15, 15, 3, 15]  # the step each episode ended at
    r = evaluate_split(_FixedAgent(), corpus, "test-in", num_envs=4, max_formulas=2)
    assert (r.formulas, r.successes, r.mean_steps, r.optimality_gap) == (2, 2, 3.0, 0.5)
    assert r.episodes.success.tolist() == [True, True]  # per formula, in split order
    assert r.episodes.ids.tolist() == [0, 1] and r.episodes.shortest.tolist() == [1, 4]
    assert r.episodes.steps.tolist() == [2, 4]
    assert all(k["novel_maps"] and k["map_seed"] == 0 and k["map_pool"] == 1 for k in made)
    assert len(made) == 4  # one env per evaluation, no probe: building one can take minutes
    # environments kept by the caller are built once per (split, seed, size, maps), then reused
    made.clear()
    kept: dict = {}
    for _ in range(3):
        evaluate_split(_FixedAgent(), corpus, "test-in", seed=2, num_envs=2, envs=kept)
    assert len(made) == 1 and set(kept) == {("test-in", 2, 2, False)}
    assert {k["map_seed"] for k in made} == {2}


# ---------------------------------------------------------------------------- CSV logs


def test_metrics_log_writes_rows_and_resume_drops_the_rows_past_the_checkpoint(tmp_path):
    log = MetricsLog(tmp_path)
    for u in (1, 2, 3):
        log.write("train", {"update": u, "env_steps": 10 * u, "reward": 0.5})
    log.write("eval", {"update": 2, "env_steps": 20, "split": "test-in", "seed": 0,
                       "success": 0.25})
    log.close()
    rows, dropped = read_metrics(tmp_path / "train.csv")
    assert dropped == 0 and [r["update"] for r in rows] == ["1", "2", "3"]
    assert list(rows[0]) == TRAIN_FIELDS and rows[0]["reward"] == "0.5" and rows[0]["lr"] == ""
    (row,) = read_metrics(tmp_path / "eval.csv")[0]
    assert list(row) == EVAL_FIELDS and row["success"] == "0.25"
    with (tmp_path / "train.csv").open("a") as f:
        f.write("4,40")  # cut short by a crash
    said: list[str] = []
    MetricsLog(tmp_path, resume_update=2, log=said.append).close()
    assert [r["update"] for r in read_metrics(tmp_path / "train.csv")[0]] == ["1", "2"]
    assert said == [f"{tmp_path / 'train.csv'}: dropped 1 malformed row(s) (left by a crash "
                    "mid-write)"]
    assert len(read_metrics(tmp_path / "eval.csv")[0]) == 1
    MetricsLog(tmp_path).close()  # a new run starts both files afresh
    assert read_metrics(tmp_path / "train.csv") == ([], 0)


def test_read_metrics_drops_a_cut_last_row_and_refuses_a_damaged_one(tmp_path):
    path = tmp_path / "train.csv"
    head = ",".join(TRAIN_FIELDS)
    full = ",".join(["1", "10"] + [""] * (len(TRAIN_FIELDS) - 2))
    path.write_text(f"{head}\n{full}\n2,20\n")
    assert [r["update"] for r in read_metrics(path)[0]] == ["1"]
    assert read_metrics(path)[1] == 1
    path.write_text(f"{head}\n2,20\n{full}\n")
    with pytest.raises(MetricsError, match=r"train.csv, line 2: malformed row '2,20'; fix or "
                                           r"delete that line$"):
        read_metrics(path)
    rows, dropped = read_metrics(path, lenient=True)
    assert dropped == 1 and len(rows) == 1
    bad_update = ",".join(["x", "10"] + [""] * (len(TRAIN_FIELDS) - 2))
    long_row = ",".join(["1", "10"] + ["y" * 30] * (len(TRAIN_FIELDS) - 1))  # a column too many
    path.write_text(f"{head}\n{bad_update}\n{long_row}\n{full}\n")
    assert read_metrics(path, lenient=True) == (read_metrics(path, lenient=True)[0], 2)
    with pytest.raises(MetricsError, match="line 2") as err:
        read_metrics(path)
    path.write_text(f"{head}\n{long_row}\n{full}\n")
    with pytest.raises(MetricsError, match="line 2") as err:
        read_metrics(path)
    shown = str(err.value).split("malformed row ")[1].split(";")[0]
    assert len(shown) == 62 and shown.startswith("'1,10,yyy")  # 60 characters and quotes
    path.write_text("update,reward\n1,2\n")
    with pytest.raises(MetricsError, match="no column 'env_steps'"):
        read_metrics(path)
    path.write_text("env_steps\n1\n")
    with pytest.raises(MetricsError, match="no column 'update'"):
        read_metrics(path)
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(MetricsError, match="is not a CSV metrics file"):
        read_metrics(path)
    with pytest.raises(MetricsError, match=r"missing.csv: No such file or directory$"):
        read_metrics(tmp_path / "missing.csv")


# ---------------------------------------------------------------------------- checkpoints


@pytest.mark.parametrize("model", MODELS)
def test_a_reloaded_agent_gives_the_same_outputs_and_optimiser_state(symbol_corpus, tmp_path,
                                                                     model):
    corpus = read_corpus(symbol_corpus)
    env = make_env(corpus, "train", 6, seed=0, model=model)
    torch.manual_seed(1)
    agent = build_agent(EnvSpec.from_env(env), A2CConfig(model=model, hidden=16, num_envs=6))
    optimizer = torch.optim.RMSprop(agent.parameters(), lr=0.01, alpha=0.9, eps=1e-4)
    obs, _ = env.reset(seed=0)
    start = np.ones(6, dtype=bool)
    agent(obs, None, start)[1].sum().backward()
    optimizer.step()
    counters = {"update": 7, "env_steps": 630, "wall_time": 1.5, "curriculum": {"limit": 3}}
    torch.manual_seed(42)
    save_checkpoint(tmp_path, agent, optimizer, counters)
    ckpt = load_checkpoint(tmp_path)
    again = ckpt.agent()
    assert ckpt.counters["update"] == 7 and ckpt.counters["curriculum"] == {"limit": 3}
    assert ckpt.spec == agent.spec and ckpt.config == agent.config
    rng = np.random.default_rng(0)
    state_a = state_b = None
    with torch.no_grad():
        for _ in range(3):  # outputs and recurrent states, step for step
            la, va, state_a = agent(obs, state_a, start)
            lb, vb, state_b = again(obs, state_b, start)
            assert torch.equal(la, lb) and torch.equal(va, vb)
            obs, *_ = env.step(rng.integers(0, 2, (6, 5)).astype(np.int8))
            start = np.zeros(6, dtype=bool)
    fresh = torch.optim.RMSprop(again.parameters(), lr=0.5)
    restore_optimizer(fresh, again, ckpt)
    assert fresh.param_groups[0]["lr"] == 0.01 and fresh.param_groups[0]["alpha"] == 0.9
    for p, q in zip(agent.parameters(), again.parameters()):
        for key, value in optimizer.state[p].items():
            assert torch.equal(torch.as_tensor(value), torch.as_tensor(fresh.state[q][key]))
    torch.manual_seed(42)
    assert torch.equal(ckpt.rng, torch.get_rng_state())
    assert load_checkpoint(tmp_path / "checkpoint.safetensors").counters == ckpt.counters
    assert (tmp_path / "config.json").exists()


def test_a_checkpoint_without_optimizer_still_loads(symbol_corpus, tmp_path):
    env = make_env(read_corpus(symbol_corpus), "train", 2, seed=0)
    agent = build_agent(EnvSpec.from_env(env), A2CConfig(hidden=8))
    save_checkpoint(tmp_path, agent, None, {"update": 0})
    ckpt = load_checkpoint(tmp_path)
    assert ckpt.optimizer == {} and "optimizer_groups" not in ckpt.counters


def test_a_checkpoint_of_another_model_is_refused(symbol_corpus, tmp_path):
    from ltl_agent.errors import CheckpointError

    env = make_env(read_corpus(symbol_corpus), "train", 2, seed=0)
    agent = build_agent(EnvSpec.from_env(env), A2CConfig(hidden=8))
    save_checkpoint(tmp_path, agent, None, {"update": 0})
    ckpt = load_checkpoint(tmp_path)
    ckpt.config = dataclasses.replace(ckpt.config, model="no-language")
    with pytest.raises(CheckpointError, match="does not fit a 'no-language' model"):
        ckpt.agent()


# ---------------------------------------------------------------------------- CLI


def test_config_command_lists_every_field_with_its_default_and_help():
    r = CliRunner().invoke(main, ["config"])
    assert r.exit_code == 0, r.output
    lines = {line.split()[0]: line for line in r.output.splitlines()}
    fields = dataclasses.fields(A2CConfig)
    assert list(lines) == [f.name for f in fields]
    helps = field_help()
    for f in fields:
        default = getattr(A2CConfig(), f.name)
        assert lines[f.name].split()[1] == repr(default).split()[0], f.name
        assert lines[f.name].rstrip().endswith(helps.get(f.name, "")), f.name
    assert "0.001" in lines["lr"] and "The learning-rate" not in lines["lr"]
    assert "Seeds torch, numpy and every environment reset." in lines["seed"]
    assert helps["curriculum_window"].startswith("...window in updates")


def test_wilson_bounds_are_clamped_where_rounding_leaves_the_unit_range():
    assert wilson_interval(20, 20)[1] == 1.0  # 1 + 2e-16 before the clamp
    assert wilson_interval(0, 7)[0] == 0.0  # -1e-17 before the clamp


class _FakeWriter:
    """Records what MetricsLog sends to TensorBoard."""

    def __init__(self, folder: str = "") -> None:
        self.folder = folder
        self.scalars: list[tuple[str, float, int]] = []
        self.closed = False

    def add_scalar(self, tag: str, value: float, step: int) -> None:
        self.scalars.append((tag, value, step))

    def close(self) -> None:
        self.closed = True


def test_tensorboard_gets_every_finite_numeric_column_at_the_env_step(tmp_path, monkeypatch):
    import ltl_agent.metrics as metrics

    writers: list[_FakeWriter] = []
    monkeypatch.setattr(metrics, "_tensorboard_writer",
                        lambda folder: writers.append(_FakeWriter(str(folder))) or writers[-1])
    log = MetricsLog(tmp_path)
    assert log.run == tmp_path and writers[0].folder == str(tmp_path / "tb")
    log.write("train", {"update": 1, "env_steps": 30, "reward": 0.5, "lr": "", "sps": 7})
    log.write("eval", {"update": 1, "env_steps": 30, "split": "test-in", "seed": 3,
                       "success": 0.25, "mean_steps": float("nan"), "optimality_gap": None})
    assert writers[0].scalars == [("train/sps", 7.0, 30), ("train/reward", 0.5, 30),
                                  ("eval/test-in/success", 0.25, 30)]
    log.close()
    assert writers[0].closed
    # resume: the event files are rebuilt from the rows the CSVs keep
    MetricsLog(tmp_path, resume_update=1).close()
    assert writers[1].scalars == [("train/sps", 7.0, 30), ("train/reward", 0.5, 30),
                                  ("eval/test-in/success", 0.25, 30)]


def test_the_tensorboard_writer_starts_afresh_or_is_absent(tmp_path, monkeypatch):
    from ltl_agent.metrics import _tensorboard_writer

    (tmp_path / "events.out.tfevents.1.host").write_text("old")
    (tmp_path / "notes.txt").write_text("mine")
    fake = SimpleNamespace(SummaryWriter=_FakeWriter)
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", fake)
    writer = _tensorboard_writer(tmp_path)
    assert isinstance(writer, _FakeWriter) and writer.folder == str(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # not installed
    assert _tensorboard_writer(tmp_path) is None


def test_resume_drops_a_damaged_middle_row_instead_of_failing(tmp_path):
    log = MetricsLog(tmp_path)
    for u in (1, 2):
        log.write("train", {"update": u, "env_steps": 10 * u})
    log.close()
    text = (tmp_path / "train.csv").read_text().splitlines()
    (tmp_path / "train.csv").write_text("\n".join([text[0], "x,1", *text[1:]]) + "\n")
    said: list[str] = []
    MetricsLog(tmp_path, resume_update=5, log=said.append).close()
    assert [r["update"] for r in read_metrics(tmp_path / "train.csv")[0]] == ["1", "2"]
    assert len(said) == 1 and "dropped 1 malformed row(s)" in said[0]


def _constant_agent(agent, bit_logit: float, value: float):
    """Make ``agent`` act deterministically (every bit ``bit_logit``) and value every state at
    ``value``."""
    with torch.no_grad():
        agent.actor.weight.zero_()
        agent.actor.bias.fill_(bit_logit)
        agent.critic.weight.zero_()
        agent.critic.bias.fill_(value)


def test_the_value_loss_is_the_squared_error_to_the_discounted_return(g_a_corpus):
    """All bits on solves "G a": +1 each of 15 steps, the episode ends with the rollout. With
    lambda = 1 the target is the discounted return, whatever the critic says (here 0.5)."""
    agent, env, cfg = _agent_and_env(g_a_corpus, gamma=0.9, gae_lambda=1.0)
    _constant_agent(agent, 50.0, 0.5)
    _, s = rollout_and_loss(agent, env, cfg, reset_seed=0)
    returns = [(1 - 0.9 ** (15 - t)) / (1 - 0.9) for t in range(15)]
    assert s["value_loss"] == pytest.approx(sum((r - 0.5) ** 2 for r in returns) / 15, rel=1e-5)
    assert abs(s["policy_loss"]) < 1e-12 and s["entropy"] < 1e-12


def test_every_violation_starts_a_new_episode_with_its_own_return(g_a_corpus):
    agent, env, cfg = _agent_and_env(g_a_corpus)
    _constant_agent(agent, -50.0, 0.0)  # a always false: a violation (-1) at every step
    _, s = rollout_and_loss(agent, env, cfg, reset_seed=0)
    assert s["episodes"] == 32 * 15 and s["successes"] == 0
    assert s["return_sum"] == pytest.approx(-32 * 15.0)


def test_the_rollout_carries_the_recurrent_state_and_resets_with_the_given_seed(g_a_corpus):
    agent, env, cfg = _agent_and_env(g_a_corpus)
    seen: list[tuple[object, object]] = []
    returned: list[object] = [None]

    class Spy:
        def __getattr__(self, name):
            return getattr(agent, name)

        def __call__(self, obs, state, start):
            seen.append((state, start))
            out = agent(obs, state, start)
            returned.append(out[2])
            return out

    seeds: list[int | None] = []
    real_reset = env.reset
    env.reset = lambda seed=None, **kw: seeds.append(seed) or real_reset(seed=seed, **kw)
    rollout_and_loss(Spy(), env, cfg, reset_seed=12345)
    assert seeds == [12345]
    assert len(seen) == cfg.rollout_steps + 1  # 15 steps and the bootstrap value
    assert all(state is returned[i] for i, (state, _) in enumerate(seen))
    first_start = np.asarray(seen[0][1])
    assert first_start.shape == (32,) and first_start.all()


def _saved(symbol_corpus, where, optimizer: bool = False):
    env = make_env(read_corpus(symbol_corpus), "train", 2, seed=0)
    agent = build_agent(EnvSpec.from_env(env), A2CConfig(hidden=8))
    opt = torch.optim.RMSprop(agent.parameters(), lr=0.01) if optimizer else None
    save_checkpoint(where, agent, opt, {"update": 0})
    return agent


def test_checkpoint_paths_and_missing_checkpoint_messages(symbol_corpus, tmp_path):
    from ltl_agent.checkpoint import CHECKPOINT, checkpoint_path
    from ltl_agent.errors import CheckpointError

    assert checkpoint_path(tmp_path / "nowhere") == tmp_path / "nowhere" / CHECKPOINT
    assert checkpoint_path(tmp_path / "x.safetensors") == tmp_path / "x.safetensors"
    assert checkpoint_path(tmp_path) == tmp_path / CHECKPOINT
    gone = tmp_path / "gone"
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(gone)
    assert str(err.value) == (f"no checkpoint at {gone / CHECKPOINT} (the directory {gone} does "
                              f"not exist); train one with `ltl-agent train ... --out {gone}`")
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(tmp_path)
    assert str(err.value) == (f"no checkpoint at {tmp_path / CHECKPOINT}; train one with "
                              f"`ltl-agent train ... --out {tmp_path}`")
    nested = tmp_path / "a" / "b"
    _saved(symbol_corpus, nested)  # parent folders are made
    assert (nested / CHECKPOINT).exists()


def test_a_file_of_another_format_is_refused_with_both_formats(tmp_path):
    from safetensors.torch import save_file

    from ltl_agent.errors import CheckpointError

    path = tmp_path / "checkpoint.safetensors"
    save_file({"x": torch.zeros(1)}, str(path), metadata={"format": "other/9"})
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(tmp_path)
    assert str(err.value) == (f"{path} has format 'other/9', expected 'ltl-agent-checkpoint/1' "
                              "(not an ltl-agent checkpoint, or from another version)")


def test_a_checkpoint_missing_or_adding_weights_names_three_of_them(symbol_corpus, tmp_path):
    from ltl_agent.errors import CheckpointError

    _saved(symbol_corpus, tmp_path)
    ckpt = load_checkpoint(tmp_path)
    names = sorted(ckpt.model)
    ckpt.model.pop(names[0])
    with pytest.raises(CheckpointError, match=rf"missing \['{names[0]}'\], unexpected \[\]$"):
        ckpt.agent()
    ckpt.model = {}
    with pytest.raises(CheckpointError, match=r"missing \['[^']+', '[^']+', '[^']+'\], "
                                              r"unexpected \[\]$"):
        ckpt.agent()
    ckpt = load_checkpoint(tmp_path)
    ckpt.model.update({f"extra{i}": torch.zeros(1) for i in range(4)})
    with pytest.raises(CheckpointError, match=r"missing \[\], unexpected \['extra0', 'extra1', "
                                              r"'extra2'\]$"):
        ckpt.agent()


def test_restoring_an_optimizer_from_a_checkpoint_saved_without_one(symbol_corpus, tmp_path):
    agent = _saved(symbol_corpus, tmp_path)
    fresh = torch.optim.RMSprop(agent.parameters(), lr=0.25)
    restore_optimizer(fresh, agent, load_checkpoint(tmp_path))
    assert fresh.param_groups[0]["lr"] == 0.25 and not fresh.state


def test_truncated_garbage_and_bad_metadata_checkpoints_are_clear_errors(symbol_corpus, tmp_path):
    import json

    from safetensors import safe_open
    from safetensors.torch import save_file

    from ltl_agent.errors import CheckpointError

    _saved(symbol_corpus, tmp_path)
    path = tmp_path / "checkpoint.safetensors"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"is not a readable checkpoint \(.*\); it may be "
                                              r"truncated or corrupt: restore it or retrain$"):
        load_checkpoint(tmp_path)
    path.write_bytes(data)
    with safe_open(str(path), framework="pt") as f:
        meta, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    for key, value in (("config", "{"), ("spec", "[]"), ("counters", None)):
        edited = {k: v for k, v in {**meta, key: value}.items() if v is not None}
        save_file(tensors, str(path), metadata=edited)
        with pytest.raises(CheckpointError, match=f"^{path}: corrupt metadata"):
            load_checkpoint(tmp_path)
    save_file(tensors, str(path), metadata={**meta, "counters": json.dumps({"update": 4})})
    assert load_checkpoint(tmp_path).counters == {"update": 4}


# ---------------------------------------------------------------------------- progression agent


def test_the_progression_agent_encodes_each_env_alone_and_reads_the_progressed_tree(
    symbol_corpus,
):
    """Batching many trees into one graph changes nothing: each env's outputs equal those of a
    batch of one; and the tree the agent reads follows the episode (G a -> false after !a)."""
    corpus = read_corpus(symbol_corpus)
    env = make_env(corpus, "train", 10, seed=0, model="progression", selection="sequential")
    torch.manual_seed(0)
    agent = build_agent(EnvSpec.from_env(env), A2CConfig(model="progression", num_envs=10))
    obs, _ = env.reset(seed=0)
    start = np.ones(10, dtype=bool)
    rng = np.random.default_rng(0)
    with torch.no_grad():
        for _ in range(3):
            logits, value, state = agent(obs, None, start)
            assert state is None
            for i in range(10):
                one = {k: v[i : i + 1] for k, v in obs.items()}
                li, vi, _ = agent(one, None, start[i : i + 1])
                torch.testing.assert_close(li[0], logits[i], rtol=1e-5, atol=1e-6)
                torch.testing.assert_close(vi[0], value[i], rtol=1e-5, atol=1e-6)
            before = obs["formula_kinds"].copy()
            obs, _, done, _, info = env.step(rng.integers(0, 2, (10, 5)).astype(np.int8))
            start = done
    assert not np.array_equal(before, info["final_obs"]["formula_kinds"])
    false = env.vocabulary["false"]
    shown = info["final_obs"]
    assert info["violation"].any()
    assert (shown["formula_kinds"][info["violation"], 0] == false).all()
    assert (shown["formula_mask"][info["violation"]].sum(1) == 1).all()


# ---------------------------------------------------------------------------- lookahead head


@pytest.mark.parametrize("model", ["ours", "no-language"])
def test_craft_logits_score_each_actions_lookahead_valuation(craft_corpus, model):
    corpus = read_corpus(craft_corpus)
    env = make_env(corpus, "train", 8, seed=0)
    obs, _ = env.reset(seed=0)
    spec = EnvSpec.from_env(env)
    torch.manual_seed(0)
    agent = build_agent(spec, A2CConfig(model=model))
    start = np.ones(8, dtype=bool)
    look = obs["lookahead"]
    with torch.no_grad():
        agent.actor.weight.zero_()  # the logits are then the lookahead scores alone
        logits = agent(obs, None, start)[0].numpy()
        # action 0 is shown the valuation of action 1; the encoder still sees the true one, so
        # the root's state is unchanged and only action 0's logit moves, to action 1's
        encode = agent.encoder.forward
        agent.encoder.forward = lambda t: encode({**t, "lookahead": torch.as_tensor(look)})
        swapped = look.copy()
        swapped[:, 0] = look[:, 1]
        moved = agent({**obs, "lookahead": swapped}, None, start)[0].numpy()
    np.testing.assert_allclose(moved[:, 1:], logits[:, 1:], atol=1e-6)
    np.testing.assert_allclose(moved[:, 0], logits[:, 1], atol=1e-6)
    same = (look[:, :, None] == look[:, None, :]).all(-1)  # (N, a, b): equal valuations
    close = np.isclose(logits[:, :, None], logits[:, None, :], atol=1e-6)
    np.testing.assert_array_equal(close, same)  # one valuation, one score; others differ
    assert (~same).any()
    off = build_agent(spec, A2CConfig(model=model, lookahead_head=False))
    assert off.lookahead_query is None
    assert sum(p.numel() for p in off.parameters()) < sum(p.numel() for p in agent.parameters())


def test_a_craft_agent_trained_without_lookahead_acts_in_envs_without_it(craft_corpus):
    corpus = read_corpus(craft_corpus)
    spec = EnvSpec.from_env(make_env(corpus, "train", 2, seed=0, lookahead=False))
    assert "lookahead" not in spec.obs
    agent = build_agent(spec, A2CConfig())
    assert agent.lookahead_query is None  # nothing to score
    r = evaluate_split(agent, corpus, "test-in", num_envs=2, max_formulas=2)
    assert r.formulas == min(2, len(corpus.split_indices("test-in")))
    assert "lookahead" in EnvSpec.from_env(make_env(corpus, "train", 1, seed=0)).obs
    assert "lookahead" in EnvSpec.from_env(
        make_env(corpus, "train", 1, seed=0, spec=EnvSpec.from_env(
            make_env(corpus, "train", 1, seed=0)))).obs


_REFAULTS = """
import resource, sys, torch
from ltl_agent.config import retain_freed_memory
applied = retain_freed_memory() if sys.argv[1] == "retain" else None
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def update():  # 160 MB live at once, then all freed: an update's autograd graph
    live = [torch.empty(1 << 20).fill_(1.0) for _ in range(40)]
    del live
update()
before = faults()
for _ in range(5):
    update()
print(applied, (faults() - before) / 5 / (40 * 1024))
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the setting is glibc's")
def test_freed_tensor_memory_is_reused_instead_of_faulted_in_again():
    """After ``retain_freed_memory`` (part of ``configure_torch``) an update that frees 160 MB and
    allocates it again touches almost no new pages; glibc's default gives most of it back."""
    def pages_refaulted(mode: str) -> tuple[str, float]:
        out = subprocess.run([sys.executable, "-c", _REFAULTS, mode], capture_output=True,
                             text=True, check=True).stdout.split()
        return out[0], float(out[1])

    applied, retained = pages_refaulted("retain")
    assert applied == "True"
    assert retained < 0.1  # share of the 160 MB's pages faulted in again per update
    assert pages_refaulted("default")[1] > 4 * retained  # what the setting changes
