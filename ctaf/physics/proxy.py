"""The contract between a trial and a robot proxy.

A trial builds a pybullet world for one :class:`Course`, asks a :class:`Proxy` to
spawn its body, then steps the world, calling :meth:`Proxy.control` each physics
step, and classifies the outcome from the body's pose. Success is reaching the
course's goal box; nothing here scripts the motion of the body.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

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


class Proxy(ABC):
    """A physically simulated robot body with its controller.

    Subclasses set :attr:`name` (wheeled, legged or flying) and
    :attr:`default_capability`; the capability parameters are the xi recorded in
    calibration tables.
    """

    name: ClassVar[str]
    default_capability: ClassVar[dict[str, float]]
    ground: ClassVar[bool] = True  # ground robots fail when flipped

    def __init__(self, capability: dict[str, float] | None = None):
        self.capability = dict(self.default_capability)
        if capability:
            self.capability.update({k: float(v) for k, v in capability.items()})
        self.body: int = -1

    @abstractmethod
    def spawn(self, client: int, course: Course, rng: np.random.Generator) -> int:
        """Load the body at the (jittered) start; randomize mass and friction with rng."""

    @abstractmethod
    def control(self, client: int, t: float) -> None:
        """Apply actuator commands for physics time ``t`` (called every step)."""
