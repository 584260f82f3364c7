"""The envs work with RL libraries as they are: every action the declared space contains is
accepted (SB3 hands MultiBinary actions over as float32), Stable-Baselines3 PPO trains through
``gymnasium.make`` and through the native vector env, a CleanRL-style loop runs on
``gymnasium.make_vec``, and the SB3 baseline script writes ltl-agent's ``eval.json``."""

from __future__ import annotations

import importlib.util
import json
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.wrappers import FlattenObservation
from gymnasium.wrappers.vector import RecordEpisodeStatistics
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import VecMonitor

import ltl_envs  # noqa: F401  (registers the ids)
from ltl_agent.evaluate import SplitResult
from ltl_envs import CraftEnv, CraftVectorEnv, SymbolEnv, SymbolVectorEnv
from ltl_envs.errors import ActionError

from .conftest import SYMBOL_TEST

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sb3_baseline():
    """``scripts/sb3_baseline.py`` as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location("sb3_baseline", ROOT / "scripts/sb3_baseline.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["sb3_baseline"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["sb3_baseline"]


@pytest.fixture(scope="module")
def craft_vectors(craft_corpus):
    """Two identical Craft vector envs (building one solves map pools: seconds, so once)."""
    return (CraftVectorEnv(craft_corpus, "train", 2, seed=0),
            CraftVectorEnv(craft_corpus, "train", 2, seed=0))


@pytest.fixture(scope="module")
def craft_singles(craft_corpus):
    return CraftEnv(craft_corpus, seed=0), CraftEnv(craft_corpus, seed=0)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # Tiny networks on a shared 2-core machine: threads only add contention.
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


class ActionLog(gym.Wrapper):
    """Records every action handed to ``step`` and whether the action space contained it."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.dtypes: set[str] = set()
        self.contained: list[bool] = []

    def step(self, action):
        self.dtypes.add(str(np.asarray(action).dtype))
        self.contained.append(bool(self.action_space.contains(action)))
        return self.env.step(action)


# ---------------------------------------------------------------- accepted and refused actions
SYMBOL_ACCEPTED = [
    np.array([[1, 0, 0, 1, 0], [0, 1, 1, 0, 1]], dtype=np.float32),  # what SB3 and CleanRL pass
    np.array([[1, 0, 0, 1, 0], [0, 1, 1, 0, 1]], dtype=np.float64),
    np.array([[1, 0, 0, 1, 0], [0, 1, 1, 0, 1]], dtype=bool),
    np.array([[1, 0, 0, 1, 0], [0, 1, 1, 0, 1]], dtype=np.uint64),
    [[1, 0, 0, 1, 0], [0, 1, 1, 0, 1]],
]


@pytest.mark.parametrize("actions", SYMBOL_ACCEPTED, ids=lambda a: str(np.asarray(a).dtype))
def test_symbol_accepts_every_action_its_space_contains(symbol_corpus, actions):
    env = SymbolVectorEnv(symbol_corpus, "train", 2, seed=0)
    env.reset()
    assert all(env.single_action_space.contains(np.asarray(row)) for row in np.asarray(actions))
    obs, _, _, _, info = env.step(actions)
    assert info["valuation"].tolist() == [0b01001, 0b10110]
    assert (obs["valuation"] == np.asarray(actions, dtype=np.int8)).all()
    assert obs["valuation"].dtype == np.int8  # whatever came in, the observation keeps its dtype
    single = SymbolEnv(symbol_corpus, seed=0)
    single.reset()
    _, _, _, _, info = single.step(np.asarray(actions)[1])
    assert info["valuation"] == 0b10110


CRAFT_ACCEPTED = [
    np.array([3, 4], dtype=np.int8), np.array([3, 4], dtype=np.uint32), np.array([3, 4]),
    [3, 4],
]


@pytest.mark.parametrize("actions", CRAFT_ACCEPTED, ids=lambda a: str(np.asarray(a).dtype))
def test_craft_accepts_every_action_its_space_contains(craft_vectors, actions):
    env, twin = craft_vectors
    env.reset(seed=0)
    twin.reset(seed=0)
    assert env.action_space.contains(np.asarray(actions))
    obs, *_ = env.step(actions)
    ref, *_ = twin.step(np.array([3, 4], dtype=np.int64))
    assert all((obs[k] == ref[k]).all() for k in ref)


