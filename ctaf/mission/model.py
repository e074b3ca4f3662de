"""The mission MDP as a generative model: ``step(state, joint_action, rng)``.

One MDP step is one decision epoch: every active robot carries out its action,
the clock advances by the longest action, then artifacts are reported over the
radio network. All outcomes come from :class:`ctaf.mission.rules.Rules`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ctaf.capability.model import CapabilityModel
from ctaf.mission.actions import (FRONTIER, GUIDED, SEARCH, Action,
                                  JointAction, respects_supervisor)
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
        """Sample (next_state, reward, info) for ``joint`` from ``state``.

        Robots act in index order; an inactive robot's action is ignored. A robot
        whose frontier policy finds nowhere to go stays.
        """
        rules = self.rules
        longest = 0.0
        failures_before = 0
        found_before = state.reported + state.lost
        for r in state.robots:
            found_before += r.unreported
            if r.status & FAILED:
                failures_before += 1
        start = rules.start_time
        for i, action in enumerate(joint):
            robot = state.robots[i]
            if not robot.status & MOBILE or state.time_s < start[i]:
                continue
            kind = action.kind
            if kind == FRONTIER or kind == GUIDED:
                if kind == FRONTIER:
                    move = rules.frontier_target(state, i, rng)
                else:
                    target = action.target
                    move = (target, rules.passage_between[(state.robots[i].location, target)])
                if move is None:
                    duration = rules.stay_time
                else:
                    duration = rules.move_time(i, move[1], kind == GUIDED)
                    state = rules.cross(state, i, move[0], move[1], kind == GUIDED, rng)
            elif kind == SEARCH:
                duration = rules.search_time[i][state.robots[i].location]
                state = rules.search(state, i, rng)
            else:
                duration = rules.stay_time
            if duration > longest:
                longest = duration
        if longest == 0.0:
            longest = rules.stay_time
        state = MissionState(state.time_s + longest, state.robots, state.visited,
                             state.coverage, state.remaining, state.reported, state.lost,
                             state.collapsed, state.comms)
        state = rules.apply_battery(state)
        state, reward = rules.report(state)
        failures = -failures_before
        found = state.reported + state.lost - found_before
        for r in state.robots:
            found += r.unreported
            if r.status & FAILED:
                failures += 1
        return state, float(reward), StepInfo(longest, failures, found)
