"""Legged proxy: an Aliengo quadruped with a terrain-aware statically stable crawl.

The body moves only through the contact forces of its legs. Each step the
controller computes a desired body pose (advancing along the course, with height
and pitch following the feet and a lateral sway that keeps the centre of mass over
the support triangle) and a world-frame target for every foot: stance feet stay
where they touched down, swing feet follow a lift-move-descend profile to a
foothold planned from the known hazard geometry (for stairs: the safe middle of a
tread, away from riser edges). Joint targets come from an analytic leg IK and are
sent as POSITION_CONTROL commands with the URDF effort limit.

See docs/legged-gait.md for the gait and its parameters. Another quadruped URDF is
driven the same way through a :class:`LeggedBody` (a robot file,
:mod:`ctaf.physics.robot_file`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ctaf.physics import aliengo_width
from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.physics.pb import p, pybullet_data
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
_POSITION_CONTROL = p.POSITION_CONTROL
_PI, _TWO_PI = math.pi, 2.0 * math.pi
_sqrt, _atan2, _acos = math.sqrt, math.atan2, math.acos


@dataclass(frozen=True)
class LeggedBody:
    """The quadruped URDF the crawl drives, with the leg geometry its IK needs.

    Lengths are the URDF's own (before scaling); ``joints`` are the hip-roll,
    thigh and knee joint indices of FR, FL, RR, RL in that order; ``toes`` the
    index of each leg's toe link; ``efforts`` one effort limit per joint.
    """

    urdf: str
    hip_xy: dict[str, tuple[float, float]]
    lateral: float
    link: float
    joints: tuple[int, ...]
    toes: dict[str, int]
    efforts: tuple[float, ...]
    knee_limits: tuple[float, float] = _KNEE_LIMITS
    roll_limit: float = _ROLL_LIMIT
    toe_radius: float = 0.0265
    trunk_mass_scale: float = 1.0   # on body_mass_kg (a widened Aliengo's heavier trunk)


ALIENGO = LeggedBody("aliengo/aliengo.urdf", _HIP_XY, _HIP_LATERAL, _LINK,
                     joints=(1, 2, 3, 5, 6, 7, 9, 10, 11, 13, 14, 15),
                     toes={"FR": 4, "FL": 8, "RR": 12, "RL": 16}, efforts=(_EFFORT,) * 12)
# Aliengo's outer width (toe to toe in the zero pose). Not in default_capability: the
# reference entries of the shipped table were keyed (and seeded) without it, and a
# robot without a width_m is this one.
ALIENGO_WIDTH_M = aliengo_width.REFERENCE_WIDTH_M

# Crawl schedule: (start phase, end phase, swinging legs; none for a four-foot sway pause).
_CRAWL = ((0.00, 0.20, ()), (0.20, 0.35, ("RR",)), (0.35, 0.50, ("FR",)),
          (0.50, 0.70, ()), (0.70, 0.85, ("RL",)), (0.85, 1.00, ("FL",)))


def _smooth(s: float) -> float:
    """Cubic smoothstep of ``s`` clipped to [0, 1]."""
    if not s > 0.0:        # = min(1.0, max(0.0, s)), written out
        s = 0.0
    elif not s < 1.0:
        s = 1.0
    return s * s * (3.0 - 2.0 * s)


def _tri_margin(c: np.ndarray, tri: list[np.ndarray]) -> float:
    """Signed distance of point ``c`` inside triangle ``tri`` (xy; negative outside)."""
    a, b, d = ((float(v[0]), float(v[1])) for v in tri)
    cx, cy = float(c[0]), float(c[1])
    area2 = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0])
    if abs(area2) < 1e-9:
        return -math.inf
    sgn = 1.0 if area2 > 0 else -1.0
    out = math.inf
    for p0, p1 in ((a, b), (b, d), (d, a)):
        ex, ey = p1[0] - p0[0], p1[1] - p0[1]
        n = math.hypot(ex, ey)
        out = min(out, sgn * (ex * (cy - p0[1]) - ey * (cx - p0[0])) / n)
    return out


def _closest_in_triangle(q: np.ndarray, tri: list[np.ndarray], margin: float) -> np.ndarray:
    """The point nearest ``q`` at least ``margin`` inside triangle ``tri`` (xy).

    The triangle shrunk by ``margin`` is the triangle scaled about its incentre by
    (r - margin) / r (r the inradius); if it is empty, the incentre.
    """
    # Element-wise vector arithmetic on plain floats (the same operations, in the
    # same order, as on 2-vectors); dot products stay numpy dots of 2-vectors.
    (ax, ay), (bx, by), (dx, dy) = ((float(v[0]), float(v[1])) for v in tri)
    la = math.sqrt(_dot2(bx - dx, by - dy, bx - dx, by - dy))   # np.linalg.norm(b - d)
    lb = math.sqrt(_dot2(dx - ax, dy - ay, dx - ax, dy - ay))
    ld = math.sqrt(_dot2(ax - bx, ay - by, ax - bx, ay - by))
    per = la + lb + ld
    if per < 1e-9:
        return np.array((ax, ay))
    ix = (la * ax + lb * bx + ld * dx) / per
    iy = (la * ay + lb * by + ld * dy) / per
    area = 0.5 * abs((bx - ax) * (dy - ay) - (by - ay) * (dx - ax))
    r = 2.0 * area / per
    if r <= margin + 1e-6:
        return np.array((ix, iy))
    k = (r - margin) / r
    v = [(ix + k * (x - ix), iy + k * (y - iy)) for x, y in ((ax, ay), (bx, by), (dx, dy))]
    qx, qy = float(q[0]), float(q[1])
    if _tri_margin((qx, qy), v) >= 0.0:
        return np.array((qx, qy))
    best, best_d = v[0], math.inf
    for (px, py), (p1x, p1y) in ((v[0], v[1]), (v[1], v[2]), (v[2], v[0])):
        ex, ey = p1x - px, p1y - py
        s = min(1.0, max(0.0, float(_dot2(qx - px, qy - py, ex, ey)
                                    / max(1e-12, _dot2(ex, ey, ex, ey)))))
        cx, cy = px + s * ex, py + s * ey
        dd = float(_dot2(qx - cx, qy - cy, qx - cx, qy - cy))
        if dd < best_d:
            best, best_d = (cx, cy), dd
    return np.array(best)


def _dot2(ux: float, uy: float, vx: float, vy: float) -> np.float64:
    """``np.dot`` of the 2-vectors (ux, uy) and (vx, vy), as numpy computes it."""
    return np.array((ux, uy)).dot(np.array((vx, vy)))


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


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
    d = side * lateral
    dd = d * d
    return _ik(float(foot[0]), float(foot[1]), float(foot[2]), d, dd, dd + 1e-6,
               0.2 * link, 1.98 * link, 2.0 * link * link, *_LIMITS)


_LIMITS = (_KNEE_LIMITS[0], _KNEE_LIMITS[1], _ROLL_LIMIT)


def _ik(x: float, y: float, z: float, d: float, dd: float, r2_min: float,
        reach_lo: float, reach_hi: float, ll2: float, knee_lo: float, knee_hi: float,
        roll_limit: float) -> tuple[float, float, float]:
    """:func:`leg_ik` on plain floats, with its per-leg constants precomputed.

    ``d = side * lateral``, ``dd = d * d``, ``r2_min = dd + 1e-6``, ``reach_lo =
    0.2 * link``, ``reach_hi = 1.98 * link``, ``ll2 = 2.0 * link * link``; then the
    body's knee and hip-roll limits. The clamps
    are conditionals with exactly the semantics of the builtins they replace
    (``max(a, b)`` is ``a`` unless ``b > a``; ``min(a, b)`` is ``a`` unless ``b < a``).
    """
    # (The lint waivers below: avoiding the builtin min/max calls is the point.)
    r2 = y * y + z * z
    if r2_min > r2:          # max(y² + z², d² + 1e-6)  # noqa: PLR1730
        r2 = r2_min
    zs = -_sqrt(r2 - dd)
    roll = _atan2(z, y) - _atan2(zs, d)
    roll = (roll + _PI) % _TWO_PI - _PI
    reach = _sqrt(x * x + zs * zs)
    if reach_lo > reach:     # min(max(reach, 0.2 link), 1.98 link)  # noqa: PLR1730
        reach = reach_lo
    if reach_hi < reach:  # noqa: PLR1730
        reach = reach_hi
    c = (reach * reach - ll2) / ll2
    if not c > -1.0:         # min(1.0, max(-1.0, c))
        c = -1.0
    knee = -_acos(c if c < 1.0 else 1.0)  # noqa: FURB136
    thigh = _atan2(-x, -zs) - 0.5 * knee
    if not roll > -roll_limit:
        roll = -roll_limit
    if roll_limit < roll:  # noqa: PLR1730
        roll = roll_limit
    if not knee > knee_lo:
        knee = knee_lo
    if knee_hi < knee:  # noqa: PLR1730
        knee = knee_hi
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
        self.known = course.hazard in ("stairs", "flat", "passage", "shaft") or len(self.edges) > 0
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
        width_m: outer width (not in ``default_capability``; 0.321 m when absent): another
            value loads an Aliengo with the hips moved sideways and the trunk widened
            (:mod:`ctaf.physics.aliengo_width`); leg_length_m then scales that body.
        step_height_m: highest a swing foot is lifted above its lift-off point.
        swing_clearance_m: wanted clearance of the swing foot over the highest
            ground between lift-off and touchdown.
        body_height_m: nominal hip height above the mean stance-foot height.
        rough_body_height_m: the same on scanned (rubble-like) ground, lower for
            a lower centre of mass.
        body_mass_kg: trunk mass (before the ±10 % trial randomization).
        speed_mps: commanded forward speed of the body.
        cycle_s: duration of one crawl cycle (four swings, two sway pauses).
        foot_margin_m: least distance of a planned foothold from a riser edge.
        sway_m: lateral centre-of-mass sway amplitude.
        stance_extra_m: lateral stance widening beyond the hip-pitch joints.
        rough_swing_clearance_m: the same on scanned (rubble-like) ground, higher so
            the calf and knee clear the debris.
        rough_speed_mps: commanded speed on scanned (rubble-like) ground; a brisker
            crawl spends less time on three feet over a sloped foothold.
        rough_stance_extra_m: the same on scanned (rubble-like) ground, wider for a
            larger support triangle.
    """

    name: ClassVar[str] = "legged"
    default_capability: ClassVar[dict[str, float]] = {
        "leg_length_m": 0.5,
        "step_height_m": 0.22,
        "swing_clearance_m": 0.07,
        "body_height_m": 0.38,
        "rough_body_height_m": 0.34,
        "body_mass_kg": _TRUNK_MASS,
        "speed_mps": 0.15,
        "cycle_s": 2.0,
        "foot_margin_m": 0.08,
        "sway_m": 0.04,
        "stance_extra_m": 0.03,
        "rough_stance_extra_m": 0.08,
        "rough_swing_clearance_m": 0.10,
        "rough_speed_mps": 0.18,
    }

    parameters: ClassVar = ROBOT_PARAMETERS["legged"]
    # Measured on 18 Dec: on a 10-40 degree ramp the crawl climbs ~0.7 m and then
    # slides back and falls, on known or scanned ground alike. That is this gait's
    # limit, not a quadruped's, so slopes keep the labelled prior for legged robots.
    unsupported_hazards: ClassVar[dict[str, str]] = {
        "slope": "the crawl gait slides back and falls on ramps of 10 degrees and more "
                 "(a gait limitation); legged x slope keeps the labelled prior"}

    SETTLE_S = 0.5           # stand still before the first step
    LEAD_MAX_M = 0.08        # desired body position may lead the real one by this much
    FILTER_S = 0.25          # time constant of the height/pitch filters
    FOOT_LOW_WEIGHT = 0.5    # foothold score per metre above the lowest scanned spot
    CALF_WEIGHT = 5.0        # foothold score per metre of ground above the calf line
    TILT_HOLD = 0.12         # rad of roll (or pitch error) that holds the gait clock
    HOLD_MAX_S = 1.0         # ... for at most this long at a time
    REACH_MAX_M = 0.40       # highest hip above a stance foot (legs 0.5 m; keeps a bent knee)
    ATT_GAIN = 0.0           # extra roll/pitch command per radian of tilt
    GATE_M = 0.02            # COM margin in the support triangle needed to lift a leg
    TARGET_M = 0.04          # margin the corrective body shift aims for
    WAIT_MAX_S = 1.0         # longest wait for that margin before stepping anyway
    SHIFT_K = 4.0            # 1/s, gain of the corrective shift on the COM error
    SHIFT_MAX_M = 0.08       # largest corrective shift
    SHIFT_FADE_S = 1.0       # time constant of its fading while four feet are down
    CONTROL_DT = 1.0 / 120.0  # controller period; the motors hold targets in between
    # One 1/240 s stepSimulation per runner call: numSubSteps=2 at a 2/240 s fixed step
    # is not the same dynamics for these position servos (it made the robot fall on
    # the reference stairs in 2 of 8 trials that pass at 1/240 s).
    substeps: ClassVar[int] = 1
    POS_GAIN = 0.35
    SWING_GAIN = 1.0         # stiffer servo for swing legs (they must track their path)
    VEL_GAIN = 1.0

    def __init__(self, capability: dict[str, float] | None = None,
                 model: LeggedBody = ALIENGO):
        super().__init__(capability)
        self.model = model

    # ------------------------------------------------------------------ spawn
    def spawn(self, client: int, course: Course, rng: np.random.Generator) -> int:
        """Load the robot standing at the jittered start; randomize friction and mass."""
        cap = self.capability
        self.client = client
        self.course = course
        # The gait's lengths were tuned on Aliengo's 0.5 m legs and scale with the leg
        # length; the URDF is scaled from its own leg length (equal for Aliengo).
        model = self.model
        width = cap.get("width_m", ALIENGO_WIDTH_M)
        if model is ALIENGO and width != ALIENGO_WIDTH_M:
            model = aliengo_width.width_variant(model, width)
        self.scale = cap["leg_length_m"] / (2.0 * _LINK)
        self.body_scale = cap["leg_length_m"] / (2.0 * model.link)
        self.link = model.link * self.body_scale
        self.lateral = model.lateral * self.body_scale
        self.hip_xy = {k: np.array(v) * self.body_scale for k, v in model.hip_xy.items()}
        self.toe_r = model.toe_radius * self.body_scale
        self.terrain = TerrainModel(course)
        self.max_z = float((course.geometry or {}).get("max_z", 0.5))
        rough = self.rough = not self.terrain.known  # scanned ground: lower, wider, gated
        self.h_nom = cap["rough_body_height_m" if rough else "body_height_m"] * self.scale
        self.wide = cap["rough_stance_extra_m" if rough else "stance_extra_m"] * self.scale
        self.speed = cap["rough_speed_mps" if rough else "speed_mps"]

        start = np.asarray(course.start_xyz, dtype=float)
        goal_c = 0.5 * (np.asarray(course.goal_min, float) + np.asarray(course.goal_max, float))
        lane = goal_c[:2] - start[:2]
        self.lane_yaw = math.atan2(lane[1], lane[0]) if np.linalg.norm(lane) > 1e-6 else 0.0
        self.lane_origin = start[:2].copy()
        self.goal_c = goal_c
        self._constants()

        # Randomization (all from rng, in a fixed order).
        jitter = rng.uniform(-0.04, 0.04, size=2)
        yaw0 = self.lane_yaw + float(rng.uniform(-0.08, 0.08))
        self.mu = float(rng.uniform(0.6, 1.0))
        mass_k = float(rng.uniform(0.9, 1.1))

        self.randomized = {"jitter_x": float(jitter[0]), "jitter_y": float(jitter[1]),
                           "yaw0": float(yaw0), "foot_friction": self.mu, "mass_scale": mass_k}
        xy0 = start[:2] + jitter
        ground0 = self.terrain.height(float(xy0[0]))
        z0 = ground0 + self.h_nom + 0.005
        quat = p.getQuaternionFromEuler([0.0, 0.0, yaw0])
        path = model.urdf if model.urdf.startswith("/") else (
            pybullet_data.getDataPath() + "/" + model.urdf)
        # Visual meshes only matter for rendering (~30 ms of the ~35 ms load otherwise).
        flags = {} if self.visual else {"flags": p.URDF_IGNORE_VISUAL_SHAPES}
        self.body = p.loadURDF(path, [xy0[0], xy0[1], z0], quat, globalScaling=self.body_scale,
                               physicsClientId=client, **flags)
        self.joints = list(model.joints)
        self.toe = dict(model.toes)
        for link in range(-1, p.getNumJoints(self.body, physicsClientId=client)):
            p.changeDynamics(self.body, link, lateralFriction=self.mu, physicsClientId=client)
        p.changeDynamics(self.body, -1, mass=cap["body_mass_kg"] * model.trunk_mass_scale
                         * self.body_scale ** 3 * mass_k, physicsClientId=client)
        for j in self.joints:  # a little joint damping (the URDF has none)
            p.changeDynamics(self.body, j, jointDamping=0.05, physicsClientId=client)
        n = len(self.joints)
        # motor commands: fixed per trial
        self._forces = [effort * self.body_scale ** 3 for effort in model.efforts]
        self._vel_gains = [self.VEL_GAIN] * n
        self._zero_vel = [0.0] * n
        # Links with mass, for the whole-body centre of mass.
        n_links = p.getNumJoints(self.body, physicsClientId=client)
        self.base_mass = p.getDynamicsInfo(self.body, -1, physicsClientId=client)[0]
        self.mass_links = [j for j in range(n_links)
                           if p.getDynamicsInfo(self.body, j, physicsClientId=client)[0] > 0.0]
        self.link_mass = np.array([p.getDynamicsInfo(self.body, j, physicsClientId=client)[0]
                                   for j in self.mass_links])
        self.total_mass = self.base_mass + float(self.link_mass.sum())
        self.toe_row = {leg: self.mass_links.index(j) for leg, j in self.toe.items()}

        # Gait state.
        self.yaw_des = yaw0
        self.pos_des = [float(xy0[0]), float(xy0[1])]
        self.z_des = z0
        self.pitch_des = 0.0
        self.foot: dict[str, tuple[float, float, float]] = {}  # world-frame foot targets
        self.swing: dict[str, dict[str, Any]] = {}
        self.last_t = None
        self.started: set[tuple[int, str]] = set()
        R = _rotz(yaw0)
        for leg in LEGS:
            hip = self._nominal_foot_offset(leg)
            w = np.array([xy0[0], xy0[1], 0.0]) + R @ hip
            w[2] = self.terrain.height(float(w[0])) + self.toe_r
            self.foot[leg] = tuple(w.tolist())
        # Put the joints in the standing pose so the robot lands on its feet.
        targets = self._joint_targets(np.array([xy0[0], xy0[1], z0]), 0.0, yaw0, None)
        for j, q in zip(self.joints, targets):
            p.resetJointState(self.body, j, q, physicsClientId=client)
        self._send(targets)
        self.gait_t = 0.0
        self.held = 0.0
        self.hold_run = 0.0
        self.shift_x = self.shift_y = 0.0   # COM correction added to the body position
        self._foothold_pattern = None
        self.wait_run = 0.0        # time the clock has waited for support at a swing start
        return self.body

    def _constants(self) -> None:
        """Per-trial constants of the hot loop, as plain floats.

        Each is the value the control step used to compute (from numpy scalars)
        every call; float arithmetic on them gives the same results.
        """
        legs = []
        for leg in LEGS:   # (leg, hip x, hip y, then the IK constants of _ik)
            d = (1.0 if leg[1] == "L" else -1.0) * self.lateral
            legs.append((leg, float(self.hip_xy[leg][0]), float(self.hip_xy[leg][1]),
                         d, d * d, d * d + 1e-6))
        self._legs = tuple(legs)
        self._neg_hip_x = tuple(-leg[1] for leg in legs)
        self._ik_link = (0.2 * self.link, 1.98 * self.link, 2.0 * self.link * self.link,
                         *self.model.knee_limits, self.model.roll_limit)
        self._span = 2.0 * float(self.hip_xy["FR"][0])
        self._reach = self.REACH_MAX_M * self.scale
        self._ux, self._uy = math.cos(self.lane_yaw), math.sin(self.lane_yaw)
        self._lx0, self._ly0 = (float(v) for v in self.lane_origin)
        self._along_goal = ((float(self.goal_c[0]) - self._lx0) * self._ux
                            + (float(self.goal_c[1]) - self._ly0) * self._uy)
        self._amp = self.capability["sway_m"] * self.scale
        self._due = self.CONTROL_DT - 1e-9
        self._kp: dict[tuple[bool, ...], list[float]] = {}

    # --------------------------------------------------------------- helpers
    def _nominal_foot_offset(self, leg: str) -> np.ndarray:
        hx, hy = self.hip_xy[leg]
        side = 1.0 if leg[1] == "L" else -1.0
        return np.array([hx, hy + side * (self.lateral + self.wide), 0.0])

    def _joint_targets(self, base: np.ndarray, pitch: float, yaw: float,
                       actual: tuple[np.ndarray, np.ndarray] | None,
                       roll: float = 0.0) -> list[float]:
        """IK of all legs for a desired trunk pose (swing legs use the actual pose).

        Stance feet are placed relative to the *desired* pose, so their joint
        servos push the trunk towards it; swing feet are placed relative to the
        *actual* pose, so they follow their world-frame path.
        """
        cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
        # Columns of R = Rz(yaw) Ry(pitch); local = R^T (foot - origin).
        R_des = ((cy * cp, sy * cp, -sp), (-sy, cy, 0.0), (cy * sp, sy * sp, cp))
        if roll:
            cr, sr = math.cos(roll), math.sin(roll)
            r0, r1, r2 = R_des  # rows of (Rz Ry)^T; Rx^T mixes rows 1 and 2
            R_des = (r0, tuple(cr * a + sr * b for a, b in zip(r1, r2)),
                     tuple(-sr * a + cr * b for a, b in zip(r1, r2)))
        ox, oy, oz = float(base[0]), float(base[1]), float(base[2])
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_des
        foot, swing = self.foot, self.swing
        ik_link = self._ik_link
        out: list[float] = []
        for leg, hx, hy, d, dd, r2_min in self._legs:
            f0, f1, f2 = foot[leg]
            if actual is not None and leg in swing:
                o, R = actual
                dx, dy, dz = f0 - o[0], f1 - o[1], f2 - o[2]
                (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = R
                lx = a00 * dx + a10 * dy + a20 * dz
                ly = a01 * dx + a11 * dy + a21 * dz
                lz = a02 * dx + a12 * dy + a22 * dz
            else:
                dx, dy, dz = f0 - ox, f1 - oy, f2 - oz
                lx = r00 * dx + r01 * dy + r02 * dz
                ly = r10 * dx + r11 * dy + r12 * dz
                lz = r20 * dx + r21 * dy + r22 * dz
            out.extend(_ik(lx - hx, ly - hy, lz, d, dd, r2_min, *ik_link))
        return out

    def _send(self, targets: list[float]) -> None:
        """POSITION_CONTROL of all joints; swing legs get a stiffer servo."""
        swing = self.swing
        mask = ("FR" in swing, "FL" in swing, "RR" in swing, "RL" in swing)
        kp = self._kp.get(mask)
        if kp is None:
            kp = self._kp[mask] = [g for m in mask
                                   for g in [self.SWING_GAIN if m else self.POS_GAIN] * 3]
        # Positional arguments (bodyUniqueId, jointIndices, controlMode, targetPositions,
        # targetVelocities, forces, positionGains, velocityGains, physicsClientId):
        # pybullet parses keywords ~1 us slower a call; zero target velocities are the
        # default it uses when none are given (trials bit-identical).
        p.setJointMotorControlArray(self.body, self.joints, _POSITION_CONTROL, targets,
                                    self._zero_vel, self._forces, kp, self._vel_gains,
                                    self.client)

    def _scan(self, xy: np.ndarray, z_ref: float) -> np.ndarray:
        """Ground heights under points ``xy`` by vertical rays (a height scanner).

        Rays start above the highest ground the course can have; a ray that hits
        the robot itself gives NaN.
        """
        # Start above anything a foot could step onto, but below any ceiling.
        top = z_ref + min(0.35 * self.scale, max(0.0, self.max_z - z_ref) + 0.25 * self.scale)
        xy = np.asarray(xy, dtype=float)[:, :2]
        frm = np.empty((len(xy), 3))   # pybullet reads the same doubles as from lists
        frm[:, :2] = xy
        frm[:, 2] = top
        to = frm.copy()
        to[:, 2] = top - 2.0
        hits = p.rayTestBatch(frm, to, physicsClientId=self.client)
        if not hits:
            return np.empty(0)
        # Columns of the hit tuples (object id, link, fraction, position, normal).
        ids, _, _, where, _ = zip(*hits)
        ids = np.array(ids)
        z = np.array(where)[:, 2]
        miss = (ids < 0) | (ids == self.body)
        terrain = getattr(self, "terrain_id", None)
        if terrain is not None:
            miss |= ids != terrain
        z[miss] = math.nan
        return z

    def _pick_foothold(self, nominal: np.ndarray, z_ref: float) -> np.ndarray:
        """The best scanned spot near ``nominal``.

        Scores: flatness over a 7 cm ring, height above the lowest spot, distance
        from nominal, and room for the calf, which slants up and back from the
        foot to the knee (ground behind the foot must stay under that line).
        """
        k = self.scale
        pattern = self._foothold_pattern
        if pattern is None:   # depends on the scale only: once per trial
            offsets = [(dx * k, dy * k) for dx in (0.0, -0.04, 0.04, -0.08, 0.08, -0.12, 0.12)
                       for dy in (0.0, -0.03, 0.03, -0.06, 0.06)]
            ring = [(0.0, 0.0)] + [(r * k * math.cos(a), r * k * math.sin(a))
                                   for r in (0.035, 0.07)
                                   for a in np.linspace(0.0, 2.0 * math.pi, 6, endpoint=False)]
            back = (0.05 * k, 0.10 * k, 0.15 * k)
            near = np.array([0.3 * math.hypot(*o) for o in offsets])
            pattern = self._foothold_pattern = (offsets, np.array(offsets)[:, None, :], ring,
                                                back, near)
        offsets, off_arr, ring, back, near = pattern
        fx, fy = math.cos(self.yaw_des), math.sin(self.yaw_des)
        probe = ring + [(-d * fx, -d * fy) for d in back]
        pts = ((np.asarray(nominal, float)[None, None, :] + off_arr)
               + np.array(probe)[None, :, :]).reshape(-1, 2)
        h = self._scan(pts, z_ref).reshape(len(offsets), len(probe))
        valid = ~np.isnan(h)
        low = float(np.nanmin(h)) if valid.any() else 0.0
        n_ring = len(ring)
        kc = 0.01 * k
        # Every offset at once; each score is the same float operations, in the same
        # order, as scoring the offsets one by one.
        foot = h[:, 0]
        calf = np.maximum(0.0, h[:, n_ring] - (foot + 0.8 * back[0] - kc))
        for j in range(1, len(back)):
            calf = calf + np.maximum(0.0, h[:, n_ring + j] - (foot + 0.8 * back[j] - kc))
        ring_h = h[:, :n_ring]
        # Flat first, then low (the floor between debris is the safest), then near.
        score = ((ring_h.max(axis=1) - ring_h.min(axis=1)) + self.FOOT_LOW_WEIGHT * (foot - low)
                 + near + self.CALF_WEIGHT * calf)
        score[~valid.all(axis=1)] = math.inf   # a NaN: a ray hit the robot
        best = int(np.argmin(score))           # the first of equal scores
        if not score[best] < math.inf:
            return nominal
        return nominal + np.array(offsets[best])

    def _toe_pos(self, leg: str) -> np.ndarray:
        st = p.getLinkState(self.body, self.toe[leg], 0, 0, self.client)
        return np.array(st[0])

    def _toe_contact(self, leg: str, min_normal_z: float = -1.0) -> bool:
        """Whether the toe of ``leg`` touches the ground (normal z above a bound)."""
        # (bodyA, bodyB, linkIndexA, linkIndexB, physicsClientId), by position
        pts = p.getContactPoints(self.body, -1, self.toe[leg], -2, self.client)
        return any(c[2] != self.body and c[7][2] > min_normal_z for c in pts)

    def _sense(self, pos: tuple) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Whole-body centre of mass and toe positions (one getLinkStates call)."""
        ls = p.getLinkStates(self.body, self.mass_links, physicsClientId=self.client)
        xyz = np.array([s[0] for s in ls])
        com = (self.base_mass * np.asarray(pos) + self.link_mass @ xyz) / self.total_mass
        toes = {leg: xyz[r] for leg, r in self.toe_row.items()}
        return com, toes

    def _support(self, leg: str, toes: dict[str, np.ndarray]) -> list[np.ndarray]:
        """The support triangle while ``leg`` swings (a swinging support foot at its goal)."""
        return [self.swing[o]["goal"][:2] if o in self.swing else toes[o][:2]
                for o in LEGS if o != leg]

    # --------------------------------------------------------------- control
    def control(self, client: int, t: float) -> None:
        """Advance the gait to time ``t`` and send joint position targets.

        Targets are recomputed every :attr:`CONTROL_DT` of sim time, whether the
        runner calls every 1/240 s step or every ``substeps`` steps.
        """
        last = self.last_t
        if last is not None and t - last < self._due:
            return
        # The clamps below are conditionals with exactly the semantics of the min/max
        # calls they replace (max(a, b) is b only if b > a; min(a, b) b only if b < a).
        if last is None:
            dt = self.CONTROL_DT
        else:
            dt = t - last
            if not dt > 1e-4:
                dt = 1e-4
        self.last_t = t
        cap = self.capability
        pos, orn = p.getBasePositionAndOrientation(self.body, client)
        m = p.getMatrixFromQuaternion(orn)
        R_act = ((m[0], m[1], m[2]), (m[3], m[4], m[5]), (m[6], m[7], m[8]))
        if m[8] < 0.2:      # flipped: nothing left to do
            return

        cycle = cap["cycle_s"]
        walking = t >= self.SETTLE_S
        # Balance reflex: while the trunk is tilted, hold the gait clock (no new
        # swing, no advance) until the four feet have settled it again.
        roll = math.atan2(m[7], m[8])
        s6 = m[6] if m[6] < 1.0 else 1.0
        pitch = -math.asin(s6 if s6 > -1.0 else -1.0)
        tilted = abs(roll) > self.TILT_HOLD or abs(pitch - self.pitch_des) > self.TILT_HOLD
        self.hold_run = self.hold_run + dt if walking and tilted else 0.0
        if walking and tilted and self.hold_run < self.HOLD_MAX_S:
            walking = False
            self.held += dt
        # Support gate: the clock does not enter a swing slot until the COM is at
        # least GATE_M inside the triangle of the three other (actual) feet; while
        # it waits, the body is shifted towards a point TARGET_M inside.
        if self.GATE_M is not None and self.rough and t >= self.SETTLE_S:
            g = self.gait_t + (dt if walking else 0.0)
            ph = (g / cycle) % 1.0
            for a, b, legs in _CRAWL:
                if a <= ph < b:
                    break
            waiting = False
            if walking and legs and (int(g // cycle), legs[0]) not in self.started:
                com, toes = self._sense(pos)   # only at a swing start
                tri = self._support(legs[0], toes)
                if (_tri_margin(com, tri) < self.GATE_M * self.scale
                        and self.wait_run < self.WAIT_MAX_S):
                    waiting = True
                    walking = False
                    self.wait_run += dt
                    target = _closest_in_triangle(com[:2], tri, self.TARGET_M * self.scale)
                    # The correction as two floats: the same operations as on a 2-vector.
                    kd = self.SHIFT_K * dt
                    self.shift_x += kd * (float(target[0]) - float(com[0]))
                    self.shift_y += kd * (float(target[1]) - float(com[1]))
                    n = float(np.linalg.norm(np.array((self.shift_x, self.shift_y))))
                    lim = self.SHIFT_MAX_M * self.scale
                    if n > lim:
                        self.shift_x *= lim / n
                        self.shift_y *= lim / n
                else:
                    self.wait_run = 0.0
            if not waiting and not self.swing:   # four feet down: let the correction fade
                fade = 1.0 - dt / self.SHIFT_FADE_S
                if not fade > 0.0:
                    fade = 0.0
                self.shift_x *= fade
                self.shift_y *= fade
        if walking:
            self.gait_t += dt
        # Lane frame: from the start towards the goal centre; stop over the goal centre.
        ux, uy, lx0, ly0 = self._ux, self._uy, self._lx0, self._ly0
        along_des = (self.pos_des[0] - lx0) * ux + (self.pos_des[1] - ly0) * uy
        speed = self.speed if along_des < self._along_goal else 0.0

        # Heading: steer back to the lane, rate limited.
        lat = ux * (pos[1] - ly0) - uy * (pos[0] - lx0)
        lat_c = lat if lat > -0.15 else -0.15
        yaw_cmd = self.lane_yaw - (lat_c if lat_c < 0.15 else 0.15)
        dyaw = (yaw_cmd - self.yaw_des + math.pi) % (2 * math.pi) - math.pi
        if walking:
            lo, hi = -0.15 * dt, 0.15 * dt
            dyaw = dyaw if dyaw > lo else lo
            self.yaw_des += dyaw if dyaw < hi else hi
            fx, fy = math.cos(self.yaw_des), math.sin(self.yaw_des)
            self.pos_des[0] += speed * dt * fx
            self.pos_des[1] += speed * dt * fy
            lead = (self.pos_des[0] - pos[0]) * fx + (self.pos_des[1] - pos[1]) * fy
            if lead > self.LEAD_MAX_M:  # do not run away from a body that lags
                self.pos_des[0] -= (lead - self.LEAD_MAX_M) * fx
                self.pos_des[1] -= (lead - self.LEAD_MAX_M) * fy

        # Crawl phase, lateral sway and swing events.
        phase = (self.gait_t / cycle) % 1.0
        sway_y = 0.0
        amp = self._amp
        for a, b, legs in _CRAWL:
            if a <= phase < b:
                s = (phase - a) / (b - a)
                if not legs:
                    c = -math.cos(math.pi * s)  # gentlest transition between sides
                    sway_y = amp * c if a == 0.0 else -amp * c
                else:
                    sway_y = amp if legs[0][1] == "R" else -amp
                    for leg in legs:
                        key = (int(self.gait_t // cycle), leg)
                        if walking and key not in self.started:
                            self.started.add(key)
                            self._start_swing(leg, t, (b - a) * cycle, speed)
                break
        ramp = (t - self.SETTLE_S) / 0.3
        ramp = ramp if ramp > 0.0 else 0.0
        sway_y *= ramp if ramp < 1.0 else 1.0
        self._update_swings(t)

        # Body height and pitch follow the feet (swing feet count at their target).
        swing, foot = self.swing, self.foot
        zs = [swing[leg]["gz"] if leg in swing else foot[leg][2] for leg in LEGS]
        z_fr, z_fl, z_rr, z_rl = zs
        front = 0.5 * (z_fr + z_fl)
        rear = 0.5 * (z_rr + z_rl)
        pitch_t = -math.atan2(front - rear, self._span)
        z_t = 0.25 * (0.0 + z_fr + z_fl + z_rr + z_rl) + self.h_nom   # = sum(zs), in order
        k = dt / self.FILTER_S
        if not k < 1.0:
            k = 1.0
        if self.REACH_MAX_M and self.rough:
            # Reach: no stance leg may need to be longer than REACH_MAX_M (hip above
            # foot), or the trunk sags onto that leg and rolls towards it.
            sp = math.sin(self.pitch_des)
            hi = math.inf
            reach = self._reach
            for neg_hx, z in zip(self._neg_hip_x, zs):
                v = z + reach - neg_hx * sp   # hip height offset -hip_x * sin(pitch)
                if v < hi:
                    hi = v
            if hi < z_t:
                z_t = hi
        self.pitch_des += k * (pitch_t - self.pitch_des)
        self.z_des += k * (z_t - self.z_des)

        sx, sy = -math.sin(self.yaw_des), math.cos(self.yaw_des)
        base = (self.pos_des[0] + sway_y * sx + self.shift_x,
                self.pos_des[1] + sway_y * sy + self.shift_y, self.z_des)
        # Attitude feedback: command the stance legs to roll the trunk past level by
        # ATT_GAIN times its tilt, so the low side pushes harder.
        roll_cmd = -self.ATT_GAIN * roll
        pitch_cmd = self.pitch_des + self.ATT_GAIN * (self.pitch_des - pitch)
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
        base_future = np.asarray(self.pos_des) + speed * t_mid * fwd
        off = self._nominal_foot_offset(leg)
        off[0] *= math.cos(self.pitch_des)
        goal = np.zeros(3)
        goal[:2] = base_future + (_rotz(yaw) @ off)[:2]
        # Known geometry: keep the foothold off the riser edges.
        margin = cap["foot_margin_m"] * self.scale
        goal[0] = self.terrain.limit_rise(float(start[0]), float(goal[0]), margin)
        goal[0] = self.terrain.safe_x(float(goal[0]), margin)
        toe_r = self.toe_r
        if self.terrain.known:
            goal[2] = self.terrain.height(float(goal[0])) + toe_r
            over = self.terrain.max_height(float(start[0]), float(goal[0])) + toe_r
            clearance = cap["swing_clearance_m"] * self.scale
        else:  # unknown ground (rubble): scan it, pick a flat foothold near nominal
            goal[:2] = self._pick_foothold(goal[:2], start[2])
            h = self._scan(np.array([goal[:2]]), start[2])[0]
            goal[2] = (start[2] - toe_r if np.isnan(h) else h) + toe_r
            # Rows q + o for q on the path (f = 0..1), o in (0 * side, side, -side).
            path = (start[:2][None, :]
                    + np.linspace(0.0, 1.0, 7)[:, None] * (goal[:2] - start[:2])[None, :])
            side = np.array([-fwd[1], fwd[0]]) * 0.03 * self.scale
            offs = np.array([0.0 * side, side, -side])
            pts = (path[:, None, :] + offs[None, :, :]).reshape(-1, 2)
            heights = self._scan(pts, start[2])
            over = float(np.nanmax(heights)) + toe_r if np.any(~np.isnan(heights)) else start[2]
            clearance = cap["rough_swing_clearance_m"] * self.scale
        apex = max(over, goal[2], start[2]) + clearance
        apex = min(apex, start[2] + cap["step_height_m"] * self.scale)
        sx, sy, sz = start.tolist()
        gx, gy, gz = goal.tolist()
        # Scalar copies of start and goal for the per-step swing update.
        self.swing[leg] = {"t0": t, "T": duration, "start": start, "goal": goal,
                           "apex": float(apex), "s": (sx, sy, sz), "g": (gx, gy, gz), "gz": gz}

    def _update_swings(self, t: float) -> None:
        """Move swing feet along their profile; end a swing at touchdown."""
        # Scalar form of the start + (goal - start) * w vector arithmetic (per element).
        known = self.terrain.known
        for leg in list(self.swing):
            sw = self.swing[leg]
            s = (t - sw["t0"]) / sw["T"]
            (sx, sy, sz), (gx, gy, gz), apex = sw["s"], sw["g"], sw["apex"]
            if s < 0.35:
                z = sz + (apex - sz) * _smooth(s / 0.35)
            elif s < 0.65:
                z = apex
            else:
                # Descend to slightly below the expected ground, until contact.
                low = gz - 0.03 * self.scale
                z = apex + (low - apex) * _smooth((s - 0.65) / 0.35)
                if s >= 1.0:  # no contact yet: reach down a little further
                    z = low - 0.04 * self.scale * min(1.0, (s - 1.0) / 0.2)
            if known:   # stairs: finish the forward motion over the tread
                w = _smooth((s - 0.3) / 0.45)
                down = s > 0.7 and self._toe_contact(leg, 0.6)  # a riser face does not count
            else:       # rubble: move at the apex, then put the foot straight down
                w = _smooth((s - 0.25) / 0.4)
                down = s > 0.6 and self._toe_contact(leg)
            if down or s > 1.25:
                self.foot[leg] = p.getLinkState(self.body, self.toe[leg], 0, 0, self.client)[0]
                del self.swing[leg]
            else:
                self.foot[leg] = (sx + (gx - sx) * w, sy + (gy - sy) * w, z)
