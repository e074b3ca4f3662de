"""Import DARPA SubT Virtual Testbed worlds (``.dot`` tile graph + ``.sdf``) as scenarios.

The rules (which tile becomes which sector, where hazards go, how artifacts are
assigned, what happens to mesh-based worlds) are documented in docs/subt-import.md;
the constants below carry the numbers quoted there.
"""

from __future__ import annotations

import csv
import math
import re
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import networkx as nx
import numpy as np
import tomli_w

from ctaf.errors import InputError
from ctaf.validation import check_regular, read_bytes, read_text
from ctaf.world.team import parse_team

FORMAT = "ctaf-scenario/1"
DEFAULT_TEAM = "legged:4,wheeled:2,flying:1"
BASE_ID = "base"

# Mission defaults for imported worlds (a SubT run lasted 60 minutes; the teams' autonomy
# brought robots back to report before the end: homing, docs/scenario-format.md).
MISSION_DEFAULTS = {"time_limit_s": 3600.0, "planning_horizon": 5, "search_time_s": 60.0,
                    "stay_time_s": 30.0, "homing_margin": 1.5}
DETECTION_DEFAULTS = {"pass_probability": 0.3, "search_probability": 0.9}
# osrf/subt visibility_range model (../shared/FACTS.md).
COMMS_DEFAULTS = {"model": "subt", "tx_power_dbm": 20.0, "noise_floor_dbm": -90.0,
                  "max_range_m": 500.0, "max_visibility_cost": 10.0, "hop_bonus_m": 2.0,
                  "scale": 0.55}

ARTIFACT_TYPES = ("backpack", "rescue_randy", "phone", "extinguisher", "drill", "vent", "gas",
                  "helmet", "rope", "cube", "electrical_box", "radio", "toolbox", "valve")
_ARTIFACT_NAME = re.compile(r"^(%s)_?\d+[a-z]?$" % "|".join(ARTIFACT_TYPES))

# Rubble models: (uri/name keyword, height_m, density). First match wins.
RUBBLE_MODELS = (("large rock fall", 0.5, 0.5), ("medium rock fall", 0.3, 0.35),
                 ("wall debris", 0.8, 0.8), ("rock fall", 0.3, 0.35),
                 ("dynamic_rocks", 0.3, 0.35), ("debris", 0.5, 0.5), ("rubble", 0.3, 0.4))

CLIMB_THRESHOLD_M = 1.0        # a connection this much above the tile's lowest one is "up"
STAIR_RISE_M = 0.18            # nominal rise used to count steps
STAIR_RUN_M = 0.28
SHAFT_WIDTH_M = {"cave": 1.5, "tunnel": 1.2, "urban": 1.2}
CONSTRAINED = {"short": (1.0, 1.2), "tall": (1.0, 2.5)}   # (width_m, height_m)
NOMINAL_CLIMB_M = {"stairs": 4.0, "shaft": 10.0}           # tiles without geometry
NOMINAL_SLOPE_DEG = 15.0
HAZARD_PRIORITY = ("shaft", "stairs", "passage", "rubble", "slope")  # most severe first
LAYOUT_EDGE_M = 30.0           # edge length of the derived layout
MATCH_TOLERANCE_M = 3.0        # two connection points this close are the same joint
COLOCATED_M = 0.5              # sector centres this close come from one mesh origin
REAL_ASSIGN_M = 30.0           # artifact farther than this from real tiles -> rank rule

TERRAINS = ("tunnel", "urban", "cave")
# Name keywords for terrain, checked in order (mesh families included).
TERRAIN_KEYWORDS = (("cave", "cave"), ("jenolan", "cave"), ("frankencave", "cave"),
                    ("urban", "urban"), ("satsop", "urban"), ("tunnel", "tunnel"),
                    ("niosh", "tunnel"), ("edgar", "tunnel"), ("stix", "tunnel"),
                    ("megacavern", "tunnel"), ("mine", "tunnel"))


@dataclass
class TileType:
    """One row of tile_types.csv."""

    name: str
    connection: str
    circuit: str
    points: list[tuple[float, float, float]]


@dataclass
class _Vertex:
    vid: int
    label_id: str
    tile: str          # tile type as written in the label
    model: str         # SDF model name
    line: int
    sector: str = ""
    tile_type: TileType | None = None
    pose: tuple[float, ...] | None = None
    centre: np.ndarray | None = None
    points: np.ndarray | None = None      # world-frame connection points (k, 3)
    origin: np.ndarray | None = None
    real: bool = False                    # position from the .sdf (not derived)
    terrain: str = ""
    kind: str = "none"                    # hazard kind from the tile type
    extent: list[list[float]] | None = None


@dataclass
class _Include:
    name: str
    uri: str
    pose: tuple[float, ...]


