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

    def notify(self, event: str, state: MissionState) -> None:
        """A timed event fired (replanning policies drop stale plans)."""

    def finished(self, state: MissionState) -> bool:
        """Whether the policy has nothing left to do (ends a mission where all stay)."""
        return False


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
    counterpart of queueing for the supervisor in the SimPy world.
    """
    idle = [i for i in range(model.n_robots) if model.rules.is_active(state, i)]
    chosen = policy.decide(state, idle, {}, rng)
    joint = []
    guided = 0
    for i in range(model.n_robots):
        action = chosen.get(i, STAY_ACTION)
        if action.kind == GUIDED:
            guided += 1
            if guided > model.capacity:
                action = STAY_ACTION
        joint.append(action)
    return tuple(joint)
