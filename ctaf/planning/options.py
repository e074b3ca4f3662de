"""Goal options: per-robot macro actions for the planner ("go to sector g, search it").

One MDP step lasts one decision epoch, so a 5-step tree sees only the next few
moves of a mission, and the order in which robots take the sectors (who goes
downstairs, who takes the rubble) is decided beyond its horizon. An *option* gives
each robot a goal sector instead. The option model turns goals into the mission's
own primitive actions and runs :meth:`MissionModel.step` until some robot has
completed its goal, so a tree level is one completed goal and five levels span
most of a mission.

Goal ``g`` for robot ``i`` means: follow the route with the best *supervised*
success to ``g``; search every sector on the way whose coverage can still rise
(the search-first macro the world applies too); on arrival search ``g``. A hop is
taken by frontier-seeking (no supervisor) when the robot's own coverage policy
would take exactly that hop and its unsupervised success is at least the autonomy
threshold; otherwise it is a guided move, and the robot waits (stays) while the
supervisor is busy. ``HOLD`` stays put. Every outcome still comes from the rules.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple

import numpy as np

from ctaf.mission.actions import (DROP_ACTION, FRONTIER_ACTION, GUIDED, SEARCH,
                                  SEARCH_ACTION, STAY_ACTION, Action, JointAction)
from ctaf.mission.model import MissionModel, StepInfo
from ctaf.mission.state import MOBILE, PERCEIVING, MissionState
from ctaf.planning.assignment import assign
from ctaf.planning.baselines import FullSupervision
from ctaf.planning.config import AUTONOMY_FALLBACK, DPWConfig
from ctaf.planning.protocols import ModelWrapper
from ctaf.planning.relays import wants_relay
from ctaf.planning.routes import routes
from ctaf.planning.sampling import ModelMemo, keep_weighted, pick_weighted, robot_draws

GOTO = 10  # option kinds (distinct from the primitive action kinds)
HOLD = 11


class Goal(NamedTuple):
    """One robot's option: ``GOTO`` a sector (``target``) or ``HOLD``."""

    kind: int
    target: int = -1

    def __str__(self) -> str:
        return f"goto->{self.target}" if self.kind == GOTO else "hold"


HOLD_GOAL = Goal(HOLD)


