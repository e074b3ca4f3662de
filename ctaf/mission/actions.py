"""Robot actions and the legal joint actions under the supervisor constraint."""

from __future__ import annotations

from typing import NamedTuple

FRONTIER = 0   # frontier-seeking: the robot's own coverage policy picks the next sector
GUIDED = 1     # guided-exploration: the supervisor picks the next sector (safer)
SEARCH = 2     # local-search: stay and search intensively
STAY = 3       # hold position (e.g. as a radio relay)
DROP = 4       # drop-relay: leave one of the robot's radio relays in its sector

ACTION_NAMES = ("frontier-seeking", "guided-exploration", "local-search", "stay", "drop-relay")


class Action(NamedTuple):
    """One robot's action; ``target`` is the next sector for guided-exploration."""

    kind: int
    target: int = -1

    def __str__(self) -> str:
        name = ACTION_NAMES[self.kind]
        return f"{name}->{self.target}" if self.kind == GUIDED else name


STAY_ACTION = Action(STAY)
SEARCH_ACTION = Action(SEARCH)
FRONTIER_ACTION = Action(FRONTIER)
DROP_ACTION = Action(DROP)

JointAction = tuple[Action, ...]


def supervised_count(joint: JointAction) -> int:
    """How many robots in a joint action need the supervisor."""
    return sum(1 for a in joint if a.kind == GUIDED)


def respects_supervisor(joint: JointAction, capacity: int) -> bool:
    """The supervisor constraint: at most ``capacity`` guided robots at once."""
    return supervised_count(joint) <= capacity
