"""The SimPy mission world: durations, supervisor queue, timed events, determinism."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from ctaf.errors import InputError
from ctaf.experiments.runner import ResultsStore, run_episodes
from ctaf.mission.actions import FRONTIER_ACTION, GUIDED, SEARCH_ACTION, STAY_ACTION, Action
from ctaf.mission.model import MissionModel
from ctaf.planning.baselines import BASELINES
from ctaf.planning.policy import Policy
from ctaf.planning.registry import make_policy
from ctaf.sim.world import run_episode
from ctaf.validation import start_fresh
from ctaf.world.scenario import load_scenario

from conftest import MINIMAL, step_until_idle, write_toml


class Script(Policy):
    """Plays a fixed list of actions per robot, then stays."""

    name = "script"

    def __init__(self, plans):
        self.plans = plans

    def reset(self, model, rng):
        super().reset(model, rng)
        self.step = {i: 0 for i in self.plans}

    def decide(self, state, idle, committed, rng):
        out = {}
        for i in idle:
            plan = self.plans.get(i, [])
            k = self.step.get(i, 0)
            out[i] = plan[k] if k < len(plan) else STAY_ACTION
            self.step[i] = k + 1
        return out

    def finished(self, state):
        return all(self.step.get(i, 0) >= len(p) for i, p in self.plans.items())


@pytest.mark.parametrize("policy", ["naive", "supervision", "random"])
def test_episode_invariants(urban_model, policy):
    for k in range(200):
        r = run_episode(urban_model, BASELINES[policy](), np.random.default_rng(k))
        assert r.reward <= r.reward + r.found_unreported <= r.artifacts_total
        assert r.robot_failures <= len(urban_model.scenario.robots)
        assert 0 <= r.mission_time_s <= urban_model.scenario.time_limit_s
        assert 0 < r.explored_fraction <= 1


def test_sim_and_mdp_agree_on_traversal(urban_model):
    """The same stair crossing fails as often in the SimPy world as in the MDP step."""
    sc = urban_model.scenario
    m1, m4 = sc.sector_index("m1"), sc.sector_index("m4")
    wheeled = 1
    plan = {wheeled: [Action(GUIDED, m1), Action(GUIDED, m4)], 0: []}
    n = 1500
    sim_fail = sum(run_episode(urban_model, Script(plan), np.random.default_rng(k)).robot_failures
                   for k in range(n))
    rng = np.random.default_rng(99)
    mdp_fail = 0
    for _ in range(n):
        s = urban_model.initial_state(rng)
        for a in plan[wheeled]:
            s, _, _ = step_until_idle(urban_model, s, (STAY_ACTION, a), wheeled, rng)
        mdp_fail += s.failures
    rules = urban_model.rules
    e1 = rules.passage_between[(0, m1)]
    e2 = rules.passage_between[(m1, m4)]
    p_fail = 1 - rules.p_cross[wheeled][e1][1] * rules.p_cross[wheeled][e2][1]
    assert stats.binomtest(sim_fail, n, p_fail).pvalue > 1e-3
    assert stats.binomtest(mdp_fail, n, p_fail).pvalue > 1e-3


def test_sim_and_mdp_agree_on_coverage(urban_model):
    plan = {0: [SEARCH_ACTION], 1: []}
    sim = run_episode(urban_model, Script(plan), np.random.default_rng(0))
    s, _, _ = urban_model.step(urban_model.initial_state(np.random.default_rng(0)),
                               (SEARCH_ACTION, STAY_ACTION), np.random.default_rng(0))
    assert sim.explored_fraction == pytest.approx(s.explored_fraction())


def test_sim_and_mdp_agree_on_decision_epochs(urban_model):
    """The MDP's semi-Markov steps end exactly when the SimPy world's actions end."""
    m1 = urban_model.scenario.sector_index("m1")
    # the wheeled robot's frontier move has one target (m1) and its search is long:
    # a synchronous step (as long as the longest action) would end the legged
    # robot's guided move only after that search
    plans = {0: [SEARCH_ACTION, Action(GUIDED, m1), SEARCH_ACTION],
             1: [FRONTIER_ACTION, SEARCH_ACTION]}
    sim = run_episode(urban_model, Script(plans), np.random.default_rng(0), record=True)
    legged = urban_model.scenario.robots[0].id
    sim_times = [e["t"] for e in sim.log if e["robot"] == legged
                 and (e["action"] == "search" or e["action"].startswith("guided"))]
    state = urban_model.initial_state(np.random.default_rng(0))
    rng = np.random.default_rng(0)
    queue = {i: list(p) for i, p in plans.items()}
    mdp_times = []
    while len(mdp_times) < 3:
        joint = tuple(queue[i].pop(0) if state.tasks[i] is None and queue[i]
                      else STAY_ACTION for i in range(2))
        state, _, info = urban_model.step(state, joint, rng)
        assert info.duration_s > 0
        if state.tasks[0] is None:
            mdp_times.append(state.time_s)
    assert len(sim_times) == 3
    assert mdp_times == pytest.approx(sim_times, abs=1e-3)


def test_supervisor_is_a_queue(urban_model):
    """Two guided robots with capacity 1 move one after the other."""
    m1 = urban_model.scenario.sector_index("m1")
    plan = {0: [Action(GUIDED, m1)], 1: [Action(GUIDED, m1)]}
    r = run_episode(urban_model, Script(plan), np.random.default_rng(0), record=True)
    arrivals = [e["t"] for e in r.log if e["action"].startswith("guided")]
    command = urban_model.rules.command_time  # the supervisor's time per guided command
    assert command > 0
    legged_time = command + 15.0 / 0.7
    wheeled_time = command + 15.0 / 1.0
    assert sorted(arrivals) == pytest.approx(sorted([legged_time, legged_time + wheeled_time]),
                                            abs=1e-3)


def _line(tmp_path, extra="", robots=None):
    text = MINIMAL + extra
    if robots:
        text = text.replace('[[robots]]\nid = "w1"\ntype = "wheeled"\n', robots)
    return MissionModel(load_scenario(write_toml(tmp_path, text)),
                        __import__("ctaf.capability.defaults", fromlist=["x"]).load_model())


def test_collapse_on_only_route_makes_far_sectors_unreachable(tmp_path):
    base = _line(tmp_path)
    cut = _line(tmp_path, '\n[[events]]\ntime_s = 0.0\nkind = "collapse"\npassage = ["a", "b"]\n')
    for k in range(30):
        assert run_episode(cut, BASELINES["naive"](), np.random.default_rng(k)).reward == 0
    assert np.mean([run_episode(base, BASELINES["naive"](), np.random.default_rng(k)).reward
                    for k in range(30)]) > 1.5


def test_perception_failure_stops_finding(tmp_path):
    blind = _line(tmp_path, '\n[[events]]\ntime_s = 0.0\nkind = "perception_failure"\nrobot = "w1"\n')
    for k in range(20):
        r = run_episode(blind, BASELINES["naive"](), np.random.default_rng(k))
        assert r.reward == 0 and r.robot_failures == 0


def test_mobility_failure_is_a_failure(tmp_path):
    stuck = _line(tmp_path, '\n[[events]]\ntime_s = 5.0\nkind = "mobility_failure"\nrobot = "w1"\n')
    r = run_episode(stuck, BASELINES["naive"](), np.random.default_rng(0))
    assert r.robot_failures == 1 and r.reward == 0 and r.mission_time_s == pytest.approx(5.0)


def test_comms_outage_delays_reporting(tmp_path):
    plan = {0: [Action(GUIDED, 1), SEARCH_ACTION, STAY_ACTION, STAY_ACTION, STAY_ACTION,
                STAY_ACTION, STAY_ACTION]}
    normal = _line(tmp_path)
    out = _line(tmp_path, '\n[[events]]\ntime_s = 1.0\nkind = "comms_outage"\n'
                          'duration_s = 120.0\nsectors = ["b"]\n')
    for k in range(10):
        a = run_episode(normal, Script(plan), np.random.default_rng(k), record=True)
        b = run_episode(out, Script(plan), np.random.default_rng(k), record=True)
        ta = [e["t"] for e in a.log if e["action"] == "report"]
        tb = [e["t"] for e in b.log if e["action"] == "report"]
        assert len(ta) == len(tb)
        if ta:
            assert tb[0] >= 121.0 > ta[0]


def test_staggered_deployment_and_battery(tmp_path):
    robots = ('[[robots]]\nid = "f1"\ntype = "flying"\nstart_s = 100.0\n'
              '[robots.capability]\nendurance_s = 40.0\n')
    model = _line(tmp_path, robots=robots)
    r = run_episode(model, BASELINES["naive"](), np.random.default_rng(0), record=True)
    first = [e for e in r.log if e["robot"] == "f1"]
    assert first[0]["action"] == "deploy" and first[0]["t"] == pytest.approx(100.0)
    assert any(e["action"] == "event:battery" and e["t"] == pytest.approx(140.0) for e in r.log)
    assert all(e["t"] <= 140.0 + 1e-9 for e in r.log if e["robot"] == "f1")


def test_same_seed_same_metrics_any_workers(urban):
    one = run_episodes(urban, "naive", 60, seed=5, workers=1)
    two = run_episodes(urban, "naive", 60, seed=5, workers=2)
    assert one == two
    assert run_episodes(urban, "naive", 60, seed=6, workers=1) != one


def test_results_store_resumes_without_duplicates(urban, tmp_path):
    store = tmp_path / "rows.jsonl"
    full = run_episodes(urban, "random", 40, seed=1)
    run_episodes(urban, "random", 25, seed=1, store=store)
    with open(store, "a") as fh:
        fh.write('{"policy": "random", "seed": 1, "ind')  # killed mid-write
    again = run_episodes(urban, "random", 40, seed=1, store=store)
    assert again == full
    rows = ResultsStore(store).load()
    assert len(rows) == 40
    lines = [line for line in store.read_text().splitlines() if line.endswith("}")]
    assert len(lines) == 40 == len(store.read_text().splitlines())


def test_cli_simulate_json(tmp_path):
    out = tmp_path / "s.json"
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "simulate", "urban", "--policy",
                           "supervision", "--episodes", "30", "--seed", "2", "--json", str(out),
                           "--log", str(tmp_path / "logs")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert {"scenario", "policy", "episodes", "seed", "team", "metrics"} <= set(data)
    for m in ("reward", "robot_failures", "mission_time_s", "explored_fraction"):
        lo, hi = data["metrics"][m]["ci95"]
        assert lo <= data["metrics"][m]["mean"] <= hi
    logs = list((tmp_path / "logs").glob("*.jsonl"))
    assert len(logs) == 30
    assert all("t" in json.loads(line) for line in logs[0].read_text().splitlines())


def test_store_is_not_reused_for_another_scenario(urban, tmp_path):
    """A store keyed only by seed would hand back stale rows after a scenario change."""
    from dataclasses import replace
    store = tmp_path / "rows.jsonl"
    first = run_episodes(urban, "naive", 20, seed=1, store=store)
    short = replace(urban, time_limit_s=60.0)
    with pytest.raises(InputError, match="another configuration"):
        run_episodes(short, "naive", 20, seed=1, store=store)
    start_fresh(True)
    try:
        with pytest.warns(UserWarning, match="moved to"):
            second = run_episodes(short, "naive", 20, seed=1, store=store)
    finally:
        start_fresh(False)
    assert all(r["mission_time_s"] <= 60.0 for r in second)
    assert first != second
    assert len(store.read_text().splitlines()) == 20
    assert len(Path(f"{store}.old").read_text().splitlines()) == 20


@pytest.mark.parametrize("args,field", [
    (["--mcts", "bogus=1"], "unknown mcts option 'bogus'"),
    (["--mcts", "min_success=abc"], "min_success must be a number"),
    (["--mcts", "min_success=true"], "min_success must be a number"),
    (["--mcts", "replay_transitions=maybe"], "replay_transitions must be true or false"),
    (["--mcts", "keep_tree=1"], "keep_tree must be true or false"),
    (["--mcts", "half_life_s=abc"], "half_life_s must be a number"),
    (["--mcts", "depth=2.5"], "depth must be an integer"),
    (["--mcts", "rollout=fast"], "rollout must be one of"),
    (["--mcts", "novalue"], "expected KEY=VALUE"),
])
def test_cli_bad_mcts_option_is_one_line_exit_2(args, field):
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "simulate", "urban", "--policy",
                           "mcts", "--episodes", "1", *args], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--mcts" in lines[0] and field in lines[0]


def test_cli_mcts_options_reach_the_planner():
    from ctaf.cli import _mcts_options, build_parser
    args = build_parser().parse_args(
        ["simulate", "urban", "--policy", "mcts", "--iterations", "7",
         "--mcts", "min_autonomous_success=0.5", "--mcts", "keep_tree=true"])
    options = _mcts_options(args)
    assert options == {"iterations": 7, "min_autonomous_success": 0.5, "keep_tree": True}
    policy = make_policy("mcts", **options)
    assert (policy.config.n_iterations, policy.config.min_autonomous_success,
            policy.config.keep_tree) == (7, 0.5, True)


def test_cli_offers_every_registered_policy():
    from ctaf import cli
    from ctaf.planning.registry import POLICY_NAMES
    assert cli.POLICY_NAMES == POLICY_NAMES
