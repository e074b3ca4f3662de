"""The user's own robot: a robot file (TOML) naming a URDF that a built-in controller drives.

A robot file gives the robot's ``name``, its ``type`` (a type with a controller:
wheeled = skid steer, legged = the quadruped crawl), the ``urdf`` (a path relative
to the file, or ``pybullet_data:<path>``), the joints the controller drives and,
under ``[parameters]``, values of the controller's parameters. What the controller
needs beyond the joint names is measured from the URDF: hip positions, the
hip-to-thigh offset, effort and knee limits, toe radius and trunk mass of a
quadruped; wheel radius, track side and spin direction of each wheel, the heaviest
link and the width of a wheeled robot. See docs/calibration.md for the format.

Every problem (missing field, unknown parameter, a URDF pybullet cannot load, a
joint name not in the URDF, a link length that does not match it) raises
:class:`~ctaf.errors.InputError` naming the file and the field.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ctaf.errors import InputError
from ctaf.physics.legged import LEGS, LeggedBody, LeggedProxy
from ctaf.physics.pb import p, pybullet_data
from ctaf.physics.quiet import quiet
from ctaf.physics.wheeled import WheeledBody, WheeledProxy
from ctaf.validation import loads_toml, read_text

CONTROLLERS = {"wheeled": WheeledProxy, "legged": LeggedProxy}
PYBULLET_DATA = "pybullet_data:"
LEG_JOINTS = ("hip", "thigh", "calf")
LENGTH_TOLERANCE_M = 0.005   # a stated link length may differ this much from the URDF's
# Capability parameters measured from the URDF, not set in [parameters].
MEASURED = {"wheeled": ("wheel_radius_m", "width_m"), "legged": ()}
_TOP_FIELDS = ("name", "type", "urdf", "joints", "links", "motors", "parameters")


@dataclass(frozen=True)
class RobotFile:
    """A loaded robot file: the body a controller drives and its capability.

    ``sha256`` covers the robot file and the URDF text, so trial logs of another
    robot (or of an edited one) are not reused.
    """

    name: str
    type: str
    path: str
    urdf: str
    sha256: str
    model: WheeledBody | LeggedBody
    capability: dict[str, float]

    def proxy(self, capability: dict[str, float] | None = None):
        """A controller instance driving this robot."""
        merged = dict(self.capability)
        merged.update(capability or {})
        return CONTROLLERS[self.type](merged, self.model)

    def describe(self) -> dict[str, Any]:
        """What a calibration table records of the robot."""
        return {"name": self.name, "type": self.type, "file": self.path, "urdf": self.urdf,
                "sha256": self.sha256, "capability": dict(sorted(self.capability.items()))}


def load_robot(path: str | Path) -> RobotFile:
    """Read, check and measure the robot file at ``path``."""
    src = str(path)
    text = read_text(path, "robot file")
    data = loads_toml(text, src)
    for key in data:
        if key not in _TOP_FIELDS:
            raise InputError(src, key, f"unknown field (expected {', '.join(_TOP_FIELDS)})")
    name = _text(src, data, "name")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise InputError(src, "name", f"{name!r}: use letters, digits, '_', '.', '-' "
                                      "(it names the table and recording files)")
    rtype = _text(src, data, "type")
    if rtype not in CONTROLLERS:
        raise InputError(src, "type", f"no controller for type {rtype!r} "
                                      f"(robot files drive {', '.join(CONTROLLERS)})")
    urdf = _urdf_path(src, Path(path).parent, _text(src, data, "urdf"))
    joints = data.get("joints")
    if not isinstance(joints, dict):
        raise InputError(src, "joints", "missing (a table)")
    digest = hashlib.sha256(text.encode() + b"\0" + Path(urdf).read_bytes()).hexdigest()
    with quiet():
        client = p.connect(p.DIRECT)
    try:
        body = _load_urdf(src, client, urdf)
        names = _joint_names(client, body)
        if rtype == "wheeled":
            model, measured = _wheeled(src, client, body, names, urdf, joints)
        else:
            model, measured = _legged(src, client, body, names, urdf, joints,
                                      data.get("links"), _motors(src, data.get("motors", {})))
    finally:
        p.disconnect(client)
    for key, what in (("links", "link lengths"), ("motors", "joint torque limits")):
        if rtype != "legged" and key in data:
            raise InputError(src, key, f"only a legged robot states {what}")
    capability = {**CONTROLLERS[rtype].default_capability, **measured,
                  **_parameters(src, rtype, data.get("parameters", {}))}
    return RobotFile(name, rtype, src, urdf, digest, model, capability)


def _text(src: str, data: dict, key: str) -> str:
    if key not in data:
        raise InputError(src, key, "missing")
    value = data[key]
    if not isinstance(value, str) or not value.strip():
        raise InputError(src, key, f"expected a non-empty string, got {value!r}")
    return value.strip()


def _urdf_path(src: str, folder: Path, text: str) -> str:
    if text.startswith(PYBULLET_DATA):
        path = Path(pybullet_data.getDataPath()) / text[len(PYBULLET_DATA):]
    else:
        path = Path(text) if Path(text).is_absolute() else folder / text
    if not path.is_file():
        raise InputError(src, "urdf", f"no such file {path}")
    return str(path.resolve())


def _load_urdf(src: str, client: int, urdf: str) -> int:
    try:
        with quiet():
            return p.loadURDF(urdf, physicsClientId=client)
    except p.error as exc:
        raise InputError(src, "urdf", f"pybullet cannot load {urdf} ({exc})") from None


def _joint_names(client: int, body: int) -> dict[str, int]:
    return {p.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
            for j in range(p.getNumJoints(body, physicsClientId=client))}


def _joint(src: str, field: str, names: dict[str, int], value: Any,
           client: int, body: int) -> int:
    """The index of a named revolute joint."""
    if not isinstance(value, str):
        raise InputError(src, field, f"expected a joint name, got {value!r}")
    if value not in names:
        raise InputError(src, field, f"no joint {value!r} in the URDF")
    j = names[value]
    if p.getJointInfo(body, j, physicsClientId=client)[2] != p.JOINT_REVOLUTE:
        raise InputError(src, field, f"joint {value!r} is not a revolute joint")
    return j


def _parameters(src: str, rtype: str, values: Any) -> dict[str, float]:
    if not isinstance(values, dict):
        raise InputError(src, "parameters", "expected a table")
    allowed = [k for k in CONTROLLERS[rtype].default_capability if k not in MEASURED[rtype]]
    out = {}
    for key, value in values.items():
        field = f"parameters.{key}"
        if key in MEASURED[rtype]:
            raise InputError(src, field, "measured from the URDF; not settable")
        if key not in allowed:
            raise InputError(src, field, f"unknown {rtype} parameter "
                                         f"(expected one of {', '.join(sorted(allowed))})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise InputError(src, field, f"expected a number > 0, got {value!r}")
        out[key] = float(value)
    return out


# ------------------------------------------------------------------ geometry
def _frame(client: int, body: int, link: int) -> tuple[tuple, tuple]:
    """World pose of a link's URDF frame (the base's too) in the loaded zero pose."""
    if link < 0:
        com, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
        info = p.getDynamicsInfo(body, -1, physicsClientId=client)
        inv = p.invertTransform(info[3], info[4])
        return p.multiplyTransforms(com, orn, inv[0], inv[1])
    state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    return state[4], state[5]


def _in_base(client: int, body: int, link: int) -> tuple[float, float, float]:
    """A link frame's origin in the base frame."""
    base_pos, base_orn = _frame(client, body, -1)
    pos, _ = _frame(client, body, link)
    inv = p.invertTransform(base_pos, base_orn)
    return p.multiplyTransforms(inv[0], inv[1], pos, (0, 0, 0, 1))[0]


