"""Configuration of the MCTS-DPW planner, kept apart from the planner it builds."""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, fields, replace

ROLLOUTS = ("naive", "supervision", "hybrid", "random", "none")
LEAF_VALUES = ("potential", "none")
GOAL_OPTIONS = ("off", "on", "small-teams")
# Unsupervised success at which the heuristics and the goal options trust autonomy
# when no ``min_autonomous_success`` is set.
AUTONOMY_FALLBACK = 0.9


# Each large-team override and the plain field it sets for a large team.
TEAM_OVERRIDES = {"large_team_frontier_value": "frontier_value",
                  "large_team_frontier_from_count": "frontier_from_count",
                  "large_team_frontier_safe_entry": "frontier_safe_entry",
                  "large_team_autonomous_success": "min_autonomous_success",
                  "large_team_no_idle_success": "no_idle_success",
                  "large_team_robot_value_from_count": "robot_value_from_count"}


@dataclass(frozen=True)
class DPWConfig:
    """Double-progressive-widening MCTS parameters (MCTS.jl's DPWSolver, plus ours).

    The fields come in four groups (``FIELD_GROUPS``): the search parameters, as in
    MCTS.jl's ``DPWSolver``; the domain priors (what the planner is told about the
    mission beyond its rules); the large-team overrides, which :meth:`for_team`
    resolves once per team into the plain fields; and the goal options. The planner
    reads only a resolved configuration.

    Attributes:
        depth: tree depth in MDP steps, i.e. decision epochs (a step ends when the
            next robot is free), the planning horizon. ``None`` uses the scenario's
            ``planning_horizon``.
        exploration_constant: c in the UCB score q + c*sqrt(log N / n).
        n_iterations: simulations per decision (upper bound).
        max_time: wall-clock seconds per decision (upper bound); ``None`` = no limit.
            The search stops at whichever of the two comes first (anytime).
        k_action, alpha_action: a new joint action is added at a state node while
            #children <= k_action * N(s)^alpha_action.
        k_state, alpha_state: a new outcome is sampled at an action node while
            #children <= k_state * n(s,a)^alpha_state; otherwise a stored (s', r) is
            reused, drawn in proportion to its weight (see ``count_reuses``).
        count_reuses: a reuse adds to the weight of the outcome it drew (visit-weighted
            reuse, the default). False weighs outcomes by the fresh draws only, as
            MCTS.jl draws from its list of generated transitions (docs/planner-history.md
            has the measured comparison).
        keep_tree: reuse the subtree under the new root between decisions.
        check_repeat_state: merge identical states through one dictionary.
        check_repeat_action: never add the same joint action twice under a node.
        replay_transitions: with ``check_repeat_state`` and a model whose draws all go
            through its rules (``draws_through_rules``), a fresh outcome of an action
            node is drawn down its draw trie (:mod:`ctaf.planning.transitions`): the
            same random draws ``step`` would make, answered from the steps sampled
            there before, and ``step`` runs only when they lead somewhere new. Exact:
            the search is the same draw for draw, only faster. Off: step every time.
        rollout: leaf estimate policy, one of ``ROLLOUTS`` (``none`` = value 0).
        rollout_depth: steps of the leaf rollout. ``None`` (default) rolls out to the
            end of the horizon, i.e. ``depth - tree depth of the leaf``; an integer
            caps it independently of the tree depth (never confused with it).
        leaf_value: value of a non-terminal state where the horizon (or the
            rollout) ends: ``potential`` (:mod:`ctaf.planning.value`) or ``none`` (0).
        leaf_weight: scale of the leaf value (< 1: reward in hand beats prospects).
        frontier_value: the planner's prior for what lies past the frontier (its map
            ends there): a planning-only reward earned by each robot arriving in a
            sector that was a frontier at the root (known, unvisited) where no robot
            had been, and counted once in
            the potential leaf value for such sectors not yet reached, while some
            robot can still reach them (:class:`ctaf.planning.belief.FrontierPrior`,
            :func:`ctaf.planning.value.potential`). The mission reward reported is
            unchanged. 0 = off.
        frontier_from_count: set ``frontier_value`` at each root to the artifacts the
            scenario announces but the team has not located, per frontier sector,
            faded by the fraction of mission time left
            (:func:`ctaf.planning.belief.frontier_value_from_count`); it replaces
            ``frontier_value``.
        frontier_safe_entry: the frontier prior pays for a sector only when the robot
            reaching it could have entered it on its own with at least this success,
            and the leaf counts only such sectors: the prior rewards exploration
            autonomy can do safely, never a gamble on a risky crossing
            (:meth:`ctaf.planning.belief.FrontierPrior.safe_for`). 0 = every sector.
        large_team_frontier_value, large_team_frontier_from_count,
        large_team_frontier_safe_entry, large_team_autonomous_success,
        large_team_no_idle_success, large_team_robot_value_from_count: for a large
            team (``large_team_size``), the value of ``frontier_value``,
            ``frontier_from_count``, ``frontier_safe_entry``,
            ``min_autonomous_success``, ``no_idle_success`` and
            ``robot_value_from_count``; ``None`` (the default): no difference.
        robot_value: added to the leaf value per robot still operational, a small
            planning-only term that makes losing a robot for nothing strictly worse
            (the mission reward reported is unchanged).
        discount: per-step discount of the return.
        half_life_s: discount in mission time: a reward earned ``t`` seconds after
            the root counts ``0.5 ** (t / half_life_s)``. It makes the planner prefer
            the faster of two equally rewarding plans (e.g. autonomy over waiting for
            the supervisor's command where both are safe). ``None`` = off.
        min_success: action pruning: the tree never proposes a move whose crossing
            succeeds with probability below this (guided: supervised probability;
            frontier-seeking: unsupervised, over every passage the coverage policy
            may take). 0 disables it. Rollouts are not pruned.
        min_autonomous_success: the same pruning for frontier-seeking (autonomous)
            moves, with its own, usually higher, threshold on the unsupervised
            probability: autonomy is trusted only where it is nearly safe, and hazards
            are crossed under supervision. 0 = use ``min_success``.
        large_team_size: robots per supervisor slot from which a team counts as
            large (the supervisor is oversubscribed; with one supervisor and seven
            robots, waiting for a command at every hazard costs more than some
            autonomous risk).
        no_idle_success: the tree never proposes stay for an idle robot whose
            frontier-seeking would move it with every move it may make at least this
            safe on its own (unsupervised): a robot held where autonomy is safe only
            waits for a supervisor many robots share. 0 = off.
        robot_value_from_count: ``robot_value`` at each root is this times what one
            operational robot is still worth to the team
            (:func:`ctaf.planning.belief.future_per_robot`), so that a team does not
            spend robots as if they were free once the autonomy is pushed on. 0 = off.
        prune_dominated: never propose a local search that cannot raise coverage
            (sector already searched, or perception lost): stay does the same, sooner;
            nor a drop-relay whose relay would extend no radio range (a stay that
            costs a relay, :func:`ctaf.planning.relays.extends_range`).
        prior_weight: extra weight of the heuristic (naive / supervision) per-robot
            choices when joint actions are sampled for widening.
        goal_options: plan over goal options (:mod:`ctaf.planning.options`): each
            robot's choice is a goal sector, and one tree step runs until some robot
            has reached and searched its goal, so ``depth`` counts completed goals.
            One of ``GOAL_OPTIONS``: ``off``, ``on``, or ``small-teams`` (on below
            ``large_team_size`` robots per supervisor slot: with many robots one
            goal spans many decision epochs and an option step costs too much).
        final_action: ``q`` (MCTS.jl: argmax Q; ties: more visits, then the smaller
            joint action) or ``visits`` (the most visited child, ties: higher Q).
        seed: seed of the planner's generator when ``plan`` is given none.
    """

    # search parameters (MCTS.jl's DPWSolver)
    depth: int | None = None
    exploration_constant: float = 1.0
    n_iterations: int = 200
    max_time: float | None = None
    k_action: float = 4.0
    alpha_action: float = 0.5
    k_state: float = 2.0
    alpha_state: float = 0.3
    count_reuses: bool = True
    keep_tree: bool = False
    check_repeat_state: bool = True
    check_repeat_action: bool = True
    replay_transitions: bool = True
    rollout: str = "naive"
    rollout_depth: int | None = None
    discount: float = 1.0
    final_action: str = "q"
    seed: int = 0
    # domain priors
    leaf_value: str = "potential"
    leaf_weight: float = 0.5
    frontier_value: float = 0.0
    frontier_from_count: bool = False
    frontier_safe_entry: float = 0.0
    robot_value: float = 0.0
    robot_value_from_count: float = 0.0
    half_life_s: float | None = None
    prior_weight: float = 3.0
    min_success: float = 0.0
    min_autonomous_success: float = 0.0
    no_idle_success: float = 0.0
    prune_dominated: bool = True
    # large-team overrides (resolved by for_team)
    large_team_size: int = 3
    large_team_frontier_value: float | None = None
    large_team_frontier_from_count: bool | None = None
    large_team_frontier_safe_entry: float | None = None
    large_team_autonomous_success: float | None = None
    large_team_no_idle_success: float | None = None
    large_team_robot_value_from_count: float | None = None
    # options
    goal_options: str = "off"

    def __post_init__(self):
        if self.depth is not None and self.depth < 1:
            raise ValueError("depth must be >= 1")
        if self.n_iterations < 1:
            raise ValueError("n_iterations must be >= 1")
        if self.half_life_s is not None and not self.half_life_s > 0:
            raise ValueError("half_life_s must be > 0")
        if self.max_time is not None and not self.max_time > 0:
            raise ValueError("max_time must be > 0")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {ROLLOUTS}")
        if self.final_action not in ("q", "visits"):
            raise ValueError("final_action must be 'q' or 'visits'")
        if self.goal_options not in GOAL_OPTIONS:
            raise ValueError(f"goal_options must be one of {GOAL_OPTIONS}")
        if self.leaf_value not in LEAF_VALUES:
            raise ValueError(f"leaf_value must be one of {LEAF_VALUES}")
        if self.rollout_depth is not None and self.rollout_depth < 0:
            raise ValueError("rollout_depth must be >= 0")
        if self.large_team_size < 1:
            raise ValueError("large_team_size must be >= 1")
        thresholds = [self.min_success, self.min_autonomous_success, self.no_idle_success,
                      self.frontier_safe_entry]
        thresholds += [getattr(self, f"large_team_{name}") for name in (
            "autonomous_success", "no_idle_success", "frontier_safe_entry")]
        if not all(0.0 <= t <= 1.0 for t in thresholds if t is not None):
            raise ValueError("success thresholds must lie in [0, 1]")
        for name in ("robot_value_from_count", "large_team_robot_value_from_count"):
            if (getattr(self, name) or 0.0) < 0:
                raise ValueError(f"{name} must be >= 0")
        for name in ("k_action", "k_state"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")

    @property
    def time_limit(self) -> float:
        """``max_time`` as a float (infinity when unset)."""
        return math.inf if self.max_time is None else float(self.max_time)

    def for_team(self, n_robots: int, capacity: int) -> DPWConfig:
        """This configuration for a team of ``n_robots`` with ``capacity`` supervisor
        slots: a large team's overrides moved into the plain fields, every override
        cleared, and ``goal_options`` decided (``on`` or ``off``). Resolving twice
        changes nothing."""
        changes: dict = dict.fromkeys(TEAM_OVERRIDES)
        if self.is_large_team(n_robots, capacity):
            for override, plain in TEAM_OVERRIDES.items():
                value = getattr(self, override)
                if value is not None:
                    changes[plain] = value
        changes["goal_options"] = "on" if self.uses_goal_options(n_robots, capacity) else "off"
        return replace(self, **changes)

    def is_large_team(self, n_robots: int, capacity: int) -> bool:
        """At least ``large_team_size`` robots per supervisor slot."""
        return n_robots >= self.large_team_size * max(1, capacity)

    def uses_goal_options(self, n_robots: int, capacity: int) -> bool:
        """Whether the planner searches over goal options for this team."""
        if self.goal_options == "small-teams":
            return not self.is_large_team(n_robots, capacity)
        return self.goal_options == "on"

    def with_options(self, **changes) -> DPWConfig:
        """A copy with some fields changed (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


def _groups() -> dict[str, tuple[str, ...]]:
    """The fields per group, in declaration order (the comments in the class body)."""
    names = [f.name for f in fields(DPWConfig)]
    cut = [names.index(first) for first in ("depth", "leaf_value", "large_team_size",
                                            "goal_options")] + [len(names)]
    return {group: tuple(names[a:b]) for group, a, b in zip(
        ("search", "priors", "large_team", "options"), cut, cut[1:])}


FIELD_GROUPS = _groups()


def parse_field(name: str, text: str):
    """``text`` as a value of the field ``name``, by the field's declared type.

    ``none`` is None for an optional field; a bool is ``true``/``false``; a float
    field takes an integer as it is written (so ``1`` stays ``1``).

    Raises:
        ValueError: an unknown field, or text that is no value of its type.
    """
    hint = typing.get_type_hints(DPWConfig).get(name)
    if hint is None:
        raise ValueError(f"unknown mcts option {name!r}")
    kinds = typing.get_args(hint) or (hint,)
    if type(None) in kinds and text.strip().lower() == "none":
        return None
    kind = next(k for k in kinds if k is not type(None))
    return parse_as(kind, name, text)


def parse_as(kind: type, name: str, text: str):
    """``text`` as a ``kind`` (bool, int, float or str) for the option ``name``."""
    word = text.strip()
    if kind is bool:
        if word.lower() not in ("true", "false"):
            raise ValueError(f"{name} must be true or false, got {text!r}")
        return word.lower() == "true"
    if kind is str:
        return text
    try:
        return int(word)
    except ValueError:
        if kind is int:
            raise ValueError(f"{name} must be an integer, got {text!r}") from None
    try:
        return float(word)
    except ValueError:
        raise ValueError(f"{name} must be a number, got {text!r}") from None
