"""The capability model: p(t | tau, xi), the chance a robot gets past a hazard.

The physical part (can this body get over this obstacle at all?) comes from a
*source*: the labelled prior table (:mod:`ctaf.capability.prior`) or a physics
calibration table (:mod:`ctaf.capability.calibration`). The operational part (does
the robot's autonomy approach the hazard sensibly?) is a fixed, documented rule in
:func:`operational_factor`: supervision removes most of the autonomy's mistakes but
never makes a physically impossible crossing possible.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

ROBOT_TYPES = ("wheeled", "legged", "flying")
HAZARD_TYPES = ("none", "stairs", "rubble", "shaft", "passage", "slope")
TERRAINS = ("tunnel", "urban", "cave")

# Parameters each hazard type takes, with their defaults (metres / degrees / 0..1).
HAZARD_PARAMETERS: dict[str, dict[str, float]] = {
    "none": {},
    "stairs": {"rise_m": 0.15, "run_m": 0.30, "steps": 6},
    "rubble": {"height_m": 0.15, "density": 0.3},
    "shaft": {"width_m": 1.0, "height_m": 10.0},
    "passage": {"width_m": 1.0, "height_m": 2.0},
    "slope": {"angle_deg": 15.0},
}


@dataclass(frozen=True)
class Hazard:
    """A traversability hazard tau on a passage.

    Args:
        type: one of :data:`HAZARD_TYPES`.
        params: sorted ``(name, value)`` pairs, e.g. ``(("rise_m", 0.15), ...)``.
    """

    type: str = "none"
    params: tuple[tuple[str, float], ...] = ()

    @staticmethod
    def make(type: str, **params: float) -> "Hazard":
        """Build a hazard, filling in defaults for missing parameters."""
        merged = dict(HAZARD_PARAMETERS[type])
        merged.update({k: float(v) for k, v in params.items()})
        return Hazard(type, tuple(sorted(merged.items())))

    def param(self, name: str) -> float:
        """Return parameter ``name`` (falling back to the type's default)."""
        for key, value in self.params:
            if key == name:
                return value
        return float(HAZARD_PARAMETERS[self.type][name])

    def as_dict(self) -> dict[str, float]:
        return dict(self.params)


# Default capability of each robot type. Speeds and perception are mission-level
# figures; the physical parameters match the physics proxies (Husky, an
# Aliengo-sized quadruped, a small multirotor). The two failure rates (per hour of
# deployment) are Poisson processes in the mission rules; 0 means never.
FAILURE_RATES = ("mobility_failure_rate_per_h", "perception_failure_rate_per_h")
DEFAULT_CAPABILITIES: dict[str, dict[str, float]] = {
    "wheeled": {"speed_mps": 1.0, "perception": 0.9, "search_rate": 1.0,
                "endurance_s": float("inf"), "wheel_radius_m": 0.165, "width_m": 0.67,
                "height_m": 0.39,
                "perception_failure_rate_per_h": 0.0, "mobility_failure_rate_per_h": 0.0},
    "legged": {"speed_mps": 0.7, "perception": 0.9, "search_rate": 1.0,
               "endurance_s": float("inf"), "leg_length_m": 0.5, "width_m": 0.321,
               "height_m": 0.6,
               "perception_failure_rate_per_h": 0.0, "mobility_failure_rate_per_h": 0.0},
    "flying": {"speed_mps": 1.5, "perception": 0.7, "search_rate": 1.3,
               "endurance_s": 900.0, "span_m": 0.32, "thrust_to_weight": 2.25,
               "width_m": 0.32, "height_m": 0.15,
               "perception_failure_rate_per_h": 0.0, "mobility_failure_rate_per_h": 0.0},
}
# Capabilities any robot type may carry, recorded only when set away from their
# default (so a team without them is the same value, and fingerprint, as before):
# ``relays``, the radio relays (breadcrumbs) a robot can drop (ctaf.mission.rules).
OPTIONAL_CAPABILITIES: dict[str, float] = {"relays": 0.0}


def capability_names(type: str) -> list[str]:
    """Every capability a robot of ``type`` may set, sorted."""
    return sorted(set(DEFAULT_CAPABILITIES[type]) | set(OPTIONAL_CAPABILITIES))


def _canonical(merged: dict[str, float]) -> tuple[tuple[str, float], ...]:
    """Sorted params, without optional capabilities left at their default."""
    return tuple(sorted((k, v) for k, v in merged.items()
                        if OPTIONAL_CAPABILITIES.get(k) != v))


@dataclass(frozen=True)
class RobotCapability:
    """Capability xi = {xi^tau mobility, xi^r mission perception} of one robot.

    Args:
        type: wheeled, legged or flying.
        params: sorted ``(name, value)`` pairs; see :data:`DEFAULT_CAPABILITIES`.
    """

    type: str
    params: tuple[tuple[str, float], ...] = field(default=())

    @staticmethod
    def make(type: str, **overrides: float) -> "RobotCapability":
        merged = dict(DEFAULT_CAPABILITIES[type])
        merged.update({k: float(v) for k, v in overrides.items()})
        return RobotCapability(type, _canonical(merged))

    def param(self, name: str) -> float:
        for key, value in self.params:
            if key == name:
                return value
        if name in OPTIONAL_CAPABILITIES:
            return OPTIONAL_CAPABILITIES[name]
        return float(DEFAULT_CAPABILITIES[self.type][name])

    def as_dict(self) -> dict[str, float]:
        return dict(self.params)

    def with_params(self, **overrides: float) -> "RobotCapability":
        merged = self.as_dict()
        merged.update({k: float(v) for k, v in overrides.items()})
        return replace(self, params=_canonical(merged))

    @property
    def speed_mps(self) -> float:
        return self.param("speed_mps")

    @property
    def perception(self) -> float:
        return self.param("perception")


class PhysicalSource(Protocol):
    """Where physical crossing probabilities come from (prior or calibration)."""

    label: str

    def physical_success(self, capability: RobotCapability, hazard: Hazard) -> float:
        """Probability the body gets over ``hazard`` when driven sensibly."""


# Chance that the robot's *autonomy* handles the approach to a hazard without a
# mistake of its own (bad line, wrong speed, misjudged edge). Supervision removes
# SUPERVISED_MISTAKE_REDUCTION of those mistakes. Plain passages (type "none")
# carry a small terrain-dependent risk instead.
AUTONOMY_RELIABILITY = {"none": 1.0, "stairs": 0.85, "rubble": 0.9, "shaft": 0.9,
                        "passage": 0.92, "slope": 0.95}
TERRAIN_RELIABILITY = {"tunnel": 0.995, "urban": 0.99, "cave": 0.97}
SUPERVISED_MISTAKE_REDUCTION = 0.8
# A scenario's ``[autonomy] gap``: the share of the supervisor's advantage that the
# robots' own autonomy still lacks on an unsupervised approach. 1 is the calibrated
# autonomy above, 0 autonomy as safe as supervision, above 1 worse autonomy.
AUTONOMY_GAP_RANGE = (0.0, 5.0)


def operational_factor(hazard: Hazard, supervised: bool, terrain: str = "tunnel",
                       autonomy_gap: float = 1.0) -> float:
    """Probability the approach itself goes right (see module docstring).

    Unsupervised, the autonomy makes ``(1 - reliability) * (s + gap * (1 - s))`` of
    mistakes, ``s`` the share supervision leaves; ``autonomy_gap`` 1 gives the
    calibrated autonomy, 0 the supervised figure. Supervised crossings ignore it.
    """
    reliability = AUTONOMY_RELIABILITY[hazard.type] * TERRAIN_RELIABILITY.get(terrain, 0.99)
    left = 1.0 - SUPERVISED_MISTAKE_REDUCTION
    if supervised:
        return 1.0 - (1.0 - reliability) * left
    if autonomy_gap == 1.0:  # the calibrated autonomy, bit for bit
        return reliability
    return max(0.0, 1.0 - (1.0 - reliability) * (left + autonomy_gap * (1.0 - left)))


class CapabilityModel:
    """p(t | tau, xi, supervised): physical source times the operational factor."""

    def __init__(self, source: PhysicalSource):
        self.source = source

    @property
    def label(self) -> str:
        return self.source.label

    def success_probability(self, capability: RobotCapability, hazard: Hazard,
                            supervised: bool, terrain: str = "tunnel",
                            autonomy_gap: float = 1.0) -> float:
        """Probability that a robot of ``capability`` crosses ``hazard``.

        Args:
            capability: the robot's capability xi.
            hazard: the hazard tau on the passage (type "none" for a plain passage).
            supervised: whether the human supervisor guides the crossing.
            terrain: terrain of the passage, for the plain-passage risk.
            autonomy_gap: the scenario's ``[autonomy] gap`` (:func:`operational_factor`).
        """
        p = self.source.physical_success(capability, hazard)
        factor = operational_factor(hazard, supervised, terrain, autonomy_gap)
        return float(min(1.0, max(0.0, p * factor)))
