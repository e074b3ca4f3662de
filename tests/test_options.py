"""Goal options: routes, primitive translation, option steps, goal sampling."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ctaf.capability.defaults import load_model
from ctaf.mission.actions import (FRONTIER_ACTION, GUIDED, SEARCH, SEARCH_ACTION, STAY_ACTION,
                                  Action)
from ctaf.mission.model import MissionModel
from ctaf.mission.state import FAILED, MOBILE, PERCEIVING, RobotState, Task
from ctaf.planning.config import DPWConfig
from ctaf.planning.mcts import DPWPlanner
from ctaf.planning.options import GOTO, HOLD_GOAL, Goal, GoalSampler, OptionModel
from ctaf.planning.routes import guided_time_to, routes
from ctaf.planning.registry import make_policy
from ctaf.planning.value import potential, potential_key
from ctaf.sim.world import run_episode
from ctaf.world.scenario import load_scenario

M0, M1, M2, M3, M4, M5, M6 = range(7)
LEGGED, WHEELED = 0, 1


@pytest.fixture(scope="module")
def urban():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return MissionModel(load_scenario("urban"), load_model())


@pytest.fixture(scope="module")
def options(urban):
    return OptionModel(urban, autonomy=0.9, min_success=0.5)


def _at(urban, locations, visited, coverage=None, tasks=None):
    """A belief state with the robots at ``locations``."""
    state = urban.belief(urban.initial_state())
    robots = tuple(RobotState(loc, MOBILE | PERCEIVING, 0) for loc in locations)
    cov = coverage or tuple(1 if visited >> s & 1 else 0 for s in range(7))
    return state._replace(robots=robots, visited=visited, coverage=cov,
                          tasks=tasks or (None,) * len(locations))


def test_routes_follow_the_best_supervised_path(urban):
    rules = urban.rules
    visited = 1 << M0 | 1 << M1 | 1 << M4
    table = routes(rules, LEGGED, M0, visited, 0, 0.5)
    p, hops, first, passage = table[M5]
    assert (hops, first) == (3, M1)
    assert rules.passage_ends[passage] == (M0, M1)
    expected = rules.p_cross[LEGGED][0][1] * rules.p_cross[LEGGED][3][1] * \
        rules.p_cross[LEGGED][4][1]
    assert p == pytest.approx(expected)
    # the wheeled robot cannot take the stairs (supervised p ~ 0 < min_success)
    assert M4 not in routes(rules, WHEELED, M0, visited, 0, 0.5)
    assert M5 not in routes(rules, WHEELED, M0, visited, 0, 0.5)
    # a collapsed passage closes the route
    assert M5 not in routes(rules, LEGGED, M0, visited, 1 << 3, 0.5)


def test_primitive_uses_autonomy_only_on_a_sure_safe_hop(urban, options):
    visited = 1 << M0 | 1 << M1
    searched = (2, 2, 0, 0, 0, 0, 0)
    state = _at(urban, [M1, M1], visited, searched)
    # m2 is safe, but the coverage policy picks among m2, m3, m4 at random: guided
    assert options.primitive(state, LEGGED, Goal(GOTO, M2), True) == Action(GUIDED, M2)
    # the stairs are a hazard: guided, or wait while the supervisor is busy
    assert options.primitive(state, LEGGED, Goal(GOTO, M4), True) == Action(GUIDED, M4)
    assert options.primitive(state, LEGGED, Goal(GOTO, M4), False) == STAY_ACTION
    # from m0 the only fresh neighbour is m1, over a safe passage: frontier-seeking
    start = _at(urban, [M0, M0], 1 << M0, (2, 0, 0, 0, 0, 0, 0))
    assert options.primitive(start, WHEELED, Goal(GOTO, M1), True) == FRONTIER_ACTION
    # a sector on the way that can still be searched is searched first
    unsearched = _at(urban, [M1, M1], visited, (2, 1, 0, 0, 0, 0, 0))
    assert options.primitive(unsearched, LEGGED, Goal(GOTO, M4), True) == SEARCH_ACTION
    assert options.primitive(unsearched, LEGGED, Goal(GOTO, M4), True,
                             searching=1 << M1) == Action(GUIDED, M4)
    assert options.primitive(state, LEGGED, HOLD_GOAL, True) == STAY_ACTION


def test_goals_skip_searched_and_teammate_searched_sectors(urban, options):
    visited = 1 << M0 | 1 << M1
    search_m1 = Task(SEARCH, -1, -1, 200.0)
    state = _at(urban, [M1, M1], visited, (2, 1, 0, 0, 0, 0, 0), tasks=(None, search_m1))
    legged = options.goals(state, LEGGED)
    assert Goal(GOTO, M1) not in legged  # the wheeled robot is searching it
    assert Goal(GOTO, M0) not in legged  # searched already
    assert {Goal(GOTO, M2), Goal(GOTO, M3), Goal(GOTO, M4)} <= set(legged)
    assert HOLD_GOAL not in legged  # hold only when there is nothing to do
    assert Goal(GOTO, M4) not in options.goals(state, WHEELED)
    done = _at(urban, [M0, M0], 0b1111111, (2,) * 7)
    assert options.goals(done, LEGGED) == [HOLD_GOAL]


def test_option_step_runs_primitive_steps_until_a_goal_is_done(urban, options):
    start = _at(urban, [M0, M0], 1 << M0, (2, 0, 0, 0, 0, 0, 0))
    goals = (Goal(GOTO, M1), HOLD_GOAL)
    state, reward, info = options.step(start, goals, np.random.default_rng(5))
    assert state.robots[LEGGED].location == M1 and state.coverage[M1] == 2
    assert options.done(state, LEGGED, goals[0])
    # the same draws, replayed primitive step by primitive step, give the same state
    rng = np.random.default_rng(5)
    manual = start
    total = 0.0
    while not (manual.robots[LEGGED].location == M1 and manual.coverage[M1] == 2
               and manual.tasks[LEGGED] is None):
        manual, r, _ = urban.step(manual, options.joint(manual, goals), rng)
        total += r
    assert manual == state and total == reward
    assert info.duration_s == pytest.approx(state.time_s - start.time_s)


def test_option_step_keeps_the_supervisor_constraint(urban, options):
    state = _at(urban, [M1, M1], 1 << M0 | 1 << M1, (2, 2, 0, 0, 0, 0, 0))
    joint = options.joint(state, (Goal(GOTO, M4), Goal(GOTO, M3)))
    assert sum(a.kind == GUIDED for a in joint) == urban.capacity
    busy = state._replace(tasks=(None, Task(GUIDED, M2, 1, 100.0)))
    assert options.joint(busy, (Goal(GOTO, M4), Goal(GOTO, M3)))[LEGGED] == STAY_ACTION
    # a robot not deployed yet does not take the supervisor from one that is
    original = options.rules.start_time
    options.rules.start_time = (1e6,) + original[1:]  # the legged robot deploys later
    try:
        joint = options.joint(state, (Goal(GOTO, M4), Goal(GOTO, M3)))
    finally:
        options.rules.start_time = original
    assert joint[LEGGED] == STAY_ACTION and joint[WHEELED] == Action(GUIDED, M3)


def test_sampled_joint_goals_do_not_share_targets(urban, options):
    sampler = GoalSampler()
    state = _at(urban, [M1, M1], 1 << M0 | 1 << M1, (2, 2, 0, 0, 0, 0, 0))
    opts = sampler.options(options, state, {})
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(200):
        joint = sampler.sample(opts, {}, 1, rng)
        assert joint[LEGGED] != joint[WHEELED]
        seen.add(joint)
    assert len(seen) >= 4  # several assignments are proposed
    # the supervision heuristic sends the two robots to different sectors
    best = sampler.heuristic(options, state, {}, "supervision")
    assert best[LEGGED].kind == GOTO and best[WHEELED].kind == GOTO
    assert best[LEGGED].target != best[WHEELED].target


def test_frontier_value_counts_until_a_robot_reaches_the_frontier(urban):
    visited = 1 << M0 | 1 << M1
    state = _at(urban, [M1, M1], visited, (2, 2, 0, 0, 0, 0, 0))
    frontier = 1 << M4
    base = potential(urban, state)
    # only the legged robot can take the stairs to m4: its supervised success
    p = urban.rules.p_cross[LEGGED][3][1]
    assert potential(urban, state, frontier, 1.0) - base == pytest.approx(p)
    # reached: the prior was paid on arrival (FrontierPrior), the leaf drops it
    there = state._replace(robots=(RobotState(M4, MOBILE | PERCEIVING, 0), state.robots[1]),
                           visited=visited | 1 << M4)
    assert potential(urban, there, frontier, 1.0) == pytest.approx(potential(urban, there))
    # losing the legged robot, the only one able, loses it too
    lost = state._replace(robots=(RobotState(M1, 4, 0), state.robots[1]))
    assert potential(urban, lost, frontier, 1.0) == pytest.approx(potential(urban, lost), abs=1e-4)


def test_cargo_counts_only_if_it_can_be_brought_home_in_time(urban):
    rules = urban.rules
    visited = 1 << M0 | 1 << M1 | 1 << M4 | 1 << M5 | 1 << M6
    state = _at(urban, [M6, M0], visited)
    carrier = state._replace(robots=(RobotState(M6, MOBILE | PERCEIVING, 2), state.robots[1]))
    base_mask = rules.comms.tables(state.comms)[1]
    assert not base_mask >> M6 & 1 and base_mask >> M5 & 1  # m6 is out of radio range
    # the quickest guided way home is the one hop to m5: its travel plus the command
    passage = rules.passage_between[(M6, M5)]
    way_home = rules.travel_time[LEGGED][passage] + rules.command_time
    assert guided_time_to(rules, LEGGED, M6, visited, 0, base_mask) == pytest.approx(way_home)
    cargo = 2 * rules.p_cross[LEGGED][passage][1]
    in_time = carrier._replace(time_s=rules.time_limit - way_home - 1.0)
    too_late = carrier._replace(time_s=rules.time_limit - way_home + 1.0)
    assert potential(urban, carrier) - potential(urban, state) == pytest.approx(cargo)
    assert potential(urban, in_time) == pytest.approx(potential(urban, carrier))
    assert potential(urban, too_late) == pytest.approx(potential(urban, in_time) - cargo)
    # the leaf memo tells the two apart, and only by that
    assert potential_key(urban, in_time) == potential_key(urban, carrier)
    assert potential_key(urban, too_late) != potential_key(urban, in_time)


def test_cargo_goes_home_through_the_teams_relays(urban):
    """The leaf's radio range is the rules' own (``Rules.reach``): base plus relays."""
    rules = urban.rules
    visited = 1 << M0 | 1 << M1 | 1 << M4 | 1 << M5 | 1 << M6
    links, base_mask = rules.comms.tables(0)
    assert not base_mask >> M6 & 1 and links[M5] >> M6 & 1  # m5 relays m6
    p_home = rules.p_cross[LEGGED][rules.passage_between[(M6, M5)]][1]

    def cargo_value(relay_status):
        state = _at(urban, [M6, M5], visited)
        relay = RobotState(M5, relay_status, 0)
        empty = state._replace(robots=(state.robots[0], relay))
        full = empty._replace(robots=(RobotState(M6, MOBILE | PERCEIVING, 2), relay))
        return potential(urban, full) - potential(urban, empty)
    assert cargo_value(MOBILE | PERCEIVING) == pytest.approx(2.0)  # in range through m5
    assert cargo_value(FAILED) == pytest.approx(2 * p_home)  # no relay: cross to m5


def test_frontier_prior_pays_per_robot_arriving_where_none_had_been(urban):
    from ctaf.planning.belief import FrontierPrior
    prior = FrontierPrior(urban, 0.7)
    state = _at(urban, [M1, M1], 1 << M0 | 1 << M1, (2, 2, 0, 0, 0, 0, 0))
    joint = (Action(GUIDED, M4), FRONTIER_ACTION)  # legged down the stairs, wheeled on
    paid = 0
    for seed in range(20):
        sp, r, _ = urban.step(state, joint, np.random.default_rng(seed))
        sp2, r2, _ = prior.step(state, joint, np.random.default_rng(seed))
        assert sp2 == sp
        new = sp.visited & ~state.visited
        arrived = sum(1 for rb in sp.robots if new >> rb.location & 1)
        assert r2 - r == pytest.approx(0.7 * arrived)
        paid += arrived > 0
    assert paid > 0

    class ArriveTogether:  # both robots reach m2 in one step
        rules, n_robots, capacity = urban.rules, urban.n_robots, urban.capacity

        def step(self, s, action, rng):
            robots = tuple(rb._replace(location=M2) for rb in s.robots)
            return s._replace(robots=robots, visited=s.visited | 1 << M2), 0.0, {}
    assert FrontierPrior(ArriveTogether(), 0.7).step(state, joint, None)[1] \
        == pytest.approx(1.4)  # each robot there can push on past it
    config = DPWConfig(frontier_value=1.0, large_team_frontier_value=0.0)
    assert config.for_team(7, 1).frontier_value == 0.0
    assert config.for_team(2, 1).frontier_value == 1.0


def test_large_team_frontier_value_is_the_unlocated_artifacts_per_frontier(tmp_path,
                                                                           prior_model):
    """a-b-c-d with 1 and 2 artifacts in b and c, 3 announced: from a, b is the one
    frontier and holds 1 of them, so 2 lie past it; from b, c is the frontier and
    holds both. The planner takes that value at each root, for large teams only."""
    from conftest import MINIMAL, SECTOR_D, write_toml
    from ctaf.planning.belief import (FrontierPrior, frontier_value_from_count,
                                      unlocated_per_frontier)
    text = MINIMAL + SECTOR_D
    model = MissionModel(load_scenario(write_toml(tmp_path, text)), prior_model)
    a, b, c, d = range(4)
    start = model.initial_state(np.random.default_rng(0))
    assert unlocated_per_frontier(model, start) == pytest.approx(2.0)
    at_b = start._replace(robots=(start.robots[0]._replace(location=b),),
                          visited=1 << a | 1 << b)
    assert unlocated_per_frontier(model, at_b) == 0.0  # c holds the other two
    carried = at_b._replace(robots=(at_b.robots[0]._replace(unreported=1),),
                            remaining=(0, 0, 2, 0))
    assert unlocated_per_frontier(model, carried) == 0.0  # found, not lost from view
    at_c = carried._replace(robots=(carried.robots[0]._replace(location=c),),
                            visited=1 << a | 1 << b | 1 << c, remaining=(0, 0, 0, 0), reported=2)
    assert unlocated_per_frontier(model, at_c) == 0.0  # 1 carried + 2 reported
    config = DPWConfig(n_iterations=20, depth=2, large_team_size=1,
                       large_team_frontier_from_count=True)
    planner = DPWPlanner(model, config)
    planner.plan(start, np.random.default_rng(0))
    assert planner.frontier_value == pytest.approx(2.0)
    limit = model.rules.time_limit
    for share in (0.5, 0.1, 0.0):  # faded by the time left
        later = start._replace(time_s=limit * (1.0 - share))
        assert frontier_value_from_count(model, later) == pytest.approx(2.0 * share)
    halfway = start._replace(time_s=limit / 2)
    probe = DPWPlanner(model, config)
    probe.plan(halfway, np.random.default_rng(0))
    assert probe.frontier_value == pytest.approx(1.0)
    assert isinstance(planner.model, FrontierPrior) and planner.model.value == pytest.approx(2.0)
    planner.plan(at_b, np.random.default_rng(0))
    assert planner.frontier_value == 0.0 and planner.model is model
    small = DPWPlanner(model, config.with_options(large_team_size=2))
    small.plan(start, np.random.default_rng(0))
    assert small.frontier_value == 0.0  # not a large team: the config's own value


def test_the_frontier_prior_pays_only_for_sectors_autonomy_enters_safely(urban):
    """With safe_entry 0.9 the prior pays for a sector only when the robot arriving
    could have entered it on its own at >= 0.9 through a passage the belief knows; the
    planner's leaf counts only such frontier sectors (large teams only)."""
    from ctaf.planning.belief import FrontierPrior, restricted_model
    visited = 1 << M0 | 1 << M1
    view = restricted_model(urban, visited)
    state = _at(urban, [M1, M1], visited, (2, 2, 0, 0, 0, 0, 0))
    safe, every = FrontierPrior(view, 0.7, 0.9), FrontierPrior(view, 0.7)
    assert safe.safe_for(WHEELED, M2) and not safe.safe_for(LEGGED, M4)  # the stairs, 0.71
    assert not safe.safe_for(LEGGED, M3) and not safe.safe_for(WHEELED, M3)  # the rubble
    assert FrontierPrior(urban, 0.7, 0.9).safe_for(LEGGED, M4)  # the truth knows m4-m5
    unpaid = 0
    for seed in range(20):
        s = state
        joint = (Action(GUIDED, M4), FRONTIER_ACTION)  # legged down the stairs, wheeled on
        for _ in range(4):  # until the legged robot's guided crossing ends
            sp, r_every, _ = every.step(s, joint, np.random.default_rng(seed))
            sp2, r_safe, _ = safe.step(s, joint, np.random.default_rng(seed))
            assert sp2 == sp
            new = sp.visited & ~s.visited
            arrived = [(i, rb.location) for i, rb in enumerate(sp.robots)
                       if new >> rb.location & 1]
            paid = sum(1 for i, k in arrived if safe.safe_for(i, k))
            assert r_safe == pytest.approx(r_every - 0.7 * (len(arrived) - paid))
            unpaid += sp.robots[LEGGED].location == M4 and new >> M4 & 1
            s, joint = sp, (STAY_ACTION, STAY_ACTION)
            if sp.tasks[LEGGED] is None:
                break
    assert unpaid > 0  # the legged robot reached m4: the plain prior paid, this one not
    config = DPWConfig(n_iterations=20, depth=2, frontier_value=0.7, large_team_size=1,
                       large_team_frontier_safe_entry=0.9)
    planner = DPWPlanner(view, config)
    planner.plan(state, np.random.default_rng(0))
    assert planner.root_frontier == 1 << M2
    small = DPWPlanner(view, config.with_options(large_team_size=3))
    small.plan(state, np.random.default_rng(0))
    assert small.root_frontier == 1 << M2 | 1 << M3 | 1 << M4  # not a large team