class OptionModel(ModelWrapper):
    """The mission model seen through goal options (same rules, longer steps).

    Args:
        model: the (possibly map-restricted) mission model.
        autonomy: unsupervised success a hop needs to be taken by frontier-seeking.
        min_success: supervised success below which a passage is never routed over.
        max_steps: cap on the primitive steps of one option step.
    """

    draws_through_rules = True  # its steps are the base model's steps, nothing else drawn

    def __init__(self, model: MissionModel, autonomy: float, min_success: float,
                 max_steps: int = 32):
        super().__init__(model)
        self.scenario = model.scenario
        self.autonomy = autonomy
        self.min_success = min_success
        self.max_steps = max_steps

    @classmethod
    def for_config(cls, model: MissionModel, config: DPWConfig) -> "OptionModel":
        """The option model a planner with ``config`` uses on ``model``."""
        autonomy = config.for_team(model.n_robots, model.capacity).min_autonomous_success
        return cls(model, autonomy or AUTONOMY_FALLBACK, config.min_success)

    def routes(self, state: MissionState, i: int) -> dict[int, tuple[float, int, int, int]]:
        return routes(self.rules, i, state.robots[i].location, state.visited,
                      state.collapsed, self.min_success)

    def goals(self, state: MissionState, i: int) -> list[Goal]:
        """Robot i's options: every reachable sector it could still add coverage to
        (not one a teammate is searching), and the nearest radio sector when it
        carries unreported artifacts; ``HOLD`` only when there is none."""
        robot = state.robots[i]
        if not robot.status & MOBILE:
            return [HOLD_GOAL]
        rules = self.rules
        coverage = state.coverage
        perceiving = robot.status & PERCEIVING
        searching = 0  # a sector a teammate is searching is not a goal
        for j, task in enumerate(state.tasks):
            if j != i and task is not None and task.kind == SEARCH:
                searching |= 1 << state.robots[j].location
        out = []
        table = self.routes(state, i)
        for k in sorted(table):
            if searching >> k & 1:
                continue
            if perceiving and coverage[k] < 2 or not perceiving and not state.visited >> k & 1:
                out.append(Goal(GOTO, k))
        if robot.unreported and not rules.in_comms(state, robot.location):
            home = self.report_goal(state, i, table)
            if home is not None and Goal(GOTO, home) not in out:
                out.append(Goal(GOTO, home))
        return out or [HOLD_GOAL]

    def report_goal(self, state: MissionState, i: int, table=None) -> int | None:
        """The radio-covered sector robot i reaches in the fewest hops (best p on ties)."""
        table = table if table is not None else self.routes(state, i)
        base_mask = self.rules.home_mask(state)
        home = [(v[1], -v[0], k) for k, v in table.items() if base_mask >> k & 1]
        return min(home)[2] if home else None

    def done(self, state: MissionState, i: int, goal: Goal) -> bool:
        """Whether robot i's option has ended (reached and searched, lost, or moot)."""
        robot = state.robots[i]
        if not robot.status & MOBILE or goal.kind == HOLD:
            return True
        if state.tasks[i] is not None:
            return False
        if robot.location == goal.target:
            return not (robot.status & PERCEIVING and state.coverage[goal.target] < 2)
        return goal.target not in self.routes(state, i)

    def primitive(self, state: MissionState, i: int, goal: Goal, guided_free: bool,
                  searching: int = 0) -> Action:
        """The primitive action robot i takes now toward ``goal``.

        Args:
            guided_free: whether the supervisor can take a guided move now.
            searching: bit mask of sectors a teammate is searching (not searched twice).
        """
        robot = state.robots[i]
        loc = robot.location
        if goal.kind == HOLD or not robot.status & MOBILE:
            return STAY_ACTION
        if wants_relay(self.rules, state, i):  # a breadcrumb first (ctaf.planning.relays)
            return DROP_ACTION
        if robot.status & PERCEIVING and state.coverage[loc] < 2 and not searching >> loc & 1:
            return SEARCH_ACTION
        if loc == goal.target:
            return STAY_ACTION
        route = self.routes(state, i).get(goal.target)
        if route is None:
            return STAY_ACTION
        hop, passage = route[2], route[3]
        rules = self.rules
        if rules.p_cross[i][passage][0] >= self.autonomy \
                and self._frontier_goes(state, i, hop):
            return FRONTIER_ACTION
        return Action(GUIDED, hop) if guided_free else STAY_ACTION

    def _frontier_goes(self, state: MissionState, i: int, hop: int) -> bool:
        """Whether the robot's own coverage policy surely moves to ``hop`` now."""
        moves = self.rules.frontier_moves(state, i)
        return len(moves) == 1 and moves[0][0] == hop

    def joint(self, state: MissionState, goals) -> JointAction:
        """Primitive joint action for the idle robots (supervisor capacity kept)."""
        tasks = state.tasks
        guided = 0
        searching = 0
        for j, task in enumerate(tasks):
            if task is not None:
                if task.kind == GUIDED:
                    guided += 1
                elif task.kind == SEARCH:
                    searching |= 1 << state.robots[j].location
        rules = self.rules
        joint = [STAY_ACTION] * len(goals)  # busy, lost or not deployed: ignored by step
        wanting = []  # robots whose next hop needs the supervisor
        for i in rules.canonical:
            if tasks[i] is not None or not rules.is_active(state, i):
                continue
            a = self.primitive(state, i, goals[i], True, searching)
            if a.kind == GUIDED:
                wanting.append(i)
            elif a.kind == SEARCH:
                searching |= 1 << state.robots[i].location
            joint[i] = a
        if len(wanting) > self.capacity - guided:
            # the supervisor takes the hops that guidance helps most (ties by robot id)
            wanting.sort(key=lambda i: -rules.guidance_gain(state, i, joint[i].target))
            for i in wanting[max(0, self.capacity - guided):]:
                joint[i] = self.primitive(state, i, goals[i], False, searching)
        return tuple(joint)

    def step(self, state: MissionState, goals, rng: np.random.Generator
             ) -> tuple[MissionState, float, StepInfo]:
        """Run primitive steps until some robot's goal is done (one option step)."""
        base = self.unwrapped
        start = state.time_s
        total = 0.0
        failures = 0
        found = 0
        pending = [i for i, g in enumerate(goals) if g.kind != HOLD]
        for _ in range(self.max_steps):
            state, r, info = base.step(state, self.joint(state, goals), rng)
            total += r
            failures += info.failures
            found += info.found
            if not pending or base.is_terminal(state):
                break
            if any(self.done(state, i, goals[i]) for i in pending):
                break
        return state, total, StepInfo(state.time_s - start, failures, found)


