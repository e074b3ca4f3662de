"""Synthetic SubT-like courses: ``ctaf scenario generate`` (docs/scenario-format.md).

A course is a tree of tunnels grown on a square grid from the base (with a few
loops added), each passage carrying a hazard drawn with the requested shares.
Stairs, shafts and slopes change the height; parameter ranges stay inside what
the calibration (:mod:`ctaf.terrain.levels`) and the prior table cover. Every draw
comes from one Generator seeded through ``numpy.random.SeedSequence``, so a seed
gives the same file byte for byte.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ctaf.capability.model import HAZARD_TYPES
from ctaf.errors import InputError
from ctaf.seeding import root_sequence
from ctaf.world.team import parse_team

FORMAT = "ctaf-scenario/1"
DEFAULT_TEAM = "legged:1,wheeled:1"
MAX_SECTORS = 5000
GENERATED_HAZARDS = tuple(t for t in HAZARD_TYPES if t != "none")

GRID_M = 15.0                 # grid pitch: neighbouring sectors ~10-20 m apart
JITTER_M = 2.5                # each sector is moved up to this much in x and y
MAX_TREE_DEGREE = 3           # passages per sector while growing the tree
MAX_DEGREE = 4                # ... after the loops
CONTINUE_P = 0.75             # grow from the newest sector (else branch elsewhere)
STRAIGHT_P = 0.6              # keep the heading when growing on
LOOPS_PER_SECTOR = 0.1        # loop passages tried per sector
FLAT_DZ_M = 0.01              # a flat loop joins sectors at the same height

# Hazard parameter ranges: (low, high) drawn uniformly; ints for stair steps.
PARAMETER_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "stairs": {"rise_m": (0.10, 0.20), "run_m": (0.30, 0.30), "steps": (6, 16)},
    "rubble": {"height_m": (0.05, 0.30), "density": (0.2, 0.5)},
    "shaft": {"width_m": (0.30, 1.50), "height_m": (4.0, 12.0)},
    "passage": {"width_m": (0.40, 1.20), "height_m": (1.0, 2.0)},
    "slope": {"angle_deg": (5.0, 30.0)},
}

MISSION_BASE_S = 3600.0       # time limit up to BASE_SECTORS sectors ...
BASE_SECTORS = 50             # ... then scaled in proportion to the sector count
COMMS_RANGE_FACTOR = 3.0      # radio range = this times the mean passage length


def time_limit_s(sectors: int) -> float:
    """The mission time limit of a generated course: 3600 s x max(1, sectors / 50)."""
    return MISSION_BASE_S * max(1.0, sectors / BASE_SECTORS)


def parse_hazard_shares(text: str, flag: str = "--hazards") -> dict[str, float]:
    """Parse ``stairs:0.1,rubble:0.1`` (or ``none``) into ``{type: share}``, checked."""
    text = (text or "").strip()
    if text.lower() == "none":
        return {}
    if not text:
        raise InputError("argument", flag, "empty list (write 'none' for plain passages)")
    shares: dict[str, float] = {}
    for raw in text.split(","):
        item = raw.strip()
        htype, sep, value = item.partition(":")
        htype = htype.strip().lower()
        if not sep:
            raise InputError("argument", flag, f"{item!r} is not TYPE:SHARE")
        if htype in shares:
            raise InputError("argument", flag, f"{htype!r} given twice")
        try:
            shares[htype] = float(value)
        except ValueError:
            raise InputError("argument", flag, f"share {value.strip()!r} of {htype!r} "
                             "is not a number") from None
    check_hazard_shares(shares, flag)
    return shares


def check_hazard_shares(hazards: dict[str, float], flag: str = "--hazards") -> None:
    """Raise InputError unless types are known, shares in [0, 1] and their sum <= 1."""
    for htype, share in hazards.items():
        if htype not in GENERATED_HAZARDS:
            raise InputError("argument", flag, f"unknown hazard {htype!r} "
                             f"(choose from {','.join(GENERATED_HAZARDS)})")
        if isinstance(share, bool) or not isinstance(share, (int, float)) \
                or not 0.0 <= share <= 1.0:
            raise InputError("argument", flag, f"share of {htype!r} must be within [0, 1], "
                             f"got {share!r}")
    total = sum(hazards.values())
    if total > 1.0 + 1e-9:
        raise InputError("argument", flag, f"shares sum to {total:g} > 1")


def check_output(path: str | Path, flag: str = "-o") -> Path:
    """Raise InputError unless a file can be written at ``path`` (its folder exists)."""
    out = Path(path)
    folder = out.parent
    if out.is_dir():
        raise InputError("argument", flag, f"{out} is a folder, not a file")
    if not folder.is_dir():
        raise InputError("argument", flag, f"folder {folder} does not exist")
    if not os.access(folder, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise InputError("argument", flag, f"cannot write to {out}")
    return out


def _check_int(value, flag: str, lo: int, hi: int | None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError("argument", flag, f"must be an integer, got {value!r}")
    if not lo <= value <= (hi if hi is not None else value):
        bound = f"within [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise InputError("argument", flag, f"must be {bound}, got {value}")
    return int(value)


def _uniform(rng: np.random.Generator, lo: float, hi: float, digits: int = 3) -> float:
    return round(float(rng.uniform(lo, hi)), digits)


def _draw_parameters(htype: str, rng: np.random.Generator) -> dict[str, float | int]:
    """Hazard parameters drawn from :data:`PARAMETER_RANGES`."""
    params: dict[str, float | int] = {}
    for key, (lo, hi) in PARAMETER_RANGES[htype].items():
        if key == "steps":
            params[key] = int(rng.integers(int(lo), int(hi) + 1))
        elif lo == hi:
            params[key] = float(lo)
        else:
            params[key] = _uniform(rng, lo, hi, 1 if key == "angle_deg" else 3)
    return params


def _climb(htype: str, params: dict, horizontal_m: float) -> float:
    """Height change across a passage with this hazard (0 for flat ones)."""
    if htype == "stairs":
        return params["rise_m"] * params["steps"]
    if htype == "shaft":
        return params["height_m"]
    if htype == "slope":
        return horizontal_m * math.tan(math.radians(params["angle_deg"]))
    return 0.0


def _fit_to_climb(htype: str, params: dict, dz: float, horizontal_m: float) -> dict | None:
    """``params`` adjusted so the hazard climbs ``dz`` (a loop passage), or None."""
    if htype == "stairs":
        lo, hi = PARAMETER_RANGES["stairs"]["rise_m"]
        smin, smax = PARAMETER_RANGES["stairs"]["steps"]
        steps = int(min(smax, max(smin, round(dz / ((lo + hi) / 2)))))
        rise = round(dz / steps, 3)
        return {**params, "rise_m": rise, "steps": steps} if lo <= rise <= hi else None
    if htype == "shaft":
        lo, hi = PARAMETER_RANGES["shaft"]["height_m"]
        return {**params, "height_m": round(dz, 3)} if lo <= dz <= hi else None
    if htype == "slope":
        lo, hi = PARAMETER_RANGES["slope"]["angle_deg"]
        angle = round(math.degrees(math.atan2(dz, horizontal_m)), 1)
        return {**params, "angle_deg": angle} if lo <= angle <= hi else None
    return params if dz <= FLAT_DZ_M else None


class _Course:
    """The growing course: grid cells, positions, passages."""

    DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))

    def __init__(self, rng: np.random.Generator, types: list[str], probs: np.ndarray):
        self.rng, self.types, self.probs = rng, types, probs
        self.cells: dict[tuple[int, int], int] = {(0, 0): 0}
        self.cell: list[tuple[int, int]] = [(0, 0)]
        self.heading: list[tuple[int, int]] = [(1, 0)]
        self.pos: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
        self.degree: list[int] = [0]
        self.edges: dict[tuple[int, int], tuple[str, dict]] = {}

    def draw_hazard(self) -> tuple[str, dict]:
        htype = self.types[int(self.rng.choice(len(self.types), p=self.probs))]
        return htype, ({} if htype == "none" else _draw_parameters(htype, self.rng))

    def free_dirs(self, node: int) -> list[tuple[int, int]]:
        i, j = self.cell[node]
        return [d for d in self.DIRS
                if i + d[0] >= 1 and (i + d[0], j + d[1]) not in self.cells]

    def can_grow(self, node: int) -> bool:
        return node != 0 and self.degree[node] < MAX_TREE_DEGREE and bool(self.free_dirs(node))

    def add(self, parent: int, direction: tuple[int, int], plain: bool = False) -> int:
        """A new sector one cell from ``parent``, joined by a passage with a drawn hazard."""
        i, j = self.cell[parent]
        cell = (i + direction[0], j + direction[1])
        x = round(cell[0] * GRID_M + float(self.rng.uniform(-JITTER_M, JITTER_M)), 2)
        y = round(cell[1] * GRID_M + float(self.rng.uniform(-JITTER_M, JITTER_M)), 2)
        px, py, pz = self.pos[parent]
        htype, params = ("none", {}) if plain else self.draw_hazard()
        climb = _climb(htype, params, math.hypot(x - px, y - py))
        sign = 1.0 if self.rng.random() < 0.5 else -1.0
        node = len(self.cell)
        self.cells[cell] = node
        self.cell.append(cell)
        self.heading.append(direction)
        self.pos.append((x, y, round(pz + sign * climb, 2)))
        self.degree.append(0)
        self.join(parent, node, htype, params)
        return node

    def join(self, a: int, b: int, htype: str, params: dict) -> None:
        self.edges[(min(a, b), max(a, b))] = (htype, params)
        self.degree[a] += 1
        self.degree[b] += 1

    def grow(self, sectors: int) -> None:
        """Grow the tree: on from the newest sector mostly, else from a random one."""
        tip = self.add(0, (1, 0), plain=True)  # the base's one passage, at the west end
        open_nodes = [tip]
        while len(self.cell) < sectors:
            if self.rng.random() < CONTINUE_P and self.can_grow(tip):
                parent = tip
            else:
                while True:  # lazy removal: a sector that cannot grow never can again
                    k = int(self.rng.integers(len(open_nodes)))
                    parent = open_nodes[k]
                    if self.can_grow(parent):
                        break
                    open_nodes[k] = open_nodes[-1]
                    open_nodes.pop()
            free = self.free_dirs(parent)
            heading = self.heading[parent]
            if heading in free and self.rng.random() < STRAIGHT_P:
                direction = heading
            else:
                direction = free[int(self.rng.integers(len(free)))]
            tip = self.add(parent, direction)
            open_nodes.append(tip)

    def add_loops(self, tries: int) -> None:
        """Join grid neighbours not yet joined, when one fits the hazard drawn for the loop."""
        pairs = []
        for (i, j), a in self.cells.items():
            for di, dj in ((1, 0), (0, 1)):
                b = self.cells.get((i + di, j + dj))
                if b is not None and 0 not in (a, b) and (min(a, b), max(a, b)) not in self.edges:
                    pairs.append((min(a, b), max(a, b)))
        pairs.sort()
        pairs = [pairs[k] for k in self.rng.permutation(len(pairs))]
        cursor = {t: 0 for t in self.types}
        for _ in range(tries):
            htype, params = self.draw_hazard()
            while cursor[htype] < len(pairs):
                a, b = pairs[cursor[htype]]
                cursor[htype] += 1
                if (a, b) in self.edges or max(self.degree[a], self.degree[b]) >= MAX_DEGREE:
                    continue
                (xa, ya, za), (xb, yb, zb) = self.pos[a], self.pos[b]
                fitted = _fit_to_climb(htype, params, abs(za - zb), math.hypot(xa - xb, ya - yb))
                if fitted is not None:
                    self.join(a, b, htype, fitted)
                    break


def generate_scenario(sectors: int, hazards: dict[str, float], artifacts: int, seed: int,
                      team: str | None = None, name: str | None = None) -> dict:
    """A synthetic course as scenario TOML data (``ctaf-scenario/1``).

    Args:
        sectors: number of sectors, 2..5000; ``s000`` (zero-padded) is the base.
        hazards: ``{type: share}``: each passage independently gets that hazard
            with that probability (plain otherwise; the base's entrance is always
            plain); shares in [0, 1], sum <= 1.
        artifacts: artifacts, one each in that many distinct non-base sectors.
        seed: root seed (>= 0); the same arguments give the same data.
        team: ``--team`` spec (default ``legged:1,wheeled:1``).
        name: scenario name (default ``generated-N-sSEED``).

    Raises:
        InputError: naming the CLI flag of a bad argument.
    """
    sectors = _check_int(sectors, "--sectors", 2, MAX_SECTORS)
    artifacts = _check_int(artifacts, "--artifacts", 0, sectors - 1)
    seed = _check_int(seed, "--seed", 0, None)
    if not isinstance(hazards, dict):
        raise InputError("argument", "--hazards", "must map hazard types to shares")
    check_hazard_shares(hazards)
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise InputError("argument", "--name", "must be a non-empty string")
    robots = parse_team(team if team is not None else DEFAULT_TEAM, "--team")

    types = [t for t in GENERATED_HAZARDS if hazards.get(t, 0.0) > 0.0]
    probs = [float(hazards[t]) for t in types]
    types.append("none")
    probs.append(max(0.0, 1.0 - sum(probs)))
    probs_arr = np.array(probs) / sum(probs)

    rng = np.random.default_rng(root_sequence(seed))
    course = _Course(rng, types, probs_arr)
    course.grow(sectors)
    course.add_loops(int(LOOPS_PER_SECTOR * sectors))
    with_artifact = set((1 + rng.choice(sectors - 1, size=artifacts, replace=False)).tolist())

    width = max(3, len(str(sectors - 1)))
    ids = [f"s{k:0{width}d}" for k in range(sectors)]
    sector_tables = [{"id": ids[k], "position_m": list(course.pos[k]), "terrain": "tunnel",
                      "artifacts": int(k in with_artifact)} for k in range(sectors)]
    passage_tables = []
    lengths = []
    for (a, b), (htype, params) in sorted(course.edges.items()):
        length = round(max(1.0, math.dist(course.pos[a], course.pos[b])), 2)
        lengths.append(length)
        table: dict = {"between": [ids[a], ids[b]], "length_m": length}
        if htype != "none":
            table["hazard"] = {"type": htype, **params}
        passage_tables.append(table)

    shares = ",".join(f"{t}:{hazards[t]:g}" for t in GENERATED_HAZARDS if t in hazards) or "none"
    return {
        "format": FORMAT,
        "name": name if name is not None else f"generated-{sectors}-s{seed}",
        "description": (f"Generated course (ctaf scenario generate): {sectors} sectors, "
                        f"hazards {shares}, {artifacts} artifacts, seed {seed}"),
        "mission": {"time_limit_s": time_limit_s(sectors), "planning_horizon": 5,
                    "search_time_s": 120.0, "stay_time_s": 30.0},
        "base": {"sector": ids[0], "position_m": list(course.pos[0])},
        "comms": {"model": "geometric",
                  "range_m": round(COMMS_RANGE_FACTOR * float(np.mean(lengths)), 1),
                  "line_of_sight": False},
        "supervisor": {"capacity": 1, "command_time_s": 60.0},
        "detection": {"pass_probability": 0.3, "search_probability": 0.9},
        "sectors": sector_tables,
        "passages": passage_tables,
        "robots": robots,
    }


def hazard_counts(data: dict) -> dict[str, int]:
    """Passages per hazard type (plain ones as ``none``) in scenario ``data``."""
    counts: dict[str, int] = {}
    for p in data["passages"]:
        htype = p.get("hazard", {}).get("type", "none")
        counts[htype] = counts.get(htype, 0) + 1
    return dict(sorted(counts.items()))
