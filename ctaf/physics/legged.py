"""Legged proxy: an Aliengo quadruped with a terrain-aware statically stable crawl.

The body moves only through the contact forces of its legs. Each step the
controller computes a desired body pose (advancing along the course, with height
and pitch following the feet and a lateral sway that keeps the centre of mass over
the support triangle) and a world-frame target for every foot: stance feet stay
where they touched down, swing feet follow a lift-move-descend profile to a
foothold planned from the known hazard geometry (for stairs: the safe middle of a
tread, away from riser edges). Joint targets come from an analytic leg IK and are
sent as POSITION_CONTROL commands with the URDF effort limit.

See docs/legged-gait.md for the gait and its parameters.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import pybullet as p
import pybullet_data

from ctaf.physics.proxy import Course, Proxy

LEGS = ("FR", "FL", "RR", "RL")
# Hip-roll joint origins in the trunk frame (aliengo.urdf), metres.
_HIP_XY = {"FR": (0.2399, -0.051), "FL": (0.2399, 0.051),
           "RR": (-0.2399, -0.051), "RL": (-0.2399, 0.051)}
_HIP_LATERAL = 0.083          # hip-roll to hip-pitch offset along y (outwards)
_LINK = 0.25                  # thigh and calf length of the URDF
_EFFORT = 44.4                # N·m, URDF effort limit of every joint
_KNEE_LIMITS = (-2.775, -0.646)
_ROLL_LIMIT = 1.22
_TRUNK_MASS = 9.041
# Crawl schedule: (start phase, end phase, leg or None for a four-foot sway pause).
_CRAWL = ((0.00, 0.20, ()), (0.20, 0.35, ("RR",)), (0.35, 0.50, ("FR",)),
          (0.50, 0.70, ()), (0.70, 0.85, ("RL",)), (0.85, 1.00, ("FL",)))
# Trot: diagonal pairs, no sway.
_TROT = ((0.0, 0.4, ("FR", "RL")), (0.4, 0.5, ()), (0.5, 0.9, ("FL", "RR")), (0.9, 1.0, ()))


def _smooth(s: float) -> float:
    """Cubic smoothstep of ``s`` clipped to [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotx(roll: float) -> np.ndarray:
    c, s = math.cos(roll), math.sin(roll)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _roty(pitch: float) -> np.ndarray:
    c, s = math.cos(pitch), math.sin(pitch)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def leg_ik(foot: np.ndarray, side: float, lateral: float, link: float) -> tuple[float, float, float]:
    """Analytic IK of one leg.

    Args:
        foot: foot position relative to the hip-roll joint, trunk frame.
        side: +1 for a left leg, -1 for a right leg.
        lateral: hip-roll to hip-pitch offset (positive).
        link: thigh and calf length.

    Returns:
        (hip roll, thigh pitch, knee) joint angles.
    """
    x, y, z = float(foot[0]), float(foot[1]), float(foot[2])
    d = side * lateral
    r2 = max(y * y + z * z, d * d + 1e-6)
    zs = -math.sqrt(r2 - d * d)
    roll = math.atan2(z, y) - math.atan2(zs, d)
    roll = (roll + math.pi) % (2.0 * math.pi) - math.pi
    reach = math.sqrt(x * x + zs * zs)
    reach = min(max(reach, 0.2 * link), 1.98 * link)
    c = (reach * reach - 2.0 * link * link) / (2.0 * link * link)
    knee = -math.acos(min(1.0, max(-1.0, c)))
    thigh = math.atan2(-x, -zs) - 0.5 * knee
    roll = min(_ROLL_LIMIT, max(-_ROLL_LIMIT, roll))
    knee = min(_KNEE_LIMITS[1], max(_KNEE_LIMITS[0], knee))
    return roll, thigh, knee


class TerrainModel:
    """What the gait knows of the ground: known stair geometry, or nothing.

    Args:
        course: the trial's course.
    """

    def __init__(self, course: Course):
        g = course.geometry or {}
        self.floor_z = float(g.get("floor_z", 0.0))
        self.edges = np.asarray(g.get("edges_x", []), dtype=float)
        self.treads = np.asarray(g.get("tread_z", []), dtype=float)
        self.known = course.hazard in ("stairs", "flat", "passage") or len(self.edges) > 0
        if len(self.treads) != len(self.edges):
            n = min(len(self.treads), len(self.edges))
            self.edges, self.treads = self.edges[:n], self.treads[:n]

    def height(self, x: float) -> float:
        """Ground height at ``x`` (stairs ascend along +x)."""
        if len(self.edges) == 0:
            return self.floor_z
        k = int(np.searchsorted(self.edges, x, side="right")) - 1
        return self.floor_z if k < 0 else float(self.treads[k])

    def max_height(self, x0: float, x1: float) -> float:
        """Highest ground between ``x0`` and ``x1``."""
        lo, hi = min(x0, x1), max(x0, x1)
        h = max(self.height(lo), self.height(hi))
        for e, z in zip(self.edges, self.treads):
            if lo <= e <= hi:
                h = max(h, float(z))
        return h

    def limit_rise(self, x0: float, x1: float, margin: float) -> float:
        """Pull a foothold ``x1`` back so the step from ``x0`` crosses at most one riser."""
        if len(self.edges) == 0 or x1 <= x0:
            return x1
        ahead = self.edges[(self.edges > x0 + 1e-6) & (self.edges < x1)]
        if len(ahead) <= 1:
            return x1
        return max(x0, float(ahead[1]) - margin)

    def safe_x(self, x: float, margin: float) -> float:
        """Move a foothold ``x`` at least ``margin`` away from every riser edge."""
        if len(self.edges) == 0:
            return x
        k = int(np.argmin(np.abs(self.edges - x)))
        e = float(self.edges[k])
        if abs(x - e) >= margin:
            return x
        # Pick the side of the edge the foothold is on, unless the tread there is
        # too short to hold a margin on both ends.
        lo_end = float(self.edges[k - 1]) if k > 0 else -np.inf
        hi_end = float(self.edges[k + 1]) if k + 1 < len(self.edges) else np.inf
        before, after = e - margin, e + margin
        before_ok = before - lo_end >= margin
        after_ok = hi_end - after >= margin
        if x >= e and after_ok or not before_ok:
            return min(after, 0.5 * (e + hi_end)) if np.isfinite(hi_end) else after
        return max(before, 0.5 * (e + lo_end)) if np.isfinite(lo_end) else before


class LeggedProxy(Proxy):
    """An Aliengo (pybullet_data) walking a terrain-aware crawl.

    Capability parameters:
        leg_length_m: thigh + calf length (the URDF is scaled to match; 0.5 m native).
        step_height_m: highest a swing foot is lifted above its lift-off point.
        swing_clearance_m: wanted clearance of the swing foot over the highest
            ground between lift-off and touchdown.
        body_height_m: nominal hip height above the mean stance-foot height.
        body_mass_kg: trunk mass (before the ±10 % trial randomization).
        speed_mps: commanded forward speed of the body.
        cycle_s: duration of one crawl cycle (four swings, two sway pauses).
        foot_margin_m: least distance of a planned foothold from a riser edge.
        sway_m: lateral centre-of-mass sway amplitude.
    """

    name: ClassVar[str] = "legged"
    default_capability: ClassVar[dict[str, float]] = {
        "leg_length_m": 0.5,
        "step_height_m": 0.22,
        "swing_clearance_m": 0.07,
        "body_height_m": 0.38,
        "body_mass_kg": _TRUNK_MASS,
        "speed_mps": 0.15,
        "cycle_s": 2.0,
        "foot_margin_m": 0.08,
        "sway_m": 0.04,
        "stance_extra_m": 0.03,
        "trot": 0.0,
    }

    SETTLE_S = 0.5           # stand still before the first step
    LEAD_MAX_M = 0.08        # desired body position may lead the real one by this much
    FILTER_S = 0.25          # time constant of the height/pitch filters
    FOOT_VEL_GAIN = 0.0     # s, foothold shift per m/s of velocity error
    ATT_GAIN = 0.0
    POS_GAIN = 0.35
    VEL_GAIN = 1.0

    # ------------------------------------------------------------------ spawn
    def spawn(self, client: int, course: Course, rng: np.random.Generator) -> int:
        """Load the robot standing at the jittered start; randomize friction and mass."""
        cap = self.capability
        self.client = client
        self.course = course
        self.scale = cap["leg_length_m"] / (2.0 * _LINK)
        self.link = _LINK * self.scale
        self.lateral = _HIP_LATERAL * self.scale
        self.hip_xy = {k: np.array(v) * self.scale for k, v in _HIP_XY.items()}
        self.terrain = TerrainModel(course)
        self.h_nom = cap["body_height_m"] * self.scale

        start = np.asarray(course.start_xyz, dtype=float)
        goal_c = 0.5 * (np.asarray(course.goal_min, float) + np.asarray(course.goal_max, float))
        lane = goal_c[:2] - start[:2]
        self.lane_yaw = math.atan2(lane[1], lane[0]) if np.linalg.norm(lane) > 1e-6 else 0.0
        self.lane_origin = start[:2].copy()
        self.goal_c = goal_c

        # Randomization (all from rng, in a fixed order).
        jitter = rng.uniform(-0.04, 0.04, size=2)
        yaw0 = self.lane_yaw + float(rng.uniform(-0.08, 0.08))
        self.mu = float(rng.uniform(0.6, 1.0))
        mass_k = float(rng.uniform(0.9, 1.1))

        xy0 = start[:2] + jitter
        ground0 = self.terrain.height(float(xy0[0]))
        z0 = ground0 + self.h_nom + 0.005
        quat = p.getQuaternionFromEuler([0.0, 0.0, yaw0])
        path = pybullet_data.getDataPath() + "/aliengo/aliengo.urdf"
        self.body = p.loadURDF(path, [xy0[0], xy0[1], z0], quat, globalScaling=self.scale,
                               physicsClientId=client)
        self.joints: list[int] = []
        self.toe: dict[str, int] = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            jname = info[1].decode()
            if info[2] == p.JOINT_REVOLUTE:
                self.joints.append(j)
            if jname.endswith("_toe_fixed"):
                self.toe[jname[:2]] = j
        for link in range(-1, p.getNumJoints(self.body, physicsClientId=client)):
            p.changeDynamics(self.body, link, lateralFriction=self.mu, physicsClientId=client)
        p.changeDynamics(self.body, -1, mass=cap["body_mass_kg"] * self.scale ** 3 * mass_k,
                         physicsClientId=client)
        for j in self.joints:  # free the default velocity motors, add a little damping
            p.changeDynamics(self.body, j, jointDamping=0.05, physicsClientId=client)

        # Gait state.
        self.yaw_des = yaw0
        self.pos_des = np.array([xy0[0], xy0[1]])
        self.z_des = z0
        self.pitch_des = 0.0
        self.foot: dict[str, np.ndarray] = {}
        self.swing: dict[str, dict[str, Any]] = {}
        self.last_t = None
        self.done = False
        self.started: set[tuple[int, str]] = set()
        R = _rotz(yaw0)
        for leg in LEGS:
            hip = self._nominal_foot_offset(leg)
            w = np.array([xy0[0], xy0[1], 0.0]) + R @ hip
            w[2] = self.terrain.height(float(w[0])) + 0.0265 * self.scale
            self.foot[leg] = w
        # Put the joints in the standing pose so the robot lands on its feet.
        targets = self._joint_targets(np.array([xy0[0], xy0[1], z0]), 0.0, yaw0, None)
        for j, q in zip(self.joints, targets):
            p.resetJointState(self.body, j, q, physicsClientId=client)
        self._send(targets)
        self.phase_t0 = self.SETTLE_S
        self.prev_phase = 0.0
        return self.body

    # --------------------------------------------------------------- helpers
    def _nominal_foot_offset(self, leg: str) -> np.ndarray:
        hx, hy = self.hip_xy[leg]
        side = 1.0 if leg[1] == "L" else -1.0
        wide = self.capability["stance_extra_m"] * self.scale
        return np.array([hx, hy + side * (self.lateral + wide), 0.0])

    def _joint_targets(self, base: np.ndarray, pitch: float, yaw: float,
                       actual: tuple[np.ndarray, np.ndarray] | None,
                       roll: float = 0.0) -> list[float]:
        """IK of all legs for a desired trunk pose (swing legs use the actual pose)."""
        R_des = _rotz(yaw) @ _roty(pitch) @ _rotx(roll)
        out: list[float] = []
        for leg in LEGS:
            if actual is not None and leg in self.swing:
                origin, R = actual
            else:
                origin, R = base, R_des
            local = R.T @ (self.foot[leg] - origin)
            hx, hy = self.hip_xy[leg]
            rel = local - np.array([hx, hy, 0.0])
            side = 1.0 if leg[1] == "L" else -1.0
            out.extend(leg_ik(rel, side, self.lateral, self.link))
        return out

    def _send(self, targets: list[float]) -> None:
        n = len(self.joints)
        p.setJointMotorControlArray(
            self.body, self.joints, p.POSITION_CONTROL, targetPositions=targets,
            forces=[_EFFORT * self.scale ** 3] * n, positionGains=[self.POS_GAIN] * n,
            velocityGains=[self.VEL_GAIN] * n, physicsClientId=self.client)

    def _toe_pos(self, leg: str) -> np.ndarray:
        st = p.getLinkState(self.body, self.toe[leg], physicsClientId=self.client)
        return np.array(st[0])

    def _toe_contact(self, leg: str, min_normal_z: float = -1.0) -> bool:
        """Whether the toe of ``leg`` touches the ground (normal z above a bound)."""
        pts = p.getContactPoints(bodyA=self.body, linkIndexA=self.toe[leg],
                                 physicsClientId=self.client)
        return any(c[2] != self.body and c[7][2] > min_normal_z for c in pts)

    # --------------------------------------------------------------- control
    def control(self, client: int, t: float) -> None:
        """Advance the gait to time ``t`` and send joint position targets."""
        dt = 1.0 / 240.0 if self.last_t is None else max(1e-4, t - self.last_t)
        self.last_t = t
        cap = self.capability
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=client)
        pos = np.asarray(pos)
        R_act = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        if R_act[2, 2] < 0.2:      # flipped: go limp-ish, nothing left to do
            return

        cycle = cap["cycle_s"]
        walking = t >= self.SETTLE_S and not self.done
        # Stop once the body is over the goal centre.
        u = np.array([math.cos(self.lane_yaw), math.sin(self.lane_yaw)])
        along_goal = float(np.dot(self.goal_c[:2] - self.lane_origin, u))
        along_des = float(np.dot(self.pos_des - self.lane_origin, u))
        speed = cap["speed_mps"] if along_des < along_goal else 0.0

        # Heading: back to the lane, rate limited.
        lat = float(np.cross(u, pos[:2] - self.lane_origin))
        yaw_cmd = self.lane_yaw - float(np.clip(1.0 * lat, -0.15, 0.15))
        dyaw = (yaw_cmd - self.yaw_des + math.pi) % (2 * math.pi) - math.pi
        self.yaw_des += float(np.clip(dyaw, -0.15 * dt, 0.15 * dt)) if walking else 0.0
        if walking:
            self.pos_des += speed * dt * np.array([math.cos(self.yaw_des), math.sin(self.yaw_des)])
            fwd = np.array([math.cos(self.yaw_des), math.sin(self.yaw_des)])
            lead = float(np.dot(self.pos_des - pos[:2], fwd))
            if lead > self.LEAD_MAX_M:  # do not run away from a body that lags
                self.pos_des -= (lead - self.LEAD_MAX_M) * fwd

        # Gait phase and swing events.
        phase = ((t - self.phase_t0) / cycle) % 1.0 if walking else 0.0
        sway_y = 0.0
        trot = cap["trot"] > 0.5
        schedule = _TROT if trot else _CRAWL
        A = 0.0 if trot else cap["sway_m"] * self.scale
        for a, b, legs in schedule:
            if a <= phase < b:
                s = (phase - a) / (b - a)
                if not legs:
                    c = -math.cos(math.pi * s)  # gentlest transition between sides
                    sway_y = A * c if a == 0.0 else -A * c
                else:
                    sway_y = A if legs[0][1] == "R" else -A
                    for leg in legs:
                        key = (int((t - self.phase_t0) // cycle), leg)
                        if walking and key not in self.started:
                            self.started.add(key)
                            self._start_swing(leg, t, (b - a) * cycle, speed)
                break
        if not walking:
            sway_y = -A if t >= self.SETTLE_S else 0.0
        sway_y *= min(1.0, max(0.0, (t - self.SETTLE_S) / 0.3))
        self._update_swings(t)

        # Body height and pitch follow the feet.
        zs = {leg: (self.swing[leg]["goal"][2] if leg in self.swing else self.foot[leg][2])
              for leg in LEGS}
        front = 0.5 * (zs["FR"] + zs["FL"])
        rear = 0.5 * (zs["RR"] + zs["RL"])
        span = 2.0 * self.hip_xy["FR"][0]
        pitch_t = -math.atan2(front - rear, span)
        z_t = 0.25 * sum(zs.values()) + self.h_nom
        k = min(1.0, dt / self.FILTER_S)
        self.pitch_des += k * (pitch_t - self.pitch_des)
        self.z_des += k * (z_t - self.z_des)

        side = np.array([-math.sin(self.yaw_des), math.cos(self.yaw_des)])
        base = np.array([*(self.pos_des + sway_y * side), self.z_des])
        # Attitude feedback: command the stance legs to tilt the trunk past level, so
        # the low side pushes harder (a proportional roll/pitch servo through the legs).
        roll_act = math.atan2(R_act[2, 1], R_act[2, 2])
        pitch_act = -math.asin(max(-1.0, min(1.0, R_act[2, 0])))
        k_att = self.ATT_GAIN
        roll_cmd = -k_att * roll_act
        pitch_cmd = self.pitch_des + k_att * (self.pitch_des - pitch_act)
        targets = self._joint_targets(base, pitch_cmd, self.yaw_des, (pos, R_act), roll_cmd)
        self._send(targets)

    def _start_swing(self, leg: str, t: float, duration: float, speed: float) -> None:
        """Plan the swing of ``leg``: foothold from the terrain, apex over the ground."""
        cap = self.capability
        cycle = cap["cycle_s"]
        start = self._toe_pos(leg)
        t_mid = duration + 0.5 * (cycle - duration)   # touchdown + half the stance
        yaw = self.yaw_des
        fwd = np.array([math.cos(yaw), math.sin(yaw)])
        base_future = self.pos_des + speed * t_mid * fwd
        off = self._nominal_foot_offset(leg)
        off[0] *= math.cos(self.pitch_des)
        goal = np.zeros(3)
        goal[:2] = base_future + (_rotz(yaw) @ off)[:2]
        # Raibert-style correction: step towards where the body is drifting.
        vel = np.asarray(p.getBaseVelocity(self.body, physicsClientId=self.client)[0][:2])
        goal[:2] += self.FOOT_VEL_GAIN * (vel - speed * fwd)
        # Known geometry: keep the foothold off the riser edges.
        margin = cap["foot_margin_m"] * self.scale
        goal[0] = self.terrain.limit_rise(float(start[0]), float(goal[0]), margin)
        goal[0] = self.terrain.safe_x(float(goal[0]), margin)
        toe_r = 0.0265 * self.scale
        if self.terrain.known:
            goal[2] = self.terrain.height(float(goal[0])) + toe_r
            over = self.terrain.max_height(float(start[0]), float(goal[0])) + toe_r
            clearance = cap["swing_clearance_m"] * self.scale
        else:  # unknown ground: expect the lift-off height, lift higher
            goal[2] = start[2]
            over = start[2]
            clearance = 2.0 * cap["swing_clearance_m"] * self.scale
        apex = max(over, goal[2], start[2]) + clearance
        apex = min(apex, start[2] + cap["step_height_m"] * self.scale)
        self.swing[leg] = {"t0": t, "T": duration, "start": start, "goal": goal,
                           "apex": apex, "landed": False}

    def _update_swings(self, t: float) -> None:
        """Move swing feet along their profile; end a swing at touchdown."""
        for leg in list(self.swing):
            sw = self.swing[leg]
            s = (t - sw["t0"]) / sw["T"]
            start, goal, apex = sw["start"], sw["goal"], sw["apex"]
            if s < 0.35:
                z = start[2] + (apex - start[2]) * _smooth(s / 0.35)
            elif s < 0.65:
                z = apex
            else:
                # Descend to slightly below the expected ground, until contact.
                low = goal[2] - 0.03 * self.scale
                z = apex + (low - apex) * _smooth((s - 0.65) / 0.35)
                if s >= 1.0:  # no contact yet: reach down a little further
                    z = low - 0.04 * self.scale * min(1.0, (s - 1.0) / 0.2)
            xy = start[:2] + (goal[:2] - start[:2]) * _smooth((s - 0.3) / 0.45)
            self.foot[leg] = np.array([xy[0], xy[1], z])
            # Touchdown: a contact from below (a riser face does not count).
            if s > 0.7 and self._toe_contact(leg, 0.6) or s > 1.25:
                landed = self._toe_pos(leg)
                self.foot[leg] = landed
                del self.swing[leg]
