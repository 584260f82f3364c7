"""Symbol env: Gymnasium conformance, vector == single, rewards against the LTLf oracle, errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import ltl_envs
from ltl_datagen.corpus import read_corpus
from ltl_datagen.domains import SYMBOL
from ltl_datagen.semantics import holds
from ltl_envs import SymbolEnv, SymbolVectorEnv
from ltl_envs.errors import ActionError, CorpusDomainError, LtlEnvsError, SelectionError

from .conftest import SYMBOL_TRAIN


def test_single_env_passes_gymnasium_checker(symbol_corpus):
    env = gym.make("ltl_envs/Symbol-v0", corpus=symbol_corpus, split="train")
    check_env(env.unwrapped)
    assert env.unwrapped.horizon == 15
    assert env.unwrapped.domain is SYMBOL


def test_make_vec_returns_native_vector_env_with_same_step_autoreset(symbol_corpus):
    env = gym.make_vec(
        "ltl_envs/Symbol-v0", num_envs=8, vectorization_mode="vector_entry_point",
        corpus=symbol_corpus, split="train",
    )
    assert isinstance(env, SymbolVectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    obs, _ = env.reset(seed=0)
    assert obs["formula_kinds"].shape == (8, env.max_nodes)
    assert obs["formula_children"].shape == (8, env.max_nodes, 2)
    assert obs["formula_mask"].dtype == np.int8
    assert obs["valuation"].shape == (8, 5)
    assert env.observation_space.contains(obs)


def test_max_nodes_covers_all_splits(symbol_corpus):
    corpus = read_corpus(symbol_corpus)
    biggest = max(corpus.column("elements"))
    train = SymbolVectorEnv(symbol_corpus, "train", 2)
    test = SymbolVectorEnv(symbol_corpus, "test-1-10", 2)
    assert train.max_nodes == test.max_nodes == biggest
    assert train.num_formulas == len(SYMBOL_TRAIN)


def test_vector_env_matches_single_envs_step_for_step(symbol_corpus):
    n, seed = 4, 123
    vec = SymbolVectorEnv(symbol_corpus, "train", n)
    singles = [SymbolEnv(symbol_corpus, "train") for _ in range(n)]
    vobs, _ = vec.reset(seed=seed)
    sobs = [s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(100):
        for i in range(n):
            for key in vobs:
                np.testing.assert_array_equal(vobs[key][i], sobs[i][key])
        actions = rng.integers(0, 2, (n, 5), dtype=np.int8)
        vobs, vr, vterm, _, vinfo = vec.step(actions)
        for i, s in enumerate(singles):
            o, r, term, trunc, info = s.step(actions[i])
            assert r == pytest.approx(float(vr[i]))
            assert term == bool(vterm[i]) and not trunc
            assert info["dfa_state"] == vinfo["dfa_state"][i]
            if term:
                assert info["success"] == vinfo["success"][i]
                o, _ = s.reset()
            sobs[i] = o


def test_same_seed_same_episodes(symbol_corpus):
    def run(seed):
        env = SymbolVectorEnv(symbol_corpus, "train", 16)
        env.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = []
        for _ in range(40):
            _, r, _, _, info = env.step(rng.integers(0, 2, (16, 5)))
            out.append((r.copy(), info["formula_id"].copy()))
        return out

    a, b, c = run(5), run(5), run(6)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    assert any(not np.array_equal(x[1], y[1]) for x, y in zip(a, c))


def _expected_rewards(formula, trace, horizon, decay, dfa):
    """Rewards re-derived from the textbook evaluator (acceptance) and the DFA's dead states."""
    rewards, state, stay = [], 0, 0
    for t in range(1, len(trace) + 1):
        new = int(dfa.table[state, dfa.encode(trace[t - 1])])
        accepted = holds(formula, trace[:t])
        assert accepted == bool(dfa.accepting[new])
        if dfa.dead[new]:
            rewards.append(-1.0)
            return rewards, "violation"
        if t == horizon:
            rewards.append(1.0 if accepted else -1.0)
            return rewards, "success" if accepted else "failure"
        if accepted:
            rewards.append(1.0)
        elif new != state:
            rewards.append(0.1)
        else:
            rewards.append(0.1 * decay**stay)
        stay = 1 if new != state else stay + 1
        state = new
    return rewards, "running"