@dataclass
class _World:
    vertices: dict[int, _Vertex] = field(default_factory=dict)
    edges: list[tuple[int, int, float]] = field(default_factory=list)


def normalize_tile_name(name: str) -> str:
    """Lower-case, ``_`` to space, collapse whitespace: ``tunnel_tile_5`` -> ``tunnel tile 5``."""
    return " ".join(name.replace("_", " ").lower().split())


# --------------------------------------------------------------------------- parsing

def load_tile_types(path: str | Path) -> dict[str, TileType]:
    """Read tile_types.csv into a map from normalized tile name to :class:`TileType`."""
    path = Path(path)
    text = read_text(path)
    reader = csv.DictReader(text.splitlines())
    needed = ("tile_type", "connection_type", "circuit_type", "connection_points_local_xyz_m")
    missing = [c for c in needed if c not in (reader.fieldnames or [])]
    if missing:
        raise InputError(str(path), "header", f"missing column(s) {', '.join(missing)}")
    types: dict[str, TileType] = {}
    for lineno, row in enumerate(reader, start=2):
        name = (row["tile_type"] or "").strip()
        if not name:
            raise InputError(str(path), f"line {lineno}.tile_type", "empty tile name")
        points = []
        for chunk in (row["connection_points_local_xyz_m"] or "").split(";"):
            if not chunk.strip():
                continue
            try:
                xyz = tuple(float(v) for v in chunk.split())
            except ValueError:
                xyz = ()
            if len(xyz) != 3:
                raise InputError(str(path), f"line {lineno}.connection_points_local_xyz_m",
                                 f"{chunk.strip()!r} is not 'x y z'")
            points.append(xyz)
        types[normalize_tile_name(name)] = TileType(
            name, (row["connection_type"] or "").strip().upper(),
            (row["circuit_type"] or "").strip().upper(), points)
    return types


_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_VERTEX = re.compile(r"^(\d+)\s*\[(.*)\]\s*;?$")
_EDGE = re.compile(r"^(\d+)\s*(--|->)\s*(\d+)\s*(?:\[(.*)\])?\s*;?$")
_LABEL = re.compile(r'(?:^|[\s,;])label\s*=\s*(?:"([^"]*)"|([^\s,;\]]+))')


def _label(attrs: str | None) -> str | None:
    """The ``label`` attribute of a dot attribute list, or None."""
    m = _LABEL.search(attrs or "")
    return None if m is None else (m.group(1) if m.group(1) is not None else m.group(2))


def parse_dot(path: str | Path, warnings: list[str]) -> _World:
    """Parse a dot_generator visibility graph (vertices with labels, ``--`` edges)."""
    path = Path(path)
    src = str(path)
    text = read_text(path)
    # Blank out comments but keep newlines so line numbers stay right.
    text = _COMMENT.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    world = _World()
    raw_edges: list[tuple[int, int, float, int]] = []
    opened = closed = False
    no_label = directed = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("//", 1)[0].strip()
        if not line or line.startswith("#"):
            continue
        if not opened:
            if re.match(r"^(strict\s+)?(di)?graph\b[^{]*\{$", line):
                opened = True
                continue
            raise InputError(src, f"line {lineno}", f"expected 'graph {{', got {line[:40]!r}")
        if line == "}":
            closed = True
            continue
        if closed:
            raise InputError(src, f"line {lineno}", "text after the closing '}'")
        m = _VERTEX.match(line)
        if m:
            vid = int(m.group(1))
            label = _label(m.group(2))
            if label is None:
                raise InputError(src, f"line {lineno}.label", "vertex without a label")
            parts = label.split("::")
            if len(parts) != 3 or not all(p.strip() for p in parts):
                raise InputError(src, f"line {lineno}.label",
                                 f"{label!r} is not ID::TILE_TYPE::MODEL_NAME")
            if vid in world.vertices:
                raise InputError(src, f"line {lineno}", f"vertex {vid} declared twice")
            world.vertices[vid] = _Vertex(vid, parts[0].strip(), parts[1].strip(),
                                          parts[2].strip(), lineno)
            continue
        m = _EDGE.match(line)
        if m:
            a, b = int(m.group(1)), int(m.group(3))
            directed += m.group(2) == "->"
            label = _label(m.group(4))
            if label is None:
                cost = 1.0
                no_label += 1
            else:
                try:
                    cost = float(label.strip())
                except ValueError:
                    raise InputError(src, f"line {lineno}.label",
                                     f"edge cost {label!r} is not a number") from None
                if not math.isfinite(cost) or cost < 0:
                    raise InputError(src, f"line {lineno}.label",
                                     f"edge cost {label!r} must be >= 0")
            raw_edges.append((a, b, cost, lineno))
            continue
        raise InputError(src, f"line {lineno}", f"unrecognised statement {line[:60]!r}")
    if not opened:
        raise InputError(src, "graph", "no 'graph {' block")
    if not closed:
        raise InputError(src, "graph", "missing closing '}'")
    if len(world.vertices) < 2:
        raise InputError(src, "graph", f"need at least 2 labelled vertices, "
                         f"found {len(world.vertices)}")
    if no_label:
        warnings.append(f"{src}: {no_label} edge(s) without a cost label; cost 1 assumed")
    if directed:
        warnings.append(f"{src}: {directed} directed edge(s) ('->') read as undirected")
    seen: set[tuple[int, int]] = set()
    loops = dups = 0
    for a, b, cost, lineno in raw_edges:
        for v in (a, b):
            if v not in world.vertices:
                raise InputError(src, f"line {lineno}", f"edge endpoint {v} has no vertex label")
        if a == b:
            loops += 1
            continue
        key = (min(a, b), max(a, b))
        if key in seen:
            dups += 1
            continue
        seen.add(key)
        world.edges.append((a, b, cost))
    if loops:
        warnings.append(f"{src}: {loops} self-loop edge(s) ignored")
    if dups:
        warnings.append(f"{src}: {dups} duplicate edge(s) ignored (first cost kept)")
    mismatched = [v for v in world.vertices.values() if v.label_id != str(v.vid)]
    if mismatched:
        warnings.append(f"{src}: {len(mismatched)} label(s) whose first field differs from "
                        f"the vertex id (e.g. vertex {mismatched[0].vid} labelled "
                        f"{mismatched[0].label_id!r}); the vertex id is used")
    return world