@pytest.mark.parametrize(
    "action", [3, np.int64(3), np.int8(3), np.array(3), np.array(3, np.uint16)], ids=repr
)
def test_single_craft_accepts_integer_scalars_and_0d_arrays(craft_singles, action):
    env, twin = craft_singles
    env.reset(seed=0)
    twin.reset(seed=0)
    assert env.action_space.contains(action)
    obs, *_ = env.step(action)
    ref, *_ = twin.step(3)
    assert all((obs[k] == ref[k]).all() for k in ref)


@pytest.mark.parametrize(("actions", "words"), [
    (np.full((2, 5), 0.5), r"must be 0 or 1, got 0\.5 \(env 0\)"),
    (np.full((2, 5), 2), r"must be 0 or 1, got 2 \(env 0\)"),
    (np.array([[0, 0, 0, 0, 0], [0, 0, np.nan, 0, 0]]), r"must be 0 or 1, got nan \(env 1\)"),
    (np.zeros((2, 4)), r"shape \(2, 5\).*got \(2, 4\)"),
    (np.zeros(5), r"shape \(2, 5\).*got \(5,\)"),
    (np.array([["1"] * 5] * 2), "got dtype <U1"),
    ([[0, 1], [1]], "one array"),
    (None, r"got \(\)"),
])
def test_symbol_refuses_what_its_space_does_not_contain(symbol_corpus, actions, words):
    env = SymbolVectorEnv(symbol_corpus, "train", 2, seed=0)
    env.reset()
    with pytest.raises(ActionError, match=words) as exc:
        env.step(actions)
    message = str(exc.value)
    assert message.startswith("ltl_envs/Symbol-v0: ") and "\n" not in message


@pytest.mark.parametrize(("action", "words"), [
    (2.0, "floats are refused.*got dtype float64"),  # gymnasium's Discrete refuses it too
    (np.float32(1), "got dtype float32"),
    (np.uint64(1), "got dtype uint64"),
    (5, "0..4.*got 5"),
    (-1, "0..4.*got -1"),
    (np.array([3]), r"an action must have shape \(\).*got \(1,\)"),
    ("up", "got dtype <U2"),
    (None, "got dtype object"),
])
def test_craft_refuses_what_its_space_does_not_contain(craft_singles, action, words):
    env, _ = craft_singles
    env.reset(seed=0)
    assert not env.action_space.contains(action)
    with pytest.raises(ActionError, match=words) as exc:
        env.step(action)
    message = str(exc.value)
    assert message.startswith("ltl_envs/Craft-v0: ") and "\n" not in message


