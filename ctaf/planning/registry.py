"""Policies by name: ``make_policy("mcts", iterations=200)`` for the CLI and runners."""

from __future__ import annotations

from ctaf.planning.baselines import BASELINES
from ctaf.planning.config import DPWConfig
from ctaf.planning.policy import Policy

POLICY_NAMES = ("naive", "supervision", "random", "mcts")

# The per-decision budget used for Table I (measured: see docs/planner.md).
DEFAULT_MCTS = DPWConfig()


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
        alias = {"iterations": "n_iterations"}
        changes = {}
        for key, value in fields.items():
            key = alias.get(key, key)
            if key == "restrict_map":
                continue
            if key not in DPWConfig.__dataclass_fields__:
                raise ValueError(f"unknown mcts option {key!r}")
            changes[key] = value
        config = DEFAULT_MCTS.with_options(**changes)
        restrict = options.get("restrict_map")
        return MCTSPolicy(config, restrict_map=True if restrict is None else bool(restrict))
    raise ValueError(f"unknown policy {name!r} (choose from {', '.join(POLICY_NAMES)})")
