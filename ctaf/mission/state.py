"""The mission state s = (s^m map, s^x robots, s^r mission): compact and hashable.

The state also holds each robot's task in progress (the action it started, with
its finish time), so one MDP step is one decision epoch of the SimPy world: the
next moment some robot finishes its action (a semi-Markov step).
"""

from __future__ import annotations

from typing import NamedTuple

# Robot status bit flags (health x^h is irreversible: flags are only ever cleared,
# except FAILED/DOCKED which are only ever set).
MOBILE = 1       # mobility works
PERCEIVING = 2   # mission perception works
FAILED = 4       # lost in the field (traversal failure, mobility failure, flat battery)
DOCKED = 8       # flyer that landed at the base when its battery ran out (not a failure)

UNKNOWN = -1     # artifact count not known to the planner (drawn from the prior on demand)


class RobotState(NamedTuple):
    """x_i = {x^m location, x^h health flags, x^r unreported artifacts}."""

    location: int
    status: int
    unreported: int


class Task(NamedTuple):
    """An action in progress.

    Attributes:
        kind: the action kind (``ctaf.mission.actions``); a move whose target was
            gone when it started is a stay.
        target: the sector a move goes to (-1 for search and stay).
        passage: the passage a move crosses (-1 for search and stay).
        finish_s: mission time at which the action ends and its outcome applies.
    """

    kind: int
    target: int
    passage: int
    finish_s: float


class MissionState(NamedTuple):
    """The full mission state.

    Attributes:
        time_s: mission clock.
        robots: one RobotState per team member.
        visited: bitmask of sectors some robot has been in.
        coverage: per sector, 0 (unseen), 1 (passed through) or 2 (searched).
        remaining: per sector, artifacts not yet found (UNKNOWN in a planner's belief).
        reported: artifacts reported to the base (the reward so far).
        lost: found artifacts lost with their robot before being reported.
        collapsed: bitmask of passages that collapsed.
        comms: index of the active comms condition (0 = nominal).
        tasks: per robot, its Task in progress or None (idle, or not yet deployed).
        relays: bitmask of the sectors holding a dropped radio relay (a breadcrumb:
            a radio that links like a standing robot, for the rest of the mission).
        relays_left: per robot, the relays it still carries; ``()`` when the team
            carries none (then the state is the same value as without relays).
    """

    time_s: float
    robots: tuple[RobotState, ...]
    visited: int
    coverage: tuple[int, ...]
    remaining: tuple[int, ...]
    reported: int
    lost: int
    collapsed: int
    comms: int
    tasks: tuple[Task | None, ...]
    relays: int = 0
    relays_left: tuple[int, ...] = ()

    @property
    def failures(self) -> int:
        return sum(1 for r in self.robots if r.status & FAILED)

    @property
    def unreported(self) -> int:
        return sum(r.unreported for r in self.robots)

    def explored_fraction(self) -> float:
        return sum(1 for c in self.coverage if c > 0) / len(self.coverage)
