"""Baseline policies of the paper's Table I: naive autonomy, full supervision, random."""

from __future__ import annotations

from collections import deque


from ctaf.mission.actions import (FRONTIER_ACTION, GUIDED, SEARCH_ACTION, STAY_ACTION,
                                  Action)
from ctaf.mission.state import PERCEIVING, UNKNOWN, MissionState
from ctaf.planning.policy import Policy


class NaiveAutonomy(Policy):
    """A = {frontier-seeking, stay, local-search}: search here, else seek a frontier."""

    name = "naive"

    def decide(self, state, idle, committed, rng):
        actions = {}
        for i in idle:
            robot = state.robots[i]
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2:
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
        if robot.status & PERCEIVING and state.coverage[robot.location] < 2:
            return True
        return self._has_work(state, i, None)

    def _has_work(self, state, i, rng) -> bool:
        return self.model.rules.has_frontier_target(state, i)


class FullSupervision(Policy):
    """A = {guided-exploration, stay, local-search}: the supervisor steers every move.

    The supervisor sends a robot toward the known sector with the best expected
    artifacts per hop, weighted by the chance of getting there under supervision,
    and never over a passage whose supervised success is below ``min_success``.
    A robot carrying unreported artifacts outside radio coverage is brought back.
    """

    name = "supervision"
    min_success = 0.5
    explore_value = 0.5

    def decide(self, state, idle, committed, rng):
        actions: dict[int, Action] = {}
        claimed = {a.target for a in committed.values() if a.kind == GUIDED}
        claimed |= {state.robots[j].location for j, a in committed.items()
                    if a == SEARCH_ACTION}
        for i in idle:
            robot = state.robots[i]
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2 \
                    and robot.location not in claimed:
                actions[i] = SEARCH_ACTION
                claimed.add(robot.location)
                continue
            target = self.choose_target(state, i, claimed)
            if target is None:
                actions[i] = STAY_ACTION
            else:
                claimed.add(target[1])
                actions[i] = Action(GUIDED, target[0])
        return actions

    def finished(self, state):
        rules = self.model.rules
        for i in range(self.model.n_robots):
            if not rules.is_active(state, i):
                continue
            robot = state.robots[i]
            if robot.status & PERCEIVING and state.coverage[robot.location] < 2:
                return False
            if self.choose_target(state, i, set()) is not None:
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

    def choose_target(self, state: MissionState, i: int, claimed: set[int]):
        """(next sector, goal sector) for robot i, or None to stay."""
        rules = self.model.rules
        start = state.robots[i].location
        # Best-first over the known open graph, tracking the path success probability.
        best = None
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
            _, base_mask = rules.comms.tables(state.comms)
            home = [v for v in prob if base_mask >> v & 1 and v != start]
            if home:
                goal = min(home, key=lambda v: (hops[v], v))
                return first[goal], goal
        for v in prob:
            if v == start or v in claimed:
                continue
            if not state.robots[i].status & PERCEIVING and state.visited >> v & 1:
                continue  # without perception only new ground (as a relay scout) helps
            score = self.sector_value(state, v) * prob[v] / hops[v]
            if score > 0 and (best is None or score > best[0] + 1e-12):
                best = (score, v)
        if best is None:
            return None
        return first[best[1]], best[1]


class RandomPolicy(Policy):
    """Any available action, uniformly at random."""

    name = "random"

    def decide(self, state, idle, committed, rng):
        rules = self.model.rules
        actions = {}
        for i in idle:
            options = rules.robot_actions(state, i)
            actions[i] = options[int(rng.integers(len(options)))]
        return actions


BASELINES = {"naive": NaiveAutonomy, "supervision": FullSupervision, "random": RandomPolicy}