# ---------------------------------------------------------------- Stable-Baselines3
def test_sb3_env_checker_passes_and_the_craft_grid_is_not_taken_for_an_image(craft_corpus):
    env = gym.make("ltl_envs/Craft-v0", corpus=craft_corpus, split="train")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    messages = [str(w.message) for w in caught]
    # The remarks left: the (max_nodes, 2) children and (5, 18) lookahead arrays are neither 1-d
    # nor images. No more "is an image but the bounds are not [0, 255]" or channel-axis guesses
    # about the grid.
    assert sorted(m.split(" has ")[0] for m in messages) == [
        "Your observation formula_children", "Your observation lookahead"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(FlattenObservation(env))
    assert not caught


def _ppo(env, n_steps: int) -> PPO:
    return PPO("MultiInputPolicy", env, n_steps=n_steps, batch_size=64, n_epochs=1, seed=0,
               device="cpu")


@pytest.mark.parametrize("name", ["Symbol", "Craft"])
def test_sb3_ppo_trains_through_gymnasium_make(name, symbol_corpus, craft_corpus):
    corpus = symbol_corpus if name == "Symbol" else craft_corpus
    env = ActionLog(gym.make(f"ltl_envs/{name}-v0", corpus=corpus, split="train"))
    model = _ppo(env, n_steps=128).learn(256)
    assert model.num_timesteps == 256
    assert len(env.contained) == 256 and all(env.contained)
    # SB3 samples Bernoulli actions as float32 and categorical ones as int64 scalars.
    assert env.dtypes == ({"float32"} if name == "Symbol" else {"int64"})
    lengths = [ep["l"] for ep in model.ep_info_buffer]
    assert len(lengths) >= 256 // 15 and max(lengths) <= 15  # episodes end by the horizon


@pytest.mark.parametrize("name", ["Symbol", "Craft"])
def test_sb3_ppo_trains_on_the_native_vector_env(name, symbol_corpus, craft_corpus, sb3_baseline):
    corpus = symbol_corpus if name == "Symbol" else craft_corpus
    venv = gym.make_vec(f"ltl_envs/{name}-v0", num_envs=8, vectorization_mode="vector_entry_point",
                        corpus=corpus, split="train")
    native = sb3_baseline.NativeVecEnv(venv)
    model = _ppo(VecMonitor(native), n_steps=32).learn(512)
    assert model.num_timesteps == 512 and native.steps == 512
    episodes = list(model.ep_info_buffer)
    # each of the 8 environments finishes at least 64 // 15 episodes of at most 15 steps
    assert len(episodes) >= 8 * (64 // 15) and max(ep["l"] for ep in episodes) <= 15
    assert len(model.ep_success_buffer) == len(episodes)  # every episode end reports is_success


def test_native_vec_env_hands_sb3_the_finished_episodes_last_observation(
    symbol_corpus, sb3_baseline
):
    venv = SymbolVectorEnv(symbol_corpus, "train", 4, seed=3)
    native = sb3_baseline.NativeVecEnv(venv)
    native.seed(3)
    native.reset()
    for _ in range(15):  # the horizon: every episode ends by step 15
        obs, _, done, infos = native.step(np.ones((4, 5), dtype=np.float32))
        for i in np.flatnonzero(done):
            final = infos[i]["terminal_observation"]
            assert (final["valuation"] == 1).all()  # the step just taken, not a fresh reset
            assert (obs["valuation"][i] == 0).all()  # the new episode starts from zeros
            assert isinstance(infos[i]["is_success"], bool)
        if done.all():
            break
    assert done.any()


# ---------------------------------------------------------------- CleanRL-style loop
def test_cleanrl_style_loop_on_make_vec_records_episode_statistics(symbol_corpus):
    envs = gym.make_vec("ltl_envs/Symbol-v0", num_envs=8, vectorization_mode="vector_entry_point",
                        corpus=symbol_corpus, split="train")
    envs = RecordEpisodeStatistics(envs)
    assert isinstance(envs.single_action_space, gym.spaces.MultiBinary)
    envs.reset(seed=1)
    probs = torch.full((8, 5), 0.5)
    generator = torch.Generator().manual_seed(1)
    returns = np.zeros(8)
    finished = 0
    for _ in range(60):
        action = torch.bernoulli(probs, generator=generator)  # float32, as CleanRL's ppo.py
        _, reward, term, trunc, infos = envs.step(action.numpy())
        returns += reward
        done = term | trunc
        if done.any():
            assert (infos["_episode"] == done).all() and (infos["_success"] == done).all()
            assert (infos["episode"]["l"][done] == infos["elapsed"][done]).all()
            assert np.allclose(infos["episode"]["r"][done], returns[done])
            assert infos["success"][done].dtype == bool
            finished += int(done.sum())
            returns[done] = 0
    assert finished == envs.episode_count and finished >= 8 * 60 // 15


# ---------------------------------------------------------------- the SB3 baseline script
def test_sb3_baseline_script_trains_and_writes_ltl_agent_eval_json(
    tmp_path, symbol_corpus, sb3_baseline
):
    config = sb3_baseline.BaselineConfig(total_env_steps=256, num_envs=4, n_steps=64,
                                         eval_num_envs=2)
    out = tmp_path / "sb3"
    payload = sb3_baseline.run(Path(symbol_corpus), out, config, verbose=False)
    assert json.loads((out / "eval.json").read_text()) == payload
    assert payload["env_steps"] == 256 and payload["update"] == 1
    (result,) = payload["results"]
    assert set(result) == {f for f in SplitResult.__dataclass_fields__} - {"episodes"}
    assert result["split"] == "test-1-10" and result["formulas"] == len(SYMBOL_TEST)
    assert result["successes"] == round(result["success"] * len(SYMBOL_TEST))
    assert result["ci_low"] <= result["success"] <= result["ci_high"]
    saved = json.loads((out / "config.json").read_text())
    assert saved["total_env_steps"] == 256 and saved["policy"] == "MultiInputPolicy"
    assert (out / "model.zip").stat().st_size > 0 and (out / "progress.csv").exists()
    with pytest.raises(SystemExit, match="not an empty folder"):
        sb3_baseline.run(Path(symbol_corpus), out, config, verbose=False)
