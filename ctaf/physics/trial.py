"""One randomized trial: build the world, spawn a proxy, step, classify the outcome.

Every trial opens its own ``pybullet.DIRECT`` connection (a fresh connection gives
bit-identical results; restoreState does not), builds the hazard as one concave
mass-0 triangle mesh, and steps at 240 Hz (a proxy may set ``substeps`` so that
one stepSimulation call advances several 1/240 s steps under constant actuator
commands; the physics step is unchanged) until the proxy reaches the goal box or
fails. Outcomes:

- ``success``: the base is inside the goal box;
- ``flipped``: a ground proxy's up-axis tilts past ~73 degrees (a flyer's past 90);
- ``fell``: the base drops 0.25 m below the highest point it reached (off a tread,
  back down the stairs, off the floor edge);
- ``collision``: the proxy's own check (the flyer striking terrain in flight);
- ``stuck``: the distance to the goal has not shrunk by 5 cm in 3 s;
- ``timeout``: the course's time limit ran out.

All randomness comes from one Generator derived from (entry seed, trial index):
terrain seed, terrain friction, then whatever the proxy draws in ``spawn``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ctaf.physics.pb import p, pybullet_data
from ctaf.physics.quiet import quiet
from ctaf.physics.registry import make_proxy
from ctaf.terrain import Terrain, generate

DT = 1.0 / 240.0
CHECK_EVERY = 12           # classify every 0.05 s of sim time (rounded to whole calls)
STUCK_WINDOW_S = 3.0
STUCK_PROGRESS_M = 0.05
FALL_DROP_M = 0.25
OUTCOMES = ("success", "flipped", "stuck", "fell", "collision", "timeout")


def trial_rng(seed: int, trial: int) -> np.random.Generator:
    """The Generator of trial ``trial`` of an entry seeded with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(trial),)))


def time_limit(course, capability: dict[str, float]) -> float:
    """The course's time limit, stretched for a proxy slower than ~1 m/s.

    Courses set limits for a ~1 m/s robot; a proxy whose capability names a lower
    ``speed_mps`` gets ``1.5 * path_m / speed_mps + 4`` s if that is longer.
    """
    limit = float(course.time_limit_s)
    speed = capability.get("speed_mps")
    path = course.geometry.get("path_m")
    if speed and path and speed > 0:
        limit = max(limit, 1.5 * float(path) / float(speed) + 4.0)
    return limit