def _floats(text: str | None, src: str, field_name: str,
            warnings: list[str] | None = None) -> tuple[float, ...]:
    """Parse a pose: 3 or 6 leading numbers; trailing non-pose tokens are warned about."""
    tokens = (text or "").split()
    values: list[float] = []
    for tok in tokens[:6]:
        try:
            values.append(float(tok))
        except ValueError:
            break
    if len(values) < 3 or not all(math.isfinite(v) for v in values):
        raise InputError(src, field_name,
                         f"{(text or '').strip()[:60]!r} is not 'x y z [roll pitch yaw]'")
    if len(values) != 6 and len(tokens) > len(values) or len(tokens) > 6:
        if warnings is not None:
            warnings.append(f"{src}: {field_name}: {(text or '').strip()[:60]!r}: only the "
                            f"first {len(values)} numbers are used")
    return tuple(values) + (0.0,) * (6 - len(values))


_XML_COMMENT = re.compile(r"<!--(.*?)-->", re.DOTALL)


def _drop_comments(text: str) -> tuple[str, int]:
    """Blank out XML comments as Gazebo's parser reads them; count those holding '--'.

    A comment runs from ``<!--`` to the first ``-->`` (a ``--`` inside is allowed, as
    TinyXML2 allows it). Newlines are kept, so error lines stay those of the file.
    An unclosed comment is left for the XML parser to refuse.
    """
    loose = 0

    def blank(match: re.Match) -> str:
        nonlocal loose
        loose += "--" in match.group(1) or match.group(1).endswith("-")
        return "\n" * match.group(0).count("\n")

    return _XML_COMMENT.sub(blank, text), loose


def parse_sdf(path: str | Path, warnings: list[str] | None = None) -> list[_Include]:
    """All ``<include>`` elements of an SDF world (comments are skipped), with poses."""
    path = Path(path)
    src = str(path)
    try:
        raw = read_bytes(path)
    except OSError as exc:
        raise InputError(src, "file", f"cannot read ({exc})") from None
    if b"\x00" in raw:
        raise InputError(src, "file", "is binary (it holds NUL bytes), not an SDF world")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(src, "file", f"is not UTF-8 text ({exc.reason} at byte "
                                      f"{exc.start})") from None
    text, loose = _drop_comments(text)
    if loose and warnings is not None:
        warnings.append(f"{src}: {loose} comment(s) hold '--', which strict XML forbids; "
                        "read as Gazebo does (a comment ends at the first '-->')")
    try:
        root = ET.fromstring(text.encode("utf-8"))
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else "?"
        raise InputError(src, f"line {line}", f"not valid XML ({exc})") from None
    includes = []
    for i, inc in enumerate(root.iter("include")):
        name = (inc.findtext("name") or "").strip()
        uri = " ".join((inc.findtext("uri") or "").split())
        if not name:
            name = uri.rsplit("/", 1)[-1]
        pose = _floats(inc.findtext("pose") or "0 0 0", src, f"include {name or i}.pose",
                      warnings)
        includes.append(_Include(name, uri, pose))
    return includes


# --------------------------------------------------------------------------- geometry

