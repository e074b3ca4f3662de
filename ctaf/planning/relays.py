"""When the heuristic policies drop a radio relay (Team CoSTAR's breadcrumbs).

The rule, shared by naive autonomy, full supervision, the planner's heuristic joint
actions, its rollouts and its goal options: a robot that carries a relay drops it,
before anything else, when it stands at the edge of the radio infrastructure's
range, i.e.

* its sector is in radio contact with the base without any robot's help (directly
  or through relays already dropped: :meth:`Rules.home_mask`),
* some open passage out of the sector leads to a sector that is not, and
* a relay there would link to a sector not yet in contact (it extends the range).

So relays are laid one after another along the way out of range, as the robots
leave it. The planner's tree may also choose ``drop-relay`` elsewhere (primitive
joint actions), wherever the relay would extend the range (:func:`extends_range`;
with ``prune_dominated``, a drop that would not is pruned as a costlier stay); this
rule is what its heuristics play.
"""

from __future__ import annotations

from ctaf.mission.state import MissionState


def extends_range(rules, state: MissionState, i: int) -> bool:
    """Whether a relay robot ``i`` may drop now would be in radio contact and link to a
    sector not yet in contact (else it is wasted: a stay that costs a relay)."""
    if not rules.can_drop(state, i):
        return False
    loc = state.robots[i].location
    home = rules.home_mask(state)
    return bool(home >> loc & 1 and rules.comms.tables(state.comms)[0][loc] & ~home)


def wants_relay(rules, state: MissionState, i: int) -> bool:
    """Whether robot ``i`` drops a relay now under the breadcrumb rule above."""
    if not extends_range(rules, state, i):
        return False
    home = rules.home_mask(state)
    collapsed = state.collapsed
    return any(not collapsed >> e & 1 and not home >> j & 1
               for j, e in rules.adjacency[state.robots[i].location])
