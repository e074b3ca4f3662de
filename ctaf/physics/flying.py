"""Flying proxy: a quadrotor rigid body under four rotor thrusts.

The body is a central box with four rotor discs in "+" layout, so its extent
along both axes equals ``span_m``. Each rotor's thrust follows its command through
a first-order motor lag and is capped at ``thrust_to_weight * m g / 4``; the sum of
rotor forces and moments (plus the rotor drag torque, km/kf as in cf2x) acts on
the body. A cascaded controller (position -> velocity -> attitude, geometric SO(3)
attitude error, yaw held at 0) follows waypoints planned from the known course
geometry, using a position estimate with a random-walk bias and white noise.

Disturbances: an Ornstein-Uhlenbeck gust force of per-trial strength, linear air
drag, and turbulence near walls (cf2x models none; this is the shaft's wall
effect) whose strength decays with the gap between rotor tips and wall.
Touching terrain after take-off counts as a ``collision`` (a rotor strike).
"""

from __future__ import annotations

import math

import numpy as np

from ctaf.physics.pb import p
from ctaf.physics.proxy import Course, Proxy

G = 9.81
KM_OVER_KF = 7.94e-12 / 3.16e-10  # rotor drag torque per newton of thrust (cf2x)


class FlyingProxy(Proxy):
    """Quadrotor with position and attitude control, gusts and estimate noise.

    Capability parameters: ``thrust_to_weight``, ``span_m`` (rotor tip to tip),
    ``mass_kg``, ``endurance_s`` (used by the mission, not limiting in a trial),
    ``position_noise_m`` (std of the estimate's white noise and initial bias).
    """

    name = "flying"
    default_capability = {"thrust_to_weight": 2.25, "span_m": 0.32, "mass_kg": 1.0,
                          "endurance_s": 900.0, "position_noise_m": 0.02}
    ground = False
    control_every = 2  # controller at 120 Hz; forces applied every 240 Hz step

    def spawn(self, client: int, course: Course, rng: np.random.Generator) -> int:
        cap = self.capability
        self.course, self.rng, self.client = course, rng, client
        span = cap["span_m"]
        self.rotor_r = min(0.25 * span, 0.08)
        self.arm = span / 2 - self.rotor_r
        m = cap["mass_kg"] * float(rng.uniform(0.95, 1.05))
        self.mass = m
        hub = max(0.04, 0.3 * self.arm)
        shapes = [p.GEOM_BOX] + [p.GEOM_CYLINDER] * 4
        rotor_xy = [(self.arm, 0.0), (0.0, self.arm), (-self.arm, 0.0), (0.0, -self.arm)]
        frames = [(0, 0, 0)] + [(x, y, 0.015) for x, y in rotor_xy]
        col = p.createCollisionShapeArray(
            shapes, radii=[0] + [self.rotor_r] * 4,
            halfExtents=[(hub, hub, 0.02)] + [(0, 0, 0)] * 4,
            lengths=[0] + [0.01] * 4, collisionFramePositions=frames,
            physicsClientId=client)
        vis = p.createVisualShapeArray(
            shapes, radii=[0] + [self.rotor_r] * 4,
            halfExtents=[(hub, hub, 0.02)] + [(0, 0, 0)] * 4,
            lengths=[0] + [0.01] * 4, visualFramePositions=frames,
            rgbaColors=[(0.15, 0.15, 0.2, 1)] + [(0.9, 0.3, 0.1, 1)] * 4,
            physicsClientId=client) if hasattr(p, "createVisualShapeArray") else -1
        jitter = rng.uniform(-1.0, 1.0, size=2) * 0.1
        x, y, z = course.start_xyz
        self.body = p.createMultiBody(m, col, vis, [x + jitter[0], y + jitter[1], z + 0.03],
                                      physicsClientId=client)
        ixx = m * (2 * self.arm**2) / 6 + 1e-4
        self.inertia = np.array([ixx, ixx, 2 * ixx])
        p.changeDynamics(self.body, -1, localInertiaDiagonal=self.inertia.tolist(),
                         linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        rx = np.array([xy[0] for xy in rotor_xy])
        ry = np.array([xy[1] for xy in rotor_xy])
        spin = np.array([1.0, -1.0, 1.0, -1.0])
        # [T, tau_x, tau_y, tau_z] = A f
        self.mix = np.vstack([np.ones(4), ry, -rx, spin * KM_OVER_KF])
        self.unmix = np.linalg.inv(self.mix)
        self.f_max = cap["thrust_to_weight"] * m * G / 4
        self.f = np.full(4, 0.0)
        self.f_cmd = np.full(4, 0.0)
        self.tau_motor = 0.03
        # Disturbances and estimate noise, all from this trial's generator.
        noise = cap["position_noise_m"]
        self.bias = rng.normal(0.0, noise, size=3)
        self.noise = noise
        self.gust_sigma = float(rng.uniform(0.02, 0.10)) * m * G
        self.gust_tau = 0.6
        self.gust = rng.normal(0.0, self.gust_sigma, size=3) * np.array([1, 1, 0.3])
        self.wall_sigma = 0.25 * m * G
        self.drag = 0.3 * m
        self.waypoints = self._plan(course, (x + jitter[0], y + jitter[1]))
        self.wp = 0
        self.airborne = False
        self.ierr = np.zeros(3)
        self.randomized = {"mass_scale": m / cap["mass_kg"], "gust_sigma_n": self.gust_sigma,
                           "bias_x": float(self.bias[0]), "bias_y": float(self.bias[1]),
                           "jitter_x": float(jitter[0]), "jitter_y": float(jitter[1])}
        self._step = 0
        self.start_z = z
        return self.body

    @staticmethod
    def _plan(course: Course, start_xy: tuple[float, float]) -> list[np.ndarray]:
        geo = course.geometry
        goal = (np.asarray(course.goal_min) + np.asarray(course.goal_max)) / 2
        if course.hazard == "shaft":
            cx, cy = geo["center_xy"]
            top = geo["top_z"]
            return [np.array([cx, cy, geo["bottom_z"] - 0.35]), np.array([cx, cy, top + 0.5]),
                    np.array([goal[0], goal[1], top + 0.6])]
        cruise = float(geo.get("max_z", 0.0)) + 0.8
        if "ceiling_z" in geo:
            cruise = min(cruise, 0.5 * geo["ceiling_z"])
        return [np.array([start_xy[0], start_xy[1], cruise]),
                np.array([goal[0], goal[1], cruise])]

    def _wall_gap(self, pos: np.ndarray) -> float:
        """Gap between the rotor tips and the nearest known wall (inf if none near)."""
        geo, half = self.course.geometry, self.capability["span_m"] / 2
        if self.course.hazard == "shaft" and pos[2] > geo["bottom_z"] - 0.2:
            cx, cy = geo["center_xy"]
            off = max(abs(pos[0] - cx), abs(pos[1] - cy))
            return geo["width_m"] / 2 - half - off
        if self.course.hazard == "passage":
            x0, x1 = geo["span_x"]
            if x0 - 0.3 < pos[0] < x1 + 0.3:
                return geo["width_m"] / 2 - half - abs(pos[1])
        return math.inf

    def control(self, client: int, t: float) -> None:
        dt = 1.0 / 240.0
        self._step += 1
        if (self._step - 1) % self.control_every == 0:
            self._update(client, dt * self.control_every)
        self.f += (self.f_cmd - self.f) * min(1.0, dt / self.tau_motor)
        wrench = self.mix @ self.f
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=client) \
            if self._step % self.control_every else (self._pos, self._orn)
        R = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        force = R[:, 2] * wrench[0] + self._disturbance
        p.applyExternalForce(self.body, -1, force.tolist(), pos, p.WORLD_FRAME,
                             physicsClientId=client)
        p.applyExternalTorque(self.body, -1, (R @ wrench[1:]).tolist(), p.WORLD_FRAME,
                              physicsClientId=client)

    def _update(self, client: int, dtc: float) -> None:
        rng = self.rng
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=client)
        vel, omega = p.getBaseVelocity(self.body, physicsClientId=client)
        self._pos, self._orn = pos, orn
        pos, vel = np.asarray(pos), np.asarray(vel)
        R = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        # Disturbances: OU gust force, drag, wall turbulence.
        a = dtc / self.gust_tau
        self.gust += -a * self.gust + self.gust_sigma * math.sqrt(2 * a) * rng.normal(size=3) \
            * np.array([1, 1, 0.3])
        gap = self._wall_gap(pos)
        turb = np.zeros(3)
        if gap < 0.4:
            turb[:2] = rng.normal(size=2) * self.wall_sigma * math.exp(-max(gap, 0.0) / 0.08)
        self._disturbance = self.gust + turb - self.drag * vel
        # Noisy estimate: random-walk bias plus white noise.
        self.bias += rng.normal(0.0, 0.2 * self.noise * math.sqrt(dtc), size=3)
        est = pos + self.bias + rng.normal(0.0, self.noise, size=3)
        v_est = vel + rng.normal(0.0, 0.05, size=3)
        if not self.airborne and pos[2] > self.start_z + 0.15:
            self.airborne = True
        target = self.waypoints[self.wp]
        err = target - est
        if np.linalg.norm(err) < 0.15 and self.wp < len(self.waypoints) - 1:
            self.wp += 1
            target = self.waypoints[self.wp]
            err = target - est
        # Position -> velocity (limited) -> acceleration.
        self.ierr = np.clip(self.ierr + err * dtc, -0.5, 0.5)
        v_des = np.empty(3)
        v_des[:2] = 1.6 * err[:2]
        nh = np.linalg.norm(v_des[:2])
        if nh > 1.0:
            v_des[:2] *= 1.0 / nh
        v_des[2] = float(np.clip(1.5 * err[2], -0.8, 1.5))
        acc = 4.5 * (v_des - v_est) + 3.0 * self.ierr
        acc[:2] = np.clip(acc[:2], -4.0, 4.0)
        f_des = self.mass * (acc + np.array([0.0, 0.0, G]))
        f_des[2] = max(f_des[2], 0.2 * self.mass * G)
        z_des = f_des / np.linalg.norm(f_des)
        x_c = np.array([1.0, 0.0, 0.0])
        y_des = np.cross(z_des, x_c)
        y_des /= np.linalg.norm(y_des)
        x_des = np.cross(y_des, z_des)
        Rd = np.column_stack([x_des, y_des, z_des])
        e_m = 0.5 * (Rd.T @ R - R.T @ Rd)
        e_r = np.array([e_m[2, 1], e_m[0, 2], e_m[1, 0]])
        w_body = R.T @ np.asarray(omega)
        wn = 22.0
        tau = self.inertia * (-(wn**2) * e_r - 2 * 0.8 * wn * w_body)
        thrust = float(f_des @ R[:, 2])
        f_cmd = self.unmix @ np.array([thrust, *tau])
        self.f_cmd = np.clip(f_cmd, 0.0, self.f_max)

    _disturbance = np.zeros(3)

    def failure(self, client: int, t: float) -> str | None:
        """``collision`` if the airborne body touches terrain."""
        if self.airborne and p.getContactPoints(self.body, self.terrain_id,
                                                physicsClientId=client):
            return "collision"
        return None