class GoalSampler:
    """Joint goals for the DPW tree: heuristic children first, then sampled ones.

    The same interface :class:`ctaf.planning.mcts.DPWPlanner` uses for primitive
    joint actions. Goals never break the supervisor constraint (the option model
    keeps it), so sampling is plain weighted sampling per robot.
    """

    stages = ("supervision", "nearest")
    idle = HOLD_GOAL

    def __init__(self, prior_weight: float = 3.0,
                 explore_value: float = FullSupervision.explore_value):
        self.prior_weight = prior_weight
        self.explore_value = explore_value
        self._memo = ModelMemo().get

    def fixed_at(self, model, state, fixed):
        return fixed or {}

    def goal_set(self, model: OptionModel, state: MissionState, i: int) -> list[Goal]:
        return self._memo(model, ("goals", state, i), model.goals, state, i)

    def options(self, model: OptionModel, state: MissionState, fixed: Mapping[int, Goal]):
        """Per robot: (goals, cumulative weights), or None for a fixed robot."""
        best = self.heuristic(model, state, fixed, "supervision")
        out = []
        for i in range(model.n_robots):
            if i in fixed:
                out.append(None)
                continue
            goals = self.goal_set(model, state, i)
            weights, total = [], 0.0
            for g in goals:
                total += 1.0 + (self.prior_weight if g == best[i] else 0.0)
                weights.append(total)
            out.append((goals, weights))
        return out

    def heuristic(self, model: OptionModel, state: MissionState, fixed, kind: str):
        """``supervision``: each robot to its best value x success / hops sector, not
        claimed by a teammate (the full-supervision baseline's score, on the best
        supervised route and the belief's expected artifacts); ``nearest``:
        each robot to its fewest-hop unclaimed sector; ``naive``/``hybrid`` alias them."""
        kind = "nearest" if kind == "naive" else "supervision" if kind == "hybrid" else kind
        if fixed:
            return self._heuristic(model, state, dict(fixed), kind)
        return self._memo(model, (kind, state), self._heuristic, model, state, {}, kind)

    def _heuristic(self, model: OptionModel, state: MissionState, fixed, kind: str):
        rules = model.rules
        claimed = 0
        for j, task in enumerate(state.tasks):
            if task is not None and task.kind == SEARCH:
                claimed |= 1 << state.robots[j].location
        for g in fixed.values():
            if g.kind == GOTO:
                claimed |= 1 << g.target
        joint = [HOLD_GOAL] * model.n_robots
        values: dict[int, dict[int, float]] = {}
        for i in rules.canonical:
            if i in fixed:
                joint[i] = fixed[i]
                continue
            robot = state.robots[i]
            if not robot.status & MOBILE:
                continue
            table = model.routes(state, i)
            if robot.unreported and not rules.in_comms(state, robot.location):
                home = model.report_goal(state, i, table)
                if home is not None:
                    joint[i] = Goal(GOTO, home)
                    continue
            scores = values[i] = {}
            for g in self.goal_set(model, state, i):
                if g.kind != GOTO or claimed >> g.target & 1:
                    continue
                p, hops = table[g.target][0], table[g.target][1]
                if kind == "nearest":
                    score = 1.0 / (1 + hops)
                else:
                    value = rules.expected_hidden(state, g.target) if state.coverage[
                        g.target] < 2 else 0.0
                    if not state.visited >> g.target & 1:
                        value += self.explore_value
                    score = value * p / max(1, hops)
                scores[g.target] = score
        # distinct targets for the free robots, decided jointly (not first come)
        for i, target in assign(list(values), values).items():
            joint[i] = Goal(GOTO, target)
        return tuple(joint)

    def rollout_joint(self, model, state, kind, rng, step_only=False):
        """The joint goal a rollout of ``kind`` plays (``step_only`` changes nothing here)."""
        return self.heuristic(model, state, {}, kind)

    def sample(self, options, fixed, capacity, rng) -> tuple:
        """One joint goal drawn robot by robot (in random order) from the weights.

        Two robots never get the same target unless one has no other choice.
        """
        n = len(options)
        joint = [HOLD_GOAL] * n
        claimed = 0
        for i, g in fixed.items():
            joint[i] = g
            if g.kind == GOTO:
                claimed |= 1 << g.target
        draws, order = robot_draws(n, rng)
        for i in order:
            if options[i] is None:
                continue
            goals, cum = options[i]
            if len(goals) > 1:
                free, weights = keep_weighted(
                    goals, cum, lambda g: g.kind != GOTO or not claimed >> g.target & 1)
                if free:
                    goals, cum = free, weights
            g = goals[0] if len(goals) == 1 else pick_weighted(goals, cum, draws[n + i])
            if g.kind == GOTO:
                claimed |= 1 << g.target
            joint[i] = g
        return tuple(joint)
