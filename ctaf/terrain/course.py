"""What a proxy may know about a hazard course: start, goal box and known geometry.

It lives with the terrain that produces it, so terrain never imports physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Course:
    """What a proxy may know about the hazard in one trial.

    Args:
        hazard: "stairs", "rubble", "shaft", "passage" or "flat".
        params: the hazard parameters (e.g. ``rise_m``, ``run_m``, ``steps``).
        start_xyz: nominal start position of the robot base (before jitter).
        goal_min: min corner of the goal box (world frame, metres).
        goal_max: max corner of the goal box.
        geometry: hazard-specific known geometry, e.g. for stairs
            ``{"edges_x": [...], "tread_z": [...]}`` (x of each riser, z of the tread
            after it), for a shaft ``{"center_xy": ..., "width_m": ..., "top_z": ...}``.
        time_limit_s: trial timeout.
    """

    hazard: str
    params: dict[str, float]
    start_xyz: tuple[float, float, float]
    goal_min: tuple[float, float, float]
    goal_max: tuple[float, float, float]
    geometry: dict[str, Any] = field(default_factory=dict)
    time_limit_s: float = 30.0

    def reached(self, position: np.ndarray | tuple[float, float, float]) -> bool:
        """Whether ``position`` lies inside the goal box."""
        p = np.asarray(position, dtype=float)
        return bool(np.all(p >= self.goal_min) and np.all(p <= self.goal_max))
