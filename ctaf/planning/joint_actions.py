"""Joint actions for the team: the heuristic ones and a sampler that never enumerates them.

A joint action is built one robot at a time (as in multiagent rollout), each robot's
action drawn from a prior that favours the naive-autonomy and the full-supervision
choices, under the supervisor's capacity. :class:`JointActionSampler` is what the
primitive DPW tree widens with; :class:`ctaf.planning.options.GoalSampler` plays the
same part over goal options.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ctaf.mission.actions import (DROP_ACTION, FRONTIER, FRONTIER_ACTION, GUIDED, SEARCH,
                                  SEARCH_ACTION, STAY, STAY_ACTION, Action, JointAction)
from ctaf.mission.model import MissionModel
from ctaf.mission.rules import task_action
from ctaf.mission.state import MOBILE, PERCEIVING, MissionState
from ctaf.planning.config import AUTONOMY_FALLBACK
from ctaf.planning.relays import extends_range, wants_relay
from ctaf.planning.sampling import ModelMemo, keep_weighted, pick_weighted, robot_draws
from ctaf.planning.team_supervision import (PlannerSupervision, assignment_key,
                                            choice_while_supervisor_busy,
                                            plan_while_supervisor_busy)
from ctaf.seeding import uniform_list

_HEURISTIC_STAGES = ("naive", "supervision", "hybrid")  # the first children, in order


def naive_joint(model: MissionModel, state: MissionState,
                fixed: Mapping[int, Action] | None = None,
                carrying_on: Action | None = None) -> JointAction:
    """The naive-autonomy joint action: drop a relay at the edge of radio range
    (:mod:`ctaf.planning.relays`), else search an unsearched sector, else seek a frontier.

    A frontier-seeking robot with nowhere to go stays (the model's ``step`` does
    that), so this matches :class:`NaiveAutonomy` inside the MDP. A robot with a
    task in progress gets its task's action, or ``carrying_on`` when given: the
    model's ``step`` ignores those entries, so a joint that only goes to ``step``
    may skip them.
    """
    rules = model.rules
    start = rules.start_time
    now = state.time_s
    coverage = state.coverage
    tasks = state.tasks
    relays_left = state.relays_left  # empty: no robot carries a relay to drop
    joint = []
    for i, r in enumerate(state.robots):
        task = tasks[i]
        if task is not None:  # mid-action: it carries on
            joint.append(task_action(task) if carrying_on is None else carrying_on)
        elif fixed and i in fixed:
            joint.append(fixed[i])
        elif not r.status & MOBILE or now < start[i]:
            joint.append(STAY_ACTION)
        elif relays_left and relays_left[i] and wants_relay(rules, state, i):
            joint.append(DROP_ACTION)
        elif r.status & PERCEIVING and coverage[r.location] < 2:
            joint.append(SEARCH_ACTION)
        else:
            joint.append(FRONTIER_ACTION)
    return tuple(joint)


def fixed_at(model: MissionModel, state: MissionState,
             fixed: Mapping[int, Action] | None) -> Mapping[int, Action]:
    """The actions held fixed in ``state``: ``fixed``, and every task in progress."""
    if not any(state.tasks):
        return fixed or {}
    out = dict(fixed or {})
    out.update(model.rules.busy_actions(state))
    return out


def count_joint_actions(options, fixed: Mapping[int, Action], capacity: int,
                        cap: int = 1 << 30) -> int:
    """How many joint actions the sampler can produce (supervisor capacity kept).

    A small dynamic programme over robots on the number of guided robots, capped at
    ``cap`` so that it stays cheap for large teams.
    """
    used = sum(1 for a in fixed.values() if a.kind == GUIDED)
    ways = [0] * (capacity + 1)
    if used > capacity:
        return 0
    ways[used] = 1
    for opt in options:
        if opt is None:
            continue
        unguided = opt[2] if len(opt) == 3 else None  # (actions, weights) without guided
        other = len(unguided[0]) if unguided is not None else \
            sum(1 for a in opt[0] if a.kind != GUIDED)
        guided = len(opt[0]) - other
        new = [0] * (capacity + 1)
        for g, w in enumerate(ways):
            if not w:
                continue
            new[g] = min(cap, new[g] + w * other)
            if g < capacity:
                new[g + 1] = min(cap, new[g + 1] + w * guided)
        ways = new
    return min(cap, sum(ways))


class RobotChoices(list):
    """What :meth:`JointActionSampler.options` returns: per robot (actions, cumulative
    weights, the pair without guided actions), or None for a held robot; plus, for
    the ``held`` actions it was built with, the robots that choose (``free``), the
    joint with the held actions in place (``base``) and how many are guided."""

    __slots__ = ("held", "free", "base", "guided")


def _not_guided(action: Action) -> bool:
    return action.kind != GUIDED


def _choice_entry(actions: list[Action], cum: list) -> tuple:
    """(actions, cumulative weights, the pair without the guided actions)."""
    return actions, cum, keep_weighted(actions, cum, _not_guided)


def risky(model: MissionModel, state: MissionState, i: int, action: Action,
          min_success: float, min_autonomous: float | None = None) -> bool:
    """Whether ``action`` may send robot ``i`` over a passage it crosses with p < min_success.

    Guided: the supervised crossing to its target. Frontier-seeking: every move the
    rules' coverage policy may make (``frontier_moves``), with the unsupervised
    probability, held to ``max(min_success, min_autonomous)``.
    """
    if action.kind not in (FRONTIER, GUIDED):
        return False
    if action.kind == FRONTIER and min_autonomous is not None:
        min_success = max(min_success, min_autonomous)
    if min_success <= 0.0:
        return False
    rules = model.rules
    loc = state.robots[i].location
    p_cross = rules.p_cross[i]
    if action.kind == GUIDED:
        e = rules.passage_between[(loc, action.target)]
        return p_cross[e][1] < min_success
    least = least_frontier_success(rules, state, i)
    return least is not None and least < min_success


def least_frontier_success(rules, state: MissionState, i: int) -> float | None:
    """The lowest unsupervised success over the moves frontier-seeking may make robot
    ``i`` take (``Rules.frontier_moves``), or None when it would not move."""
    moves = rules.frontier_moves(state, i)
    if not moves:
        return None
    p_cross = rules.p_cross[i]
    return min(p_cross[e][0] for _, e in moves)


def seeks_safely(model: MissionModel, state: MissionState, i: int, threshold: float) -> bool:
    """Whether frontier-seeking would move robot ``i`` with every move it may make at
    least ``threshold`` safe on its own."""
    least = least_frontier_success(model.rules, state, i)
    return least is not None and (threshold <= 0.0 or least >= threshold)


class JointActionSampler:
    """Feasible joint actions built one robot at a time from a heuristic prior.

    Each robot's legal actions get weight 1, plus ``prior_weight`` for the naive
    choice and for the full-supervision choice. Robots are visited in a random
    order; once the supervisor's capacity is used, guided actions are excluded. With
    ``no_idle_success``, a robot whose frontier-seeking is that safe on its own is
    never offered stay, and the heuristic joints send it frontier-seeking instead.
    """

    stages = _HEURISTIC_STAGES
    idle = STAY_ACTION  # what a robot does in the answer at a terminal root

    def __init__(self, prior_weight: float = 3.0, min_success: float = 0.0,
                 prune_dominated: bool = False, min_autonomous: float = 0.0,
                 no_idle_success: float = 0.0):
        self.prior_weight = prior_weight
        self.no_idle_success = no_idle_success
        self.min_success = min_success
        self.min_autonomous = min_autonomous
        self.prune_dominated = prune_dominated
        self._supervision = PlannerSupervision()
        self._memo = ModelMemo().get

    def supervision_choice(self, model: MissionModel, state: MissionState, i: int,
                           claimed: int = 0, choices: dict | None = None) -> tuple[Action, int]:
        """The full-supervision baseline's (action, goal sector) for robot ``i``, memoized.

        ``claimed`` is a bit mask of sectors teammates are already heading to or
        searching; the supervisor sends robot ``i`` elsewhere (as the baseline does).
        The goal is -1 for a stay. ``choices``: this state's memo
        (:meth:`_choices_at`), for callers that ask for several robots.
        """
        if choices is None:
            choices = self._choices_at(model, state)
        hit = choices.get((i, claimed))
        if hit is None:
            hit = choices[(i, claimed)] = self._supervision_choice(model, state, i, claimed)
        return hit

    def _choices_at(self, model: MissionModel, state: MissionState) -> dict:
        """The memo of ``state``'s supervision choices, keyed (robot, claimed).

        One dictionary per state, so that a caller asking for several robots
        hashes the state once.
        """
        return self._memo(model, ("choices", state), dict)

    def _supervision_choice(self, model: MissionModel, state: MissionState, i: int,
                            claimed: int) -> tuple[Action, int]:
        robot = state.robots[i]
        if state.relays_left and wants_relay(model.rules, state, i):  # a breadcrumb first
            return DROP_ACTION, -1
        if robot.status & PERCEIVING and state.coverage[robot.location] < 2 \
                and not claimed >> robot.location & 1:
            return SEARCH_ACTION, robot.location
        if robot.unreported:  # the way home depends on the team's radio relays
            return self._supervision_target(model, state, i, claimed)
        # Otherwise the baseline's choice reads only this robot, the map, the
        # coverage and what is left: many states share it.
        key = ("target", i, robot, state.visited, state.collapsed, state.coverage,
               state.remaining, claimed)
        return self._memo(model, key, self._supervision_target, model, state, i, claimed)

    def _supervision_target(self, model: MissionModel, state: MissionState, i: int,
                            claimed: int) -> tuple[Action, int]:
        sup = self._supervision
        sup.model = model
        taken = {s for s in range(model.rules.n_sectors) if claimed >> s & 1}
        target = sup.choose_target(state, i, taken)
        return (STAY_ACTION, -1) if target is None else (Action(GUIDED, target[0]), target[1])

    def options(self, model: MissionModel, state: MissionState,
                fixed: Mapping[int, Action]) -> list[tuple | None]:
        """Per robot: (actions, cumulative weights, the same two without the guided
        actions, or None for a single action), or None for a fixed robot.

        ``fixed`` must already hold the tasks in progress (:func:`fixed_at`).
        """
        rules = model.rules
        naive = naive_joint(model, state, fixed)
        choices = None
        out = RobotChoices()
        for i in range(model.n_robots):
            if i in fixed:
                out.append(None)
                continue
            actions = rules.robot_actions(state, i)
            if (self.min_success > 0 or self.min_autonomous > 0) and len(actions) > 1:
                actions = [a for a in actions if not risky(
                    model, state, i, a, self.min_success, self.min_autonomous)]
            if self.no_idle_success and len(actions) > 1 and STAY_ACTION in actions \
                    and seeks_safely(model, state, i, self.no_idle_success):
                actions = [a for a in actions if a.kind != STAY]
            if self.prune_dominated and len(actions) > 1:
                robot = state.robots[i]
                if not robot.status & PERCEIVING or state.coverage[robot.location] >= 2:
                    # a search that cannot raise coverage only takes longer than stay
                    actions = [a for a in actions if a.kind != SEARCH]
                if actions[-1] == DROP_ACTION and not extends_range(rules, state, i):
                    actions = actions[:-1]  # a wasted relay: a stay that costs one
            if len(actions) == 1:
                out.append((actions, [1.0], None))
                continue
            if choices is None:
                choices = self._choices_at(model, state)
            sup = self.supervision_choice(model, state, i, 0, choices)[0]
            out.append(self._weighted(actions, naive[i], sup))
        out.held = fixed
        out.free = [i for i, o in enumerate(out) if o is not None]
        out.base = tuple([fixed.get(i, STAY_ACTION) for i in range(len(out))])
        guided = 0
        for a in fixed.values():
            if a.kind == GUIDED:
                guided += 1
        out.guided = guided
        return out

    def _weighted(self, actions: list[Action], naive: Action, sup: Action) -> tuple:
        """The choice entry of one robot (as :func:`_choice_entry`): weight 1 per
        action, plus ``prior_weight`` for the naive and for the supervision choice."""
        prior = self.prior_weight
        weights, kept, kept_weights = [], [], []
        total = kept_total = 0.0
        for a in actions:
            w = 1.0
            if a == naive:
                w += prior
            if a == sup:
                w += prior
            before = total
            total += w
            weights.append(total)
            if a.kind != GUIDED:  # keep_weighted's arithmetic, on the same sums
                kept_total += total - before
                kept.append(a)
                kept_weights.append(kept_total)
        return actions, weights, (kept, kept_weights)

    def heuristic(self, model: MissionModel, state: MissionState,
                  held: Mapping[int, Action], kind: str) -> JointAction:
        """The naive, the (capacity-trimmed) supervision or the hybrid joint action.

        ``held`` are the actions held fixed, tasks in progress included
        (:func:`fixed_at`): those robots keep them. With ``min_success`` set, a
        robot whose heuristic action is risky stays.
        """
        if kind == "hybrid":
            joint = self._supervised_joint(model, state, held,
                                           self.min_autonomous or AUTONOMY_FALLBACK)
        elif kind == "naive":
            joint = naive_joint(model, state, held)
            if self.min_success > 0 or self.min_autonomous > 0:
                joint = tuple(STAY_ACTION if i not in held and risky(
                    model, state, i, a, self.min_success, self.min_autonomous) else a
                    for i, a in enumerate(joint))
        else:
            joint = self._supervised_joint(model, state, held, None)
        if self.no_idle_success:
            joint = tuple(FRONTIER_ACTION if a.kind == STAY and i not in held
                          and model.rules.is_active(state, i)
                          and seeks_safely(model, state, i, self.no_idle_success) else a
                          for i, a in enumerate(joint))
        return joint

    def hybrid_joint(self, model: MissionModel, state: MissionState,
                     fixed: Mapping[int, Action]) -> JointAction:
        """Supervised autonomy: autonomy where it is safe, the supervisor elsewhere.

        Per robot: search where coverage can rise; else frontier-seeking when none
        of the moves the coverage policy may make is risky (``min_autonomous``,
        0.9 when unset); else the full-supervision choice while the supervisor has
        capacity, otherwise stay. Not memoized per state: in a large team's rollouts
        states rarely repeat, and hashing each cost more than the repeats saved.
        """
        threshold = self.min_autonomous or AUTONOMY_FALLBACK
        return self._supervised_joint(model, state, fixed_at(model, state, fixed), threshold)

    def _supervised_joint(self, model: MissionModel, state: MissionState,
                          fixed: Mapping[int, Action], autonomy: float | None) -> JointAction:
        """Supervision choices, assigned jointly and trimmed to the supervisor's capacity
        by their value (surplus robots stay; ties by robot id).

        With ``autonomy`` set, a robot that has nothing to search takes frontier-seeking
        instead when no move it may make is below that unsupervised success.
        """
        rules = model.rules
        guided = 0
        claimed = 0  # sectors a teammate is heading to or searching
        for j, a in fixed.items():
            if a.kind == GUIDED:
                guided += 1
                claimed |= 1 << a.target
            elif a.kind == SEARCH:
                claimed |= 1 << state.robots[j].location
        joint = [STAY_ACTION] * model.n_robots
        supervised = []  # robots the supervisor decides for
        for i in rules.canonical:
            if i in fixed:
                joint[i] = fixed[i]
                continue
            if not rules.is_active(state, i):
                continue
            if autonomy is not None:
                robot = state.robots[i]
                searchable = robot.status & PERCEIVING and state.coverage[robot.location] < 2
                if not searchable and seeks_safely(model, state, i, autonomy):
                    joint[i] = FRONTIER_ACTION
                    continue
            supervised.append(i)
        if len(supervised) == 1:
            i = supervised[0]
            if guided >= model.capacity:
                joint[i] = choice_while_supervisor_busy(rules, state, i, claimed)
            else:
                joint[i] = self.supervision_choice(model, state, i, claimed,
                                                   self._choices_at(model, state))[0]
        elif supervised:  # several at once: one joint assignment, the queue by value
            plan = self._plan(model, state, tuple(supervised), claimed, guided)
            queue = sorted((i for i in supervised if plan[i][0].kind == GUIDED),
                           key=lambda i: (-plan[i][2], rules.rank[i]))
            waiting = set(queue[max(0, model.capacity - guided):])
            for i in supervised:
                joint[i] = STAY_ACTION if i in waiting else plan[i][0]
        return tuple(joint)

    def _plan(self, model: MissionModel, state: MissionState, robots: tuple[int, ...],
              claimed: int, guided: int) -> dict:
        """The supervision assignment's plan for ``robots`` (:mod:`.team_supervision`:
        none needed while the supervisor is busy, else memoized on what it reads)."""
        if guided >= model.capacity:
            sup = self._supervision
            sup.model = model
            plan = plan_while_supervisor_busy(sup, state, robots, claimed)
            if plan is not None:
                return plan
        return self._memo(model, assignment_key(state, robots, claimed), self._assignment,
                          model, state, list(robots), claimed)

    def _assignment(self, model: MissionModel, state: MissionState, robots: list[int],
                    claimed: int) -> dict:
        sup = self._supervision
        sup.model = model
        taken = {s for s in range(model.rules.n_sectors) if claimed >> s & 1}
        return sup.assign(state, robots, taken)

    fixed_at = staticmethod(fixed_at)

    def rollout_joint(self, model: MissionModel, state: MissionState, kind: str,
                      rng: np.random.Generator, step_only: bool = False) -> JointAction:
        """The joint action a rollout of ``kind`` plays (random: uniform per robot).

        ``step_only``: the joint only goes to ``step``, so the naive rollout may give
        robots with a task in progress a stay placeholder (``step`` ignores them).
        """
        if kind == "naive":
            return naive_joint(model, state, None, STAY_ACTION if step_only else None)
        if kind == "hybrid":
            return self.hybrid_joint(model, state, {})
        if kind == "supervision":
            return self.heuristic(model, state, fixed_at(model, state, None), kind)
        busy = fixed_at(model, state, None)
        options = self.options(model, state, busy)
        options = [None if o is None else _choice_entry(o[0], list(range(1, len(o[0]) + 1)))
                   for o in options]
        return self.sample(options, busy, model.capacity, rng)

    def sample(self, options, fixed: Mapping[int, Action], capacity: int,
               rng: np.random.Generator) -> JointAction:
        """One joint action drawn robot by robot, respecting the supervisor capacity."""
        n = len(options)
        if type(options) is RobotChoices and options.held is fixed:
            if len(options.free) < 2:
                # At most one robot chooses (the others are held): the robot order
                # does not matter, only its uniform does. The same draws and result.
                draws = uniform_list(rng, 2 * n)
                base = options.base
                if not options.free:
                    return base
                i = options.free[0]
                actions, cum, unguided = options[i]
                if len(actions) == 1:
                    a = actions[0]
                else:
                    if options.guided >= capacity:
                        actions, cum = unguided
                    a = pick_weighted(actions, cum, draws[n + i])
                return base[:i] + (a,) + base[i + 1:]
            joint = list(options.base)  # the held actions in place, stay elsewhere
            guided = options.guided
            draws = uniform_list(rng, 2 * n)  # robot_draws' draws; its order, free robots only
            order = sorted(options.free, key=draws.__getitem__)
        else:
            joint = [STAY_ACTION] * n
            guided = 0
            for i, a in fixed.items():
                joint[i] = a
                if a.kind == GUIDED:
                    guided += 1
            draws, order = robot_draws(n, rng)
        for i in order:
            opt = options[i]
            if opt is None:
                continue
            actions, cum, unguided = opt
            if len(actions) == 1:
                joint[i] = actions[0]
                continue
            if guided >= capacity:
                actions, cum = unguided
            a = pick_weighted(actions, cum, draws[n + i])
            if a.kind == GUIDED:
                guided += 1
            joint[i] = a
        return tuple(joint)