def test_a_large_team_never_idles_where_autonomy_is_safe(urban):
    """With no_idle_success 0.9, stay leaves the choices (and the heuristic joints) of
    an idle robot whose frontier moves are all that safe on its own, and only there."""
    from ctaf.planning.joint_actions import JointActionSampler
    start = _at(urban, [M0, M0], 1 << M0)  # frontier-seeking: m0 -> m1, 0.99 on its own
    crossroads = _at(urban, [M1, M0], 1 << M0 | 1 << M1, (2, 2, 0, 0, 0, 0, 0))
    assert min(urban.rules.p_cross[LEGGED][e][0] for _, e in
               urban.rules.frontier_moves(crossroads, LEGGED)) < 0.9  # the rubble, the stairs

    def stays(sampler, state):
        choices = sampler.options(urban, state, sampler.fixed_at(urban, state, {}))
        return [STAY_ACTION in entry[0] for entry in choices]
    plain, eager = JointActionSampler(), JointActionSampler(no_idle_success=0.9)
    assert stays(plain, start) == [True, True]
    assert stays(eager, start) == [False, False]
    assert stays(eager, crossroads) == [True, False]  # m0's robot still has m1 to go to
    for kind in eager.stages:
        joint = eager.heuristic(urban, start, eager.fixed_at(urban, start, {}), kind)
        assert STAY_ACTION not in joint, kind


