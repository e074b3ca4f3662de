"""Wheeled proxy: Clearpath Husky from pybullet_data under wheel velocity control.

The four wheel joints (2-5: front left, front right, rear left, rear right) run
under VELOCITY_CONTROL with a torque limit; a heading controller steers the
skid-steer base along the line through the goal box centre. Whether Husky gets up
a step or over debris is decided by the contact dynamics alone.

``wheel_radius_m`` and ``width_m`` act on the body: a robot that differs from the
reference loads a copy of husky.urdf with the wheels' cylinders (and visual
meshes) scaled to the radius and the wheel joints moved sideways to the width
(:func:`husky_variant`); the reference robot loads husky.urdf itself.

Another skid-steer URDF is driven the same way through a :class:`WheeledBody` (a
robot file, :mod:`ctaf.physics.robot_file`); its wheel radius and width are
measured from its URDF and recorded, not varied.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.physics.pb import p, pybullet_data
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


# husky.urdf's own geometry: wheel collision radius, wheel width, wheel joint y.
URDF_WHEEL_RADIUS = 0.17775
URDF_WHEEL_WIDTH = 0.1143
URDF_WHEEL_Y = 0.2854


def husky_variant(wheel_radius_m: float, width_m: float) -> str:
    """Path of a husky.urdf copy for a robot of this wheel radius and outer width.

    The capability's radius maps to the URDF's in proportion (the reference 0.165 m
    is the URDF's 0.17775 m cylinder); the wheel joints sit at y = +-(width_m -
    wheel width) / 2. Written once per process into the temp directory (atomic
    rename, so parallel workers never read a partial file).
    """
    ref = WheeledProxy.default_capability
    k = wheel_radius_m / ref["wheel_radius_m"]
    y = URDF_WHEEL_Y * (width_m - URDF_WHEEL_WIDTH) / (ref["width_m"] - URDF_WHEEL_WIDTH)
    src = Path(pybullet_data.getDataPath()) / "husky" / "husky.urdf"
    text = src.read_text()
    text = text.replace('filename="meshes/', f'filename="{src.parent}/meshes/')
    text = text.replace(f'radius="{URDF_WHEEL_RADIUS}"', f'radius="{URDF_WHEEL_RADIUS * k:.6f}"')
    text = text.replace('meshes/wheel.stl"', f'meshes/wheel.stl" scale="{k:.6f} 1 {k:.6f}"')
    text = re.sub(r'xyz="(-?0\.256) (-?)0\.2854 0\.03282"',
                  lambda m: f'xyz="{m.group(1)} {m.group(2)}{y:.6f} 0.03282"', text)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"ctaf-husky-{digest}.urdf"
    if not out.exists():
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, out)
    return str(out)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class WheeledProxy(Proxy):
    """Husky with a heading controller.

    Capability parameters: ``wheel_radius_m`` (Husky's 0.165 m), ``width_m`` (outer
    width over the wheels, 0.67 m), ``wheel_speed_rad_s`` (commanded wheel speed of
    the reference wheel; another radius turns at the speed giving the same ground
    speed), ``wheel_torque_nm`` (motor torque limit).
    """

    name = "wheeled"
    default_capability = {"wheel_radius_m": 0.165, "wheel_speed_rad_s": 6.0,
                          "wheel_torque_nm": 40.0, "width_m": 0.67}
    parameters = ROBOT_PARAMETERS["wheeled"]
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
        cap, ref = self.capability, self.default_capability
        urdf, self._speed = self.model.urdf, cap["wheel_speed_rad_s"]
        if self.model is HUSKY and (cap["wheel_radius_m"], cap["width_m"]) != (
                ref["wheel_radius_m"], ref["width_m"]):
            urdf = husky_variant(cap["wheel_radius_m"], cap["width_m"])
            self._speed *= ref["wheel_radius_m"] / cap["wheel_radius_m"]
            # Larger wheels reach lower under the axles: spawn that much higher.
            z += max(0.0, cap["wheel_radius_m"] - ref["wheel_radius_m"]) * (
                URDF_WHEEL_RADIUS / ref["wheel_radius_m"])
        with quiet():
            body = p.loadURDF(urdf, [x + jitter[0], y + jitter[1], z + 0.05], orn,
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
            speed = self._speed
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

