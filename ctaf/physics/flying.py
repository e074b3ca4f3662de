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
    substeps = 3       # one stepSimulation call = 3 physics steps of 1/240 s
    control_every = 1  # controller every call (80 Hz); wrench held over its substeps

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
        self._force = [0.0, 0.0, 0.0]
        self._torque = [0.0, 0.0, 0.0]
        self.randomized = {"mass_scale": m / cap["mass_kg"], "gust_sigma_n": self.gust_sigma,
                           "bias_x": self.bias[0], "bias_y": self.bias[1],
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

    def _wall_gap(self, x: float, y: float, z: float) -> float:
        """Gap between the rotor tips and the nearest known wall (inf if none near)."""
        geo, half = self.course.geometry, self.capability["span_m"] / 2
        if self.course.hazard == "shaft" and z > geo["bottom_z"] - 0.2:
            cx, cy = geo["center_xy"]
            return geo["width_m"] / 2 - half - max(abs(x - cx), abs(y - cy))
        if self.course.hazard == "passage":
            x0, x1 = geo["span_x"]
            if x0 - 0.3 < x < x1 + 0.3:
                return geo["width_m"] / 2 - half - abs(y)
        return math.inf

    def control(self, client: int, t: float) -> None:
        """Update the controller every ``control_every`` steps; apply the wrench every step."""
        if self._step % self.control_every == 0:
            self._update(client, self.control_every * self.substeps / 240.0)
        self._step += 1
        p.applyExternalForce(self.body, -1, self._force, (0.0, 0.0, 0.0), p.LINK_FRAME,
                             physicsClientId=client)
        p.applyExternalTorque(self.body, -1, self._torque, p.WORLD_FRAME,
                              physicsClientId=client)

    def _noise(self) -> list[float]:
        if not self._normals:  # draw in blocks: same sequence whatever the block size
            self._normals = self.rng.normal(size=(128, 14)).tolist()[::-1]
        return self._normals.pop()

    def _update(self, client: int, dtc: float) -> None:
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=client)
        vel, omega = p.getBaseVelocity(self.body, physicsClientId=client)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = p.getMatrixFromQuaternion(orn)
        n = self._noise()
        m, sqrt = self.mass, math.sqrt
        # Disturbances: OU gust force, linear drag, turbulence near walls.
        a = dtc / self.gust_tau
        k = self.gust_sigma * sqrt(2 * a)
        gust = self.gust
        gust[0] += -a * gust[0] + k * n[0]
        gust[1] += -a * gust[1] + k * n[1]
        gust[2] += -a * gust[2] + 0.3 * k * n[2]
        gap = self._wall_gap(*pos)
        turb = self.wall_sigma * math.exp(-max(gap, 0.0) / 0.08) if gap < 0.4 else 0.0
        dist = (gust[0] + turb * n[3] - self.drag * vel[0],
                gust[1] + turb * n[4] - self.drag * vel[1],
                gust[2] - self.drag * vel[2])
        # Noisy estimate: random-walk bias plus white noise.
        b, sb, sn = self.bias, 0.2 * self.noise * sqrt(dtc), self.noise
        for i in range(3):
            b[i] += sb * n[5 + i]
        est = [pos[i] + b[i] + sn * n[8 + i] for i in range(3)]
        v_est = [vel[i] + 0.05 * n[11 + i] for i in range(3)]
        if not self.airborne and pos[2] > self.start_z + 0.15:
            self.airborne = True
        target = self.waypoints[self.wp]
        err = [target[i] - est[i] for i in range(3)]
        if self.wp < len(self.waypoints) - 1 and \
                err[0] ** 2 + err[1] ** 2 + err[2] ** 2 < 0.15 ** 2:
            self.wp += 1
            target = self.waypoints[self.wp]
            err = [target[i] - est[i] for i in range(3)]
        # Position -> velocity (limited) -> acceleration (PI on position).
        ie = self.ierr
        for i in range(3):
            ie[i] = min(0.5, max(-0.5, ie[i] + err[i] * dtc))
        vx, vy = 1.6 * err[0], 1.6 * err[1]
        nh = math.hypot(vx, vy)
        if nh > 1.0:
            vx, vy = vx / nh, vy / nh
        vz = min(1.5, max(-0.8, 1.5 * err[2]))
        ax = min(4.0, max(-4.0, 4.5 * (vx - v_est[0]) + 3.0 * ie[0]))
        ay = min(4.0, max(-4.0, 4.5 * (vy - v_est[1]) + 3.0 * ie[1]))
        az = 4.5 * (vz - v_est[2]) + 3.0 * ie[2]
        fx, fy, fz = m * ax, m * ay, max(m * (az + G), 0.2 * m * G)
        fn = sqrt(fx * fx + fy * fy + fz * fz)
        zx, zy, zz = fx / fn, fy / fn, fz / fn
        # y_des = z_des x (1,0,0), x_des = y_des x z_des (yaw held at 0).
        yx, yy, yz = 0.0, zz, -zy
        yn = sqrt(yy * yy + yz * yz)
        yy, yz = yy / yn, yz / yn
        xx, xy_, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
        # M = Rd^T R, with R columns c0=(r0,r3,r6), c1=(r1,r4,r7), c2=(r2,r5,r8).
        m01 = xx * r1 + xy_ * r4 + xz * r7
        m02 = xx * r2 + xy_ * r5 + xz * r8
        m10 = yx * r0 + yy * r3 + yz * r6
        m12 = yx * r2 + yy * r5 + yz * r8
        m20 = zx * r0 + zy * r3 + zz * r6
        m21 = zx * r1 + zy * r4 + zz * r7
        e0, e1, e2 = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
        w0 = r0 * omega[0] + r3 * omega[1] + r6 * omega[2]
        w1 = r1 * omega[0] + r4 * omega[1] + r7 * omega[2]
        w2 = r2 * omega[0] + r5 * omega[1] + r8 * omega[2]
        wn = 22.0
        kp, kd = wn * wn, 2 * 0.8 * wn
        ix, iy, iz = self.inertia
        wrench = (fx * r2 + fy * r5 + fz * r8, ix * (-kp * e0 - kd * w0),
                  iy * (-kp * e1 - kd * w1), iz * (-kp * e2 - kd * w2))
        # Rotor commands, saturated, through the motor lag.
        f, alpha, fmax, U = self.f, self.motor_alpha, self.f_max, self.unmix
        for i in range(4):
            cmd = U[i][0] * wrench[0] + U[i][1] * wrench[1] + U[i][2] * wrench[2] \
                + U[i][3] * wrench[3]
            f[i] += (min(fmax, max(0.0, cmd)) - f[i]) * alpha
        A = self.mix
        thrust = f[0] + f[1] + f[2] + f[3]
        tb = [A[j][0] * f[0] + A[j][1] * f[1] + A[j][2] * f[2] + A[j][3] * f[3]
              for j in (1, 2, 3)]
        # Thrust (and disturbance) in the body frame; torque in the world frame.
        self._force = [r0 * dist[0] + r3 * dist[1] + r6 * dist[2],
                       r1 * dist[0] + r4 * dist[1] + r7 * dist[2],
                       r2 * dist[0] + r5 * dist[1] + r8 * dist[2] + thrust]
        self._torque = [r0 * tb[0] + r1 * tb[1] + r2 * tb[2],
                        r3 * tb[0] + r4 * tb[1] + r5 * tb[2],
                        r6 * tb[0] + r7 * tb[1] + r8 * tb[2]]

    def failure(self, client: int, t: float) -> str | None:
        """``collision`` if the airborne body touches terrain."""
        if self.airborne and p.getContactPoints(self.body, self.terrain_id,
                                                physicsClientId=client):
            return "collision"
        return None
