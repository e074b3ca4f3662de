"""Policies by name: ``make_policy("mcts", iterations=200)`` for the CLI and runners."""

from __future__ import annotations

from ctaf.planning.baselines import BASELINES
from ctaf.planning.config import DPWConfig, parse_as, parse_field
from ctaf.planning.policy import Policy

POLICY_NAMES = ("naive", "supervision", "random", "mcts")

# The configuration of the "mcts" policy (Table I); see docs/planner.md for why.
DEFAULT_MCTS = DPWConfig(n_iterations=100, min_success=0.5, min_autonomous_success=0.9,
                         large_team_size=3, large_team_autonomous_success=0.5,
                         rollout="hybrid", half_life_s=1800.0, final_action="visits",
                         prune_dominated=True, goal_options="small-teams",
                         frontier_value=1.0, large_team_frontier_value=0.0,
                         large_team_frontier_from_count=True,
                         large_team_frontier_safe_entry=0.9)
SEARCH_FIRST = True


ALIASES = {"iterations": "n_iterations"}  # mcts option -> DPWConfig field
POLICY_FLAGS = ("restrict_map", "search_first")  # mcts options that are not config fields


def parse_mcts_option(key: str, text: str):
    """One ``KEY=VALUE`` mcts option's value, parsed by the type of what it sets.

    Raises:
        ValueError: an unknown key or a value of the wrong type.
    """
    if key in POLICY_FLAGS:
        return parse_as(bool, key, text)
    return parse_field(ALIASES.get(key, key), text)


def make_policy(name: str, **options) -> Policy:
    """Build a policy by name.

    Args:
        name: one of ``POLICY_NAMES``.
        **options: for ``mcts``: ``iterations``, ``depth``, ``max_time``, ``seed``, and
            any other :class:`DPWConfig` field by its own name (``None`` = default).
            Baselines take no options (``None`` values are ignored).

    Raises:
        ValueError: an unknown name or option.
    """
    if name in BASELINES:
        extra = [k for k, v in options.items() if v is not None and k != "seed"]
        if extra:
            raise ValueError(f"policy {name!r} takes no options (got {', '.join(extra)})")
        return BASELINES[name]()
    if name == "mcts":
        from ctaf.planning.mcts import MCTSPolicy
        fields = dict(options)
        changes = {}
        for key, value in fields.items():
            key = ALIASES.get(key, key)
            if key in POLICY_FLAGS:
                continue
            if key not in DPWConfig.__dataclass_fields__:
                raise ValueError(f"unknown mcts option {key!r}")
            changes[key] = value
        config = DEFAULT_MCTS.with_options(**changes)
        restrict = options.get("restrict_map")
        first = options.get("search_first")
        return MCTSPolicy(config, restrict_map=True if restrict is None else bool(restrict),
                          search_first=SEARCH_FIRST if first is None else bool(first))
    raise ValueError(f"unknown policy {name!r} (choose from {', '.join(POLICY_NAMES)})")