def _names_list(src: str, field: str, value: Any, names: dict[str, int],
                client: int, body: int) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise InputError(src, field, "expected a non-empty list of joint names")
    return tuple(_joint(src, f"{field}[{i}]", names, v, client, body)
                 for i, v in enumerate(value))


def _wheeled(src: str, client: int, body: int, names: dict[str, int], urdf: str,
             joints: dict) -> tuple[WheeledBody, dict[str, float]]:
    for key in joints:
        if key not in ("left", "right", "hold"):
            raise InputError(src, f"joints.{key}", "unknown (expected left, right, hold)")
    for key in ("left", "right"):
        if key not in joints:
            raise InputError(src, f"joints.{key}", "missing (the wheel joints of that side)")
    left = _names_list(src, "joints.left", joints["left"], names, client, body)
    right = _names_list(src, "joints.right", joints["right"], names, client, body)
    hold = _names_list(src, "joints.hold", joints["hold"], names, client, body) \
        if "hold" in joints else ()
    signs = {}
    for side, wheels, want in (("left", left, 1.0), ("right", right, -1.0)):
        for i, j in enumerate(wheels):
            if math.copysign(1.0, _in_base(client, body, j)[1]) != want:
                raise InputError(src, f"joints.{side}[{i}]",
                                 f"wheel is not on the {side} (y {'>' if want > 0 else '<'} 0)")
        signs[side] = tuple(_spin_sign(client, body, j) for j in wheels)
    masses = [p.getDynamicsInfo(body, j, physicsClientId=client)[0]
              for j in range(-1, p.getNumJoints(body, physicsClientId=client))]
    heaviest = max(range(len(masses)), key=lambda i: (masses[i], -i)) - 1
    model = WheeledBody(urdf, left, right, hold, signs["left"], signs["right"], heaviest)
    radius = max(_aabb_extent(client, body, j, 2) / 2.0 for j in left + right)
    lo, hi = zip(*(p.getAABB(body, j, physicsClientId=client)
                   for j in range(-1, p.getNumJoints(body, physicsClientId=client))))
    width = max(a[1] for a in hi) - min(a[1] for a in lo)
    return model, {"wheel_radius_m": round(radius, 4), "width_m": round(width, 4)}


