"""Leaf values for the receding horizon: what the team could still gain after it.

A horizon of a few steps is short beside a mission: a plan that loses a robot in
its last steps pays nothing for it inside the horizon. The *potential* leaf value
closes that gap with an optimistic, rule-based estimate of the reward still
within reach of the surviving team:

    V(s) = sum_k E[hidden_k] * (1 - prod_i (1 - P_i(reach k) * d_i))
         + sum_i unreported_i * P_i(reach radio range) * c_i

over known, not yet searched sectors k and operational robots i, where:

* P_i(reach k) is the best product of *supervised* crossing probabilities over known
  open passages, and d_i = search_detection * perception_i: the chance that at least
  one surviving robot, each trying on its own, finds what sector k still hides;
* radio range is the rules' own (``Rules.reach``: the base's range and the team's
  relays where they stand, as a report sees it);
* c_i is robot i's credit for the time left (:func:`cargo_credit`), from T_i, its
  quickest way back into the base's radio range (its own homing's travel time when
  the scenario's autonomy homes, ``Rules.way_home``; else every hop guided, travel
  plus the supervisor's command time): 0 for cargo that cannot be brought home before
  the mission ends, falling to it linearly inside homing's window (measured on
  tunnel_qual_ign, docs/planner-history.md).

The product over robots gives a spare robot its insurance value (losing it lowers V
even while another robot could still reach the same sectors). P_i comes from
:func:`ctaf.planning.routes.reach_probabilities` (a max-product Dijkstra that, like
the rules, expands visited sectors only). It is scaled by ``leaf_weight`` < 1 so
that reward in hand beats reward in prospect. Every probability comes from the
mission rules' own tables.
"""

from __future__ import annotations

import math

from ctaf.mission.model import MissionModel
from ctaf.mission.state import FAILED, MOBILE, PERCEIVING, MissionState
from ctaf.planning.routes import guided_time_to, reach_probabilities


def potential(model: MissionModel, state: MissionState, frontier: int = 0,
              frontier_value: float = 0.0) -> float:
    """The potential leaf value V(s) (see the module docstring); 0 at a terminal state.

    Args:
        frontier: bit mask of the sectors that were frontier sectors (known,
            unvisited) at the planning root: what lies beyond them is unknown.
        frontier_value: the prior value of reaching each such sector not yet
            visited (``DPWConfig.frontier_value``), weighted by the chance that some
            robot reaches it: 1 - prod_i (1 - P_i(reach k)).
    """
    rules = model.rules
    if rules.is_terminal(state):
        return 0.0
    coverage, visited, collapsed = state.coverage, state.visited, state.collapsed
    memo = rules.memo("search_misses")
    miss: dict[int, float] = {}
    beyond: dict[int, float] = {}
    carried = 0.0
    unexplored = frontier & ~visited if frontier_value else 0
    credit = cargo_credit(model, state)
    radio = None
    for i, r in enumerate(state.robots):
        status = r.status
        if not status & MOBILE or status & FAILED:
            continue
        reach = reach_probabilities(model, state, i) if r.unreported or unexplored else None
        if r.unreported and credit[i]:
            if radio is None:
                radio = rules.reach(state)
            home = max((p for k, p in reach.items() if radio >> k & 1), default=0.0)
            carried += r.unreported * home * credit[i]
        if unexplored:  # reaching a frontier sector reveals what lies past it
            for k, p in reach.items():
                if unexplored >> k & 1:
                    beyond[k] = beyond.get(k, 1.0) * (1.0 - p)
        if not status & PERCEIVING:
            continue
        key = (i, r.location, visited, collapsed)
        terms = memo.table.get(key)  # Memo.get spelled out: per robot of every leaf
        if terms is None:
            terms = memo.store(key, _search_misses(model, state, i))
        for k, keep in terms:
            if coverage[k] < 2:
                m = miss.get(k)
                miss[k] = keep if m is None else m * keep
    total = carried
    expected_hidden = rules.expected_hidden
    for k, m in miss.items():
        total += (1.0 - m) * expected_hidden(state, k)
    for m in beyond.values():
        total += (1.0 - m) * frontier_value
    return total


def potential_key(model: MissionModel, state: MissionState) -> tuple:
    """What :func:`potential` reads of ``state``: states with equal keys have equal
    potential (for one map and frontier), whatever their clock, tasks or score.

    The robots (location, health, cargo), the visited and collapsed masks, coverage,
    the remaining artifacts, the comms condition, whether time is up, and, when some
    robot carries cargo, the carriers' credit for the time left (:func:`cargo_credit`)
    and the radio range with the team's relays (``Rules.reach``).
    """
    carrying = False
    for r in state.robots:
        if r.unreported:
            carrying = True
            break
    if not carrying:  # then potential reads neither the credits nor the radio range
        return (state.robots, state.visited, state.collapsed, state.coverage,
                state.remaining, state.comms, state.time_s >= model.rules.time_limit)
    return (state.robots, state.visited, state.collapsed, state.coverage, state.remaining,
            state.comms, state.time_s >= model.rules.time_limit,
            cargo_credit(model, state), model.rules.reach(state))


def cargo_credit(model: MissionModel, state: MissionState) -> tuple[float, ...]:
    """Per robot, the share of its cargo the leaf credits, by the time left to bring it
    home. The way back is the robot's own homing (``Rules.way_home``: travel only) when
    the scenario's autonomy homes (``homing_margin`` > 0), else the quickest chain of
    guided hops (:func:`ctaf.planning.routes.guided_time_to`), the one move that can
    then bring it back. The one way the clock enters :func:`potential`.

    Cargo whose way back T ends after the time limit is stranded: 0. With homing, the
    robot's own rule turns back once the time left is ``homing_margin`` x T; inside that
    window the credit falls linearly from 1 to 0 at a time left of T, so a carrier
    that dawdles there loses value and one that heads home keeps it (measured on
    tunnel_qual_ign, docs/planner-history.md). 1 for a robot carrying nothing.
    """
    rules = model.rules
    margin = rules.homing_margin
    left = rules.time_limit - state.time_s
    out = []
    base_mask = None
    for i, r in enumerate(state.robots):
        if not r.unreported:
            out.append(1.0)
            continue
        if margin:
            home = rules.way_home(state, i)
            seconds = math.inf if home is None else home[1]
        else:
            if base_mask is None:
                base_mask = rules.home_mask(state)
            seconds = guided_time_to(rules, i, r.location, state.visited,
                                     state.collapsed, base_mask)
        if seconds > left:
            out.append(0.0)
        elif margin > 1.0 and left < margin * seconds:
            out.append((left - seconds) / ((margin - 1.0) * seconds))
        else:
            out.append(1.0)
    return tuple(out)


def _search_misses(model: MissionModel, state: MissionState, i: int) -> list[tuple[int, float]]:
    """``[(k, 1 - P_i(reach k) d_i)]`` over the sectors robot ``i`` can reach, in the
    order of :func:`reach_probabilities`."""
    q = model.rules.detection[i][1]  # a search's
    return [(k, 1.0 - p * q) for k, p in reach_probabilities(model, state, i).items()]