def test_a_large_team_prices_its_robots_from_the_announced_count(tmp_path, prior_model):
    """future_per_robot: the announced artifacts neither reported nor carried, per robot
    that can move, faded by the time left; the planner takes it for large teams only."""
    from conftest import MINIMAL, write_toml
    from ctaf.planning.belief import future_per_robot
    from ctaf.planning.registry import DEFAULT_MCTS
    model = MissionModel(load_scenario(write_toml(tmp_path, MINIMAL)), prior_model)
    start = model.initial_state(np.random.default_rng(0))
    assert future_per_robot(model, start) == pytest.approx(3.0)  # b's 1 and c's 2
    later = start._replace(time_s=1000.0, reported=1,
                           robots=(start.robots[0]._replace(unreported=1),))
    assert future_per_robot(model, later) == pytest.approx(0.5)  # 1 left, half the time
    lost = later._replace(robots=(later.robots[0]._replace(status=FAILED),))
    assert future_per_robot(model, lost) == 0.0
    config = DEFAULT_MCTS.with_options(n_iterations=20, depth=2, goal_options="off",
                                       large_team_no_idle_success=0.9,
                                       large_team_robot_value_from_count=0.25)
    small = DPWPlanner(model, config)
    small.plan(start, np.random.default_rng(0))
    assert small.robot_value == 0.0 and small.sampler.no_idle_success == 0.0
    large = DPWPlanner(model, config.with_options(large_team_size=1))
    large.plan(start, np.random.default_rng(0))
    assert large.robot_value == pytest.approx(0.25 * 3.0)
    assert large.sampler.no_idle_success == 0.9
    large.plan(later, np.random.default_rng(0))
    assert large.robot_value == pytest.approx(0.25 * 0.5)