def _spin_sign(client: int, body: int, joint: int) -> float:
    """+1 where a positive joint speed rolls the wheel forwards (+x), else -1."""
    axis = p.getJointInfo(body, joint, physicsClientId=client)[13]
    _, orn = _frame(client, body, joint)
    world = p.rotateVector(orn, axis)
    return 1.0 if world[1] > 0 else -1.0


def _aabb_extent(client: int, body: int, link: int, axis: int) -> float:
    lo, hi = p.getAABB(body, link, physicsClientId=client)
    return hi[axis] - lo[axis]


def _motors(src: str, motors: Any) -> dict[str, float]:
    """Torque limits (N·m) per joint role that replace the URDF's effort limits."""
    if not isinstance(motors, dict):
        raise InputError(src, "motors", "expected a table")
    out = {}
    for key, value in motors.items():
        part = key.removesuffix("_nm")
        if part not in LEG_JOINTS or not key.endswith("_nm"):
            raise InputError(src, f"motors.{key}", "unknown (expected hip_nm, thigh_nm, calf_nm)")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise InputError(src, f"motors.{key}", f"expected a torque > 0, got {value!r}")
        out[part] = float(value)
    return out


def _legged(src: str, client: int, body: int, names: dict[str, int], urdf: str,
            joints: dict, links: Any, motors: dict[str, float]
            ) -> tuple[LeggedBody, dict[str, float]]:
    for key in joints:
        if key not in LEGS:
            raise InputError(src, f"joints.{key}", f"unknown leg (expected {', '.join(LEGS)})")
    index: dict[str, dict[str, int]] = {}
    for leg in LEGS:
        table = joints.get(leg)
        if not isinstance(table, dict):
            raise InputError(src, f"joints.{leg}", "missing (a table of hip, thigh, calf)")
        for key in table:
            if key not in LEG_JOINTS:
                raise InputError(src, f"joints.{leg}.{key}", "unknown (expected hip, thigh, calf)")
        index[leg] = {}
        for part in LEG_JOINTS:
            if part not in table:
                raise InputError(src, f"joints.{leg}.{part}", "missing")
            index[leg][part] = _joint(src, f"joints.{leg}.{part}", names, table[part],
                                      client, body)
    toes = {leg: _toe(src, client, body, leg, index[leg]["calf"]) for leg in LEGS}
    thigh, calf = _links(src, links)
    hip_xy, lateral = {}, []
    for leg in LEGS:
        hip = _in_base(client, body, index[leg]["hip"])
        knee = _in_base(client, body, index[leg]["calf"])
        upper = _in_base(client, body, index[leg]["thigh"])
        toe = _in_base(client, body, toes[leg])
        if (hip[0] > 0) != (leg[0] == "F") or (hip[1] > 0) != (leg[1] == "L"):
            raise InputError(src, f"joints.{leg}.hip", f"hip at x={hip[0]:.3f}, y={hip[1]:.3f} "
                                                       f"is not the {leg} corner of the trunk")
        hip_xy[leg] = (round(hip[0], 5), round(hip[1], 5))
        lateral.append(abs(upper[1] - hip[1]))
        for field, stated, a, b in (("links.thigh_m", thigh, upper, knee),
                                    ("links.calf_m", calf, knee, toe)):
            urdf_len = math.dist(a, b)
            if abs(urdf_len - stated) > LENGTH_TOLERANCE_M:
                raise InputError(src, field, f"{stated:g} m, but the URDF's {leg} leg has "
                                             f"{urdf_len:.4f} m")
    ordered = tuple(index[leg][part] for leg in LEGS for part in LEG_JOINTS)
    efforts = []
    for leg in LEGS:
        for part in LEG_JOINTS:
            info = p.getJointInfo(body, index[leg][part], physicsClientId=client)
            effort = motors.get(part, float(info[10]))
            if not effort > 0:
                raise InputError(src, f"joints.{leg}.{part}", "joint has no effort limit "
                                                              f"in the URDF (give motors.{part}_nm)")
            efforts.append(effort)
    knee = p.getJointInfo(body, index["FR"]["calf"], physicsClientId=client)
    if not knee[8] < knee[9] <= 0.0:
        raise InputError(src, "joints.FR.calf", f"knee range [{knee[8]:g}, {knee[9]:g}] is "
                                                "not the crawl's (a negative knee angle)")
    hips = [p.getJointInfo(body, index[leg]["hip"], physicsClientId=client) for leg in LEGS]
    roll = min(min(-h[8], h[9]) for h in hips)
    if not roll > 0:
        raise InputError(src, "joints.FR.hip", "hip-roll range does not include 0")
    model = LeggedBody(urdf, hip_xy, round(sum(lateral) / 4, 5), thigh, ordered, toes,
                       tuple(efforts), (float(knee[8]), float(knee[9])), float(roll),
                       _toe_radius(client, body, toes["FR"]))
    trunk = p.getDynamicsInfo(body, -1, physicsClientId=client)[0]
    return model, {"leg_length_m": thigh + calf, "body_mass_kg": round(trunk, 4)}


