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

from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.physics.pb import p
from ctaf.physics.proxy import Course, Proxy

G = 9.81
KM_OVER_KF = 7.94e-12 / 3.16e-10  # rotor drag torque per newton of thrust (cf2x)
_WN = 22.0                          # attitude loop natural frequency (rad/s), damping 0.8
_KP, _KD = _WN * _WN, 2 * 0.8 * _WN
TURB_REF_HOLD_S = 1.0 / 80.0        # hold time at which wall_sigma is the turbulence std
_ORIGIN = (0.0, 0.0, 0.0)
_LINK_FRAME, _WORLD_FRAME = p.LINK_FRAME, p.WORLD_FRAME


class FlyingProxy(Proxy):
    """Quadrotor with position and attitude control, gusts and estimate noise.

    Capability parameters: ``thrust_to_weight``, ``span_m`` (rotor tip to tip),
    ``mass_kg``, ``endurance_s`` (used by the mission, not limiting in a trial),
    ``position_noise_m`` (std of the estimate's white noise and initial bias).
    """

    name = "flying"
    default_capability = {"thrust_to_weight": 2.25, "span_m": 0.32, "mass_kg": 1.0,
                          "endurance_s": 900.0, "position_noise_m": 0.02}
    parameters = ROBOT_PARAMETERS["flying"]
    ground = False
    # Control rate: one stepSimulation call = 5 physics steps of 1/240 s, the controller
    # runs once per call (48 Hz, the control rate of gym-pybullet-drones' cf2x at 240 Hz
    # physics) and its rotor wrench is a zero-order hold over the 5 steps. The attitude
    # loop (natural frequency 22 rad/s, ~3.5 Hz) is sampled ~14x faster than its
    # bandwidth; tilt statistics are the same at 30, 40, 48, 60 and 80 Hz.
    substeps = 5
    control_every = 1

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
        self.inertia = [float(ixx), float(ixx), float(2 * ixx)]
        p.changeDynamics(self.body, -1, localInertiaDiagonal=self.inertia,
                         linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        rx = np.array([xy[0] for xy in rotor_xy])
        ry = np.array([xy[1] for xy in rotor_xy])
        spin = np.array([1.0, -1.0, 1.0, -1.0])
        # [T, tau_x, tau_y, tau_z] = A f; the controller inverts A.
        self.mix = np.vstack([np.ones(4), ry, -rx, spin * KM_OVER_KF]).tolist()
        self.unmix = np.linalg.inv(np.asarray(self.mix)).tolist()
        self.f_max = cap["thrust_to_weight"] * m * G / 4
        self.f = [0.0] * 4
        self.motor_alpha = 1.0 - math.exp(-self.control_every * self.substeps / 240.0 / 0.03)
        # Disturbances and estimate noise, all from this trial's generator.
        noise = cap["position_noise_m"]
        self.bias = rng.normal(0.0, noise, size=3).tolist()
        self.noise = noise
        self.gust_sigma = float(rng.uniform(0.02, 0.10)) * m * G
        self.gust_tau = 0.6
        g0 = rng.normal(0.0, self.gust_sigma, size=3).tolist()
        self.gust = [g0[0], g0[1], 0.3 * g0[2]]
        self.wall_sigma = 0.25 * m * G
        self.drag = 0.3 * m
        self.waypoints = [tuple(float(v) for v in w)
                          for w in self._plan(course, (x + jitter[0], y + jitter[1]))]
        self.wp = 0
        self.airborne = False
        self.ierr = [0.0, 0.0, 0.0]
        self._normals: list[list[float]] = []
        self._force = (0.0, 0.0, 0.0)
        self._torque = (0.0, 0.0, 0.0)
        self.randomized = {"mass_scale": m / cap["mass_kg"], "gust_sigma_n": self.gust_sigma,
                           "bias_x": self.bias[0], "bias_y": self.bias[1],
                           "jitter_x": float(jitter[0]), "jitter_y": float(jitter[1])}
        self._step = 0
        self.start_z = z
        self._constants()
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

    def control(self, client: int, t: float) -> None:
        """Update the controller every ``control_every`` calls; apply the wrench every call.

        pybullet keeps an applied force and torque over all ``substeps`` internal
        steps of one stepSimulation call and clears them afterwards (checked in
        tests/test_physics.py), so the wrench is a zero-order hold over the call.
        """
        if self._step % self.control_every == 0:
            self._update(client)
        self._step += 1
        # physicsClientId passed by position: pybullet parses keywords ~0.4 us slower
        p.applyExternalForce(self.body, -1, self._force, _ORIGIN, _LINK_FRAME, client)
        p.applyExternalTorque(self.body, -1, self._torque, _WORLD_FRAME, client)

    def _noise(self) -> list[float]:
        if not self._normals:  # draw in blocks: same sequence whatever the block size
            self._normals = self.rng.normal(size=(128, 14)).tolist()[::-1]
        return self._normals.pop()

    def _constants(self) -> None:
        """Per-trial constants of the hot loop (same arithmetic as computing them each call)."""
        dtc = self.control_every * self.substeps / 240.0
        self._dtc = dtc
        a = dtc / self.gust_tau
        self._gust_a = a
        self._gust_k = self.gust_sigma * math.sqrt(2 * a)
        self._bias_k = 0.2 * self.noise * math.sqrt(dtc)
        # Wall turbulence is white noise held over one control period: its std
        # wall_sigma is defined for a 1/80 s hold and scales by sqrt(1/80 s / hold), so
        # its spectral density (impulse variance per second) does not depend on the rate.
        self._turb_sigma = self.wall_sigma * math.sqrt(TURB_REF_HOLD_S / dtc)
        geo, half = self.course.geometry, self.capability["span_m"] / 2
        # Wall gap = gap between the rotor tips and the nearest known wall: in a shaft
        # (above its floor) half width - half span - max(|x - cx|, |y - cy|); in a
        # passage (within 0.3 m of its ends) half width - half span - |y|; else inf.
        # Kind 1 shaft, 2 passage, 0 none.
        if self.course.hazard == "shaft":
            cx, cy = geo["center_xy"]
            self._wall = (1, geo["bottom_z"] - 0.2, float(cx), float(cy),
                          geo["width_m"] / 2 - half)
        elif self.course.hazard == "passage":
            x0, x1 = geo["span_x"]
            self._wall = (2, x0 - 0.3, x1 + 0.3, 0.0, geo["width_m"] / 2 - half)
        else:
            self._wall = (0, 0.0, 0.0, 0.0, 0.0)
        self._unmix_rows = [tuple(float(v) for v in row) for row in self.unmix]
        self._mix_rows = [tuple(float(v) for v in row) for row in self.mix[1:]]

    def _update(self, client: int) -> None:
        """One controller update: scalar math only (no numpy in the hot loop)."""
        body = self.body
        (px, py, pz), orn = p.getBasePositionAndOrientation(body, client)
        (ux, uy, uz), (o0, o1, o2) = p.getBaseVelocity(body, client)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = p.getMatrixFromQuaternion(orn)
        n = self._noise()
        m, sqrt, dtc = self.mass, math.sqrt, self._dtc
        # Disturbances: OU gust force, linear drag, turbulence near walls.
        a, k = self._gust_a, self._gust_k
        gust = self.gust
        g0 = gust[0] + (-a * gust[0] + k * n[0])
        g1 = gust[1] + (-a * gust[1] + k * n[1])
        g2 = gust[2] + (-a * gust[2] + 0.3 * k * n[2])
        gust[0], gust[1], gust[2] = g0, g1, g2
        kind, w0_, w1_, w2_, w3_ = self._wall
        gap = math.inf
        if kind == 1:
            if pz > w0_:
                dx, dy = abs(px - w1_), abs(py - w2_)
                gap = w3_ - (dx if dx >= dy else dy)
        elif kind == 2 and w0_ < px < w1_:
            gap = w3_ - abs(py)
        if gap < 0.4:
            turb = self._turb_sigma * math.exp(-(gap if gap > 0.0 else 0.0) / 0.08)
        else:
            turb = 0.0
        drag = self.drag
        d0 = g0 + turb * n[3] - drag * ux
        d1 = g1 + turb * n[4] - drag * uy
        d2 = g2 - drag * uz
        # Noisy estimate: random-walk bias plus white noise.
        b, sb, sn = self.bias, self._bias_k, self.noise
        b0 = b[0] + sb * n[5]
        b1 = b[1] + sb * n[6]
        b2 = b[2] + sb * n[7]
        b[0], b[1], b[2] = b0, b1, b2
        ex, ey, ez = px + b0 + sn * n[8], py + b1 + sn * n[9], pz + b2 + sn * n[10]
        vex, vey, vez = ux + 0.05 * n[11], uy + 0.05 * n[12], uz + 0.05 * n[13]
        if not self.airborne and pz > self.start_z + 0.15:
            self.airborne = True
        tx, ty, tz = self.waypoints[self.wp]
        e0, e1, e2 = tx - ex, ty - ey, tz - ez
        if self.wp < len(self.waypoints) - 1 and e0 ** 2 + e1 ** 2 + e2 ** 2 < 0.15 ** 2:
            self.wp += 1
            tx, ty, tz = self.waypoints[self.wp]
            e0, e1, e2 = tx - ex, ty - ey, tz - ez
        # Position -> velocity (limited) -> acceleration (PI on position).
        ie = self.ierr
        i0, i1, i2 = ie[0] + e0 * dtc, ie[1] + e1 * dtc, ie[2] + e2 * dtc
        i0 = -0.5 if i0 < -0.5 else (0.5 if i0 > 0.5 else i0)
        i1 = -0.5 if i1 < -0.5 else (0.5 if i1 > 0.5 else i1)
        i2 = -0.5 if i2 < -0.5 else (0.5 if i2 > 0.5 else i2)
        ie[0], ie[1], ie[2] = i0, i1, i2
        vx, vy = 1.6 * e0, 1.6 * e1
        nh = math.hypot(vx, vy)
        if nh > 1.0:
            vx, vy = vx / nh, vy / nh
        vz = 1.5 * e2
        vz = -0.8 if vz < -0.8 else (1.5 if vz > 1.5 else vz)
        ax = 4.5 * (vx - vex) + 3.0 * i0
        ax = -4.0 if ax < -4.0 else (4.0 if ax > 4.0 else ax)
        ay = 4.5 * (vy - vey) + 3.0 * i1
        ay = -4.0 if ay < -4.0 else (4.0 if ay > 4.0 else ay)
        az = 4.5 * (vz - vez) + 3.0 * i2
        fx, fy, fz = m * ax, m * ay, m * (az + G)
        if fz < 0.2 * m * G:
            fz = 0.2 * m * G
        fn = sqrt(fx * fx + fy * fy + fz * fz)
        zx, zy, zz = fx / fn, fy / fn, fz / fn
        # y_des = z_des x (1,0,0), x_des = y_des x z_des (yaw held at 0).
        yn = sqrt(zz * zz + zy * zy)
        yy, yz = zz / yn, -zy / yn
        xx, xy_, xz = yy * zz - yz * zy, yz * zx, -(yy * zx)
        # M = Rd^T R, with R columns c0=(r0,r3,r6), c1=(r1,r4,r7), c2=(r2,r5,r8).
        m01 = xx * r1 + xy_ * r4 + xz * r7
        m02 = xx * r2 + xy_ * r5 + xz * r8
        m10 = yy * r3 + yz * r6
        m12 = yy * r5 + yz * r8
        m20 = zx * r0 + zy * r3 + zz * r6
        m21 = zx * r1 + zy * r4 + zz * r7
        a0, a1, a2 = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
        w0 = r0 * o0 + r3 * o1 + r6 * o2
        w1 = r1 * o0 + r4 * o1 + r7 * o2
        w2 = r2 * o0 + r5 * o1 + r8 * o2
        ix, iy, iz = self.inertia
        T = fx * r2 + fy * r5 + fz * r8
        tq0 = ix * (-_KP * a0 - _KD * w0)
        tq1 = iy * (-_KP * a1 - _KD * w1)
        tq2 = iz * (-_KP * a2 - _KD * w2)
        # Rotor commands, saturated, through the motor lag.
        f, alpha, fmax = self.f, self.motor_alpha, self.f_max
        for i, (c0, c1, c2, c3) in enumerate(self._unmix_rows):
            cmd = c0 * T + c1 * tq0 + c2 * tq1 + c3 * tq2
            cmd = 0.0 if cmd < 0.0 else (fmax if cmd > fmax else cmd)
            f[i] += (cmd - f[i]) * alpha
        f0, f1, f2, f3 = f
        thrust = f0 + f1 + f2 + f3
        (a10, a11, a12, a13), (a20, a21, a22, a23), (a30, a31, a32, a33) = self._mix_rows
        tb0 = a10 * f0 + a11 * f1 + a12 * f2 + a13 * f3
        tb1 = a20 * f0 + a21 * f1 + a22 * f2 + a23 * f3
        tb2 = a30 * f0 + a31 * f1 + a32 * f2 + a33 * f3
        # Thrust (and disturbance) in the body frame; torque in the world frame.
        self._force = (r0 * d0 + r3 * d1 + r6 * d2,
                       r1 * d0 + r4 * d1 + r7 * d2,
                       r2 * d0 + r5 * d1 + r8 * d2 + thrust)
        self._torque = (r0 * tb0 + r1 * tb1 + r2 * tb2,
                        r3 * tb0 + r4 * tb1 + r5 * tb2,
                        r6 * tb0 + r7 * tb1 + r8 * tb2)

    def failure(self, client: int, t: float) -> str | None:
        """``collision`` if the airborne body touches terrain."""
        if self.airborne and p.getContactPoints(self.body, self.terrain_id,
                                                physicsClientId=client):
            return "collision"
        return None
