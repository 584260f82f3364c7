"""Craft env: conformance, closer-until, planner optimality/soundness, oracle agreement, errors."""

from __future__ import annotations

import copy
from importlib.metadata import entry_points

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ltl_datagen.automaton import compile_formula
from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import CRAFT
from ltl_datagen.formula import Formula, parse
from ltl_datagen.semantics import holds
from ltl_envs import CraftEnv, CraftVectorEnv
from ltl_envs.craft import planner
from ltl_envs.craft import world as W
from ltl_envs.craft.closer import closer_until
from ltl_envs.craft.env import compile_craft
from ltl_envs.errors import (
    ActionError,
    ArgumentError,
    CorpusDomainError,
    FormulaTransformError,
    LtlEnvsError,
)
from ltl_envs.solvability import candidate_maps, craft_solvable

from .craft_runs import lasting_acceptance, rollout
from .lockstep import step_in_lockstep


def _trace_sets(valuations):
    return [{p for b, p in enumerate(W.ALPHABET) if (int(v) >> b) & 1} for v in valuations]


def test_single_craft_env_passes_gymnasium_checker(craft_corpus):
    env = gym.make("ltl_envs/Craft-v0", corpus=craft_corpus, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_render_draws_a_scene_without_the_env_module(craft_corpus):
    """render.py depends on the world only: the env hands it a Scene (no import cycle), and the
    text grid shows the robot, a resource only while it lies on the map, and walls."""
    import ast
    import inspect

    from ltl_envs.craft import render

    imported = {n.module for n in ast.walk(ast.parse(inspect.getsource(render)))
                if isinstance(n, ast.ImportFrom)}
    assert "env" not in imported and "ltl_envs.craft.env" not in imported
    env = CraftVectorEnv(corpus=craft_corpus, num_envs=1, render_mode="rgb_array")
    env.reset(seed=3)
    scene = env.scene(0)
    assert scene.formula == str(env.formula(0)) and scene.t == 0
    assert np.array_equal(render.draw(scene), env.render_env(0))
    rows = render.text(scene)
    assert len(rows) == W.SIZE and rows[0] == "#" * W.SIZE
    r, c = divmod(scene.pos, W.SIZE)
    assert rows[r][c] == render.ROBOT_TEXT[scene.dir]
    gold = W.OBJECTS.index("gold")
    held = render.Scene(**{**scene.__dict__, "status": np.array([1, 0, 0, 0])})
    gr, gc = divmod(int(scene.objects[gold]), W.SIZE)
    assert rows[gr][gc] == render.LETTERS["gold"]
    assert render.text(held)[gr][gc] == "."


def test_make_vec_craft_observation_layout(craft_corpus):
    env = gym.make_vec("ltl_envs/Craft-v0", num_envs=6, vectorization_mode="vector_entry_point",
                       corpus=craft_corpus, split="train")
    assert isinstance(env, CraftVectorEnv)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["grid"].shape == (6, 11, 7, 7)
    assert (obs["grid"][:, 10].reshape(6, -1).sum(1) == 1).all()  # one robot
    assert (obs["grid"][:, 0].reshape(6, -1).sum(1) == 24).all()  # the wall ring
    assert obs["direction"].sum(1).tolist() == [1.0] * 6
    assert "closer_gem" in env.vocabulary and env.vocabulary["closer_gem"] > env.vocabulary["gem"]
    assert (info["shortest"] >= 1).all()


def _polarities(f: Formula, positive=True):
    if f.is_ap:
        yield f.name, positive
    for c in f.children:
        yield from _polarities(c, positive != (f.op == "!"))


@pytest.mark.parametrize("text", [
    "F gem", "!gem", "G !grass & F factory", "!(tree & !gold) U bin", "F (gem & F !gem)",
    "G (!(silver | !tree))",
])
def test_closer_until_rewrites_exactly_the_positive_occurrences(text):
    f = parse(text, CRAFT)
    g = closer_until(f)
    positive = [p for p, pos in _polarities(f) if pos]
    rewritten = [n for n in g.walk() if n.op == "U" and n.children[0].is_ap
                 and n.children[0].name == f"closer_{n.children[1].name}"]
    assert sorted(n.children[1].name for n in rewritten) == sorted(positive)
    assert g.size == f.size + 2 * len(positive)
    # Negative occurrences stay bare: removing the rewrites gives the formula back.
    undo = {f"closer_{p}": None for p in CRAFT.propositions}
    assert _undo(g, undo) == f


def _undo(g: Formula, names) -> Formula:
    if g.op == "U" and g.children[0].is_ap and g.children[0].name in names:
        return g.children[1]
    if g.is_ap:
        return g
    return Formula(g.op, tuple(_undo(c, names) for c in g.children))


def test_closer_until_refuses_operators_without_polarity():
    with pytest.raises(FormulaTransformError, match="polarity"):
        closer_until(parse("gem <-> tree", CRAFT))


def test_vector_craft_env_matches_single_envs_step_for_step(craft_corpus):
    n, seed = 3, 11
    vec = CraftVectorEnv(craft_corpus, "train", n)
    singles = [CraftEnv(craft_corpus, "train") for _ in range(n)]
    vobs, _ = vec.reset(seed=seed)
    sobs = [s.reset(seed=seed + i)[0] for i, s in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(60):
        for i in range(n):
            for key in vobs:
                np.testing.assert_array_equal(vobs[key][i], sobs[i][key])
        actions = rng.integers(0, 5, n)
        vobs, vr, vterm, _, vinfo = vec.step(actions)
        for i, s in enumerate(singles):
            o, r, term, _, info = s.step(actions[i])
            assert r == pytest.approx(float(vr[i])) and term == bool(vterm[i])
            assert info["shortest"] == vinfo["shortest"][i]
            if term:
                o, _ = s.reset()
            sobs[i] = o


def test_precompute_builds_every_formula_up_front_and_changes_no_episode(craft_corpus):
    lazy = CraftVectorEnv(craft_corpus, "train", 4, seed=3)
    eager = CraftVectorEnv(craft_corpus, "train", 4, seed=3)
    eager.precompute()
    assert (eager._pool_start >= 0).all() and (lazy._pool_start < 0).all()
    a, _ = lazy.reset(seed=5)
    b, _ = eager.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(40):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
        actions = rng.integers(0, 5, 4)
        a, ra, ta, _, _ = lazy.step(actions)
        b, rb, tb, _, _ = eager.step(actions)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)


def test_planner_solutions_succeed_in_the_env_and_reach_acceptance_at_shortest(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 64, seed=2)
    env.reset()
    plans = env.optimal_actions()
    shortest = env.shortest.copy()
    first_lasting = np.full(64, -1)
    for t in range(env.horizon):
        _, _, term, _, info = env.step(plans[:, t].astype(np.int64))
        acc = env.bank.accepting(env.f, info["dfa_state"]) if not term.any() else None
        if acc is not None:
            first_lasting = np.where(acc & (first_lasting < 0), t + 1, first_lasting)
            first_lasting = np.where(~acc, -1, first_lasting)
    assert term.all() and info["success"].all()
    # The plan's first step of lasting acceptance is exactly the planner's "shortest" (checked on
    # steps before T, where the DFA state is still observable without reset).
    seen = first_lasting >= 0
    assert (first_lasting[seen] == shortest[seen]).all()


def test_shortest_is_optimal_against_exhaustive_random_search(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 1, seed=0)
    f = parse("F (gold & F workbench)", CRAFT)
    dfa = compile_craft(closer_until(f))
    world_map = env.maps.map(3)
    sol = planner.solve(world_map, dfa, 15)
    assert sol is not None
    best = _random_search(world_map, dfa, 15, 4000, np.random.default_rng(0), first_lasting=True)
    assert best >= sol.shortest


def _random_search(world_map, dfa, horizon, n, rng, first_lasting=False):
    """Simulate n random action sequences; return the best first-lasting-acceptance step (or the
    number of accepted traces when first_lasting is False), judged by the LTLf oracle."""
    actions = rng.integers(0, 5, (n, horizon))
    # Bias half of them towards moving straight, which random search otherwise rarely does.
    actions[: n // 2] = np.repeat(rng.integers(0, 5, (n // 2, horizon // 3 + 1)), 3, axis=1)[
        :, :horizon]
    vals = rollout(world_map, actions)[1]
    accepted, lasting = lasting_acceptance(dfa, vals)
    if first_lasting:
        return int(lasting[accepted].min()) if accepted.any() else 99
    return int(accepted.sum()), vals


def _map_rows(bank):
    return {(*bank.objects[j].tolist(), int(bank.robot[j]), int(bank.direction[j]))
            for j in range(bank.bank_size)}


def test_novel_maps_never_coincide_with_training_maps(craft_corpus):
    """Evaluation banks (novel=True, one per evaluation seed) share no map with the training bank
    of any of those seeds, nor with each other; a seed gives the same novel maps every time."""
    from ltl_envs.craft.maps import MapBank

    train = set().union(*(_map_rows(MapBank(15, map_seed=s)) for s in range(4)))
    novel = [_map_rows(MapBank(15, map_seed=s, novel=True)) for s in range(8)]
    assert all(len(rows) == 256 for rows in novel)
    assert not train & set().union(*novel)
    assert all(not novel[a] & novel[b] for a in range(8) for b in range(a))
    assert _map_rows(MapBank(15, map_seed=3, novel=True)) == novel[3]
    env = CraftVectorEnv(corpus=craft_corpus, num_envs=4, novel_maps=True, map_seed=5)
    env.reset(seed=0)
    used = {(*env.objects[i].tolist(), int(env._start_pos[i]), int(env._start_dir[i]))
            for i in range(4)}
    assert used <= novel[5] and not used & train
    with pytest.raises(ArgumentError, match="novel_maps must be True or False, got 1"):
        CraftVectorEnv(corpus=craft_corpus, novel_maps=1)


def test_unsolvable_map_is_never_solved_by_random_search():
    f = parse("G gem", CRAFT)
    g = closer_until(f)
    dfa = compile_craft(g)
    bank_u = __import__("ltl_envs.craft.maps", fromlist=["MapBank"]).MapBank(15, bank_size=40)
    unsolvable = [j for j in range(40) if planner.solve(bank_u.map(j), dfa, 15) is None]
    solvable = [j for j in range(40) if j not in unsolvable]
    assert unsolvable and solvable
    rng = np.random.default_rng(1)
    for j in unsolvable[:5]:
        count, vals = _random_search(bank_u.map(j), dfa, 15, 3000, rng)
        assert count == 0
        # ... and the textbook evaluator agrees on a sample of the traces.
        for v in vals[:30]:
            assert not holds(g, _trace_sets(v))


def test_rewards_and_success_agree_with_ltlf_oracle(craft_corpus):
    n = 32
    env = CraftVectorEnv(craft_corpus, "train", n, seed=4)
    env.reset()
    rng = np.random.default_rng(3)
    traces = [[] for _ in range(n)]
    episodes = successes = 0
    while episodes < 1000:
        # Half the time follow the plan so that successes occur.
        plan_a = env.optimal_actions()[np.arange(n), np.minimum(env.t, env.horizon - 1)]
        actions = np.where(rng.random(n) < 0.5, plan_a, rng.integers(0, 5, n)).astype(np.int64)
        formulas = [env.run_formula(i) for i in range(n)]
        _, _, term, _, info = env.step(actions)
        for i in range(n):
            traces[i].append(int(info["valuation"][i]))
            if term[i]:
                sets = _trace_sets(traces[i])
                if info["violation"][i]:
                    assert not holds(formulas[i], sets)
                    assert len(sets) <= env.horizon
                else:
                    assert len(sets) == env.horizon
                    assert bool(info["success"][i]) == holds(formulas[i], sets)
                successes += int(info["success"][i])
                traces[i] = []
                episodes += 1
    assert successes > 50


def test_valuation_bits_match_the_observation(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 16, seed=0, autoreset=False)
    obs, _ = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, _, term, _, info = env.step(rng.integers(0, 5, 16))
        held_bits = (info["valuation"][:, None] >> np.arange(5, 9)) & 1
        np.testing.assert_array_equal(held_bits, obs["inventory"][:, :4])
        adjacent = (info["valuation"][:, None] >> np.arange(5)) & 1
        np.testing.assert_array_equal(adjacent, np.isclose(obs["distances"][:, :5] * 8, 1))
        if term.any():
            break


def test_lookahead_row_of_the_action_taken_is_the_valuation_the_step_gives(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 32, seed=1)
    obs, _ = env.reset()
    rng = np.random.default_rng(1)
    seen = np.zeros(5, dtype=int)
    for _ in range(60):
        look = obs["lookahead"]
        assert look.shape == (32, 5, len(W.ALPHABET))
        a = rng.integers(0, 5, 32)
        obs, _, _, _, info = env.step(a)
        bits = (info["valuation"][:, None] >> np.arange(len(W.ALPHABET))) & 1
        np.testing.assert_array_equal(look[np.arange(32), a], bits)
        seen += np.bincount(a, minlength=5)
    assert (seen > 0).all()


def test_valuation_shows_the_bits_the_last_step_gave_and_zeros_after_a_reset(craft_corpus):
    env = CraftVectorEnv(craft_corpus, "train", 32, seed=2)
    assert env.single_observation_space["valuation"].shape == (len(W.ALPHABET),)
    obs, _ = env.reset()
    assert obs["valuation"].dtype == np.int8 and not obs["valuation"].any()
    rng = np.random.default_rng(2)
    resets = lit = 0
    for _ in range(60):
        a = rng.integers(0, 5, 32)
        obs, _, term, trunc, info = env.step(a)
        bits = (info["valuation"][:, None] >> np.arange(len(W.ALPHABET))) & 1
        done = term | trunc
        np.testing.assert_array_equal(obs["valuation"][~done], bits[~done])
        assert not obs["valuation"][done].any()  # the next episode's first observation
        resets += int(done.sum())
        lit += int(bits[~done].any(axis=1).sum())
    assert resets > 20 and lit > 100


def test_lookahead_can_be_left_out_for_the_papers_observation(craft_corpus):
    env = CraftEnv(craft_corpus, "train", lookahead=False)
    assert "lookahead" not in env.observation_space.spaces
    obs, _ = env.reset(seed=0)
    assert "lookahead" not in obs
    check_env(env, skip_render_check=True)
    with pytest.raises(ArgumentError, match="lookahead"):
        CraftVectorEnv(craft_corpus, "train", 2, lookahead=1)
    env = CraftEnv(craft_corpus, "train", valuation=False)
    assert "valuation" not in env.observation_space.spaces
    assert "valuation" not in env.reset(seed=0)[0]
    with pytest.raises(ArgumentError, match="valuation"):
        CraftVectorEnv(craft_corpus, "train", 2, valuation="yes")


def test_revisits_count_earlier_visits_of_each_actions_successor(craft_corpus):
    """Against a by-hand history: each episode's world states (cell, direction, status) kept
    as tuples, each action's successor from ``W.step`` on one state, counted in the history."""
    from ltl_envs.craft.env import REVISIT_CAP

    n = 8
    env = CraftVectorEnv(craft_corpus, "train", n, seed=3, revisits=True, lookahead=False)
    assert env.single_observation_space["revisits"].shape == (5,)
    obs, _ = env.reset()
    rng = np.random.default_rng(3)
    history: list[list[tuple]] = [[] for _ in range(n)]
    capped = repeats = resets = 0
    for _ in range(80):
        for i in range(n):
            now = (int(env.pos[i]), int(env.dir[i]), tuple(env.status[i].tolist()))
            history[i].append(now)
            for a in range(5):
                one = W.WorldBatch(env.objects[i : i + 1], env.pos[i : i + 1],
                                   env.dir[i : i + 1], env.status[i : i + 1])
                nxt = W.step(one, np.array([a]))
                key = (int(nxt.pos[0]), int(nxt.dir[0]), tuple(nxt.status[0].tolist()))
                count = history[i].count(key)
                assert obs["revisits"][i, a] == pytest.approx(min(count, REVISIT_CAP)
                                                              / REVISIT_CAP)
                capped += count > REVISIT_CAP
            repeats += len(history[i]) != len(set(history[i]))
        # mostly left-right moves, so that states repeat
        obs, _, term, trunc, _ = env.step(rng.choice([2, 3, 4], n))
        for i in np.flatnonzero(term | trunc):
            history[i] = []
            resets += 1
    assert resets > 10 and repeats > 50 and capped > 0
    assert "revisits" not in CraftVectorEnv(craft_corpus, "train", 2).observation_space.spaces
    check_env(CraftEnv(craft_corpus, "train", revisits=True), skip_render_check=True)
    with pytest.raises(ArgumentError, match="revisits"):
        CraftVectorEnv(craft_corpus, "train", 2, revisits=1)


def test_unsolvable_formula_is_reported_and_served_as_failure(tmp_path):
    path = tmp_path / "hard.parquet"
    write_formula_list(path, {"train": ["G gem & G !gem", "F tree"]}, CRAFT)
    env = CraftVectorEnv(str(path), "train", 8, selection="sequential", seed=0, map_tries=8)
    env.reset()
    bad_id = int(env.bank.ids[0])
    assert env.unsolvable == {bad_id: 8}
    assert (env.shortest[env.f == 0] == -1).all()
    _, _, _, _, info = env.step(np.zeros(8, dtype=np.int64))
    assert not info["success"][env.bank.ids[0] == info["formula_id"]].any()


def test_craft_bad_inputs_are_clear_errors(symbol_corpus, craft_corpus):
    with pytest.raises(CorpusDomainError, match="'symbol' corpus"):
        CraftVectorEnv(symbol_corpus, "train", 2)
    env = CraftVectorEnv(craft_corpus, "train", 2, seed=0)
    env.reset()
    with pytest.raises(ActionError, match=r"0\.\.4"):
        env.step(np.array([0, 5]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.array([0]))


def test_solvability_entry_point_is_discoverable_and_deterministic():
    (ep,) = [e for e in entry_points(group="ltl_datagen.solvability") if e.name == "craft"]
    check = ep.load()
    assert check is craft_solvable
    f = parse("F (gold & F workbench)", CRAFT)
    assert check(f, horizon=15, n_maps=4, seed=0) is True
    assert check(parse("G gem & G !gem", CRAFT), horizon=15, n_maps=4, seed=0) is False
    # the maps are a pure function of the seed, and differ between seeds
    maps = [[(m.objects.tolist(), m.robot, m.direction) for m in candidate_maps(3, s)]
            for s in (0, 0, 1)]
    assert maps[0] == maps[1] != maps[2]
    # operators closer-until cannot rewrite as typed are put in core form first
    typed = "F gold & G(gold -> F workbench)"
    assert check(typed, horizon=15, n_maps=4, seed=0) is True
    assert check("(gold M gem) & G !gold", horizon=15, n_maps=4, seed=0) is False


def test_compiled_transformed_dfa_matches_oracle_on_random_traces():
    g = closer_until(parse("(tree U gold) & G !bin", CRAFT))
    dfa = compile_formula(g, tuple(p for p in W.ALPHABET if p in g.propositions()))
    rng = np.random.default_rng(0)
    for _ in range(200):
        trace = [{p for p in dfa.propositions if rng.random() < 0.4} for _ in range(6)]
        assert dfa.accepts(trace) == holds(g, trace)


def test_the_env_keeps_its_closer_until_dfas_in_the_disk_cache(craft_corpus, tmp_path,
                                                               monkeypatch):
    """A second process builds the same env from the cache without compiling (what makes a
    Craft evaluation or a --resume start in seconds, not minutes)."""
    import ltl_datagen.dfa_cache as dc

    monkeypatch.setenv("LTL_DFA_CACHE", str(tmp_path / "dfa"))
    dc._compile.cache_clear()
    env = CraftVectorEnv(corpus=craft_corpus, split="train", num_envs=2)
    env.reset(seed=0)
    tables = {i: env.bank.dfa(i).table.copy() for i in range(env.bank.n)}
    assert tables and len(list((tmp_path / "dfa").glob("*.npz"))) == len(tables)
    dc._compile.cache_clear()
    monkeypatch.setattr(dc, "compile_formula", lambda *a: pytest.fail("compiled again"))
    again = CraftVectorEnv(corpus=craft_corpus, split="train", num_envs=2)
    again.reset(seed=0)
    for i, table in tables.items():
        np.testing.assert_array_equal(again.bank.dfa(i).table, table)
    dc._compile.cache_clear()


def test_renamed_episodes_are_the_plain_episodes_up_to_names(craft_corpus):
    """rename_propositions: workshops are permuted among themselves, resources among themselves,
    the bin never; the map, the grid, distances, inventory, lookahead and the shown formula are
    the plain episode's renamed, and the same actions live the same episode (rewards, DFA states,
    valuations of the original formula, the planner's optimum); seeded, the renamings replay."""
    n = 32
    env = CraftVectorEnv(craft_corpus, "train", n, seed=5, rename_propositions=True)
    plain = CraftVectorEnv(craft_corpus, "train", n, seed=5)
    obs, info = env.reset()
    pobs, _ = plain.reset()
    rng = np.random.default_rng(5)
    kind_letter = {env.vocabulary[a]: i for i, a in enumerate(W.ALPHABET)}
    seen, episodes, successes = set(), 0, 0
    for _ in range(120):
        perm = env.perm.copy()
        assert (perm[:, W.BIN] == W.BIN).all()
        assert (np.sort(perm[:, :W.BIN], axis=1) == np.arange(W.BIN)).all()
        assert (np.sort(perm[:, W.FIXED:], axis=1) == np.arange(W.FIXED, W.N_OBJECTS)).all()
        seen.update(map(tuple, perm))
        letters = np.concatenate([perm, perm + W.N_OBJECTS], axis=1)
        rows = np.arange(n)[:, None]
        np.testing.assert_array_equal(env.objects[rows, perm], plain.objects)
        np.testing.assert_array_equal(obs["grid"][rows, 1 + perm], pobs["grid"][:, 1:10])
        np.testing.assert_array_equal(obs["grid"][:, [0, 10]], pobs["grid"][:, [0, 10]])
        np.testing.assert_array_equal(obs["distances"][rows, perm], pobs["distances"])
        res = perm[:, W.FIXED:] - W.FIXED
        np.testing.assert_array_equal(
            obs["inventory"][rows, np.concatenate([res, res + W.N_RESOURCES], axis=1)],
            pobs["inventory"])
        np.testing.assert_array_equal(
            np.take_along_axis(obs["lookahead"], letters[:, None, :], 2), pobs["lookahead"])
        np.testing.assert_array_equal(np.take_along_axis(obs["valuation"], letters, 1),
                                      pobs["valuation"])
        for i in range(n):
            for k, shown in zip(pobs["formula_kinds"][i], obs["formula_kinds"][i]):
                a = kind_letter.get(int(k))
                want = int(k) if a is None else env.vocabulary[W.ALPHABET[letters[i, a]]]
                assert int(shown) == want
        np.testing.assert_array_equal(env.shortest, plain.shortest)
        np.testing.assert_array_equal(env.optimal_actions(), plain.optimal_actions())
        plan_a = env.optimal_actions()[np.arange(n), np.minimum(env.t, env.horizon - 1)]
        actions = np.where(rng.random(n) < 0.6, plan_a, rng.integers(0, 5, n)).astype(np.int64)
        obs, pobs, term, info = step_in_lockstep(
            env, plain, actions, ("valuation", "dfa_state", "success", "formula_id", "shortest"))
        episodes += int(term.sum())
        successes += int(info["success"].sum())
    assert episodes > 200 and successes > 50 and len(seen) > 100  # 24 x 24 renamings
    scene = env.scene(0)
    assert scene.formula == str(env.shown_formula(env.formula(0), 0))
    again = CraftVectorEnv(craft_corpus, "train", n, seed=5, rename_propositions=True)
    again.reset()
    first = CraftVectorEnv(craft_corpus, "train", n, seed=5, rename_propositions=True)
    first.reset()
    np.testing.assert_array_equal(again.perm, first.perm)


def test_augment_seeds_change_the_pictures_and_nothing_else(craft_corpus):
    """reset(options={"augment_seeds": ...}): equal episode seeds give the same formulas, maps
    (up to the renaming) and robot, through autoresets; the renamings and operand orders follow
    the augmentation seeds; a later seeded reset without them returns to the episode seeds."""
    n = 12
    kw = {"rename_propositions": True, "commute_operands": True, "map_pool": 8}
    views = CraftVectorEnv(craft_corpus, "train", n, **kw)
    plain = CraftVectorEnv(craft_corpus, "train", n, **kw)
    worlds = [7] * n  # one episode seed everywhere: one formula, one map in every env
    views.reset(seed=worlds, options={"augment_seeds": list(range(100, 100 + n))})
    plain.reset(seed=worlds)
    rows = np.arange(n)[:, None]
    assert len({tuple(p) for p in plain.perm}) == 1  # the episode seed's renaming, everywhere
    assert len({tuple(p) for p in views.perm}) > n // 2  # each env's augmentation seed's
    pictures = set()
    for _ in range(40):
        np.testing.assert_array_equal(views.f, plain.f)
        np.testing.assert_array_equal(views.pos, plain.pos)
        # the object named perm[o] stands where o stands: the plain map, renamed twice
        np.testing.assert_array_equal(views.objects[rows, views.perm],
                                      plain.objects[rows, plain.perm])
        pictures.update((tuple(p), views._children[i].tobytes())
                        for i, p in enumerate(views.perm))
        move = np.full(n, int(plain.optimal_actions()[0, min(plain.t[0], plain.horizon - 1)]))
        _, _, term, _, info = views.step(move)
        _, _, pterm, _, pinfo = plain.step(move)
        np.testing.assert_array_equal(term, pterm)
        np.testing.assert_array_equal(info["dfa_state"], pinfo["dfa_state"])
        np.testing.assert_array_equal(info["valuation"], pinfo["valuation"])
    assert len(pictures) > n  # pictures differ between envs and between episodes
    views.reset(seed=worlds)
    plain.reset(seed=worlds)
    np.testing.assert_array_equal(views.perm, plain.perm)
    with pytest.raises(ArgumentError, match="3 seeds for 12 environments"):
        views.reset(seed=worlds, options={"augment_seeds": [1, 2, 3]})


def test_renamed_formula_holds_on_the_renamed_world_exactly_when_the_original_does(craft_corpus):
    """An oracle owing nothing to the env's renaming: the shown (renamed) run formula, evaluated
    by the textbook semantics on the trace renamed letter by letter, agrees with the episode's
    success."""
    n = 16
    env = CraftVectorEnv(craft_corpus, "train", n, seed=9, rename_propositions=True)
    env.reset()
    rng = np.random.default_rng(9)
    traces = [[] for _ in range(n)]
    checked = successes = 0
    while checked < 300:
        shown = [env.shown_formula(env.run_formula(i), i) for i in range(n)]
        letters = [dict(zip(W.ALPHABET, (W.ALPHABET[b] for b in env._letter_perm[i])))
                   for i in range(n)]
        plan_a = env.optimal_actions()[np.arange(n), np.minimum(env.t, env.horizon - 1)]
        actions = np.where(rng.random(n) < 0.7, plan_a, rng.integers(0, 5, n)).astype(np.int64)
        _, _, term, _, info = env.step(actions)
        for i in range(n):
            traces[i].append({letters[i][p] for p in _trace_sets([info["valuation"][i]])[0]})
            if term[i]:
                if not info["violation"][i]:
                    assert bool(info["success"][i]) == holds(shown[i], traces[i])
                    checked += 1
                    successes += int(info["success"][i])
                traces[i] = []
    assert successes > 30


def test_the_rename_flag_is_checked(craft_corpus):
    with pytest.raises(ArgumentError, match="rename_propositions"):
        CraftVectorEnv(craft_corpus, "train", 2, rename_propositions="yes")


@pytest.mark.parametrize("rename", [False, True])
def test_action_violations_predict_the_violation_of_the_action_taken(craft_corpus, rename):
    """The auxiliary training signal: for the action actually taken, ``action_violations`` (read
    before the step) is exactly the step's ``violation``, renamed episodes included, and every
    other action's label is what a step of that action would report (a copy of the env takes it)."""
    n = 32
    env = CraftVectorEnv(craft_corpus, "train", n, seed=7, rename_propositions=rename)
    with pytest.raises(LtlEnvsError, match="reset"):
        env.action_violations()
    env.reset()
    rng = np.random.default_rng(7)
    fatal = safe = 0
    for t in range(80):
        if rename:
            assert (env.perm != np.arange(env.perm.shape[1])).any()
        labels = env.action_violations()
        assert labels.shape == (n, 5) and labels.dtype == bool
        if t % 20 == 0:  # every action, on copies of the env
            for a in range(5):
                _, _, _, _, info = copy.deepcopy(env).step(np.full(n, a))
                np.testing.assert_array_equal(info["violation"], labels[:, a])
        a = rng.integers(0, 5, n)
        _, _, _, _, info = env.step(a)
        np.testing.assert_array_equal(info["violation"], labels[np.arange(n), a])
        fatal += int(labels.sum())
        safe += int((~labels).sum())
    assert fatal > 20 and safe > 2000
    with pytest.raises(LtlEnvsError, match="valuations"):
        env.would_violate(np.zeros((n + 1, 5), dtype=np.int64))


@pytest.mark.parametrize("bias", [1.0, 2.5])
def test_plan_bias_draws_pool_maps_in_proportion_to_their_shortest_plan(craft_corpus, bias):
    """With ``plan_bias=b`` each episode's map is one of its formula's pool, drawn with
    probability proportional to ``shortest ** b``: the drawn plans' frequencies per formula
    match that law (a chi-square bound over thousands of resets); 0 is the uniform draw."""
    n = 64
    env = CraftVectorEnv(craft_corpus, "train", n, plan_bias=bias)
    env.precompute()
    counts: dict[int, dict[int, int]] = {}
    for seed in range(60):
        env.reset(seed=1000 * seed)
        for i in range(n):
            p = int(env.f[i])
            a, m = env._pool_start[p], env._pool_len[p]
            pool = env._pool_map[a : a + m]
            # the world the env set up is one of the pool's maps, with that map's plan
            hits = [k for k, j in enumerate(pool)
                    if np.array_equal(env.maps.objects[j], env.objects[i])
                    and env.maps.robot[j] == env.pos[i] and env.maps.direction[j] == env.dir[i]]
            assert hits and env.shortest[i] in env._pool_shortest[a : a + m][hits]
            c = counts.setdefault(p, {})
            c[int(env.shortest[i])] = c.get(int(env.shortest[i]), 0) + 1
    varied = 0
    for p, c in counts.items():
        a, m = env._pool_start[p], env._pool_len[p]
        plans = env._pool_shortest[a : a + m].astype(float)
        values = sorted(set(plans.tolist()))
        if len(values) < 2:
            continue
        varied += 1
        total = sum(c.values())
        w = {v: (plans == v).sum() * v**bias for v in values}
        z = sum(w.values())
        chi2 = sum((c.get(int(v), 0) - total * w[v] / z) ** 2 / (total * w[v] / z) for v in values)
        assert chi2 < 4 * len(values) + 20, (p, c, w)
    assert varied >= 3
    with pytest.raises(ArgumentError, match="plan_bias"):
        CraftVectorEnv(craft_corpus, "train", 2, plan_bias=-1)
    with pytest.raises(ArgumentError, match="plan_bias"):
        CraftVectorEnv(craft_corpus, "train", 2, plan_bias=float("nan"))


def test_plan_bias_shifts_draws_to_long_plans_and_zero_changes_nothing(craft_corpus):
    """More bias, longer drawn plans on average; ``plan_bias=0`` replays the default env."""
    means = []
    for bias in (0.0, 2.0, 6.0):
        env = CraftVectorEnv(craft_corpus, "train", 256, plan_bias=bias)
        drawn = []
        for seed in range(10):
            env.reset(seed=seed * 256)
            drawn.append(env.shortest.copy())
        means.append(np.concatenate(drawn).mean())
    assert means[0] < means[1] < means[2]
    plain, zero = (CraftVectorEnv(craft_corpus, "train", 16, seed=4, **kw)
                   for kw in ({}, {"plan_bias": 0}))
    a, b = plain.reset()[0], zero.reset()[0]
    for _ in range(20):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
        act = np.random.default_rng(0).integers(0, 5, 16)
        a, b = plain.step(act)[0], zero.step(act)[0]


def test_plan_bias_keeps_a_draw_next_to_one_in_its_own_pool(craft_corpus, monkeypatch):
    """The largest draw, 1 - 2**-53, gives the formula's last pool map, never a map past its
    pool (the next formula's)."""
    from ltl_envs import rng

    env = CraftVectorEnv(craft_corpus, "train", 32, plan_bias=1.0)
    env.precompute()
    monkeypatch.setattr(rng, "to_unit", lambda u: np.full(u.shape, 1 - 2.0**-53))
    env.reset(seed=0)
    for i in range(32):
        p = int(env.f[i])
        last = env._pool_map[env._pool_start[p] + env._pool_len[p] - 1]
        assert env.maps.robot[last] == env.pos[i]
        np.testing.assert_array_equal(env.maps.objects[last], env.objects[i])