def _links(src: str, links: Any) -> tuple[float, float]:
    if not isinstance(links, dict):
        raise InputError(src, "links", "missing (thigh_m and calf_m, the leg's link lengths)")
    for key in links:
        if key not in ("thigh_m", "calf_m"):
            raise InputError(src, f"links.{key}", "unknown (expected thigh_m, calf_m)")
    out = []
    for key in ("thigh_m", "calf_m"):
        value = links.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise InputError(src, f"links.{key}", f"expected a length > 0, got {value!r}")
        out.append(float(value))
    if abs(out[0] - out[1]) > LENGTH_TOLERANCE_M:
        raise InputError(src, "links.calf_m", "the crawl's leg IK needs equal thigh and calf "
                                              f"lengths (got {out[0]:g} and {out[1]:g})")
    return out[0], out[1]


def _toe(src: str, client: int, body: int, leg: str, calf: int) -> int:
    """The link fixed below the calf joint's link (the foot the crawl places)."""
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, j, physicsClientId=client)
        if info[16] == calf and info[2] == p.JOINT_FIXED:
            return j
    raise InputError(src, f"joints.{leg}.calf", "no toe link fixed below the calf in the URDF")


def _toe_radius(client: int, body: int, toe: int) -> float:
    shapes = p.getCollisionShapeData(body, toe, physicsClientId=client)
    if shapes and shapes[0][2] == p.GEOM_SPHERE:
        return float(shapes[0][3][0])
    return _aabb_extent(client, body, toe, 2) / 2.0