def test_goal_planner_is_deterministic_and_returns_goals(urban, options):
    config = DPWConfig(n_iterations=80, depth=4, goal_options="on", rollout="hybrid")
    state = _at(urban, [M1, M1], 1 << M0 | 1 << M1, (2, 2, 0, 0, 0, 0, 0))
    plans = []
    for _ in range(2):
        planner = DPWPlanner(options, config, GoalSampler())
        plans.append(planner.plan(state, np.random.default_rng(3)))
    assert plans[0] == plans[1]
    assert all(isinstance(g, Goal) for g in plans[0])
    assert plans[0][LEGGED] != plans[0][WHEELED]
    summary = planner.root_summary()  # the tree dump names goals by sector
    labels = {v for child in summary["children"] for v in child["action"].values()}
    assert labels and all(v == "hold" or v.startswith("goto->m") for v in labels)
    assert sum(c["visits"] for c in summary["children"]) == 80


def test_goal_option_policy_answers_primitive_actions_in_the_world(urban):
    policy = make_policy("mcts", iterations=40)
    result = run_episode(urban, policy, np.random.default_rng(2))
    assert policy.goal_options and isinstance(policy.planner.sampler, GoalSampler)
    assert result.decisions > 0 and 0 <= result.reward <= result.artifacts_total
    policy.reset(urban, np.random.default_rng(0))
    state = urban.belief(urban.initial_state())
    out = policy.decide(state, [0], {1: Action(GUIDED, 1)}, np.random.default_rng(0))
    assert set(out) == {0} and out[0].kind != GUIDED  # the supervisor is taken


