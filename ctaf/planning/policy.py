"""The Policy interface every planner implements (baselines, MCTS)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Mapping, Sequence

import numpy as np

from ctaf.mission.actions import GUIDED, STAY_ACTION, Action, JointAction
from ctaf.mission.model import MissionModel
from ctaf.mission.state import MissionState


class Policy(ABC):
    """Chooses actions for idle robots at a decision epoch.

    ``state`` is what the team knows (:meth:`MissionModel.belief`); ``committed``
    maps robots that are mid-action to the action they are carrying out.
    """

    name: str = "policy"

    def reset(self, model: MissionModel, rng: np.random.Generator) -> None:
        """Start a new episode on ``model``."""
        self.model = model

    @abstractmethod
    def decide(self, state: MissionState, idle: Sequence[int],
               committed: Mapping[int, Action], rng: np.random.Generator) -> dict[int, Action]:
        """Return an action for each robot in ``idle``."""

    def queue_priority(self, state: MissionState, i: int, action: Action) -> float:
        """What serving robot i's guided ``action`` first is worth (higher is served first).

        By default the gain in crossing success that guidance brings on the move's
        passage; policies that score their targets give that score instead.
        """
        return self.model.rules.guidance_gain(state, i, action.target)

    def notify(self, event: str, state: MissionState) -> None:
        """A timed event fired (replanning policies drop stale plans)."""

    def finished(self, state: MissionState) -> bool:
        """Whether the policy has nothing left to do (ends a mission where all stay)."""
        return False


def guidance_keys(policy: Policy, state: MissionState, actions: Mapping[int, Action],
                  robots: Sequence[int]) -> dict[int, tuple[float, int]]:
    """The guided robots among ``robots`` with the key the supervisor's queue sorts them
    by: :meth:`Policy.queue_priority`, highest first, then robot id."""
    rank = policy.model.rules.rank
    return {i: (-policy.queue_priority(state, i, actions[i]), rank[i]) for i in robots
            if actions.get(i, STAY_ACTION).kind == GUIDED}


def fixed_actions(n_robots: int, idle: Sequence[int],
                  committed: Mapping[int, Action]) -> dict[int, Action]:
    """Actions a planner must hold fixed: committed robots keep theirs, others not idle stay."""
    idle_set = set(idle)
    fixed = dict(committed)
    for j in range(n_robots):
        if j not in idle_set and j not in fixed:
            fixed[j] = STAY_ACTION
    return fixed


def joint_action(policy: Policy, model: MissionModel, state: MissionState,
                 rng: np.random.Generator) -> JointAction:
    """A legal MDP joint action from a policy (everyone idle at once).

    Guided robots beyond the supervisor's capacity wait (stay) this step, the MDP
    counterpart of queueing for the supervisor in the SimPy world: the queue goes
    by :meth:`Policy.queue_priority`, then robot id.
    """
    rules = model.rules
    idle = [i for i in rules.canonical if rules.is_active(state, i)]
    chosen = policy.decide(state, idle, {}, rng)
    keys = guidance_keys(policy, state, chosen, idle)
    waiting = set(sorted(keys, key=keys.__getitem__)[model.capacity:])
    return tuple(STAY_ACTION if i in waiting else chosen.get(i, STAY_ACTION)
                 for i in range(model.n_robots))
