"""Joint, order-free decisions in the SimPy world, and failures at a rate."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from ctaf.capability.defaults import load_model
from ctaf.experiments.formations import team_scenario
from ctaf.experiments.runner import run_episodes
from ctaf.mission.actions import GUIDED, STAY_ACTION, Action
from ctaf.mission.model import MissionModel
from ctaf.mission.rules import MOBILITY_FAILURE, PERCEPTION_FAILURE
from ctaf.mission.state import MOBILE, PERCEIVING
from ctaf.planning.assignment import assign
from ctaf.planning.baselines import FullSupervision, NaiveAutonomy
from ctaf.planning.policy import Policy
from ctaf.seeding import episode_rng
from ctaf.sim.world import run_episode
from ctaf.world.scenario import Event, load_scenario

ROW_KEYS = ("reward", "robot_failures", "mission_time_s", "explored_fraction",
            "decisions", "supervised_actions")


@pytest.fixture(scope="module")
def urban():
    return load_scenario("urban")


def with_rates(scenario, **rates):
    robots = tuple(replace(r, capability=r.capability.with_params(**rates))
                   for r in scenario.robots)
    return replace(scenario, robots=robots)


@pytest.mark.parametrize("policy", ["naive", "supervision", "random"])
def test_a_team_listed_in_any_order_runs_the_same_episodes(urban, policy):
    runs = [run_episodes(team_scenario(urban, spec), policy, 25, 3, progress=False)
            for spec in ("legged:2,wheeled:1", "wheeled:1,legged:2",
                         "legged:1,wheeled:1,legged:1")]
    for other in runs[1:]:
        assert [[r[k] for k in ROW_KEYS] for r in other] == \
            [[r[k] for k in ROW_KEYS] for r in runs[0]]


class _Spy(NaiveAutonomy):
    def reset(self, model, rng):
        super().reset(model, rng)
        self.calls = []

    def decide(self, state, idle, committed, rng):
        self.calls.append((state.time_s, list(idle)))
        return super().decide(state, idle, committed, rng)


def test_robots_free_at_one_instant_are_decided_together(urban):
    scenario = team_scenario(urban, "wheeled:2,legged:1")
    model = MissionModel(scenario, load_model())
    spy = _Spy()
    run_episode(model, spy, episode_rng(0, 0))
    first_time, first_idle = spy.calls[0]
    assert first_time == 0.0 and sorted(first_idle) == [0, 1, 2]
    times = [t for t, _ in spy.calls]
    assert len(times) == len(set(times)), "one decision epoch per instant"


class _AllGuided(Policy):
    """Every free robot asks for a guided move at the start; the queue favours one."""

    def __init__(self, favourite: str):
        self.favourite = favourite

    def decide(self, state, idle, committed, rng):
        rules = self.model.rules
        if state.time_s > 0:
            return {i: STAY_ACTION for i in idle}
        return {i: Action(GUIDED, rules.guided_targets(state, i)[0]) for i in idle}

    def queue_priority(self, state, i, action):
        return 1.0 if self.model.rules.robot_ids[i] == self.favourite else 0.0


@pytest.mark.parametrize("favourite", ["legged1", "wheeled1"])
def test_the_supervisor_serves_by_value_not_by_list_position(urban, favourite):
    for spec in ("legged:1,wheeled:1", "wheeled:1,legged:1"):
        model = MissionModel(team_scenario(urban, spec), load_model())
        result = run_episode(model, _AllGuided(favourite), episode_rng(0, 1), record=True)
        guided = [e for e in result.log if e["action"].startswith("guided")]
        assert guided[0]["robot"] == favourite
        assert guided[1]["t"] > guided[0]["t"]  # the other one waited its turn


def test_assignment_is_joint_not_first_come():
    # robot 0 would grab sector 5 first come; jointly, 0 takes 6 and 1 takes 5
    values = {0: {5: 1.0, 6: 0.9}, 1: {5: 0.8}}
    assert assign([0, 1], values) == {0: 6, 1: 5}
    assert assign([1, 0], values) == {0: 6, 1: 5}
    assert assign([0], {0: {3: 0.0}}) == {}


def test_supervision_sends_the_robots_apart_jointly(urban):
    model = MissionModel(team_scenario(urban, "legged:2"), load_model())
    sup = FullSupervision()
    sup.reset(model, np.random.default_rng(0))
    state = model.belief(model.initial_state(np.random.default_rng(0)))
    plan = sup.assign(state, [0, 1], set())
    goals = [goal for _, goal, _ in plan.values()]
    assert len(set(goals)) == 2 and -1 not in goals


def test_rates_at_zero_change_nothing(urban):
    zero = with_rates(urban, perception_failure_rate_per_h=0.0, mobility_failure_rate_per_h=0.0)
    for policy in ("naive", "supervision"):
        a = run_episodes(urban, policy, 20, 1, progress=False)
        b = run_episodes(zero, policy, 20, 1, progress=False)
        assert [[r[k] for k in ROW_KEYS] for r in a] == [[r[k] for k in ROW_KEYS] for r in b]


def test_the_mdp_draws_failures_with_the_law_the_world_uses(urban):
    rules = MissionModel(with_rates(urban, mobility_failure_rate_per_h=1.8,
                                    perception_failure_rate_per_h=0.9), load_model()).rules
    rng = np.random.default_rng(5)
    delays = [rules.failure_delay(0, MOBILITY_FAILURE, rng) for _ in range(4000)]
    assert stats.kstest(delays, "expon", args=(0, 2000.0)).pvalue > 0.001
    for kind, seconds in ((MOBILITY_FAILURE, 600.0), (PERCEPTION_FAILURE, 1200.0)):
        p = rules.failure_probability(0, kind, seconds)
        assert p == pytest.approx(float(np.mean(np.array(delays) * (
            1.0 if kind == MOBILITY_FAILURE else 2.0) <= seconds)), abs=0.03)
    state = MissionModel(rules.scenario, load_model()).initial_state(rng)
    lost = blind = 0
    n = 3000
    for _ in range(n):
        s = rules.random_failures(state, 0.0, 600.0, rng)
        lost += not s.robots[0].status & MOBILE
        blind += s.robots[0].status & MOBILE and not s.robots[0].status & PERCEIVING
    p_lost = rules.failure_probability(0, MOBILITY_FAILURE, 600.0)
    p_blind = (1 - p_lost) * rules.failure_probability(0, PERCEPTION_FAILURE, 600.0)
    assert stats.binomtest(lost, n, p_lost).pvalue > 0.001
    assert stats.binomtest(int(blind), n, p_blind).pvalue > 0.001


def test_the_planner_model_knows_the_rates(urban):
    model = MissionModel(with_rates(urban, mobility_failure_rate_per_h=3600.0), load_model())
    state = model.initial_state(np.random.default_rng(0))
    joint = tuple(STAY_ACTION for _ in range(model.n_robots))
    s, _, info = model.step(state, joint, np.random.default_rng(1))
    # 30 s of stay at one failure per second: every robot is lost
    assert info.failures == model.n_robots


@pytest.mark.parametrize("kind", ["perception", "mobility"])
def test_failures_in_the_log_come_at_the_configured_rate(urban, kind):
    rate_per_h = 4.0
    scenario = with_rates(team_scenario(urban, "legged:1,wheeled:1"),
                          **{f"{kind}_failure_rate_per_h": rate_per_h})
    model = MissionModel(scenario, load_model())
    count, exposure = 0, 0.0
    for k in range(150):
        result = run_episode(model, NaiveAutonomy(), episode_rng(9, k), record=True)
        end = result.mission_time_s
        for rid in ("legged1", "wheeled1"):
            mine = [e for e in result.log if e["robot"] == rid]
            hit = [e["t"] for e in mine if e["action"] == f"rate:{kind}_failure"]
            lost = [e["t"] for e in mine if e["outcome"] == "failed"]
            count += bool(hit)
            exposure += min(hit + lost + [end])
    expected = rate_per_h / 3600.0 * exposure
    assert count > 20
    assert stats.poisson.cdf(count, expected) > 0.0005
    assert stats.poisson.sf(count - 1, expected) > 0.0005


def test_a_robot_lost_mid_move_frees_the_supervisor(urban):
    scenario = team_scenario(urban, "legged:1,wheeled:1")
    fail = Event(time_s=10.0, kind="mobility_failure", robot=0)
    model = MissionModel(replace(scenario, events=(fail,)), load_model())
    result = run_episode(model, _AllGuided("legged1"), episode_rng(0, 1), record=True)
    guided = [e for e in result.log if e["action"].startswith("guided")]
    # legged1 was served first and lost at 10 s: wheeled1's move began then, not later
    assert [e["robot"] for e in guided] == ["wheeled1"]
    wheeled = model.rules.robot_ids.index("wheeled1")
    passage = model.rules.passage_between[(0, int(guided[0]["action"].split("->m")[1]))]
    assert guided[0]["t"] == pytest.approx(10.0 + model.rules.move_time(wheeled, passage, True))
    assert result.events_fired == 1


def test_type_and_any_events_pick_an_operating_robot(urban):
    scenario = team_scenario(urban, "legged:2,wheeled:1")
    picked = set()
    for k in range(40):
        event = Event(time_s=5.0, kind="perception_failure", robot_type="legged")
        model = MissionModel(replace(scenario, events=(event,)), load_model())
        result = run_episode(model, NaiveAutonomy(), episode_rng(2, k), record=True)
        hit = [e for e in result.log if e["action"] == "event:perception_failure"]
        assert len(hit) == 1 and hit[0]["outcome"].startswith("legged")
        picked.add(hit[0]["outcome"])
    assert picked == {"legged1", "legged2"}


def test_drawn_event_times_follow_their_law(urban):
    event = Event(time_s=300.0, kind="comms_outage", duration_s=60.0, range_factor=0.5,
                  time_dist="uniform", time_params=(300.0, 900.0))
    model = MissionModel(replace(urban, events=(event,), time_limit_s=3600.0), load_model())
    times = []
    for k in range(60):
        result = run_episode(model, NaiveAutonomy(), episode_rng(4, k), record=True)
        times += [e["t"] for e in result.log if e["action"] == "event:comms_outage"]
    # missions may end before the outage; those that reach it see it inside the bounds
    assert times and all(300.0 <= t <= 900.0 for t in times)
    assert len(set(times)) == len(times)
    assert math.isfinite(sum(times))


@pytest.mark.slow
def test_mcts_results_do_not_depend_on_the_listing_order(urban):
    """The planner searches, so permuted teams differ episode by episode; in
    distribution they must not (99.9% paired intervals, 200 episodes; the 1000-episode
    figures are benchmarks/order_invariance.py's)."""
    first, second = (run_episodes(team_scenario(urban, spec), "mcts", 200, 0, workers=2,
                                  progress=False)
                     for spec in ("wheeled:1,legged:1", "legged:1,wheeled:1"))
    for metric in ("reward", "robot_failures", "mission_time_s"):
        d = np.array([b[metric] - a[metric] for a, b in zip(first, second)])
        half = stats.t.ppf(0.9995, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
        assert abs(d.mean()) <= half, (metric, d.mean(), half)


def test_the_order_sectors_and_passages_are_listed_in_changes_nothing(tmp_path):
    """The same course written with sectors, passages and events in another order."""
    import tomli_w
    from ctaf.validation import tomllib
    from ctaf.world.scenario import resolve
    data = tomllib.loads(resolve("urban").read_text())
    data["events"] = [
        {"kind": "mobility_failure", "robot": "any", "time_s": {"uniform": [100.0, 900.0]}},
        {"kind": "comms_outage", "time_s": 200.0, "duration_s": 300.0, "range_factor": 0.5}]
    shuffled = dict(data, sectors=data["sectors"][::-1], passages=[
        dict(p, between=p["between"][::-1]) for p in data["passages"][::-1]],
        events=data["events"][::-1])
    runs = []
    for name, d in (("a.toml", data), ("b.toml", shuffled)):
        path = tmp_path / name
        path.write_text(tomli_w.dumps(d))
        runs.append(run_episodes(load_scenario(path), "naive", 30, 2, progress=False))
    assert [[r[k] for k in ROW_KEYS] for r in runs[0]] == [[r[k] for k in ROW_KEYS]
                                                         for r in runs[1]]
