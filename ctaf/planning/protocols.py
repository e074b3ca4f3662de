"""What the planner asks of a generative model and of a joint action sampler.

:class:`GenerativeModel` is met by :class:`ctaf.mission.model.MissionModel`, by its
map-restricted views (:mod:`ctaf.planning.belief`) and by every wrapper
(:class:`ModelWrapper`: the frontier prior, the goal option model). An action of
such a model is whatever its ``step`` takes per robot: a primitive action, or a
goal option. :class:`Sampler` is met by
:class:`ctaf.planning.joint_actions.JointActionSampler` and
:class:`ctaf.planning.options.GoalSampler`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, runtime_checkable


@runtime_checkable
class GenerativeModel(Protocol):
    """A team MDP the planner can sample: (s, joint action) -> (s', r, info)."""

    rules: object       # the mission rules (map, draws, memos) the model steps with
    n_robots: int
    capacity: int       # supervisor slots

    def step(self, state, joint: Sequence, rng) -> tuple[object, float, object]:
        """One sampled transition: (next state, reward, step info)."""

    def is_terminal(self, state) -> bool:
        """Whether the mission is over in ``state``."""


@runtime_checkable
class Sampler(Protocol):
    """Joint actions for the tree: heuristic children first, then sampled ones."""

    stages: tuple[str, ...]   # the heuristic joint actions widening tries first, in order
    idle: object              # a robot's action in the answer at a terminal root

    def fixed_at(self, model: GenerativeModel, state, fixed: Mapping) -> Mapping:
        """The robots' actions held fixed in ``state`` (``fixed`` and any others)."""

    def options(self, model: GenerativeModel, state, fixed: Mapping) -> list:
        """Per robot: (choices, cumulative weights), or None for a fixed robot."""

    def heuristic(self, model: GenerativeModel, state, fixed: Mapping, kind: str) -> tuple:
        """The heuristic joint action of ``kind`` (one of ``stages``, or a rollout's)."""

    def sample(self, options: list, fixed: Mapping, capacity: int, rng) -> tuple:
        """One joint action drawn from ``options``, ``fixed`` kept."""

    def rollout_joint(self, model: GenerativeModel, state, kind: str, rng,
                      step_only: bool = False) -> tuple:
        """The joint action a rollout of ``kind`` plays; with ``step_only`` it only
        goes to ``step`` (entries ``step`` ignores may be placeholders)."""


class ModelWrapper:
    """A generative model around another, ``unwrapped``; it shares its rules, team size
    and supervisor capacity, and steps through it unless a subclass says otherwise."""

    def __init__(self, model: GenerativeModel):
        self.unwrapped = model
        self.rules = model.rules
        self.n_robots = model.n_robots
        self.capacity = model.capacity

    def step(self, state, joint, rng):
        return self.unwrapped.step(state, joint, rng)

    def is_terminal(self, state) -> bool:
        return self.unwrapped.is_terminal(state)
