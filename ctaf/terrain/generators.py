"""Hazard mesh generators: stairs, rubble, vertical shaft, narrow passage, slope.

Every generator is deterministic in its parameters and seed and returns a
:class:`Terrain`: one triangle mesh (floor included) plus the :class:`Course` a
trial runs on it. World frame: x forward, z up, the floor top at z = 0, the
robot's nominal start at the origin (``Course.start_xyz`` is the ground point
under the start; each proxy adds its own base clearance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ctaf.terrain.course import Course

FLOOR_THICKNESS = 0.2


@dataclass(frozen=True)
class Terrain:
    """A generated hazard.

    Args:
        mesh: the whole static world as one triangle mesh.
        course: start, goal box and known geometry for a trial.
        seed: the seed the mesh was generated from.
    """

    mesh: trimesh.Trimesh
    course: Course
    seed: int

    @property
    def vertices(self) -> np.ndarray:
        return np.asarray(self.mesh.vertices, dtype=float)

    @property
    def faces(self) -> np.ndarray:
        return np.asarray(self.mesh.faces, dtype=np.int64)


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi_a - lo_a,
                                transform=trimesh.transformations.translation_matrix((lo_a + hi_a) / 2))


def _floor(x0: float, x1: float, half_w: float) -> trimesh.Trimesh:
    return _box((x0, -half_w, -FLOOR_THICKNESS), (x1, half_w, 0.0))


def _merge(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    mesh = trimesh.util.concatenate(parts)
    return trimesh.Trimesh(vertices=np.round(mesh.vertices, 6), faces=mesh.faces, process=False)


def stairs(rise_m: float = 0.15, run_m: float = 0.30, steps: int = 6, width_m: float = 1.6,
           seed: int = 0) -> Terrain:
    """A straight flight of ``steps`` steps up to a landing.

    Args:
        rise_m: height of each step.
        run_m: tread depth.
        steps: number of risers.
        width_m: stair width (the floor around it is wider).
        seed: unused (stairs are regular); kept for a uniform signature.
    """
    steps = int(steps)
    if rise_m <= 0 or run_m <= 0 or steps < 1 or width_m <= 0:
        raise ValueError("stairs: rise, run, width must be > 0 and steps >= 1")
    x0, landing, hw = 0.8, 1.6, width_m / 2
    parts = [_floor(-1.5, x0, 2.0)]
    edges, treads = [], []
    for i in range(steps):
        xa = x0 + i * run_m
        z = (i + 1) * rise_m
        parts.append(_box((xa, -hw, -FLOOR_THICKNESS), (xa + run_m, hw, z)))
        edges.append(round(xa, 6))
        treads.append(round(z, 6))
    x_land = x0 + steps * run_m
    top = steps * rise_m
    parts.append(_box((x_land, -hw, -FLOOR_THICKNESS), (x_land + landing, hw, top)))
    parts.append(_floor(x0, x_land + landing, 2.0))
    course = Course(
        hazard="stairs",
        params={"rise_m": float(rise_m), "run_m": float(run_m), "steps": float(steps),
                "width_m": float(width_m)},
        start_xyz=(0.0, 0.0, 0.0),
        goal_min=(x_land + 0.4, -hw, top - 0.1),
        goal_max=(x_land + landing, hw, top + 1.5),
        geometry={"edges_x": edges, "tread_z": treads, "top_z": top, "landing_x": x_land,
                  "width_m": float(width_m), "max_z": top, "path_m": x_land + 0.8},
        time_limit_s=6.0 + 1.2 * (x_land + 0.4),
    )
    return Terrain(_merge(parts), course, int(seed))


def _rock(rng: np.random.Generator, size: float, height: float) -> trimesh.Trimesh:
    """A convex rock: hull of jittered icosphere vertices, scaled to size x size x height."""
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    pts = sphere.vertices * rng.uniform(0.75, 1.0, size=(len(sphere.vertices), 1))
    pts = pts * np.array([size / 2, size / 2 * rng.uniform(0.7, 1.0), height / 2])
    return trimesh.convex.convex_hull(pts)


def rubble(height_m: float = 0.15, density: float = 0.3, seed: int = 0,
           size_range: tuple[float, float] = (0.15, 0.45), length_m: float = 2.0,
           width_m: float = 3.0) -> Terrain:
    """A debris field of randomly placed and rotated blocks and rocks on a floor.

    Args:
        height_m: maximum debris height above the floor.
        density: fraction of the field area covered by debris footprints.
        seed: seed of the debris layout.
        size_range: min/max footprint edge of a piece (metres).
        length_m: field length along x.
        width_m: field width along y.
    """
    if height_m <= 0 or not 0 < density <= 1 or size_range[0] <= 0 or size_range[1] < size_range[0]:
        raise ValueError("rubble: height > 0, 0 < density <= 1, valid size range required")
    rng = np.random.default_rng(int(seed))
    x0 = 0.8
    mean_area = float(np.mean(size_range)) ** 2
    count = max(1, int(round(density * length_m * width_m / mean_area)))
    parts = [_floor(-1.5, x0 + length_m + 2.5, 2.5)]
    pieces: list[list[float]] = []
    for _ in range(count):
        size = rng.uniform(*size_range)
        h = rng.uniform(0.5, 1.0) * height_m
        if rng.uniform() < 0.5:
            piece = trimesh.creation.box(extents=(size, size * rng.uniform(0.6, 1.0), h))
        else:
            piece = _rock(rng, size, h)
        yaw = rng.uniform(-np.pi, np.pi)
        tilt = rng.uniform(-0.2, 0.2, size=2)
        rot = trimesh.transformations.euler_matrix(tilt[0], tilt[1], yaw, "sxyz")
        piece.apply_transform(rot)
        zmin = piece.bounds[0, 2]
        # Sink each piece so that its top is at most its nominal height.
        sink = max(piece.bounds[1, 2] - zmin - h, 0.0)
        xy = (rng.uniform(x0 + size / 2, x0 + length_m - size / 2),
              rng.uniform(-width_m / 2 + size / 2, width_m / 2 - size / 2))
        piece.apply_translation((xy[0], xy[1], -zmin - sink - 0.02))
        parts.append(piece)
        # Known footprint: centre, circumscribed horizontal radius, top height.
        half = float(np.max(np.linalg.norm(piece.vertices[:, :2] - np.asarray(xy), axis=1)))
        pieces.append([round(float(xy[0]), 6), round(float(xy[1]), 6), round(half, 6),
                       round(float(piece.bounds[1, 2]), 6)])
    x1 = x0 + length_m
    course = Course(
        hazard="rubble",
        params={"height_m": float(height_m), "density": float(density)},
        start_xyz=(0.0, 0.0, 0.0),
        goal_min=(x1 + 0.4, -1.0, -0.1),
        goal_max=(x1 + 1.6, 1.0, 1.5 + height_m),
        geometry={"field_x": [x0, x1], "field_y": [-width_m / 2, width_m / 2],
                  "max_z": float(height_m), "count": count, "path_m": x1 + 1.0,
                  "pieces": pieces},
        time_limit_s=6.0 + 1.5 * (x1 + 0.4),
    )
    return Terrain(_merge(parts), course, int(seed))


def shaft(width_m: float = 1.0, height_m: float = 4.0, roughness_m: float = 0.02,
          seed: int = 0, room_height_m: float = 1.0) -> Terrain:
    """A vertical shaft rising from a room's ceiling to an exit ledge.

    The robot starts on the room floor under the shaft; the goal is on the ledge
    beside the shaft top. Wall roughness adds bumps protruding up to
    ``roughness_m`` from each inner wall.

    Args:
        width_m: inner width of the (square) shaft.
        height_m: shaft height above the room ceiling.
        roughness_m: maximum protrusion of wall bumps.
        seed: seed of the bump layout.
        room_height_m: height of the room the shaft opens from.
    """
    if width_m <= 0 or height_m <= 0 or roughness_m < 0:
        raise ValueError("shaft: width and height must be > 0, roughness >= 0")
    rng = np.random.default_rng(int(seed))
    hw, t, rh = width_m / 2, 0.1, room_height_m
    top = rh + height_m
    big = 2.5
    parts = [_floor(-big, big, big)]
    # Ceiling with a square hole of side width_m centred on the origin.
    parts += [_box((-big, -big, rh), (-hw, big, rh + t)), _box((hw, -big, rh), (big, big, rh + t)),
              _box((-hw, -big, rh), (hw, -hw, rh + t)), _box((-hw, hw, rh), (hw, big, rh + t))]
    # Shaft walls (square tube).
    parts += [_box((-hw - t, -hw - t, rh), (-hw, hw + t, top)),
              _box((hw, -hw - t, rh), (hw + t, hw + t, top)),
              _box((-hw, -hw - t, rh), (hw, -hw, top)),
              _box((-hw, hw, rh), (hw, hw + t, top))]
    if roughness_m > 0:
        n_bumps = int(round(4 * height_m * 3))
        for _ in range(n_bumps):
            wall = int(rng.integers(4))
            z = rng.uniform(rh + 0.1, top - 0.1)
            s = rng.uniform(-hw + 0.05, hw - 0.05) if hw > 0.05 else 0.0
            d = rng.uniform(0.3, 1.0) * roughness_m
            e = rng.uniform(0.05, 0.2)
            if wall == 0:
                lo, hi = (-hw, s - e / 2, z - e / 2), (-hw + d, s + e / 2, z + e / 2)
            elif wall == 1:
                lo, hi = (hw - d, s - e / 2, z - e / 2), (hw, s + e / 2, z + e / 2)
            elif wall == 2:
                lo, hi = (s - e / 2, -hw, z - e / 2), (s + e / 2, -hw + d, z + e / 2)
            else:
                lo, hi = (s - e / 2, hw - d, z - e / 2), (s + e / 2, hw, z + e / 2)
            parts.append(_box(lo, hi))
    ledge_x0 = hw + t
    parts.append(_box((ledge_x0, -1.0, top - 0.1), (ledge_x0 + 1.4, 1.0, top)))
    course = Course(
        hazard="shaft",
        params={"width_m": float(width_m), "height_m": float(height_m),
                "roughness_m": float(roughness_m)},
        start_xyz=(0.0, 0.0, 0.0),
        goal_min=(ledge_x0 + 0.3, -0.8, top),
        goal_max=(ledge_x0 + 1.4, 0.8, top + 1.5),
        geometry={"center_xy": [0.0, 0.0], "width_m": float(width_m), "bottom_z": rh,
                  "top_z": top, "ledge_x": ledge_x0, "max_z": top,
                  "path_m": top + 1.5 + ledge_x0},
        time_limit_s=8.0 + height_m / 1.0,
    )
    return Terrain(_merge(parts), course, int(seed))


def passage(width_m: float = 1.0, height_m: float = 1.2, length_m: float = 1.5,
            seed: int = 0) -> Terrain:
    """A rectangular tunnel of ``width_m`` x ``height_m`` through a thick wall.

    Args:
        width_m: free width of the passage.
        height_m: free height of the passage.
        length_m: passage length along x.
        seed: unused (the passage is regular); kept for a uniform signature.
    """
    if width_m <= 0 or height_m <= 0 or length_m <= 0:
        raise ValueError("passage: width, height and length must be > 0")
    x0, x1, hw, big = 0.8, 0.8 + length_m, width_m / 2, 2.5
    wall_top = height_m + 0.6
    parts = [_floor(-1.5, x1 + 2.5, big),
             _box((x0, -big, -FLOOR_THICKNESS), (x1, -hw, wall_top)),
             _box((x0, hw, -FLOOR_THICKNESS), (x1, big, wall_top)),
             _box((x0, -hw, height_m), (x1, hw, wall_top))]
    course = Course(
        hazard="passage",
        params={"width_m": float(width_m), "height_m": float(height_m)},
        start_xyz=(0.0, 0.0, 0.0),
        goal_min=(x1 + 0.4, -1.0, -0.1),
        goal_max=(x1 + 1.6, 1.0, height_m),
        geometry={"span_x": [x0, x1], "width_m": float(width_m), "height_m": float(height_m),
                  "max_z": 0.0, "ceiling_z": float(height_m), "path_m": x1 + 1.0},
        time_limit_s=6.0 + 1.2 * (x1 + 0.4),
    )
    return Terrain(_merge(parts), course, int(seed))


def slope(angle_deg: float = 15.0, length_m: float = 2.0, width_m: float = 1.6,
          seed: int = 0) -> Terrain:
    """A straight ramp of ``angle_deg`` and ``length_m`` (along the surface) up to a landing.

    Args:
        angle_deg: inclination of the ramp (0 < angle < 60 degrees).
        length_m: ramp length along its surface.
        width_m: ramp width (the floor around it is wider).
        seed: unused (the ramp is regular); kept for a uniform signature.
    """
    if not 0 < angle_deg < 60 or length_m <= 0 or width_m <= 0:
        raise ValueError("slope: need 0 < angle_deg < 60 and length, width > 0")
    theta = np.radians(angle_deg)
    x0, hw, landing = 0.8, width_m / 2, 1.6
    x1, top = x0 + length_m * np.cos(theta), length_m * np.sin(theta)
    wedge = np.array([[x, y, z] for y in (-hw, hw)
                      for x, z in ((x0, -FLOOR_THICKNESS), (x1, -FLOOR_THICKNESS), (x1, top),
                                   (x0, 0.0))])
    parts = [_floor(-1.5, x1 + landing, 2.0), trimesh.convex.convex_hull(wedge),
             _box((x1, -hw, -FLOOR_THICKNESS), (x1 + landing, hw, top))]
    course = Course(
        hazard="slope",
        params={"angle_deg": float(angle_deg), "length_m": float(length_m),
                "width_m": float(width_m)},
        start_xyz=(0.0, 0.0, 0.0),
        goal_min=(x1 + 0.4, -hw, top - 0.1),
        goal_max=(x1 + landing, hw, top + 1.5),
        geometry={"ramp_x": [x0, float(x1)], "top_z": float(top), "width_m": float(width_m),
                  "max_z": float(top), "path_m": x0 + length_m + 0.8},
        time_limit_s=6.0 + 1.2 * (x0 + length_m + 0.4),
    )
    return Terrain(_merge(parts), course, int(seed))


def flat(seed: int = 0) -> Terrain:
    """Plain floor, for baselines and benchmarks."""
    course = Course(hazard="flat", params={}, start_xyz=(0.0, 0.0, 0.0),
                    goal_min=(3.5, -1.0, -0.1), goal_max=(5.0, 1.0, 1.5),
                    geometry={"max_z": 0.0, "path_m": 4.25}, time_limit_s=10.0)
    return Terrain(_merge([_floor(-1.5, 6.0, 2.5)]), course, int(seed))


GENERATORS = {"stairs": stairs, "rubble": rubble, "shaft": shaft, "passage": passage,
              "slope": slope, "flat": flat}


def generate(hazard: str, params: dict[str, float], seed: int = 0) -> Terrain:
    """Build the terrain of ``hazard`` with ``params`` and ``seed``."""
    if hazard not in GENERATORS:
        raise ValueError(f"unknown hazard {hazard!r}; expected one of {sorted(GENERATORS)}")
    kwargs = dict(params)
    if hazard == "stairs" and "steps" in kwargs:
        kwargs["steps"] = int(kwargs["steps"])
    return GENERATORS[hazard](**kwargs, seed=int(seed))
