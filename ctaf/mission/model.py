"""The mission MDP as a generative model: ``step(state, joint_action, rng)``.

One MDP step is one decision epoch of the SimPy world: the idle robots start
their actions, the clock runs until the next robot is free (its task ends, or it
deploys), the tasks ending then take effect and artifacts are reported over the
radio network. Robots mid-action carry on, so a step is semi-Markov: its duration
is the time to the next epoch. All outcomes come from
:class:`ctaf.mission.rules.Rules`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ctaf.capability.model import CapabilityModel
from ctaf.mission.actions import Action, JointAction, respects_supervisor
from ctaf.mission.rules import Rules, belief_view, initial_state
from ctaf.mission.state import FAILED, MOBILE, MissionState
from ctaf.world.scenario import Scenario


class StepInfo(NamedTuple):
    """Diagnostics of one step (immutable; a NamedTuple because it is built every step)."""

    duration_s: float
    failures: int
    found: int


class MissionModel:
    """The generative mission model the planner samples and the baselines use."""

    # Every random draw of ``step`` goes through ``self.rules``' recording helpers
    # (so a planner may replay transitions from their records).
    draws_through_rules = True

    def __init__(self, scenario: Scenario, capability: CapabilityModel):
        self.scenario = scenario
        self.rules = Rules(scenario, capability)
        self.n_robots = self.rules.n_robots
        self.capacity = self.rules.capacity

    def initial_state(self, rng: np.random.Generator | None = None) -> MissionState:
        """Ground-truth start state (artifacts drawn with ``rng``) or, without rng, a belief."""
        return initial_state(self.rules, rng)

    def belief(self, state: MissionState) -> MissionState:
        """The state as the team knows it (hidden artifacts masked)."""
        return belief_view(self.rules, state)

    def is_terminal(self, state: MissionState) -> bool:
        return self.rules.is_terminal(state)

    def robot_actions(self, state: MissionState, i: int) -> list[Action]:
        return self.rules.robot_actions(state, i)

    def is_legal(self, state: MissionState, joint: JointAction) -> bool:
        """Joint action legality: each robot's action is available, supervisor respected."""
        if len(joint) != self.n_robots or not respects_supervisor(joint, self.capacity):
            return False
        return all(a in self.rules.robot_actions(state, i) for i, a in enumerate(joint))

    def step(self, state: MissionState, joint: JointAction,
             rng: np.random.Generator) -> tuple[MissionState, float, StepInfo]:
        """Sample (next_state, reward, info) for ``joint`` from ``state`` (semi-Markov).

        Every idle, deployed robot starts its action from ``joint`` (robots with a
        task in progress carry on; their entries are ignored). The clock then runs
        to the next decision epoch, the first moment a task ends or a robot deploys,
        exactly as in the SimPy world: failures at a rate arrive, flat batteries land
        flyers, the tasks ending then take effect in robot-id order (as the world
        breaks ties), and artifacts are reported over the radio.
        """
        rules = self.rules
        robots = state.robots
        failures_before = 0
        found_before = state.reported + state.lost
        for r in robots:
            found_before += r.unreported
            if r.status & FAILED:
                failures_before += 1
        tasks = state.tasks
        start_s = state.time_s
        if None in tasks:  # every robot starting now, from one state (Rules.task)
            start = rules.start_time
            started = list(tasks)
            for i in rules.canonical:
                if tasks[i] is None and robots[i].status & MOBILE and start_s >= start[i]:
                    started[i] = rules.task(state, i, joint[i], rng)
            state = MissionState(start_s, robots, state.visited, state.coverage,
                                 state.remaining, state.reported, state.lost, state.collapsed,
                                 state.comms, tuple(started), state.relays, state.relays_left)
        now = rules.next_epoch(state)
        if rules.rate_robots or now >= rules.first_deadline:
            state = MissionState(now, state.robots, state.visited, state.coverage,
                                 state.remaining, state.reported, state.lost, state.collapsed,
                                 state.comms, state.tasks, state.relays, state.relays_left)
            if rules.rate_robots:
                state = rules.random_failures(state, start_s, now, rng)
            state = rules.apply_battery(state)
        ended = state.tasks  # every task ending now cleared at once (Rules.outcome)
        cleared = list(ended)
        ending = []
        for i in rules.canonical:
            if ended[i] is not None and ended[i].finish_s <= now:
                cleared[i] = None
                ending.append(i)
        state = MissionState(now, state.robots, state.visited, state.coverage,
                             state.remaining, state.reported, state.lost, state.collapsed,
                             state.comms, tuple(cleared), state.relays, state.relays_left)
        for i in ending:
            state = rules.outcome(state, i, ended[i], rng)
        state, reward = rules.report(state)
        failures = -failures_before
        found = state.reported + state.lost - found_before
        for r in state.robots:
            found += r.unreported
            if r.status & FAILED:
                failures += 1
        return state, float(reward), StepInfo(now - start_s, failures, found)
