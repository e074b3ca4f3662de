"""The large-team shortcuts of the planner's hybrid heuristic and of the MDP step give
exactly what the plain computations give (ctaf/planning/team_supervision.py,
ctaf/planning/routes.py, MissionModel.step): on a generated 16-robot course, over
the states the hybrid rollout visits."""

from __future__ import annotations

import numpy as np
import pytest

from ctaf.capability.defaults import load_model
from ctaf.mission.actions import GUIDED, STAY_ACTION
from ctaf.mission.model import MissionModel
from ctaf.planning.baselines import FullSupervision
from ctaf.planning.joint_actions import JointActionSampler
from ctaf.planning.routes import crossing_class, routes
from ctaf.planning.team_supervision import (PlannerSupervision, choice_while_supervisor_busy,
                                            plan_while_supervisor_busy)
from ctaf.world.generate import generate_scenario
from ctaf.world.scenario import load_scenario
from ctaf.world.subt import write_scenario

HAZARDS = {"stairs": 0.1, "rubble": 0.1, "shaft": 0.05}


@pytest.fixture(scope="module")
def team16(tmp_path_factory):
    """A 16-robot model (8 legged, 8 wheeled) on a 60-sector course, and the states
    of a few hybrid and naive rollouts on it (naive: robots of one type move in step,
    so their crossings end together)."""
    path = tmp_path_factory.mktemp("team16") / "course.toml"
    write_scenario(generate_scenario(60, HAZARDS, 6, 3, team="legged:8,wheeled:8"), path)
    model = MissionModel(load_scenario(path), load_model())
    sampler = JointActionSampler(min_autonomous=0.9)
    states = []
    for seed, kind in enumerate(("hybrid", "naive") * 3):
        rng = np.random.default_rng(seed)
        state = model.belief(model.initial_state(rng))
        for _ in range(30):
            if model.is_terminal(state):
                break
            states.append(state)
            state, _, _ = model.step(state, sampler.rollout_joint(model, state, kind, rng), rng)
    return model, states


def _idle(model, state):
    return [i for i in model.rules.canonical
            if state.tasks[i] is None and model.rules.is_active(state, i)]


def _as_played_while_busy(plan):
    """The hybrid's joint from a plan when no guided move can start: those wait."""
    return {i: STAY_ACTION if a.kind == GUIDED else a for i, (a, _, _) in plan.items()}


def test_busy_supervisor_plan_is_the_assignments(team16):
    model, states = team16
    supervision = FullSupervision()
    supervision.model = model
    answered = declined = 0
    for state in states:
        robots = _idle(model, state)
        for claimed in (0, 1 << state.robots[robots[0]].location if robots else 0):
            if len(robots) < 2:
                continue
            shortcut = plan_while_supervisor_busy(supervision, state, robots, claimed)
            if shortcut is None:
                declined += 1
                continue
            answered += 1
            taken = {s for s in range(model.rules.n_sectors) if claimed >> s & 1}
            expected = _as_played_while_busy(supervision.assign(state, robots, taken))
            assert _as_played_while_busy(shortcut) == expected
    assert answered >= 20 and declined >= 5  # both branches ran


def test_lone_robot_choice_while_busy_is_the_supervisions(team16):
    model, states = team16
    sampler = JointActionSampler()
    checked = 0
    for state in states:
        for i in _idle(model, state):
            for claimed in (0, 1 << state.robots[i].location):
                choice = sampler.supervision_choice(model, state, i, claimed)[0]
                expected = STAY_ACTION if choice.kind == GUIDED else choice
                assert choice_while_supervisor_busy(model.rules, state, i, claimed) == expected
                checked += 1
    assert checked >= 100


def test_memoized_target_tables_are_the_baselines(team16):
    model, states = team16
    plain, memoized = FullSupervision(), PlannerSupervision()
    plain.model = memoized.model = model
    for state in states[::3]:
        for i in range(model.n_robots):
            assert memoized.targets(state, i) == plain.targets(state, i)
    assert len(memoized._tables) < len(states[::3]) * model.n_robots  # tables were shared


def test_robots_of_one_type_share_their_routes(team16):
    model, states = team16
    rules = model.rules
    classes = [crossing_class(rules, i) for i in range(model.n_robots)]
    types = [r.type for r in model.scenario.robots]
    assert len(set(classes)) == 2
    assert all((classes[i] == classes[j]) == (types[i] == types[j])
               for i in range(model.n_robots) for j in range(model.n_robots))
    state = states[-1]
    for i in range(model.n_robots):
        shared = routes(rules, i, state.robots[i].location, state.visited, state.collapsed, 0.5)
        rules.fresh_memos()  # computed again for this robot alone
        assert routes(rules, i, state.robots[i].location, state.visited, state.collapsed,
                      0.5) == shared


def _step_robot_by_robot(model, state, joint, rng):
    """The MDP step as the world takes it: ``Rules.begin`` and ``Rules.finish`` one
    robot at a time, in id order (failures at a rate and batteries as in the step)."""
    rules = model.rules
    start_s = state.time_s
    for i in rules.canonical:
        if state.tasks[i] is None and state.robots[i].status & 1 \
                and start_s >= rules.start_time[i]:
            state = rules.begin(state, i, joint[i], rng)
    now = rules.next_epoch(state)
    state = state._replace(time_s=now)
    if rules.rate_robots:
        state = rules.random_failures(state, start_s, now, rng)
    if now >= rules.first_deadline:
        state = rules.apply_battery(state)
    for i in rules.canonical:
        task = state.tasks[i]
        if task is not None and task.finish_s <= now:
            state = rules.finish(state, i, rng)
    return rules.report(state)


def test_step_is_the_rules_robot_by_robot(team16):
    """The same next state and reward, from the same draws in the same order."""
    model, states = team16
    rules = model.rules
    sampler = JointActionSampler(min_autonomous=0.9)
    several = 0
    for k, state in enumerate(states):
        kind = ("hybrid", "naive")[k % 2]
        joint = sampler.rollout_joint(model, state, kind, np.random.default_rng(k))
        got, got_draws = rules.recorded(model.step, state, joint, np.random.default_rng(k))
        expected, expected_draws = rules.recorded(_step_robot_by_robot, model, state, joint,
                                                  np.random.default_rng(k))
        assert (got[0], got[1]) == (expected[0], float(expected[1]))
        assert got_draws == expected_draws
        ended = [i for i in range(model.n_robots) if state.tasks[i] is not None
                 and got[0].tasks[i] != state.tasks[i]]
        several += len(ended) > 1 and len(expected_draws) > 1
    assert several >= 10  # steps where several tasks ended together, with draws