def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _place(v: _Vertex, pose: tuple[float, ...]) -> None:
    """Set centre, world connection points and extent of a tile from its pose."""
    origin = np.array(pose[:3], dtype=float)
    v.pose, v.origin, v.real = pose, origin, True
    local = v.tile_type.points if v.tile_type else []
    if local:
        pts = origin + np.array(local, dtype=float) @ _rotation(*pose[3:6]).T
        v.points = pts
        v.centre = pts.mean(axis=0) if len(pts) >= 2 else (pts[0] + origin) / 2.0
        allp = np.vstack([pts, v.centre])
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        v.extent = [_vec(lo - np.array([3.0, 3.0, 0.5])), _vec(hi + np.array([3.0, 3.0, 3.0]))]
    else:
        v.points = None
        v.centre = origin.copy()


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def _tile_distance(p: np.ndarray, v: _Vertex) -> float:
    """Distance from ``p`` to the tile's skeleton (segments centre -> connection points)."""
    if v.points is None or not v.real:
        return float(np.linalg.norm(p - v.centre))
    return min(_segment_distance(p, v.centre, q) for q in v.points)


def _joint(va: _Vertex, vb: _Vertex) -> tuple[int | None, int | None, float]:
    """Indices of the closest pair of connection points of two tiles and their distance."""
    if va.points is None or vb.points is None or not (va.real and vb.real):
        return None, None, math.inf
    d = np.linalg.norm(va.points[:, None, :] - vb.points[None, :, :], axis=2)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return int(i), int(j), float(d[i, j])


def _derive_layout(graph: nx.Graph, fixed: dict[int, np.ndarray], base: int) -> dict:
    """Deterministic force-directed positions for the vertices not in ``fixed``.

    Free vertices start one edge length from their BFS parent (golden-angle
    directions), then a Fruchterman-Reingold relaxation in x/y moves only them;
    z is the mean of the placed neighbours. When only the base is anchored, the
    layout is scaled about the base so the median edge is :data:`LAYOUT_EDGE_M`.
    """
    pos = {v: p.copy() for v, p in fixed.items()}
    if base not in pos:
        pos[base] = np.zeros(3)
    order = [base] + [v for v in nx.bfs_tree(graph, base) if v != base] if base in graph else []
    order += sorted(v for v in graph if v not in set(order))
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for k, v in enumerate(order):
        if v in pos:
            continue
        placed = [pos[u] for u in sorted(graph.neighbors(v)) if u in pos]
        anchor = np.mean(placed, axis=0) if placed else pos[base]
        ang = golden * (k + 1)
        pos[v] = anchor + LAYOUT_EDGE_M * np.array([math.cos(ang), math.sin(ang), 0.0])
    free = [v for v in order if v not in fixed]
    if not free:
        return pos
    nodes = list(order)
    index = {v: i for i, v in enumerate(nodes)}
    xy = np.array([pos[v][:2] for v in nodes], dtype=float)
    movable = np.zeros(len(nodes), dtype=bool)
    movable[[index[v] for v in free]] = True
    adj = np.zeros((len(nodes), len(nodes)))
    for a, b in graph.edges():
        adj[index[a], index[b]] = adj[index[b], index[a]] = 1.0
    k = LAYOUT_EDGE_M
    temp = k
    iterations = 200
    for _ in range(iterations):
        delta = xy[:, None, :] - xy[None, :, :]
        dist = np.maximum(np.linalg.norm(delta, axis=2), 0.01)
        force = (k * k / dist ** 2 - adj * dist / k)      # per unit delta
        np.fill_diagonal(force, 0.0)
        disp = np.einsum("ij,ijk->ik", force, delta)
        length = np.maximum(np.linalg.norm(disp, axis=1), 1e-9)
        step = disp * (np.minimum(length, temp) / length)[:, None]
        xy[movable] += step[movable]
        temp -= k / iterations
    if set(fixed) <= {base} and graph.number_of_edges():
        # Nothing else is anchored: scale about the base so the median edge is k.
        lengths = [float(np.linalg.norm(xy[index[a]] - xy[index[b]])) for a, b in graph.edges()]
        centre = xy[index[base]].copy()
        xy = centre + (xy - centre) * (k / max(float(np.median(lengths)), 1e-6))
    for v in free:
        z_placed = [pos[u][2] for u in graph.neighbors(v) if u in fixed]
        z = float(np.mean(z_placed)) if z_placed else float(pos[base][2])
        pos[v] = np.array([xy[index[v], 0], xy[index[v], 1], z])
    return pos


# --------------------------------------------------------------------------- rules

def _keyword_terrain(name: str) -> str | None:
    low = normalize_tile_name(name)
    hits = [(low.find(word), terrain) for word, terrain in TERRAIN_KEYWORDS if word in low]
    return min(hits)[1] if hits else None


