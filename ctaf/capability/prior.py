"""The labelled PRIOR table: hand-set physical crossing probabilities.

These are priors, not measurements. Each curve is a logistic
``p = lo + (hi - lo) / (1 + exp((x - x50) / scale))`` in one hazard parameter
(decreasing in x when scale > 0), with its rationale. Physics calibration
(:mod:`ctaf.capability.calibration`) replaces them; the prior is opt-in once a
calibration table ships.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ctaf.capability.model import Hazard, RobotCapability


@dataclass(frozen=True)
class PriorCurve:
    parameter: str
    x50: float
    scale: float
    hi: float = 0.99
    lo: float = 0.0
    rationale: str = ""

    def __call__(self, x: float) -> float:
        z = (x - self.x50) / self.scale
        z = max(-60.0, min(60.0, z))
        return self.lo + (self.hi - self.lo) / (1.0 + math.exp(z))


# (robot type, hazard type) -> curve. Width curves use a *negative* scale: success
# rises with the free width.
PRIOR_TABLE: dict[tuple[str, str], PriorCurve] = {
    ("wheeled", "stairs"): PriorCurve("rise_m", 0.13, 0.008, hi=0.98, rationale=(
        "Husky climbs single steps up to 0.12 m and fails from 0.14-0.15 m (FACTS.md); "
        "a flight of several steps compounds the risk.")),
    ("legged", "stairs"): PriorCurve("rise_m", 0.24, 0.02, hi=0.95, rationale=(
        "Quadrupeds with terrain-aware gaits climb 0.05-0.23 m rises (legged_gym / "
        "Isaac Lab curricula); 0.24 m is ~50% of a 0.5 m leg.")),
    ("flying", "stairs"): PriorCurve("rise_m", 10.0, 1.0, hi=0.97, rationale=(
        "A flyer overflies stairs; residual risk is wall contact in the stairwell.")),
    ("wheeled", "rubble"): PriorCurve("height_m", 0.12, 0.025, hi=0.97, rationale=(
        "Blocks taller than ~0.7 wheel radius (0.165 m Husky) high-centre or stop it.")),
    ("legged", "rubble"): PriorCurve("height_m", 0.25, 0.03, hi=0.95, rationale=(
        "Legs step over debris up to about half their length.")),
    ("flying", "rubble"): PriorCurve("height_m", 5.0, 1.0, hi=0.97, rationale=(
        "Rubble on the floor does not obstruct flight.")),
    ("wheeled", "shaft"): PriorCurve("width_m", 100.0, 1.0, hi=0.0, lo=0.0, rationale=(
        "Ground robots cannot climb a vertical shaft.")),
    ("legged", "shaft"): PriorCurve("width_m", 100.0, 1.0, hi=0.0, lo=0.0, rationale=(
        "Ground robots cannot climb a vertical shaft.")),
    ("flying", "shaft"): PriorCurve("width_m", 0.45, -0.05, hi=0.95, rationale=(
        "Point-mass flyer with 2.25 thrust-to-weight and gusts: 18/20 at 0.5 m, 0/20 at "
        "0.3 m width (FACTS.md), for a 0.32 m span.")),
    ("wheeled", "passage"): PriorCurve("width_m", 0.80, -0.04, hi=0.98, rationale=(
        "A 0.67 m-wide Husky needs clearance to steer through a gap.")),
    ("legged", "passage"): PriorCurve("width_m", 0.60, -0.04, hi=0.98, rationale=(
        "A 0.5 m-wide quadruped with some lateral sway.")),
    ("flying", "passage"): PriorCurve("width_m", 0.60, -0.06, hi=0.95, rationale=(
        "A 0.32 m span plus margin for gusts and wall effects.")),
    ("wheeled", "slope"): PriorCurve("angle_deg", 25.0, 3.0, hi=0.98, rationale=(
        "Skid-steer platforms lose traction near 25-30 degrees.")),
    ("legged", "slope"): PriorCurve("angle_deg", 32.0, 3.0, hi=0.98, rationale=(
        "Quadrupeds hold footing on steeper slopes than wheels.")),
    ("flying", "slope"): PriorCurve("angle_deg", 90.0, 5.0, hi=0.97, rationale=(
        "Slopes do not matter to a flyer.")),
}


class PriorTable:
    """Physical source backed by :data:`PRIOR_TABLE` (label ``prior``)."""

    label = "prior (uncalibrated)"

    def physical_success(self, capability: RobotCapability, hazard: Hazard) -> float:
        if hazard.type == "none":
            return 1.0
        curve = PRIOR_TABLE[(capability.type, hazard.type)]
        return curve(hazard.param(curve.parameter))

    def rows(self) -> list[dict]:
        """The table as rows, for printing and documentation."""
        return [{"robot": r, "hazard": h, "parameter": c.parameter, "x50": c.x50,
                 "scale": c.scale, "p_max": c.hi, "rationale": c.rationale}
                for (r, h), c in PRIOR_TABLE.items()]
