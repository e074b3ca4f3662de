"""MCTS-DPW planner: optimality on small missions, widening, determinism, constraints."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ctaf.capability.defaults import load_model
from ctaf.mission.actions import GUIDED, SEARCH_ACTION, STAY_ACTION, Action
from ctaf.mission.model import MissionModel
from ctaf.mission.state import RobotState
from ctaf.planning.belief import known_adjacency, restricted_model
from ctaf.planning.config import DPWConfig
from ctaf.planning.joint_actions import JointActionSampler, count_joint_actions, naive_joint
from ctaf.planning.mcts import DPWPlanner, MCTSPolicy
from ctaf.planning.registry import make_policy
from ctaf.sim.world import run_episode
from ctaf.world.scenario import load_scenario, parse_scenario

from conftest import step_until_idle

warnings.filterwarnings("ignore", message=".*calibration.*")


def _model(scenario) -> MissionModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return MissionModel(scenario, load_model())


def _sector(sid, x, artifacts=None, prob=None, z=0.0):
    d = {"id": sid, "position_m": [x, 0.0, z + 1.0], "terrain": "urban",
         "extent_m": [[x - 5.0, -5.0, z], [x + 5.0, 5.0, z + 3.0]], "search_time_s": 60.0}
    if artifacts is not None:
        d["artifacts"] = artifacts
    else:
        d["artifact_probability"] = prob
    return d


def _toy(sectors, passages, robots, horizon=3, capacity=1, time_limit=3600.0):
    data = {"format": "ctaf-scenario/1", "name": "toy", "description": "test",
            "mission": {"time_limit_s": time_limit, "planning_horizon": horizon,
                        "search_time_s": 60.0, "stay_time_s": 30.0},
            "base": {"sector": sectors[0]["id"], "position_m": [0.0, 0.0, 1.0]},
            "comms": {"model": "geometric", "range_m": 500.0, "line_of_sight": False},
            "supervisor": {"capacity": capacity},
            "detection": {"pass_probability": 0.0, "search_probability": 1.0},
            "sectors": sectors, "passages": passages,
            "robots": [{"id": f"{t}{k}", "type": t} for k, t in enumerate(robots)]}
    return parse_scenario(data, "toy")


@pytest.fixture(scope="module")
def urban():
    return _model(load_scenario("urban"))


@pytest.fixture(scope="module")
def big():
    """Urban with a 7-robot team (capacity 1)."""
    from ctaf.world.team import parse_team
    sc = load_scenario("urban")
    from ctaf.validation import tomllib
    from ctaf.world.scenario import resolve
    data = tomllib.loads(resolve("urban").read_text())
    data["robots"] = parse_team("legged:4,wheeled:2,flying:1")
    return _model(parse_scenario(data, sc.source))


# -- optimality on small missions ------------------------------------------------------
def test_goes_to_the_sector_with_the_artifact():
    # base m0 -- m1 (1 artifact) and m0 -- m2 (none): guided to m1 is optimal.
    sc = _toy([_sector("m0", 0, 0), _sector("m1", 10, 1), _sector("m2", -10, 0)],
              [{"between": ["m0", "m1"], "length_m": 10.0},
               {"between": ["m0", "m2"], "length_m": 10.0}], ["legged"])
    model = _model(sc)
    state = model.belief(model.initial_state())
    state = state._replace(coverage=(2, 0, 0))
    planner = DPWPlanner(model, DPWConfig(depth=3, n_iterations=300, leaf_value="none"))
    joint = planner.plan(state, np.random.default_rng(1))
    assert joint == (Action(GUIDED, 1),)
    # Q averages over the exploration below the root: positive, at most the optimum 1
    assert 0.5 < planner.last_info["best_q"] <= 1.0


def test_guides_over_the_hazard_instead_of_crossing_alone():
    # The only way to the artifact is a staircase: supervised crossing is safer.
    stairs = {"type": "stairs", "rise_m": 0.18, "run_m": 0.28, "steps": 22}
    sc = _toy([_sector("m0", 0, 0), _sector("m1", 10, 1)],
              [{"between": ["m0", "m1"], "length_m": 10.0, "hazard": stairs}], ["legged"])
    model = _model(sc)
    r = model.rules
    assert r.p_cross[0][0][1] > r.p_cross[0][0][0]
    state = model.belief(model.initial_state())._replace(coverage=(2, 0))
    planner = DPWPlanner(model, DPWConfig(depth=2, n_iterations=400, leaf_value="none"))
    assert planner.plan(state, np.random.default_rng(0)) == (Action(GUIDED, 1),)
    # its value is at most the supervised success probability (search finds it for sure)
    assert 0.5 < planner.last_info["best_q"] <= r.p_cross[0][0][1] + 1e-9


def test_searches_when_the_artifact_is_here():
    sc = _toy([_sector("m0", 0, 1), _sector("m1", 10, 0)],
              [{"between": ["m0", "m1"], "length_m": 10.0}], ["wheeled"])
    model = _model(sc)
    state = model.belief(model.initial_state())
    planner = DPWPlanner(model, DPWConfig(depth=2, n_iterations=200))
    assert planner.plan(state, np.random.default_rng(0)) == (SEARCH_ACTION,)


# -- widening ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [30, 120, 400])
def test_action_children_follow_k_n_alpha(big, n):
    cfg = DPWConfig(depth=2, n_iterations=n, k_action=2.0, alpha_action=0.5)
    state = big.belief(big.initial_state())._replace(
        coverage=(2, 0, 0, 0, 0, 0, 0), visited=0b11,
        robots=tuple(RobotState(1, 3, 0) for _ in range(7)))
    planner = DPWPlanner(big, cfg)
    planner.plan(state, np.random.default_rng(0))
    expected = 0
    for visits in range(n):
        if expected <= cfg.k_action * visits ** cfg.alpha_action:
            expected += 1
    got = len(planner.tree.s_children[planner.root])
    assert got == expected
    assert got == math.floor(cfg.k_action * (n - 1) ** 0.5) + 1


def test_state_children_follow_k_n_alpha(urban):
    cfg = DPWConfig(depth=1, n_iterations=300, k_state=1.5, alpha_state=0.4, k_action=0.5,
                    alpha_action=0.01)
    state = urban.belief(urban.initial_state())._replace(coverage=(2, 0, 0, 0, 0, 0, 0))
    planner = DPWPlanner(urban, cfg)
    planner.plan(state, np.random.default_rng(0))
    for a in planner.tree.s_children[planner.root]:
        n = planner.tree.a_N[a]
        assert len(planner.tree.a_out[a]) <= math.floor(cfg.k_state * max(n - 1, 0) ** 0.4) + 1
        assert sum(planner.tree.a_out_n[a]) == n  # reuses count (count_reuses)


@pytest.mark.parametrize("count_reuses", [True, False])
def test_outcome_weights_count_reuses_only_when_asked(urban, count_reuses):
    # With every fresh draw one step (no replay, no rollout), the outcome weights sum
    # to the steps when only fresh draws count (MCTS.jl), and to the visits when
    # reuses count too (the default).
    cfg = DPWConfig(n_iterations=300, k_state=1.0, alpha_state=0.2, rollout="none",
                    replay_transitions=False, count_reuses=count_reuses)
    planner = DPWPlanner(urban, cfg)
    planner.plan(urban.belief(urban.initial_state()), np.random.default_rng(0))
    weights = sum(sum(w) for w in planner.tree.a_out_n)
    assert planner.last_info["steps"] < sum(planner.tree.a_N)  # outcomes were reused
    assert weights == (sum(planner.tree.a_N) if count_reuses else planner.last_info["steps"])


# -- determinism, terminal root, reuse ----------------------------------------------------
def test_same_seed_same_decision(urban):
    state = urban.belief(urban.initial_state())
    cfg = DPWConfig(n_iterations=150)
    a = DPWPlanner(urban, cfg)
    b = DPWPlanner(urban, cfg)
    ja = a.plan(state, np.random.default_rng(7))
    jb = b.plan(state, np.random.default_rng(7))
    assert ja == jb
    assert a.root_summary()["children"] == b.root_summary()["children"]
    # config.seed is used when no generator is given
    assert DPWPlanner(urban, cfg).plan(state) == DPWPlanner(urban, cfg).plan(state)


@pytest.mark.parametrize("team", ["urban", "big"])
@pytest.mark.parametrize("keep_tree,prior", [(False, 0.0), (True, 0.0), (False, 1.0)])
def test_replaying_transitions_is_exact(team, keep_tree, prior, request):
    """Replay on or off: the same tree, draw for draw, with fewer generative steps
    (also with the frontier prior's arrival reward on the model)."""
    model = request.getfixturevalue(team)
    rng = np.random.default_rng(5)
    replayed = 0
    for k in range(4):
        state = model.belief(model.initial_state(rng))
        for _ in range(k):
            state, _, _ = model.step(state, naive_joint(model, state), rng)
        cfg = DPWConfig(n_iterations=150, depth=5, keep_tree=keep_tree, frontier_value=prior)
        on = DPWPlanner(model, cfg)
        off = DPWPlanner(model, cfg.with_options(replay_transitions=False))
        rng_on, rng_off = np.random.default_rng(k), np.random.default_rng(k)
        for _ in range(2 if keep_tree else 1):  # with keep_tree: replan in the kept subtree
            j_on, j_off = on.plan(state, rng_on), off.plan(state, rng_off)
            assert j_on == j_off
            assert on.root_summary()["children"] == off.root_summary()["children"]
            assert on.tree.a_out_n == off.tree.a_out_n and on.n_state_nodes == off.n_state_nodes
            assert on.last_info["steps"] + on.last_info["replayed_transitions"] \
                == off.last_info["steps"]
            assert off.last_info["replayed_transitions"] == 0
            replayed += on.last_info["replayed_transitions"]
            state, _, _ = model.step(state, j_on, np.random.default_rng(k))
            if model.is_terminal(state):
                break
    assert replayed > 0


def test_models_that_draw_elsewhere_are_stepped_not_replayed(urban):
    """Replay needs a model whose draws all go through its rules; others just step."""
    class OwnDraws:  # the same model, not declaring where its draws come from
        def __init__(self, model):
            self._model = model

        def __getattr__(self, name):
            if name == "draws_through_rules":
                raise AttributeError(name)
            return getattr(self._model, name)

    state = urban.belief(urban.initial_state())
    cfg = DPWConfig(n_iterations=100, depth=5)
    plain = DPWPlanner(OwnDraws(urban), cfg)
    replaying = DPWPlanner(urban, cfg)
    assert plain.plan(state, np.random.default_rng(1)) == \
        replaying.plan(state, np.random.default_rng(1))
    assert plain.last_info["replayed_transitions"] == 0
    assert replaying.last_info["replayed_transitions"] > 0


def test_terminal_root_answers_all_stay(urban):
    state = urban.belief(urban.initial_state())._replace(time_s=1e9)
    planner = DPWPlanner(urban, DPWConfig(n_iterations=10))
    fixed = {1: SEARCH_ACTION}
    joint = planner.plan(state, np.random.default_rng(0), fixed)
    assert joint == (STAY_ACTION, SEARCH_ACTION)
    assert planner.last_info["terminal"] is True
    assert planner.root_summary()["children"] == []


def test_tree_reuse_keeps_the_right_subtree(urban):
    cfg = DPWConfig(n_iterations=400, keep_tree=True)
    planner = DPWPlanner(urban, cfg)
    state = urban.belief(urban.initial_state())
    joint = planner.plan(state, np.random.default_rng(3))
    best = planner.best_action_node()
    assert planner.tree.a_joint[best] == joint
    # the most visited outcome of the chosen action becomes the next root
    outs = planner.tree.a_out[best]
    child = outs[int(np.argmax(planner.tree.a_out_n[best]))]
    nxt = planner.tree.s_state[child]
    before = {planner.tree.a_joint[a]: (planner.tree.a_N[a], planner.tree.a_Q[a])
              for a in planner.tree.s_children[child]}
    visits = planner.tree.s_N[child]
    planner._set_root(nxt, {})
    assert planner.tree.s_state[planner.root] == nxt
    after = {planner.tree.a_joint[a]: (planner.tree.a_N[a], planner.tree.a_Q[a])
             for a in planner.tree.s_children[planner.root]}
    assert after == before and planner.tree.s_N[planner.root] == visits
    assert state not in planner.tree.lookup  # the old root and its siblings were pruned
    planner.plan(nxt, np.random.default_rng(4))
    assert planner.tree.s_N[planner.root] == visits + cfg.n_iterations


def test_anytime_time_budget(urban):
    state = urban.belief(urban.initial_state())
    planner = DPWPlanner(urban, DPWConfig(n_iterations=10 ** 9, max_time=0.05))
    planner.plan(state, np.random.default_rng(0))
    assert planner.last_info["time_s"] < 1.0
    assert planner.last_info["iterations"] >= 1


def test_dump_tree(urban, tmp_path):
    import json
    planner = DPWPlanner(urban, DPWConfig(n_iterations=50))
    planner.plan(urban.belief(urban.initial_state()), np.random.default_rng(0))
    data = json.loads(planner.dump_tree(tmp_path / "tree.json").read_text())
    assert data["visits"] == 50
    assert sum(c["visits"] for c in data["children"]) == 50
    assert set(data["children"][0]["action"]) == {"legged1", "wheeled1"}
    assert all({"visits", "q"} <= set(c) for c in data["children"])


# -- supervisor constraint, 7 robots ---------------------------------------------------------
@pytest.mark.parametrize("capacity", [1, 2])
def test_supervisor_constraint_never_broken(big, capacity):
    model = big
    model.capacity = capacity
    try:
        rng = np.random.default_rng(0)
        sampler = JointActionSampler()
        for trial in range(40):
            locs = rng.integers(0, 5, size=7)
            visited = int(rng.integers(1, 128)) | 1
            for loc in locs:
                visited |= 1 << int(loc)
            state = model.belief(model.initial_state())._replace(
                visited=visited, robots=tuple(RobotState(int(loc), 3, 0) for loc in locs))
            fixed = {0: Action(GUIDED, model.rules.guided_targets(state, 0)[0])} \
                if trial % 2 else {}
            options = sampler.options(model, state, fixed)
            for _ in range(50):
                joint = sampler.sample(options, fixed, capacity, rng)
                assert model.is_legal(state, joint)
                assert all(joint[i] == a for i, a in fixed.items())
            planner = DPWPlanner(model, DPWConfig(n_iterations=40, depth=3))
            planner.plan(state, rng, fixed)
            for a in range(planner.n_action_nodes):
                assert sum(x.kind == GUIDED for x in planner.tree.a_joint[a]) <= capacity
            for a in planner.tree.s_children[planner.root]:
                assert model.is_legal(state, planner.tree.a_joint[a])
    finally:
        model.capacity = 1


@pytest.mark.parametrize("held_robots", [(), (0,), (0, 1)])
def test_sampling_shortcut_draws_what_the_general_sampler_draws(urban, held_robots):
    """With at most one robot choosing, sample() skips the robot order: same draws,
    same joints, generator left at the same place as the robot-by-robot path."""
    sampler = JointActionSampler()
    state = urban.belief(urban.initial_state())._replace(
        visited=0b11, robots=(RobotState(1, 3, 0), RobotState(1, 3, 0)))
    guided = Action(GUIDED, urban.rules.guided_targets(state, 0)[0])
    held = {i: (guided if i == 0 else SEARCH_ACTION) for i in held_robots}
    options = sampler.options(urban, state, held)
    assert len(options.free) == 2 - len(held_robots)
    general = list(options)  # a plain list takes the robot-by-robot path
    fast_rng, slow_rng = np.random.default_rng(3), np.random.default_rng(3)
    fast = [sampler.sample(options, held, 1, fast_rng) for _ in range(200)]
    slow = [sampler.sample(general, held, 1, slow_rng) for _ in range(200)]
    assert fast == slow
    assert fast_rng.random() == slow_rng.random()
    assert len(set(fast)) > 1 or len(held_robots) == 2


def test_count_joint_actions_matches_enumeration(urban):
    import itertools
    state = urban.belief(urban.initial_state())._replace(
        visited=0b11, robots=(RobotState(1, 3, 0), RobotState(1, 3, 0)))
    options = JointActionSampler().options(urban, state, {})
    legal = [j for j in itertools.product(*[o[0] for o in options])
             if sum(a.kind == GUIDED for a in j) <= 1]
    assert count_joint_actions(options, {}, 1) == len(legal)


def test_seven_robot_policy_runs_in_the_world(big):
    policy = make_policy("mcts", iterations=30)
    result = run_episode(big, policy, np.random.default_rng(0))
    assert result.decisions > 0 and 0 <= result.reward <= result.artifacts_total


# -- the belief: no leak beyond the frontier ---------------------------------------------------
def test_planner_map_stops_at_the_frontier(urban):
    visited = 0b11  # m0, m1
    view = restricted_model(urban, visited)
    adj = known_adjacency(urban, visited)
    # m4 (frontier) only connects back to m1; m4-m5 is not known yet
    assert [j for j, _ in adj[4]] == [1]
    assert adj[5] == () and adj[6] == ()
    assert view.rules.map.known_mask(0b10011) == 0b11111  # m4 visited in simulation
    assert urban.rules.map.known_mask(0b10011) == 0b111111  # the truth reveals m5
    assert urban.rules.adjacency[4] != view.rules.adjacency[4]


def test_planner_view_keeps_its_own_route_memo():
    """The rules' memos (coverage routes, idle actions, planner routes) are per map."""
    model = _model(load_scenario("urban"))
    view = restricted_model(model, 0b1)  # planning from the base: nothing else known
    s0 = model.belief(model.initial_state())
    state = s0._replace(visited=0b11, coverage=(2, 2, 0, 0, 0, 0, 0))  # both at the base
    rng = np.random.default_rng(0)
    assert model.rules.frontier_target(state, 0, rng) == (1, 0)  # truth: towards m1's side
    assert view.rules.frontier_target(state, 0, rng) is None  # the view knows no more
    fresh_view = restricted_model(model, 0b1)
    assert fresh_view.rules.frontier_target(state, 0, rng) is None
    assert model.rules.frontier_target(state, 0, rng) == (1, 0)
    # the idle robots' action memo too: at m1 the truth knows m1's far side, the view not
    at_m1 = state._replace(robots=(state.robots[0]._replace(location=1),) + state.robots[1:])
    truth = {a.target for a in model.rules.robot_actions(at_m1, 0) if a.kind == GUIDED}
    seen = {a.target for a in view.rules.robot_actions(at_m1, 0) if a.kind == GUIDED}
    assert seen == {0} and truth > seen
    assert {a.target for a in model.rules.robot_actions(at_m1, 0) if a.kind == GUIDED} == truth
    # and the planner's route memos (the leaf value's reach probabilities)
    from ctaf.planning.routes import reach_probabilities
    far = set(reach_probabilities(model, at_m1, 0))
    near = set(reach_probabilities(view, at_m1, 0))
    assert near < far and set(reach_probabilities(model, at_m1, 0)) == far


def test_policy_keeps_committed_robots_and_answers_idle_only(urban):
    policy = make_policy("mcts", iterations=60)
    policy.reset(urban, np.random.default_rng(0))
    state = urban.belief(urban.initial_state())
    out = policy.decide(state, [0], {1: Action(GUIDED, 1)}, np.random.default_rng(0))
    assert set(out) == {0}
    assert out[0].kind != GUIDED  # the supervisor is busy with robot 1


def test_registry():
    assert make_policy("naive").name == "naive"
    p = make_policy("mcts", iterations=12, depth=3, max_time=0.5, seed=4)
    assert isinstance(p, MCTSPolicy)
    assert (p.config.n_iterations, p.config.depth, p.config.max_time, p.config.seed) == \
        (12, 3, 0.5, 4)
    with pytest.raises(ValueError):
        make_policy("nope")
    with pytest.raises(ValueError):
        make_policy("mcts", bogus=1)


# -- decision quality ------------------------------------------------------------------
@pytest.mark.slow
def test_mcts_beats_naive_on_urban(urban):
    """Paired by episode seed; the 95% CI of the mean difference must lie above 0."""
    from ctaf.seeding import episode_rng
    n = 120
    diffs = []
    for k in range(n):
        a = run_episode(urban, make_policy("mcts", iterations=100), episode_rng(11, k))
        b = run_episode(urban, make_policy("naive"), episode_rng(11, k))
        diffs.append(a.reward - b.reward)
    d = np.asarray(diffs, float)
    half = 1.96 * d.std(ddof=1) / math.sqrt(n)
    assert d.mean() - half > 0, (d.mean(), half)


@pytest.mark.slow
def test_mcts_matches_supervision_in_reward_in_much_less_time(urban):
    """Table I's pattern against full supervision, paired by episode seed (200 episodes).

    Non-inferiority with a 5% margin: the paired 95% interval of the reward
    difference must reach -5% of supervision's mean reward, and the missions must be
    at least 20% shorter on average. Measured over 1000 paired episodes on each of five
    seeds, mcts earns about 1% less than supervision with the frontier prior (3% less
    without it; docs/planner-history.md); "no significant difference at 200 episodes" held on
    these seeds by 0.004 only before the prior, and broke under a calibration change
    within its noise. The primitive tree (``goal_options="off"``)
    gives missions 19% shorter on these episodes and fails; goal options give ~35%.
    """
    from ctaf.seeding import episode_rng
    n = 200
    d_reward, r_sup, t_mcts, t_sup = [], [], [], []
    for k in range(n):
        a = run_episode(urban, make_policy("mcts"), episode_rng(5, k))
        b = run_episode(urban, make_policy("supervision"), episode_rng(5, k))
        d_reward.append(a.reward - b.reward)
        r_sup.append(b.reward)
        t_mcts.append(a.mission_time_s)
        t_sup.append(b.mission_time_s)
    d = np.asarray(d_reward, float)
    half = 1.96 * d.std(ddof=1) / math.sqrt(n)
    assert d.mean() + half >= -0.05 * np.mean(r_sup), (d.mean(), half, np.mean(r_sup))
    assert np.mean(t_mcts) <= 0.8 * np.mean(t_sup), (np.mean(t_mcts), np.mean(t_sup))


# -- supervisor time, autonomy where safe, time-aware returns ---------------------------------
def _both_at_m1(model):
    return model.belief(model.initial_state())._replace(
        visited=0b11, coverage=(2, 2, 0, 0, 0, 0, 0),
        robots=(RobotState(1, 3, 0), RobotState(1, 3, 0)))


def test_only_feasible_root_action_respects_a_busy_supervisor(urban):
    # Robot 1 is being guided; robot 0's safe options are all guided moves or stay,
    # so the root has exactly one feasible joint action: robot 0 stays.
    cfg = DPWConfig(n_iterations=20, min_success=0.5, min_autonomous_success=0.9)
    planner = DPWPlanner(urban, cfg)
    fixed = {1: Action(GUIDED, 2)}
    joint = planner.plan(_both_at_m1(urban), np.random.default_rng(0), fixed)
    assert planner.last_info.get("forced")
    assert joint == (STAY_ACTION, Action(GUIDED, 2))
    assert urban.is_legal(_both_at_m1(urban), joint)


def test_hybrid_heuristic_uses_autonomy_only_where_safe(urban):
    from ctaf.mission.actions import FRONTIER_ACTION
    sampler = JointActionSampler(min_success=0.5, min_autonomous=0.9)
    at_m1 = _both_at_m1(urban)
    # at m1 the coverage policy may take the staircase or the rubble: no autonomy
    joint = sampler.hybrid_joint(urban, at_m1, {})
    assert FRONTIER_ACTION not in joint
    assert sum(a.kind == GUIDED for a in joint) == 1  # one supervisor, one guided robot
    # at the searched base the only way on is the plain corridor to m1: autonomy
    at_m0 = at_m1._replace(visited=0b1, coverage=(2, 0, 0, 0, 0, 0, 0),
                           robots=(RobotState(0, 3, 0), RobotState(0, 3, 0)))
    assert sampler.hybrid_joint(urban, at_m0, {}) == (FRONTIER_ACTION, FRONTIER_ACTION)


def test_half_life_discounts_rewards_by_mission_time(urban):
    state = urban.belief(urban.initial_state())
    plain = DPWPlanner(urban, DPWConfig(rollout="naive"))
    timed = DPWPlanner(urban, DPWConfig(rollout="naive", half_life_s=300.0))
    total, disc, last = plain.rollout(state, 8, np.random.default_rng(5))
    total_t, disc_t, last_t = timed.rollout(state, 8, np.random.default_rng(5))
    assert last_t == last and disc == 1.0
    assert disc_t == pytest.approx(0.5 ** ((last.time_s - state.time_s) / 300.0))
    # replay the same draws: each reward fades with the time at which it is reported
    rng = np.random.default_rng(5)
    s, expected = state, 0.0
    for _ in range(8):
        if urban.is_terminal(s):
            break
        s, r, _ = urban.step(s, naive_joint(urban, s), rng)
        expected += r * 0.5 ** ((s.time_s - state.time_s) / 300.0)
    assert total_t == pytest.approx(expected)
    assert total > 0 and total_t < total


def test_search_first_macro_leaves_a_sector_being_searched_to_the_planner(urban):
    policy = make_policy("mcts", iterations=20)
    policy.reset(urban, np.random.default_rng(0))
    plans = []
    plan = policy._plan
    policy._plan = lambda *args: plans.append(args) or plan(*args)
    state = urban.belief(urban.initial_state())  # both robots at the unsearched base
    assert policy.decide(state, [0], {}, np.random.default_rng(0)) == {0: SEARCH_ACTION}
    assert not plans  # the macro: search where coverage can rise, no planning
    policy.decide(state, [0], {1: SEARCH_ACTION}, np.random.default_rng(0))
    assert len(plans) == 1  # robot 1 is searching here: the planner decides


def test_guided_moves_cost_the_supervisors_command_time(urban):
    rules = urban.rules
    e = rules.passage_between[(0, 1)]
    assert rules.command_time == 60.0
    assert rules.move_time(0, e, True) == pytest.approx(rules.travel_time[0][e] + 60.0)
    assert rules.move_time(0, e, False) == pytest.approx(rules.travel_time[0][e])
    s = urban.initial_state(np.random.default_rng(0))._replace(coverage=(2,) + (0,) * 6)
    _, _, guided_s = step_until_idle(urban, s, (Action(GUIDED, 1), STAY_ACTION), 0,
                                     np.random.default_rng(0))
    from ctaf.mission.actions import FRONTIER_ACTION
    _, _, auto_s = step_until_idle(urban, s, (FRONTIER_ACTION, STAY_ACTION), 0,
                                   np.random.default_rng(0))
    travel = rules.travel_time[0][e]
    assert guided_s == pytest.approx(travel + 60.0)
    assert auto_s == pytest.approx(travel)
    # semi-Markov: the first step ends when the first robot is free (the stay)
    nxt, _, info = urban.step(s, (Action(GUIDED, 1), STAY_ACTION), np.random.default_rng(0))
    assert info.duration_s == pytest.approx(min(travel + 60.0, rules.stay_time))
    assert nxt.tasks[0] is not None and nxt.tasks[0].finish_s == pytest.approx(travel + 60.0)
    assert urban.robot_actions(nxt, 0) == [Action(GUIDED, 1)]  # it carries on


def test_large_teams_trust_autonomy_more(big, urban):
    config = DPWConfig(min_autonomous_success=0.9, large_team_size=3,
                       large_team_autonomous_success=0.5)
    assert config.for_team(7, 1).min_autonomous_success == 0.5
    assert config.for_team(7, 3).min_autonomous_success == 0.9   # 7 robots, 3 slots
    assert config.for_team(2, 1).min_autonomous_success == 0.9
    assert (big.n_robots, big.capacity) == (7, 1)
    assert DPWPlanner(big, config).sampler.min_autonomous == 0.5
    assert DPWPlanner(urban, config).sampler.min_autonomous == 0.9
    with pytest.raises(ValueError):
        DPWConfig(large_team_autonomous_success=1.5)


@pytest.mark.slow
# every hazard of an imported world is calibrated for every robot type
@pytest.mark.filterwarnings("error::ctaf.capability.calibration.CalibrationFallbackWarning")
def test_mcts_beats_naive_on_an_imported_subt_world_with_seven_robots():
    """final_event_07, 7 robots, one supervisor: paired episodes, same seeds."""
    from conftest import SUBT_DATA, require
    from ctaf.experiments.runner import EpisodeSpec, run_spec
    from ctaf.world.subt import import_subt
    dot = require(SUBT_DATA / "worlds" / "final_event" / "07" / "final_event_07.dot")
    data, _ = import_subt(dot, team="legged:4,wheeled:2,flying:1")
    scenario = parse_scenario(data, str(dot))
    assert len(scenario.robots) == 7 and scenario.supervisor_capacity == 1
    model = MissionModel(scenario, load_model())
    diffs = []
    for k in range(12):
        mcts = run_spec(scenario, EpisodeSpec("mcts", 0, k), model)["reward"]
        naive = run_spec(scenario, EpisodeSpec("naive", 0, k), model)["reward"]
        diffs.append(mcts - naive)
    diffs = np.array(diffs, dtype=float)
    half_width = 1.96 * diffs.std(ddof=1) / math.sqrt(len(diffs))
    assert diffs.mean() - half_width > 0, (diffs.mean(), half_width)


@pytest.mark.parametrize("team", ["urban", "big"])
def test_leaf_memo_key_holds_everything_the_potential_reads(team, request):
    """States with one potential_key have one potential; the key drops the clock,
    tasks and score, so states that differ only there share a memo entry."""
    from ctaf.planning.value import potential, potential_key
    model = request.getfixturevalue(team)
    planner = DPWPlanner(model, DPWConfig(n_iterations=300, depth=5))
    root = model.belief(model.initial_state())
    planner.plan(root, np.random.default_rng(1))
    groups: dict = {}
    for state in planner.tree.s_state:
        groups.setdefault(potential_key(model, state), []).append(state)
    shared = 0
    for key, states in groups.items():
        values = {potential(model, s, 0b1110, 0.7) for s in states}
        assert len(values) == 1, key
        shared += len({(s.time_s, s.tasks, s.reported) for s in states}) > 1
    assert shared > 0  # some states differing in clock, tasks or score share a key