def _tile_kind(v: _Vertex) -> str:
    """Hazard kind a tile type implies (see docs/subt-import.md, "Hazards")."""
    name = normalize_tile_name(v.tile)
    if "stair" in name:
        return "stairs"
    if "shaft" in name:
        return "shaft"
    if "constrained" in name:
        return "passage"
    if "ramp" in name or "elevation" in name:
        return "slope"
    if v.points is not None and len(v.points) >= 2:
        climb = float(v.points[:, 2].max() - v.points[:, 2].min())
        if climb >= CLIMB_THRESHOLD_M:
            circuit = v.tile_type.circuit if v.tile_type else ""
            return "stairs" if circuit == "URBAN" else "slope"
    return "none"


def _stairs(climb: float) -> dict:
    steps = max(1, int(round(climb / STAIR_RISE_M)))
    return {"type": "stairs", "rise_m": round(climb / steps, 4), "run_m": STAIR_RUN_M,
            "steps": steps}


def _tile_hazard(v: _Vertex, attach: int | None, entry: int | None = None) -> dict | None:
    """Hazard the tile puts on a passage entering it at connection point ``attach``.

    The climb is measured from the tile's *entry* connection point (the one on the
    cheapest route from the base), or from its lowest one when that is unknown.
    """
    kind = v.kind
    if kind == "none":
        return None
    if kind == "passage":
        low = normalize_tile_name(v.tile)
        width, height = CONSTRAINED["short" if "short" in low else "tall"]
        return {"type": "passage", "width_m": width, "height_m": height}
    if v.points is None or not v.real:
        # No geometry: nominal parameters on every passage into the tile.
        if kind == "stairs":
            return _stairs(NOMINAL_CLIMB_M["stairs"])
        if kind == "shaft":
            return {"type": "shaft", "width_m": SHAFT_WIDTH_M.get(v.terrain, 1.2),
                    "height_m": NOMINAL_CLIMB_M["shaft"]}
        return {"type": "slope", "angle_deg": NOMINAL_SLOPE_DEG}
    pts = v.points
    levels = pts if not (kind == "shaft" and len(pts) < 2) else np.vstack([pts, v.origin])
    low_idx = int(np.argmin(levels[:, 2])) if entry is None else entry
    if attach is None:
        return None
    climb = abs(float(pts[attach, 2] - levels[low_idx, 2]))
    if climb < CLIMB_THRESHOLD_M:
        return None
    if kind == "stairs":
        return _stairs(climb)
    if kind == "shaft":
        return {"type": "shaft", "width_m": SHAFT_WIDTH_M.get(v.terrain, 1.2),
                "height_m": round(climb, 3)}
    horizontal = float(np.linalg.norm(pts[attach, :2] - levels[low_idx, :2]))
    angle = math.degrees(math.atan2(climb, max(horizontal, 1.0)))
    return {"type": "slope", "angle_deg": round(min(60.0, max(1.0, angle)), 2)}


def _rubble_params(inc: _Include) -> tuple[float, float] | None:
    text = f"{inc.uri.lower()} {inc.name.lower()}"
    if "emitter" in text or "detector" in text:     # fog/dust emitters, trigger volumes
        return None
    for word, height, density in RUBBLE_MODELS:
        if word in text:
            return height, density
    return None


def _assign_to_tiles(points: list[np.ndarray], verts: dict[int, _Vertex], graph: nx.Graph,
                     base: int) -> tuple[list[int], int]:
    """Tile (vertex id) holding each point, and how many went by the rank rule.

    A point goes to the tile with the nearest skeleton among tiles whose position
    is real (from the .sdf). If some tiles have derived positions and the point is
    farther than :data:`REAL_ASSIGN_M` from every real tile, it goes by rank
    instead: points sorted by distance from the staging area are spread over the
    derived tiles sorted by cost-weighted graph distance from the base (the i-th of
    n points goes to derived tile floor((i + 0.5) / n * m)).
    """
    real = [v for v in verts.values() if v.real and v.vid != base]
    derived = [v for v in verts.values() if not v.real and v.vid != base]
    result: list[int | None] = [None] * len(points)
    by_rank: list[int] = []
    for k, p in enumerate(points):
        if real:
            nearest = min(real, key=lambda v: (_tile_distance(p, v), v.vid))
            if not derived or _tile_distance(p, nearest) <= REAL_ASSIGN_M:
                result[k] = nearest.vid
                continue
        if derived:
            by_rank.append(k)
        else:
            result[k] = base
    if by_rank:
        origin = verts[base].centre if verts[base].centre is not None else np.zeros(3)
        hops = nx.single_source_dijkstra_path_length(graph, base, weight="cost")
        ranked_tiles = sorted(derived, key=lambda v: (hops.get(v.vid, math.inf), v.vid))
        ranked = sorted(by_rank, key=lambda k: (float(np.linalg.norm(points[k] - origin)), k))
        m, n = len(ranked_tiles), len(ranked)
        for i, k in enumerate(ranked):
            result[k] = ranked_tiles[min(m - 1, int((i + 0.5) / n * m))].vid
    return [int(r) for r in result], len(by_rank)


