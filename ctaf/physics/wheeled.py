"""Wheeled proxy: Clearpath Husky from pybullet_data under wheel velocity control.

The four wheel joints (2-5: front left, front right, rear left, rear right) run
under VELOCITY_CONTROL with a torque limit; a heading controller steers the
skid-steer base along the line through the goal box centre. Whether Husky gets up
a step or over debris is decided by the contact dynamics alone. Another skid-steer
URDF is driven the same way through a :class:`WheeledBody` (a robot file,
:mod:`ctaf.physics.robot_file`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ctaf.physics.pb import p
from ctaf.physics.proxy import Course, Proxy
from ctaf.physics.quiet import quiet


@dataclass(frozen=True)
class WheeledBody:
    """The URDF a skid-steer controller drives and its joint indices.

    ``hold`` joints (e.g. a car's steering hinges) are held at angle 0; a wheel's
    sign is -1 where a positive joint speed turns it backwards; ``mass_link`` is the
    link whose mass the trial randomizes.
    """

    urdf: str
    left: tuple[int, ...]
    right: tuple[int, ...]
    hold: tuple[int, ...] = ()
    left_signs: tuple[float, ...] = (1.0, 1.0)
    right_signs: tuple[float, ...] = (1.0, 1.0)
    mass_link: int = 0

    @property
    def wheels(self) -> tuple[int, ...]:
        return self.left + self.right


HUSKY = WheeledBody("husky/husky.urdf", left=(2, 4), right=(3, 5))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class WheeledProxy(Proxy):
    """Husky with a heading controller.

    Capability parameters: ``wheel_radius_m`` (Husky's 0.165 m, recorded, not
    changed), ``wheel_speed_rad_s`` (commanded wheel speed), ``wheel_torque_nm``
    (motor torque limit), ``width_m``.
    """

    name = "wheeled"
    default_capability = {"wheel_radius_m": 0.165, "wheel_speed_rad_s": 6.0,
                          "wheel_torque_nm": 40.0, "width_m": 0.67}
    ground = True
    control_every = 4  # steps between controller updates (60 Hz at 240 Hz)

    def __init__(self, capability: dict[str, float] | None = None,
                 model: WheeledBody = HUSKY):
        super().__init__(capability)
        self.model = model

    def spawn(self, client: int, course: Course, rng: np.random.Generator) -> int:
        self.course = course
        self._goal = (np.asarray(course.goal_min) + np.asarray(course.goal_max)) / 2
        jitter = rng.uniform(-1.0, 1.0, size=3) * np.array([0.10, 0.10, 0.15])
        x, y, z = course.start_xyz
        yaw = float(jitter[2])
        orn = p.getQuaternionFromEuler((0.0, 0.0, yaw))
        with quiet():
            body = p.loadURDF(self.model.urdf, [x + jitter[0], y + jitter[1], z + 0.05], orn,
                              physicsClientId=client)
        self.body = body
        mass_scale = float(rng.uniform(0.9, 1.1))
        heavy = self.model.mass_link
        base_mass = p.getDynamicsInfo(body, heavy, physicsClientId=client)[0]
        p.changeDynamics(body, heavy, mass=base_mass * mass_scale, physicsClientId=client)
        friction = float(rng.uniform(0.6, 1.2))
        for j in self.model.wheels:
            p.changeDynamics(body, j, lateralFriction=friction, physicsClientId=client)
        if self.model.hold:
            p.setJointMotorControlArray(body, self.model.hold, p.POSITION_CONTROL,
                                        targetPositions=[0.0] * len(self.model.hold),
                                        physicsClientId=client)
        self.randomized = {"mass_scale": mass_scale, "wheel_friction": friction,
                           "jitter_x": float(jitter[0]), "jitter_y": float(jitter[1]),
                           "jitter_yaw": yaw}
        self._step = 0
        return body

    def control(self, client: int, t: float) -> None:
        self._step += 1
        if (self._step - 1) % self.control_every:
            return
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=client)
        yaw = p.getEulerFromQuaternion(orn)[2]
        dx, dy = self._goal[0] - pos[0], self._goal[1] - pos[1]
        dist = math.hypot(dx, dy)
        # Follow the line y = goal_y towards the goal; turn to face the goal near it.
        if dist > 0.3:
            look = max(0.8, min(2.0, abs(dx)))
            desired = math.atan2(dy, look if dx >= 0 else -look)
            if abs(dx) < 0.5:
                desired = math.atan2(dy, dx)
            err = _wrap(desired - yaw)
            speed = self.capability["wheel_speed_rad_s"]
            v = speed * max(0.0, math.cos(err))
            w = max(-1.0, min(1.0, 2.5 * err)) * speed * 0.6
        else:
            v = w = 0.0
        force = self.capability["wheel_torque_nm"]
        p.setJointMotorControlArray(self.body, self.model.left, p.VELOCITY_CONTROL,
                                    targetVelocities=[(v - w) * s for s in self.model.left_signs],
                                    forces=[force] * len(self.model.left),
                                    physicsClientId=client)
        p.setJointMotorControlArray(self.body, self.model.right, p.VELOCITY_CONTROL,
                                    targetVelocities=[(v + w) * s for s in self.model.right_signs],
                                    forces=[force] * len(self.model.right),
                                    physicsClientId=client)

