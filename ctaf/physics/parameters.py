"""Robot parameters that act through the physics: names, defaults, calibrated ranges.

This module does not import pybullet, so the scenario loader can check a robot's
overrides against it. Each proxy class exposes its table as ``Proxy.parameters``
(name -> :class:`RobotParameter`). A parameter is *calibrated* on the hazards
listed in its ``axes``: the calibration runs every value of ``levels`` (besides the
default, which the reference entries already cover) at each of the hazard values
given there, and fits a logistic in (hazard parameter, robot parameter).

A scenario may override a parameter only within ``[lo, hi]`` (the range of
``levels`` and the default). Capabilities a scenario could name but the physics
does not model for that type are listed in :data:`UNMODELLED`, with the reason the
loader prints when it refuses them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RobotParameter:
    """One physical parameter of a proxy.

    Args:
        name: capability key (the scenario's override name), e.g. ``wheel_radius_m``.
        default: the reference robot's value (the proxy's default capability).
        levels: the other values the calibration runs (the default is not repeated).
        axes: hazard -> values of that hazard's varied parameter the axis runs at.
        doc: what changes in the body when the parameter changes.
        transform: how the axis fit takes y: "linear", or "log_excess" (log(y - 1)).
    """

    name: str
    default: float
    levels: tuple[float, ...]
    axes: dict[str, tuple[float, ...]] = field(default_factory=dict)
    doc: str = ""
    transform: str = "linear"

    @property
    def lo(self) -> float:
        """Smallest calibrated value."""
        return min(self.default, *self.levels)

    @property
    def hi(self) -> float:
        """Largest calibrated value."""
        return max(self.default, *self.levels)

    def out_of_range(self, value: float) -> str | None:
        """Why ``value`` cannot be used (outside the calibrated range), or None."""
        if self.lo - 1e-9 <= value <= self.hi + 1e-9:
            return None
        return (f"{value:g} is outside the calibrated range [{self.lo:g}, {self.hi:g}] "
                f"of {self.name}")


ROBOT_PARAMETERS: dict[str, dict[str, RobotParameter]] = {
    "wheeled": {
        "wheel_radius_m": RobotParameter(
            "wheel_radius_m", 0.165, (0.12, 0.14, 0.19, 0.21),
            {"stairs": (0.075, 0.10, 0.125, 0.15)},
            "Husky's wheel collision cylinders (and visuals) scaled to the radius; axles "
            "stay at the chassis, so the body rides higher; the motor torque stays and "
            "the wheel speed scales so the ground speed stays"),
        "width_m": RobotParameter(
            "width_m", 0.67, (0.58, 0.80, 0.95),
            {"passage": (0.65, 0.7746, 0.90, 1.0779)},
            "outer width over the wheels: the wheel joints move sideways (track width); "
            "the 0.571 m chassis box stays"),
    },
    "legged": {
        "leg_length_m": RobotParameter(
            "leg_length_m", 0.5, (0.40, 0.45, 0.60),
            {"stairs": (0.125, 0.15, 0.20, 0.25)},
            "Aliengo scaled uniformly by leg length / 0.5 m (body, hips, links; mass by "
            "the cube, torque by the cube); the gait scales its lengths with it"),
        "width_m": RobotParameter(
            "width_m", 0.321, (0.27, 0.29, 0.36, 0.42),
            {"passage": (0.4, 0.45, 0.50, 0.5566, 0.7746, 1.0779, 1.5),
             "stairs": (0.125, 0.15, 0.20, 0.25), "rubble": (0.1125, 0.175, 0.2375, 0.3)},
            "outer width, toe to toe in the URDF's zero pose: the hip joints move sideways "
            "(legs unchanged, so the stance widens with them), the trunk widens as much, "
            "its mass by its surface area (ctaf/physics/aliengo_width.py)"),
    },
    "flying": {
        "span_m": RobotParameter(
            "span_m", 0.32, (0.22, 0.27, 0.40, 0.48),
            {"shaft": (0.4486, 0.55, 0.6708, 0.82, 1.0031),
             "passage": (0.4, 0.5566, 0.7746, 1.0779)},
            "rotor tip to tip on both axes (arm and rotor discs); wall turbulence grows "
            "as the tip gap to a wall shrinks"),
        "thrust_to_weight": RobotParameter(
            "thrust_to_weight", 2.25, (1.1, 1.15, 1.2, 1.4, 1.7, 3.0),
            {"shaft": (0.55, 0.6708, 0.82, 1.0031)},
            "each rotor's thrust cap, thrust_to_weight * m g / 4: the margin left to "
            "reject gusts and wall turbulence", "log_excess"),
    },
}

# Capabilities a scenario may name for a type but that no physics acts on.
UNMODELLED: dict[str, dict[str, str]] = {
    "wheeled": {"height_m": "no calibrated hazard depends on the robot's height"},
    "legged": {"height_m": "no calibrated hazard depends on the robot's height"},
    "flying": {"height_m": "no calibrated hazard depends on the robot's height",
               "width_m": "a flyer's width is its span: use span_m"},
}


def parameter(robot_type: str, name: str) -> RobotParameter | None:
    """The calibrated parameter ``name`` of ``robot_type``, or None."""
    return ROBOT_PARAMETERS.get(robot_type, {}).get(name)


def override_problem(robot_type: str, name: str, value: float) -> str | None:
    """Why a scenario may not set capability ``name`` to ``value``, or None if it may."""
    reason = UNMODELLED.get(robot_type, {}).get(name)
    if reason is not None:
        return f"not modelled for a {robot_type} robot ({reason})"
    spec = parameter(robot_type, name)
    return None if spec is None else spec.out_of_range(value)
