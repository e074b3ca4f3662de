"""The full-supervision assignment as the planner's hybrid heuristic asks for it, cheaper.

The hybrid joint action (:mod:`ctaf.planning.joint_actions`) hands every robot that
cannot seek safely on its own to :meth:`FullSupervision.assign`: one joint assignment
over the robots' target tables. In a large team's rollouts that ran at almost every
step, for more robots each time, one breadth-first search per robot: its cost grew
as the square of the team (benchmarks/scaling.py). Three exact shortcuts remove most
of it, each giving the plan the assignment gives:

* :class:`PlannerSupervision` memoizes a robot's target table on what it reads (its
  state, the map masks, coverage and what is left): robots waiting in place ask the
  same question step after step.
* :func:`assignment_key` keys the assignment on what it reads instead of the whole
  state (not the clock, the other robots' tasks or the score).
* :func:`plan_while_supervisor_busy` needs no assignment at all while the supervisor
  has no capacity left: every guided move waits, so only a search or a relay drop
  can start, and who searches is clear unless two robots could search one sector.
  :func:`choice_while_supervisor_busy` is the same for a lone supervised robot.
"""

from __future__ import annotations

from ctaf.mission.actions import DROP_ACTION, SEARCH_ACTION, STAY_ACTION, Action
from ctaf.mission.state import PERCEIVING, MissionState
from ctaf.planning.baselines import FullSupervision
from ctaf.planning.relays import wants_relay
from ctaf.planning.routes import crossing_class
from ctaf.planning.sampling import ModelMemo

Plan = dict[int, tuple[Action, int, float]]  # robot -> (action, goal or -1, value)


class PlannerSupervision(FullSupervision):
    """:class:`FullSupervision` whose target tables are memoized per model.

    A robot carrying nothing reads only its own state, its supervised crossing
    probabilities (robots of one :func:`crossing_class` share a table), the visited
    and collapsed masks, coverage and the remaining artifacts (a carrier's way home
    reads the radio range as well: it is not memoized). The memo empties when
    ``model`` changes (another known map) and past ``limit`` entries.
    """

    def __init__(self, limit: int = 10_000):
        super().__init__()
        self._tables = ModelMemo(limit)

    def targets(self, state: MissionState, i: int):
        robot = state.robots[i]
        if robot.unreported:
            return super().targets(state, i)
        key = (crossing_class(self.model.rules, i), robot, state.visited, state.collapsed,
               state.coverage, state.remaining)
        return self._tables.get(self.model, key, super().targets, state, i)


def assignment_key(state: MissionState, robots: tuple[int, ...], claimed: int) -> tuple:
    """What :meth:`FullSupervision.assign` reads of ``state`` for ``robots`` (without a
    generator): equal keys give equal plans on one model.

    Without cargo: those robots' own states, the map masks, coverage, what is left,
    and the radio condition with the relays (the breadcrumb rule). A carrier's way home
    reads the whole team's radio range, so then the key is the whole state.
    """
    robot_states = tuple(state.robots[i] for i in robots)
    if any(r.unreported for r in robot_states):
        return ("assign", state, robots, claimed)
    return ("assign-reads", robot_states, robots, claimed, state.visited, state.collapsed,
            state.coverage, state.remaining, state.comms, state.relays, state.relays_left)


def plan_while_supervisor_busy(supervision: FullSupervision, state: MissionState,
                               robots, claimed: int) -> Plan | None:
    """The plan of :meth:`FullSupervision.assign` for ``robots`` as the hybrid heuristic
    plays it when the supervisor has no capacity left, or None when only the
    assignment can tell.

    Every guided move then waits (the hybrid turns it into a stay), so a robot
    searches its sector, drops a relay, or stays. A robot where coverage can rise
    (its sector not ``claimed``) is worth ``search_value`` there, more than twice any
    target's score (at most the most artifacts a sector holds plus the bonus for new
    ground, times a success probability over hops): every optimal assignment gives it
    that search, if it is the only robot there. A carrier with a way home takes it (a
    guided move: it waits) and is out of the assignment. So the assignment is needed
    only when two robots could search one sector, or when a sector holds so many
    artifacts that the margin fails.
    """
    rules = supervision.model.rules
    most_hidden = max(1.0, max(state.remaining, default=0))
    if 2 * (most_hidden + supervision.explore_value) >= supervision.search_value:
        return None
    coverage = state.coverage
    plan: Plan = {}
    searching = 0  # sectors a robot of ``robots`` searches
    for i in robots:
        robot = state.robots[i]
        if robot.unreported and supervision.targets(state, i)[0] is not None:
            plan[i] = (STAY_ACTION, -1, 0.0)  # its guided way home waits
            continue
        if wants_relay(rules, state, i):
            plan[i] = (DROP_ACTION, -1, 0.0)
            continue
        loc = robot.location
        if robot.status & PERCEIVING and coverage[loc] < 2 and not claimed >> loc & 1:
            if searching >> loc & 1:
                return None  # two robots for one search: which one is the assignment's
            searching |= 1 << loc
            plan[i] = (SEARCH_ACTION, loc, supervision.search_value)
        else:
            plan[i] = (STAY_ACTION, -1, 0.0)  # a guided move would wait for the supervisor
    return plan


def choice_while_supervisor_busy(rules, state: MissionState, i: int, claimed: int) -> Action:
    """The one supervised robot's choice (``JointActionSampler.supervision_choice``) as the
    hybrid heuristic plays it when the supervisor has no capacity left: a relay drop,
    else a search where coverage can rise (its sector not ``claimed``), else a stay
    (every guided move, home or to a target, would wait)."""
    if wants_relay(rules, state, i):
        return DROP_ACTION
    robot = state.robots[i]
    loc = robot.location
    if robot.status & PERCEIVING and state.coverage[loc] < 2 and not claimed >> loc & 1:
        return SEARCH_ACTION
    return STAY_ACTION
