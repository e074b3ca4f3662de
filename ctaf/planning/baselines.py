"""Baseline policies of the paper's Table I: naive autonomy, full supervision, random."""

from __future__ import annotations

from collections import deque

import numpy as np

from ctaf.mission.actions import (DROP_ACTION, FRONTIER_ACTION, GUIDED, SEARCH_ACTION,
                                  STAY_ACTION, Action)
from ctaf.mission.state import PERCEIVING, UNKNOWN, MissionState
from ctaf.planning.assignment import assign
from ctaf.planning.policy import Policy
from ctaf.planning.relays import wants_relay


class NaiveAutonomy(Policy):
    """A = {frontier-seeking, stay, local-search, drop-relay}: drop a relay at the edge
    of radio range (:mod:`ctaf.planning.relays`), else search here, else seek a frontier."""

    name = "naive"

    def decide(self, state, idle, committed, rng):
        actions = {}
        for i in idle:
            robot = state.robots[i]
            if wants_relay(self.model.rules, state, i):
                actions[i] = DROP_ACTION
            elif robot.status & PERCEIVING and state.coverage[robot.location] < 2:
                actions[i] = SEARCH_ACTION
            elif self._has_work(state, i, rng):
                actions[i] = FRONTIER_ACTION
            else:
                actions[i] = STAY_ACTION
        return actions

    def finished(self, state):
        return not any(self._wants_to_act(state, i) for i in range(self.model.n_robots)
                       if self.model.rules.is_active(state, i))

    def _wants_to_act(self, state, i) -> bool:
        robot = state.robots[i]
        if robot.status & PERCEIVING and state.coverage[robot.location] < 2 \
                or wants_relay(self.model.rules, state, i):
            return True
        return self._has_work(state, i, None)

    def _has_work(self, state, i, rng) -> bool:
        return self.model.rules.has_frontier_target(state, i)