def test_rewards_and_success_agree_with_ltlf_oracle_on_random_episodes(symbol_corpus):
    n = 64
    env = SymbolVectorEnv(symbol_corpus, "train", n, seed=3)
    corpus = read_corpus(symbol_corpus)
    by_id = {r.id: r for r in corpus.records("train")}
    env.reset()
    rng = np.random.default_rng(7)
    traces = [[] for _ in range(n)]
    rewards = [[] for _ in range(n)]
    ids = env.bank.ids[env.f].copy()
    episodes = 0
    while episodes < 2000:
        # Bias towards sparse valuations so that some formulas get satisfied.
        actions = (rng.random((n, 5)) < rng.choice([0.15, 0.5, 0.85])).astype(np.int8)
        _, r, term, _, info = env.step(actions)
        for i in range(n):
            traces[i].append({p for p, b in zip(SYMBOL.propositions, actions[i]) if b})
            rewards[i].append(float(r[i]))
            if term[i]:
                rec = by_id[int(info["formula_id"][i])]
                assert rec.id == ids[i]
                want, outcome = _expected_rewards(rec.formula, traces[i], 15, 0.8, rec.dfa)
                np.testing.assert_allclose(rewards[i], want, rtol=1e-6)
                assert outcome in ("violation", "success", "failure")
                assert bool(info["violation"][i]) == (outcome == "violation")
                assert bool(info["success"][i]) == (outcome == "success")
                if outcome != "violation":
                    assert bool(info["success"][i]) == holds(rec.formula, traces[i])
                else:
                    # No extension of a violating prefix is accepted (spot-check some).
                    for _ in range(3):
                        ext = traces[i] + [
                            {p for p in SYMBOL.propositions if rng.random() < 0.5}
                            for _ in range(15 - len(traces[i]))
                        ]
                        assert not holds(rec.formula, ext)
                traces[i], rewards[i] = [], []
                episodes += 1
        ids = env.bank.ids[env.f].copy()


def test_final_obs_holds_the_finished_episode(symbol_corpus):
    env = SymbolVectorEnv(symbol_corpus, "train", 4, seed=0)
    obs, _ = env.reset()
    ones = np.ones((4, 5), dtype=np.int8)
    for _ in range(15):
        obs, _, term, _, info = env.step(ones)
        if term.all():
            break
    assert "final_obs" in info
    done = info["_final_obs"]
    np.testing.assert_array_equal(info["final_obs"]["valuation"][done], 1)
    np.testing.assert_array_equal(obs["valuation"][done], 0)  # the new episodes' first obs


def test_sequential_selection_visits_every_formula_in_order(symbol_corpus):
    env = SymbolVectorEnv(symbol_corpus, "train", 5, selection="sequential", seed=0)
    _, info = env.reset()
    seen = list(info["formula_id"])
    zeros = np.zeros((5, 5), dtype=np.int8)
    while len(seen) < 2 * env.num_formulas:
        _, _, term, _, _ = env.step(zeros)
        seen.extend(env.bank.ids[env.f[term]])
    ids = list(env.bank.ids)
    assert seen[: len(ids)] == ids


def test_curriculum_limits_formula_size_and_rejects_empty_selection(symbol_corpus):
    env = SymbolVectorEnv(symbol_corpus, "train", 32, seed=0)
    env.set_max_elements(2)
    env.reset()
    sizes = env.bank.elements[env.f]
    assert sizes.max() <= 2
    with pytest.raises(SelectionError, match="no formula"):
        env.set_max_elements(0)
    single = gym.make("ltl_envs/Symbol-v0", corpus=symbol_corpus)
    single.unwrapped.set_max_elements(2)
    single.reset(seed=0)
    assert single.unwrapped.vector.bank.elements[single.unwrapped.vector.f[0]] <= 2


def test_selection_callback_chooses_formula(symbol_corpus):
    target = None

    def pick_last(rng, candidate_ids):
        nonlocal target
        target = int(candidate_ids[-1])
        return target

    env = SymbolVectorEnv(symbol_corpus, "train", 3, selection=pick_last, seed=0)
    _, info = env.reset()
    assert list(info["formula_id"]) == [target] * 3


def test_wrong_domain_corpus_is_a_clear_error(craft_corpus):
    with pytest.raises(CorpusDomainError, match="'craft' corpus"):
        SymbolVectorEnv(craft_corpus, "train", 2)


def test_unknown_split_is_a_clear_error(symbol_corpus):
    with pytest.raises(Exception, match="no split 'validation'"):
        SymbolVectorEnv(symbol_corpus, "validation", 2)


def test_bad_actions_are_clear_errors(symbol_corpus):
    env = SymbolVectorEnv(symbol_corpus, "train", 2, seed=0)
    env.reset()
    with pytest.raises(ActionError, match="0 or 1"):
        env.step(np.full((2, 5), 2))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros((2, 4), dtype=np.int8))
    single = SymbolEnv(symbol_corpus)
    with pytest.raises(LtlEnvsError, match="reset"):
        single.step(np.zeros(5, dtype=np.int8))


def test_errors_are_value_errors():
    assert issubclass(ltl_envs.LtlEnvsError, ValueError)


def _renamed(f, names):
    """``f`` with each proposition p replaced by ``names[p]`` (the textbook way, node by node)."""
    from ltl_datagen.formula import Formula

    if f.is_ap:
        return Formula("ap", (), names[f.name])
    return Formula(f.op, tuple(_renamed(c, names) for c in f.children))