def test_goal_option_policy_handles_timed_events_and_late_deployment():
    """A collapse, a sensor failure and a late robot: the policy replans and never
    moves over the collapsed stairs once they are gone."""
    from ctaf.validation import tomllib

    from ctaf.world.scenario import parse_scenario, resolve
    data = tomllib.loads(resolve("urban").read_text())
    data["robots"][1]["start_s"] = 60.0
    data["events"] = [
        {"time_s": 150.0, "kind": "collapse", "passage": ["m1", "m4"]},
        {"time_s": 250.0, "kind": "perception_failure", "robot": "wheeled1"}]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = MissionModel(parse_scenario(data, "urban+events"), load_model())
    rules = model.rules
    for k in range(6):
        policy = make_policy("mcts", iterations=40)
        asked = []

        def checked(state, idle, committed, rng, _decide=policy.decide, _asked=asked):
            out = _decide(state, idle, committed, rng)
            for i, a in out.items():  # never a guided move over a collapsed passage
                if a.kind == GUIDED:
                    e = rules.passage_between[(state.robots[i].location, a.target)]
                    assert not state.collapsed >> e & 1, (state.time_s, i, a)
                    _asked.append(state.collapsed)
            return out
        policy.decide = checked
        result = run_episode(model, policy, np.random.default_rng(k), record=True)
        assert policy.goal_options and 0 <= result.reward <= result.artifacts_total
        assert any(asked) or result.robot_failures  # it went on guiding after the collapse
        wheeled = [e for e in result.log if e["robot"] == "wheeled1"]
        assert wheeled[0]["action"] == "deploy" and wheeled[0]["t"] == pytest.approx(60.0)
        found_blind = [e for e in wheeled if e["t"] > 250.0 + 1e-9
                       and e["outcome"].startswith("found") and e["outcome"] != "found 0"]
        assert not found_blind  # a robot without perception finds nothing
