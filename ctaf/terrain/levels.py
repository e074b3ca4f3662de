"""Difficulty levels of each hazard: which parameter varies, over what range.

Ranges follow the legged-locomotion curricula in FACTS.md (stair rise 0.05-0.25 m,
debris 0.05-0.30 m; slopes up to 0.4 rad in legged_gym's curriculum, here to 40
degrees so that the wheeled and legged limits fall inside) and span a shaft from
narrower than the flyer's span to wide open. The fixed parameters are those the
calibration uses for every level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REFERENCE_STAIRS = {"rise_m": 0.15, "run_m": 0.30, "steps": 6}


@dataclass(frozen=True)
class LevelSpec:
    """How one hazard's difficulty is swept.

    Args:
        parameter: the varied hazard parameter (the x of the logistic fit).
        lo: easiest/hardest end of the range (inclusive).
        hi: other end of the range (inclusive).
        spacing: "linear" or "geometric".
        fixed: the other parameters, held constant.
        anchors: values that must appear among the levels (added if absent).
        extra: values added to the ``k`` levels (e.g. near a known transition).
    """

    parameter: str
    lo: float
    hi: float
    spacing: str
    fixed: dict[str, float]
    anchors: tuple[float, ...] = ()
    extra: tuple[float, ...] = ()


LEVEL_SPECS: dict[str, LevelSpec] = {
    "stairs": LevelSpec("rise_m", 0.05, 0.25, "linear", {"run_m": 0.30, "steps": 6},
                        anchors=(0.15,), extra=(0.125,)),
    "rubble": LevelSpec("height_m", 0.05, 0.30, "linear", {"density": 0.3}),
    "shaft": LevelSpec("width_m", 0.30, 1.50, "geometric", {"height_m": 4.0, "roughness_m": 0.02},
                       extra=(0.55,)),
    "passage": LevelSpec("width_m", 0.40, 1.50, "geometric", {"height_m": 1.2}),
    "slope": LevelSpec("angle_deg", 5.0, 40.0, "linear", {"length_m": 2.0}, anchors=(15.0,)),
}

HAZARDS = tuple(LEVEL_SPECS)


def level_values(hazard: str, k: int) -> list[float]:
    """The ``k`` values of the varied parameter, anchors and extras included."""
    spec = LEVEL_SPECS[hazard]
    if k < 1:
        raise ValueError("need at least one level")
    if k == 1:
        values = np.array([spec.anchors[0] if spec.anchors else (spec.lo + spec.hi) / 2])
    elif spec.spacing == "geometric":
        values = np.geomspace(spec.lo, spec.hi, k)
    else:
        values = np.linspace(spec.lo, spec.hi, k)
    extra = {round(float(v), 4) for v in (*spec.anchors, *spec.extra)}
    out = {round(float(v), 4) for v in values} | extra
    return sorted(out)


def levels(hazard: str, k: int) -> list[dict[str, float]]:
    """Full parameter dicts of ``k`` difficulty levels of ``hazard``."""
    spec = LEVEL_SPECS[hazard]
    return [{**spec.fixed, spec.parameter: v} for v in level_values(hazard, k)]