def test_renamed_episodes_show_a_permuted_formula_whose_oracle_agrees(symbol_corpus):
    """rename_propositions: the observed tree is the formula with its propositions renamed by the
    episode's permutation (structure unchanged), and rewards and success are those of that
    renamed formula on the emitted trace (textbook evaluator); seeded, the permutations replay."""
    n = 32
    env = SymbolVectorEnv(symbol_corpus, "train", n, seed=11, rename_propositions=True)
    plain = SymbolVectorEnv(symbol_corpus, "train", n, seed=11)
    corpus = read_corpus(symbol_corpus)
    by_id = {r.id: r for r in corpus.records("train")}
    props = SYMBOL.propositions
    obs, _ = env.reset()
    pobs, _ = plain.reset()
    rng = np.random.default_rng(3)
    traces = [[] for _ in range(n)]
    rewards = [[] for _ in range(n)]
    seen_perms, episodes, successes = set(), 0, 0
    while episodes < 600:
        for key in ("formula_children", "formula_mask"):
            np.testing.assert_array_equal(obs[key], pobs[key])  # same formulas, same shapes
        kind_of = {env.vocabulary[p]: j for j, p in enumerate(props)}
        for i in range(n):
            perm = env.perm[i]
            shown = [kind_of.get(int(k)) for k in obs["formula_kinds"][i]]
            for k, s in zip(pobs["formula_kinds"][i], shown):
                j = kind_of.get(int(k))
                assert (s is None) if j is None else s == perm[j]
            seen_perms.add(tuple(perm))
        actions = (rng.random((n, 5)) < rng.choice([0.15, 0.5, 0.85])).astype(np.int8)
        ids = env.bank.ids[env.f].copy()
        perms = env.perm.copy()
        obs, r, term, _, info = env.step(actions)
        # the plain env, fed the actions renamed back, lives the same episodes
        pobs, pr, pterm, _, _ = plain.step(np.take_along_axis(actions, perms, axis=1))
        np.testing.assert_array_equal(r, pr)
        np.testing.assert_array_equal(term, pterm)
        for i in range(n):
            traces[i].append({p for p, b in zip(props, actions[i]) if b})
            rewards[i].append(float(r[i]))
            if term[i]:
                rec = by_id[int(ids[i])]
                names = {p: props[perms[i][j]] for j, p in enumerate(props)}
                shown_formula = _renamed(rec.formula, names)
                back = {v: k for k, v in names.items()}
                original_trace = [{back[p] for p in v} for v in traces[i]]
                want, outcome = _expected_rewards(rec.formula, original_trace, 15, 0.8, rec.dfa)
                np.testing.assert_allclose(rewards[i], want, rtol=1e-6)
                assert bool(info["success"][i]) == (outcome == "success")
                if outcome != "violation":
                    assert bool(info["success"][i]) == holds(shown_formula, traces[i])
                successes += outcome == "success"
                traces[i], rewards[i] = [], []
                episodes += 1
    assert len(seen_perms) > 60 and successes > 0  # 5! = 120 permutations, drawn per episode
    again = SymbolVectorEnv(symbol_corpus, "train", n, seed=11, rename_propositions=True)
    again.reset()
    first = SymbolVectorEnv(symbol_corpus, "train", n, seed=11, rename_propositions=True)
    first.reset()
    np.testing.assert_array_equal(again.perm, first.perm)
    with pytest.raises(LtlEnvsError, match="rename_propositions must be True or False"):
        SymbolVectorEnv(symbol_corpus, "train", 1, rename_propositions="yes")


@pytest.mark.parametrize("domain", ["symbol", "craft"])
def test_step_info_masks_and_truncation_follow_gymnasium(domain, symbol_corpus, craft_corpus):
    """Per-env info entries carry their ``_key`` masks (gymnasium's vector convention): episode
    results are marked only where an episode ended; ``truncated`` is an all-False bool array."""
    env = ltl_envs.CraftVectorEnv(craft_corpus, "train", 8) if domain == "craft" else \
        SymbolVectorEnv(symbol_corpus, "train", 8)
    env.reset(seed=3)
    env.action_space.seed(0)
    ended = 0
    for _ in range(40):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        assert trunc.dtype == np.bool_ and not trunc.any() and trunc.shape == (8,)
        assert np.array_equal(info["_success"], term)
        assert np.array_equal(info["_formula_id"], term)
        assert not info["success"][~term].any()
        if domain == "craft":
            assert np.array_equal(info["_shortest"], term)
        ended += int(term.sum())
    assert ended > 0


def test_without_autoreset_a_finished_env_must_be_reset(symbol_corpus):
    env = SymbolVectorEnv(symbol_corpus, "train", 4, autoreset=False)
    env.reset(seed=0)
    done = np.zeros(4, dtype=bool)
    steps = 0
    while not done.any():
        _, _, done, _, _ = env.step(np.zeros((4, 5), dtype=np.int8))
        steps += 1
    assert steps <= env.horizon
    with pytest.raises(LtlEnvsError, match=r"the episode has ended; call reset\(\) first"):
        env.step(np.zeros((4, 5), dtype=np.int8))
    env.reset(seed=1)
    env.step(np.zeros((4, 5), dtype=np.int8))  # stepping again after the reset is fine
