"""The contract between a trial and a robot proxy.

A trial builds a pybullet world for one :class:`Course`, asks a :class:`Proxy` to
spawn its body, then steps the world, calling :meth:`Proxy.control` each physics
step, and classifies the outcome from the body's pose. Success is reaching the
course's goal box; nothing here scripts the motion of the body.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ctaf.physics.parameters import RobotParameter
from ctaf.terrain.course import Course


class Proxy(ABC):
    """A physically simulated robot body with its controller.

    Subclasses set :attr:`name` (wheeled, legged or flying),
    :attr:`default_capability` (the xi recorded in calibration tables) and
    :attr:`parameters`: the physical parameters a calibration varies, each with its
    default (equal to the one in ``default_capability``), calibrated levels and the
    hazards it is calibrated on (:mod:`ctaf.physics.parameters`).
    """

    name: ClassVar[str]
    default_capability: ClassVar[dict[str, float]]
    parameters: ClassVar[dict[str, RobotParameter]] = {}
    # Hazards the proxy's controller cannot be calibrated on, with the reason.
    unsupported_hazards: ClassVar[dict[str, str]] = {}
    ground: ClassVar[bool] = True  # ground robots fail when flipped
    # Whether the trial renders; a proxy may skip loading visual shapes when False.
    visual: bool = True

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