def build_world(client: int, terrain: Terrain, friction: float, visual: bool = False) -> int:
    """Create the gravity, time step and the terrain as a concave static mesh."""
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setTimeStep(DT, physicsClientId=client)
    verts = terrain.vertices.tolist()
    idx = terrain.faces.reshape(-1).tolist()
    col = p.createCollisionShape(p.GEOM_MESH, vertices=verts, indices=idx,
                                 physicsClientId=client)
    vis = -1
    if visual:
        vv, vi, vn = _visual_mesh(terrain)
        vis = p.createVisualShape(p.GEOM_MESH, vertices=vv, indices=vi, normals=vn,
                                  rgbaColor=(0.62, 0.58, 0.52, 1.0), physicsClientId=client)
    body = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def _visual_mesh(terrain: Terrain) -> tuple[list, list, list]:
    """Unshared vertices with face normals (flat shading) for rendering only.

    For a shaft the walls on the -y side are cut away so the camera sees inside.
    """
    tri = terrain.vertices[terrain.faces]
    course = terrain.course
    if course.hazard == "shaft":
        hw, bottom = course.geometry["width_m"] / 2, course.geometry["bottom_z"]
        c = tri.mean(axis=1)
        tri = tri[~((c[:, 1] < -hw + 1e-6) & (c[:, 2] > bottom - 0.01))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    verts = tri.reshape(-1, 3)
    return verts.tolist(), list(range(len(verts))), np.repeat(n, 3, axis=0).tolist()


def run_trial(proxy: str, hazard: str, params: dict[str, float], seed: int, trial: int,
              capability: dict[str, float] | None = None, record: str | Path | None = None,
              bare: bool = False, profile: bool = False, robot_file=None) -> dict[str, Any]:
    """Run one trial and return its outcome record.

    Args:
        proxy: wheeled, legged or flying.
        hazard: stairs, rubble, shaft, passage or flat.
        params: hazard parameters (see :mod:`ctaf.terrain.levels`).
        seed: the entry seed.
        trial: trial index within the entry.
        capability: overrides of the proxy's capability parameters.
        record: a path (``.gif``, or a directory for PNG frames) to render to.
        bare: skip the controller and classification (benchmark baseline).
        profile: also return ``loop_s`` (stepping loop wall time) and ``step_s``
            (of which inside stepSimulation).
        robot_file: a :class:`~ctaf.physics.robot_file.RobotFile` whose body the
            ``proxy`` type's controller drives instead of the built-in one.

    Returns:
        ``{"outcome", "sim_time_s", "steps", "terrain_seed", "final_xyz", "randomized"}``.
    """
    rng = trial_rng(seed, trial)
    terrain_seed = int(rng.integers(0, 2**31 - 1))
    friction = float(rng.uniform(0.7, 1.1))
    terrain = generate(hazard, params, terrain_seed)
    course = terrain.course
    robot = (make_proxy(proxy, capability) if robot_file is None
             else robot_file.proxy(capability))
    robot.visual = record is not None
    with quiet():
        client = p.connect(p.DIRECT)
    frames: list[np.ndarray] = []
    try:
        terrain_id = build_world(client, terrain, friction, visual=record is not None)
        body = robot.spawn(client, course, rng)
        sub = int(getattr(robot, "substeps", 1))
        if sub > 1:  # one stepSimulation call advances `sub` internal 1/240 s steps
            p.setPhysicsEngineParameter(fixedTimeStep=DT * sub, numSubSteps=sub,
                                        physicsClientId=client)
        robot.terrain_id = terrain_id
        # Classify every CHECK_EVERY steps, i.e. every `check_calls` stepSimulation calls
        # (exactly every 12 steps when `sub` divides 12; every 10 steps for sub = 5).
        check_calls = max(1, round(CHECK_EVERY / sub))
        check = getattr(robot, "failure", None)
        goal_c = tuple(((np.asarray(course.goal_min, dtype=float)
                         + np.asarray(course.goal_max, dtype=float)) / 2).tolist())
        # The goal box as plain floats: the check below is course.reached without numpy.
        (gx0, gy0, gz0), (gx1, gy1, gz1) = (np.asarray(course.goal_min, dtype=float).tolist(),
                                            np.asarray(course.goal_max, dtype=float).tolist())
        n_max = int(math.ceil(time_limit(course, robot.capability) / DT))
        best, best_t, max_z = math.inf, 0.0, -math.inf
        outcome, step = "timeout", 0
        frame_dt, next_frame = 1.0 / 12.0, 0.0
        clock = time.perf_counter
        step_s, loop0 = 0.0, clock()
        for step in range(sub, n_max + sub, sub):
            t = step * DT
            if not bare:
                robot.control(client, t)
            if profile:
                t0 = clock()
                p.stepSimulation(physicsClientId=client)
                step_s += clock() - t0
            else:
                p.stepSimulation(physicsClientId=client)
            if record is not None and t >= next_frame:
                frames.append(_frame(client, body, hazard))
                next_frame += frame_dt
            if bare or (step // sub) % check_calls:
                continue
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
            if gx0 <= pos[0] <= gx1 and gy0 <= pos[1] <= gy1 and gz0 <= pos[2] <= gz1:
                outcome = "success"
                break
            up_z = p.getMatrixFromQuaternion(orn)[8]
            if up_z < (0.3 if robot.ground else 0.0):
                outcome = "flipped"
                break
            if check is not None:
                reason = check(client, t)
                if reason:
                    outcome = reason
                    break
            if robot.ground:
                max_z = max(max_z, pos[2])
                if pos[2] < max_z - FALL_DROP_M or pos[2] < -1.0:
                    outcome = "fell"
                    break
                dist = math.hypot(goal_c[0] - pos[0], goal_c[1] - pos[1])
            else:
                dist = math.dist(goal_c, pos)
            if dist < best - STUCK_PROGRESS_M:
                best, best_t = dist, t
            elif t - best_t > STUCK_WINDOW_S:
                outcome = "stuck"
                break
        loop_s = clock() - loop0
        pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
    finally:
        p.disconnect(client)
    if record is not None and frames:
        save_frames(frames, Path(record))
    extra = {"loop_s": loop_s, "step_s": step_s} if profile else {}
    return {**extra, "outcome": outcome, "sim_time_s": round(step * DT, 6), "steps": step,
            "terrain_seed": terrain_seed, "final_xyz": [round(float(v), 4) for v in pos],
            "randomized": {"terrain_friction": round(friction, 6),
                           **{k: round(float(v), 6) for k, v in
                              getattr(robot, "randomized", {}).items()}}}


def _frame(client: int, body: int, hazard: str, size: tuple[int, int] = (240, 180)) -> np.ndarray:
    pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
    if hazard == "shaft":
        view = p.computeViewMatrixFromYawPitchRoll(pos, 2.5, 0.0, -20.0, 0.0, 2,
                                                   physicsClientId=client)
    else:
        view = p.computeViewMatrixFromYawPitchRoll(pos, 3.0, 45.0, -25.0, 0.0, 2,
                                                   physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(60.0, size[0] / size[1], 0.05, 30.0,
                                        physicsClientId=client)
    _, _, rgba, _, _ = p.getCameraImage(size[0], size[1], view, proj,
                                        renderer=p.ER_TINY_RENDERER, physicsClientId=client)
    return np.asarray(rgba, dtype=np.uint8).reshape(size[1], size[0], 4)[:, :, :3]


def save_frames(frames: list[np.ndarray], path: Path, max_frames: int = 90) -> Path:
    """Write ``frames`` as an animated GIF (``*.gif``) or as PNGs in a directory.

    Long trials are subsampled to ``max_frames`` evenly spaced frames; the GIF's
    frame duration keeps it playing at sim-time speed.
    """
    from PIL import Image

    duration = 1000.0 / 12.0
    if len(frames) > max_frames:
        keep = np.linspace(0, len(frames) - 1, max_frames).round().astype(int)
        duration *= (len(frames) - 1) / (max_frames - 1)
        frames = [frames[i] for i in keep]
    images = [Image.fromarray(f) for f in frames]
    if path.suffix.lower() == ".gif":
        path.parent.mkdir(parents=True, exist_ok=True)
        images[0].save(path, save_all=True, append_images=images[1:],
                       duration=int(round(duration)), loop=0)
    else:
        path.mkdir(parents=True, exist_ok=True)
        for i, im in enumerate(images):
            im.save(path / f"frame_{i:04d}.png")
    return path