class FullSupervision(Policy):
    """A = {guided-exploration, stay, local-search}: the supervisor steers every move.

    The supervisor values each known sector for each free robot by its expected
    artifacts per hop, weighted by the chance of getting there under supervision,
    never routing over a passage whose supervised success is below ``min_success``.
    The free robots are assigned jointly (:func:`ctaf.planning.assignment.assign`):
    a robot standing where coverage can still rise searches there (one robot per
    sector), the others head for distinct sectors so that the total value is
    highest; exact ties between robots are broken at random. A robot carrying unreported
    artifacts outside radio coverage is brought back; one at the edge of radio range
    with a relay drops it first (:mod:`ctaf.planning.relays`). Robots queue for the
    supervisor by the value of their target.
    """

    name = "supervision"
    min_success = 0.5
    explore_value = 0.5
    search_value = 1e6  # searching where coverage can rise comes before any move

    def reset(self, model, rng):
        super().reset(model, rng)
        self.values: dict[int, float] = {}

    def decide(self, state, idle, committed, rng):
        claimed = {a.target for a in committed.values() if a.kind == GUIDED}
        claimed |= {state.robots[j].location for j, a in committed.items()
                    if a == SEARCH_ACTION}
        plan = self.assign(state, idle, claimed, rng)
        self.values = {i: value for i, (_, _, value) in plan.items()}
        return {i: action for i, (action, _, _) in plan.items()}

    def queue_priority(self, state, i, action):
        return self.values.get(i, 0.0)

    def finished(self, state):
        rules = self.model.rules
        for i in range(self.model.n_robots):
            if not rules.is_active(state, i):
                continue
            robot = state.robots[i]
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2 \
                    or wants_relay(rules, state, i):
                return False
            home, targets = self.targets(state, i)
            if home is not None or any(score > 0 for score, _ in targets.values()):
                return False
        return True

    def sector_value(self, state: MissionState, s: int) -> float:
        rules = self.model.rules
        if state.coverage[s] >= 2:
            return 0.0
        remaining = state.remaining[s]
        if remaining == UNKNOWN:
            value, is_count = rules.artifact_prior[s]
            expected = value
        else:
            expected = float(remaining)
        bonus = self.explore_value if not state.visited >> s & 1 else 0.0
        return expected + bonus

    def assign(self, state: MissionState, robots, claimed: set[int],
               rng: np.random.Generator | None = None
               ) -> dict[int, tuple[Action, int, float]]:
        """Robot -> (action, goal sector or -1, value) for ``robots``, decided jointly.

        ``claimed``: sectors a teammate is already heading to or searching. With
        ``rng``, exact ties between robots are broken at random (the robots enter the
        assignment in a random order drawn over their id order); without, by robot id.
        """
        rank = self.model.rules.rank
        out: dict[int, tuple[Action, int, float]] = {}
        values: dict[int, dict[int, float]] = {}
        first_steps: dict[int, dict[int, int]] = {}
        for i in sorted(robots, key=rank.__getitem__):
            robot = state.robots[i]
            home, targets = self.targets(state, i)
            if home is not None:  # bring the artifacts back (not exclusive)
                out[i] = (Action(GUIDED, home[0]), home[1], float(robot.unreported))
                continue
            if wants_relay(self.model.rules, state, i):  # a breadcrumb before leaving
                out[i] = (DROP_ACTION, -1, 0.0)
                continue
            table = {goal: score for goal, (score, _) in targets.items() if goal not in claimed}
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2 \
                    and robot.location not in claimed:
                table[robot.location] = self.search_value
            values[i] = table
            first_steps[i] = {goal: first for goal, (_, first) in targets.items()}
        free = [i for i in sorted(robots, key=rank.__getitem__) if i in values]
        if rng is not None and len(free) > 1:
            free = [free[k] for k in rng.permutation(len(free))]
        chosen = assign(free, values) if free else {}
        for i in free:
            goal = chosen.get(i)
            if goal is None:
                out[i] = (STAY_ACTION, -1, 0.0)
            elif goal == state.robots[i].location:
                out[i] = (SEARCH_ACTION, goal, values[i][goal])
            else:
                out[i] = (Action(GUIDED, first_steps[i][goal]), goal, values[i][goal])
        return out

    def choose_target(self, state: MissionState, i: int, claimed: set[int]):
        """(next sector, goal sector) of robot i's move alone, or None to stay."""
        home, targets = self.targets(state, i)
        if home is not None:
            return home
        table = {goal: score for goal, (score, _) in targets.items() if goal not in claimed}
        goal = assign([i], {i: table}).get(i)
        return None if goal is None else (targets[goal][1], goal)

    def targets(self, state: MissionState, i: int):
        """(way home or None, {goal sector: (score, first step)}) for robot i.

        The way home, (first step, goal), is set when the robot carries unreported
        artifacts outside radio coverage and can reach coverage.
        """
        rules = self.model.rules
        start = state.robots[i].location
        # Breadth-first over the known open graph, tracking the path success probability.
        prob = {start: 1.0}
        first = {start: -1}
        hops = {start: 0}
        queue = deque([start])
        while queue:
            u = queue.popleft()
            if not state.visited >> u & 1:
                continue
            for v, e in rules.adjacency[u]:
                if state.collapsed >> e & 1 or v in prob:
                    continue
                p = rules.p_cross[i][e][1]
                if p < self.min_success:
                    continue
                prob[v] = prob[u] * p
                hops[v] = hops[u] + 1
                first[v] = v if u == start else first[u]
                queue.append(v)
        carrying = state.robots[i].unreported > 0
        if carrying and not rules.in_comms(state, start):
            base_mask = rules.home_mask(state)
            home = [v for v in prob if base_mask >> v & 1 and v != start]
            if home:
                goal = min(home, key=lambda v: (hops[v], v))
                return (first[goal], goal), {}
        targets = {}
        perceiving = state.robots[i].status & PERCEIVING
        for v in prob:
            if v == start:
                continue
            if not perceiving and state.visited >> v & 1:
                continue  # without perception only new ground (as a relay scout) helps
            score = self.sector_value(state, v) * prob[v] / hops[v]
            if score > 0:
                targets[v] = (score, first[v])
        return None, targets


class RandomPolicy(Policy):
    """Any available action, uniformly at random."""

    name = "random"

    def decide(self, state, idle, committed, rng):
        rules = self.model.rules
        actions = {}
        for i in sorted(idle, key=rules.rank.__getitem__):  # draws in id order
            options = rules.robot_actions(state, i)
            actions[i] = options[int(rng.integers(len(options)))]
        return actions


BASELINES = {"naive": NaiveAutonomy, "supervision": FullSupervision, "random": RandomPolicy}