def _find_tile_types(dot_path: Path) -> Path | None:
    for folder in [dot_path.resolve().parent, *dot_path.resolve().parents]:
        candidate = folder / "tile_types.csv"
        if candidate.is_file():
            return candidate
    return None


def _vec(a: np.ndarray) -> list[float]:
    return [round(float(x), 3) + 0.0 for x in a]   # + 0.0 turns -0.0 into 0.0


# --------------------------------------------------------------------------- importer

_NO_SDF = "without an .sdf"
_DERIVED = "their positions are derived by a deterministic force layout"


def position_source(warnings: Sequence[str]) -> str:
    """Where an import's sector positions came from, read off its warnings.

    Returns ``sdf`` (every tile placed from the ``.sdf``), ``derived`` (some or all laid
    out from the graph, as in the mesh-based worlds) or ``none`` (no ``.sdf``).
    """
    text = " ".join(warnings)
    if _NO_SDF in text:
        return "none"
    return "derived" if _DERIVED in text else "sdf"


def import_subt(dot_path: str | Path, sdf_path: str | Path | None = None,
                team: str | Sequence[dict] | None = None,
                tile_types_path: str | Path | None = None) -> tuple[dict, list[str]]:
    """Import a SubT testbed world as ``ctaf-scenario/1`` data.

    Args:
        dot_path: the world's ``.dot`` visibility graph.
        sdf_path: the world's ``.sdf``; default: the ``.dot`` path with suffix ``.sdf``.
        team: a ``--team`` spec string or a list of robot dicts; default
            :data:`DEFAULT_TEAM`.
        tile_types_path: tile_types.csv; default: the first one found in the
            ``.dot``'s directory or its ancestors.

    Returns:
        ``(data, warnings)``: a dict that serializes to the documented TOML, and
        human-readable warnings about everything the import had to guess or drop.

    Raises:
        InputError: a file is missing or malformed (names the file and the line/field).
    """
    warnings: list[str] = []
    dot_path = Path(dot_path)
    dsrc = str(dot_path)
    check_regular(dot_path, "file")
    if sdf_path is None:
        candidate = dot_path.with_suffix(".sdf")
        sdf_path = candidate if candidate.is_file() else None
        if sdf_path is None:
            warnings.append(f"{dsrc}: no {candidate.name} next to it; {_NO_SDF} there "
                            "are no tile poses, artifacts or rubble")
    else:
        check_regular(sdf_path, "file")
    if tile_types_path is None:
        tile_types_path = _find_tile_types(dot_path)
        if tile_types_path is None:
            warnings.append(f"{dsrc}: no tile_types.csv in its directory or above; every "
                            "tile is treated as a type missing from tile_types.csv")
    else:
        check_regular(tile_types_path, "file")
    tile_types = load_tile_types(tile_types_path) if tile_types_path else {}
    if isinstance(team, str) or team is None:
        robots = parse_team(DEFAULT_TEAM if team is None else team)
    else:
        robots = [dict(r) for r in team]

    world = parse_dot(dot_path, warnings)
    includes = parse_sdf(sdf_path, warnings) if sdf_path else []
    by_name: dict[str, _Include] = {}
    for inc in includes:
        by_name.setdefault(inc.name, inc)

    # ---- base vertex
    base_candidates = [v for v in world.vertices.values()
                       if normalize_tile_name(v.tile) == "base station"
                       or v.model.lower() == "basestation"]
    if base_candidates:
        base = min(base_candidates, key=lambda v: v.vid).vid
        if len(base_candidates) > 1:
            warnings.append(f"{dsrc}: {len(base_candidates)} base_station vertices; "
                            f"vertex {base} is the base")
    else:
        base = 0 if 0 in world.vertices else min(world.vertices)
        warnings.append(f"{dsrc}: no base_station vertex; vertex {base} is the base")

    graph = nx.Graph()
    graph.add_nodes_from(world.vertices)
    for a, b, cost in world.edges:
        graph.add_edge(a, b, cost=cost)

    # ---- keep the base's connected component
    keep = nx.node_connected_component(graph, base)
    dropped = sorted(set(graph) - keep)
    if dropped:
        shown = ", ".join(f"{v} ({world.vertices[v].tile})" for v in dropped[:5])
        more = f" and {len(dropped) - 5} more" if len(dropped) > 5 else ""
        warnings.append(f"{dsrc}: dropped {len(dropped)} vertex(es) not connected to the "
                        f"base: {shown}{more}")
    graph = graph.subgraph(keep).copy()
    verts = {vid: world.vertices[vid] for vid in sorted(keep)}

    # ---- tile types, poses, geometry
    unknown: Counter = Counter()
    no_pose: list[int] = []
    for vid, v in verts.items():
        v.sector = BASE_ID if vid == base else f"t{vid}"
        if vid == base:
            inc = by_name.get("staging_area")
            tname = inc.uri.rsplit("/", 1)[-1] if inc else ""
            v.tile_type = tile_types.get(normalize_tile_name(tname)) if tname else None
            if inc:
                _place(v, inc.pose)
            continue
        v.tile_type = tile_types.get(normalize_tile_name(v.tile))
        if v.tile_type is None:
            unknown[v.tile] += 1
        inc = by_name.get(v.model)
        if inc is None:
            no_pose.append(vid)
        else:
            _place(v, inc.pose)
    if unknown:
        names = ", ".join(sorted(unknown)[:6]) + (" ..." if len(unknown) > 6 else "")
        warnings.append(f"{dsrc}: {sum(unknown.values())} tile(s) of {len(unknown)} type(s) "
                        f"missing from tile_types.csv ({names}); terrain from the name or "
                        "the neighbours, no connection geometry")

    # Co-located centres: sections of one mesh posed at a shared origin.
    placed = [v for v in verts.values() if v.real and v.vid != base]
    colocated: set[int] = set()
    for i, va in enumerate(placed):
        for vb in placed[i + 1:]:
            if np.linalg.norm(va.centre - vb.centre) < COLOCATED_M:
                colocated.update((va.vid, vb.vid))
    for vid in colocated:
        verts[vid].real = False
    if no_pose:
        warnings.append(f"{dsrc}: {len(no_pose)} of {len(verts) - 1} tile(s) have no pose in "
                        f"the .sdf (mesh-based world?); {_DERIVED}")
    if colocated:
        warnings.append(f"{dsrc}: {len(colocated)} tile(s) share a pose with another tile "
                        f"(mesh sections at a common origin); {_DERIVED}")
    fixed = {vid: v.centre for vid, v in verts.items() if v.real}
    if len(fixed) < len(verts):
        layout = _derive_layout(graph, fixed, base)
        for vid, v in verts.items():
            if not v.real:
                v.centre = layout[vid]
                v.extent = None

    # ---- terrain
    def direct_terrain(v: _Vertex) -> str | None:
        circuit = v.tile_type.circuit if v.tile_type else ""
        if circuit in ("TUNNEL", "URBAN", "CAVE"):
            return circuit.lower()
        if circuit in ("TRANSITION", "UNIVERSAL", "STAGING_AREA") or v.vid == base:
            return None
        if v.tile_type is not None and "transition" in normalize_tile_name(v.tile):
            return None
        return _keyword_terrain(v.tile)

    for v in verts.values():
        v.terrain = direct_terrain(v) or ""
    known_mix = Counter(v.terrain for v in verts.values() if v.terrain)
    world_major = min(known_mix, key=lambda t: (-known_mix[t], TERRAINS.index(t))) \
        if known_mix else "tunnel"
    pending = [v for v in verts.values() if not v.terrain]
    while pending:
        progress = False
        for v in pending:
            mix = Counter(verts[u].terrain for u in graph.neighbors(v.vid) if verts[u].terrain)
            if mix:
                best = max(mix.values())
                tied = [t for t in TERRAINS if mix.get(t) == best]
                kw = _keyword_terrain(v.tile)
                v.terrain = kw if kw in tied else tied[0]
                progress = True
        pending = [v for v in pending if not v.terrain]
        if not progress:
            for v in pending:
                v.terrain = _keyword_terrain(v.tile) or world_major
            pending = []

    # ---- hazards
    for v in verts.values():
        v.kind = "none" if v.vid == base else _tile_kind(v)
    passages = []
    conflicts = 0
    hazards_of: dict[tuple[int, int], list[dict]] = {}
    # Entry point of each tile: where the cheapest route from the base comes in.
    # Climbs are measured from there, so a multi-level tile charges the level
    # change to the passages that leave it at another level, not to the way in.
    entry: dict[int, int] = {}
    for vid, route in nx.single_source_dijkstra_path(graph, base, weight="cost").items():
        v = verts[vid]
        if len(route) < 2 or v.points is None or not v.real:
            continue
        prev = verts[route[-2]]
        _, idx, gap = _joint(prev, v)
        if (idx is None or gap > MATCH_TOLERANCE_M) and prev.centre is not None:
            idx = int(np.argmin(np.linalg.norm(v.points - prev.centre, axis=1)))
        if idx is not None:
            entry[vid] = idx
    joints: dict[tuple[int, int], np.ndarray] = {}
    for a, b in sorted((min(e), max(e)) for e in graph.edges()):
        va, vb = verts[a], verts[b]
        ia, ib, gap = _joint(va, vb)
        matched = gap <= MATCH_TOLERANCE_M
        if matched:
            joint = (va.points[ia] + vb.points[ib]) / 2.0
            length = float(np.linalg.norm(va.centre - joint) + np.linalg.norm(joint - vb.centre))
        else:
            joint = (va.centre + vb.centre) / 2.0
            length = float(np.linalg.norm(va.centre - vb.centre))
        joints[(a, b)] = joint
        found = []
        for v, idx, other in ((va, ia, vb), (vb, ib, va)):
            if v.kind == "none":
                continue
            if idx is None and v.points is not None and v.real and other.centre is not None:
                idx = int(np.argmin(np.linalg.norm(v.points - other.centre, axis=1)))
            h = _tile_hazard(v, idx, entry.get(v.vid))
            if h:
                found.append(h)
        hazards_of[(a, b)] = found
        passages.append({"between": [va.sector, vb.sector],
                         "length_m": round(max(length, 1.0), 3),
                         "visibility_cost": float(graph.edges[a, b]["cost"])})

    # Rubble from rock/debris models: on one passage of the tile holding the model.
    rubble = [(inc, _rubble_params(inc)) for inc in includes]
    rubble = [(inc, params) for inc, params in rubble if params is not None]
    n_rubble = len(rubble)
    if rubble:
        points = [np.array(inc.pose[:3]) for inc, _ in rubble]
        holders, ranked = _assign_to_tiles(points, verts, graph, base)
        paths = nx.single_source_dijkstra_path(graph, base, weight="cost")
        for (inc, params), vid, p in zip(rubble, holders, points):
            if verts[vid].real:
                keys = [(min(u, vid), max(u, vid)) for u in sorted(graph.neighbors(vid))]
                key = min(keys, key=lambda k: float(np.linalg.norm(joints[k] - p)))
            else:
                prev = paths[vid][-2]
                key = (min(prev, vid), max(prev, vid))
            hazards_of[key].append({"type": "rubble", "height_m": params[0],
                                    "density": params[1]})
        if ranked:
            warnings.append(f"{dsrc}: {ranked} rubble model(s) assigned to derived-position "
                            "tiles by rank of distance from the staging area")
    for passage, key in zip(passages, sorted((min(e), max(e)) for e in graph.edges())):
        found = hazards_of[key]
        if not found:
            continue
        best = min(found, key=lambda h: (HAZARD_PRIORITY.index(h["type"]),
                                         -max(v for k, v in h.items() if k != "type")))
        if len({h["type"] for h in found}) > 1:
            conflicts += 1
        passage["hazard"] = best
    if conflicts:
        warnings.append(f"{dsrc}: {conflicts} passage(s) had more than one hazard; the most "
                        f"severe was kept (order {', '.join(HAZARD_PRIORITY)})")

    # ---- artifacts
    artifacts = [inc for inc in includes if _ARTIFACT_NAME.match(inc.name.lower())]
    counts: Counter = Counter()
    if artifacts:
        holders, ranked = _assign_to_tiles([np.array(a.pose[:3]) for a in artifacts],
                                           verts, graph, base)
        counts.update(holders)
        if ranked:
            warnings.append(f"{dsrc}: {ranked} artifact(s) could not be placed by geometry; "
                            "assigned to derived-position tiles by rank of distance from "
                            "the staging area")
    if not artifacts and sdf_path:
        warnings.append(f"{sdf_path}: no artifacts found")

    # ---- sectors
    sectors = []
    for vid, v in sorted(verts.items(), key=lambda kv: (kv[0] != base, kv[0])):
        centre = v.centre if v.centre is not None else np.zeros(3)
        sector = {"id": v.sector, "position_m": _vec(centre), "terrain": v.terrain}
        if v.extent is not None:
            sector["extent_m"] = v.extent
        sector["artifacts"] = int(counts.get(vid, 0))
        sectors.append(sector)

    base_table = {"sector": BASE_ID}
    station = by_name.get("base_station")
    if station is not None:
        base_table["position_m"] = _vec(np.array(station.pose[:3]))

    hazard_count = Counter(p["hazard"]["type"] for p in passages if "hazard" in p)
    description = (f"Imported from {dot_path.name} by ctaf.world.subt: {len(sectors)} sectors, "
                   f"{len(passages)} passages, {sum(counts.values())} artifacts, hazards "
                   + (", ".join(f"{k} {hazard_count[k]}" for k in sorted(hazard_count))
                      or "none") + f", {n_rubble} rubble model(s).")
    data = {
        "format": FORMAT,
        "name": dot_path.stem,
        "description": description,
        "mission": dict(MISSION_DEFAULTS),
        "base": base_table,
        "comms": dict(COMMS_DEFAULTS),
        "supervisor": {"capacity": 1, "command_time_s": 60.0},
        "detection": dict(DETECTION_DEFAULTS),
        "sectors": sectors,
        "passages": passages,
        "robots": robots,
    }
    return data, warnings


def write_scenario(data: dict, path: str | Path) -> None:
    """Write scenario ``data`` as TOML to ``path``."""
    Path(path).write_text(tomli_w.dumps(data))
