"""The scenario schema (``ctaf-scenario/1``) and its loader.

See docs/scenario-format.md. Every validation error is an :class:`InputError`
naming the file and the field.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from ctaf.capability.model import (AUTONOMY_GAP_RANGE, FAILURE_RATES, HAZARD_PARAMETERS,
                                   HAZARD_TYPES, ROBOT_TYPES, TERRAINS, Hazard, RobotCapability,
                                   capability_names)
from ctaf.errors import InputError
from ctaf.physics.parameters import override_problem
from ctaf.validation import check_limit, read_toml

FORMAT = "ctaf-scenario/1"
EVENTS_FORMAT = "ctaf-events/1"
EVENT_KINDS = ("perception_failure", "mobility_failure", "comms_outage", "collapse")
ROBOT_EVENT_KINDS = ("perception_failure", "mobility_failure")
TIME_DISTS = ("fixed", "uniform", "exponential")
ANY_ROBOT = "any"  # ``robot = "any"`` in an event; not allowed as a robot id
COMMS_MODELS = ("geometric", "subt")


@dataclass(frozen=True)
class Sector:
    """A sector m_i of the map."""

    id: str
    index: int
    position: tuple[float, float, float]
    terrain: str
    extent: tuple[tuple[float, float, float], tuple[float, float, float]]
    artifacts: int | None
    artifact_probability: float | None
    search_time_s: float


@dataclass(frozen=True)
class Passage:
    """An undirected passage between two sectors, with its hazard tau."""

    index: int
    a: int
    b: int
    length_m: float
    hazard: Hazard
    visibility_cost: float = 1.0

    def other(self, sector: int) -> int:
        return self.b if sector == self.a else self.a


@dataclass(frozen=True)
class RobotSpec:
    """One robot of the team: its id, capability xi and deployment time."""

    id: str
    capability: RobotCapability
    start_s: float = 0.0

    @property
    def type(self) -> str:
        return self.capability.type


@dataclass(frozen=True)
class CommsSpec:
    """Radio parameters (geometric range + line of sight, or the SubT model)."""

    model: str = "geometric"
    range_m: float = 30.0
    line_of_sight: bool = True
    tx_power_dbm: float = 20.0
    noise_floor_dbm: float = -90.0
    max_range_m: float = 500.0
    max_visibility_cost: float = 10.0
    hop_bonus_m: float = 2.0
    scale: float = 0.55
    fading_exponent: float = 1.5
    packet_bytes: int = 100
    fading_variance_db2: float = 10.0
    relays: tuple[int, ...] = ()  # sector indices holding a fixed relay (breadcrumb)


GEOMETRIC_ONLY = ("range_m", "line_of_sight")
SUBT_ONLY = ("tx_power_dbm", "noise_floor_dbm", "max_range_m", "max_visibility_cost",
             "hop_bonus_m", "scale", "fading_exponent", "packet_bytes", "fading_variance_db2")


def comms_field_unused(model: str, key: str) -> str | None:
    """Why a comms model does not use a field, or None when it does."""
    if model == "subt" and key in GEOMETRIC_ONLY:
        return "is not used by the subt comms model (set its coverage through " \
               "fading_exponent, max_visibility_cost or relays; docs/comms.md)"
    if model == "geometric" and key in SUBT_ONLY:
        return "is used only by the subt comms model, not by the geometric one"
    return None


@dataclass(frozen=True)
class Event:
    """A timed event (robot index, passage index and sector indices resolved).

    A robot event (perception_failure, mobility_failure) strikes exactly one of:
    the robot at index ``robot`` (written ``robot = "<id>"``), one operating robot of
    type ``robot_type`` (``type = "legged"``) or any operating robot (``any_robot``,
    ``robot = "any"``); the last two are picked when the event fires.

    Its time is ``time_dist``: "fixed" (at ``time_s``), "uniform" (``time_params`` =
    (lo, hi); ``time_s`` = lo) or "exponential" (``time_params`` = (mean,);
    ``time_s`` = 0.0). ``label`` (e.g. ``events[2]``) names the event in error lines;
    it takes no part in equality.
    """

    time_s: float
    kind: str
    robot: int = -1
    duration_s: float = 0.0
    range_factor: float = 1.0
    sectors: tuple[int, ...] = ()
    passage: int = -1
    robot_type: str = ""
    any_robot: bool = False
    time_dist: str = "fixed"
    time_params: tuple[float, ...] = ()
    label: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: map, comms, team, supervisor, events, mission limits."""

    name: str
    description: str
    source: str
    sectors: tuple[Sector, ...]
    passages: tuple[Passage, ...]
    base_sector: int
    base_position: tuple[float, float, float]
    comms: CommsSpec
    supervisor_capacity: int
    pass_detection: float
    search_detection: float
    robots: tuple[RobotSpec, ...]
    time_limit_s: float
    planning_horizon: int
    stay_time_s: float
    events: tuple[Event, ...] = field(default=())
    supervisor_command_s: float = 0.0
    homing_margin: float = 0.0
    autonomy_gap: float = 1.0  # [autonomy] gap (ctaf.capability.model.operational_factor)

    def sector_index(self, sector_id: str) -> int:
        for s in self.sectors:
            if s.id == sector_id:
                return s.index
        raise KeyError(sector_id)

    def with_team(self, robots: tuple[RobotSpec, ...] | list[RobotSpec]) -> "Scenario":
        """Return a copy with another team, its robot events carried over.

        An event naming a robot id the new team has is kept (index remapped); one
        naming an id the team lacks becomes a type event (one operating robot of the
        old robot's type, picked at fire time) if the team has that type, with one
        warning; otherwise :class:`InputError`. Type events need the type in the new
        team; ``any`` events are always kept. Events stay canonically sorted.
        """
        robots = tuple(robots)
        index = {r.id: i for i, r in enumerate(robots)}
        types = {r.type for r in robots}
        team = _team_text(robots)
        kept: list[Event] = []
        converted: list[str] = []
        for e in self.events:
            label = e.label or "events"
            if e.robot >= 0:
                old = self.robots[e.robot]
                if old.id in index:
                    kept.append(replace(e, robot=index[old.id]))
                elif old.type in types:
                    kept.append(replace(e, robot=-1, robot_type=old.type))
                    converted.append(f"{label} ({old.id} -> any {old.type})")
                else:
                    raise InputError(self.source, f"{label}.robot",
                                     f"names robot {old.id!r}, but the team ({team}) has "
                                     f"neither that robot nor a {old.type} robot")
            elif e.robot_type:
                if e.robot_type not in types:
                    raise InputError(self.source, f"{label}.type",
                                     f"needs a {e.robot_type} robot, but the team ({team}) "
                                     "has none")
                kept.append(e)
            else:
                kept.append(e)
        if converted:
            warnings.warn(f"{self.source}: the team ({team}) lacks robots named by events; "
                          f"each now strikes a robot of the same type picked when it fires: "
                          + ", ".join(converted), stacklevel=2)
        new = replace(self, robots=robots, events=())
        return replace(new, events=canonical_events(kept, new))

    @property
    def total_artifacts_expected(self) -> float:
        return sum(s.artifacts if s.artifacts is not None else s.artifact_probability
                   for s in self.sectors)


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------
def builtin_names() -> list[str]:
    """Names of the scenarios shipped in the package."""
    folder = resources.files("ctaf.world") / "builtin"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def resolve(spec: str) -> Path:
    """Map a built-in name or a path to a file path."""
    if spec in builtin_names():
        return Path(str(resources.files("ctaf.world") / "builtin" / f"{spec}.toml"))
    path = Path(spec)
    if not path.exists():
        raise InputError(spec, "scenario", "no such file and not a built-in scenario "
                         f"(built-ins: {', '.join(builtin_names())})")
    return path


def load_scenario(spec: str | Path) -> Scenario:
    """Load and validate a scenario from a built-in name or a TOML path."""
    path = resolve(str(spec))
    return parse_scenario(read_toml(path, "scenario"), str(path))


def _relay_sectors(c: _Reader, index_of: dict[str, int]) -> tuple[int, ...]:
    """``comms.relays``: sector ids holding a fixed relay, as sorted indices."""
    ids = c.get("relays", list, [])
    for k, sid in enumerate(ids):
        if not isinstance(sid, str) or sid not in index_of:
            c.fail(f"relays[{k}]", f"unknown sector {sid!r}")
    if len(set(ids)) != len(ids):
        c.fail("relays", "lists a sector twice")
    return tuple(sorted(index_of[sid] for sid in ids))


class _Reader:
    """Typed access to a TOML table that records the dotted field path."""

    def __init__(self, source: str, table: Any, where: str):
        self.source, self.where = source, where
        if not isinstance(table, dict):
            self.fail("", "must be a table")
        self.table = table
        self.used: set[str] = set()

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where and key else (self.where or key)

    def fail(self, key: str, reason: str):
        raise InputError(self.source, self.path(key) or "(top level)", reason)

    def get(self, key: str, kind: type | tuple, default: Any = ..., *, positive=False,
            unit_interval=False, nonnegative=False):
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                self.fail(key, "is required")
            return default
        value = self.table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds:
            self.fail(key, f"must be {self._kind_name(kinds)}, not a boolean")
        if not isinstance(value, kinds):
            self.fail(key, f"must be {self._kind_name(kinds)}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value) and key != "endurance_s":
            self.fail(key, "must be finite")
        if positive and not value > 0:
            self.fail(key, f"must be > 0, got {value}")
        if nonnegative and value < 0:
            self.fail(key, f"must be >= 0, got {value}")
        if unit_interval and not 0.0 <= value <= 1.0:
            self.fail(key, f"must be within [0, 1], got {value}")
        return value

    def vector(self, key: str, default: Any = ...) -> tuple[float, float, float]:
        value = self.get(key, list, default)
        if value is default and default is not ...:
            return value
        if len(value) != 3 or not all(_number(v) and math.isfinite(v) for v in value):
            self.fail(key, "must be a list of three finite numbers [x, y, z]")
        return tuple(float(v) for v in value)

    def choice(self, key: str, options: tuple[str, ...], default: Any = ...) -> str:
        value = self.get(key, str, default)
        if value not in options:
            self.fail(key, f"must be one of {', '.join(options)}, got {value!r}")
        return value

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            self.fail(unknown[0], "unknown key")

    @staticmethod
    def _kind_name(kinds) -> str:
        names = {float: "a number", int: "an integer", str: "a string", bool: "a boolean",
                 list: "a list", dict: "a table"}
        return " or ".join(names.get(k, k.__name__) for k in kinds)


_LIMIT_OF = {"sectors": "sectors", "passages": "passages", "robots": "robots",
             "events": "events"}


def _table_list(top: _Reader, key: str, required: bool) -> list[_Reader]:
    raw = top.get(key, list, ... if required else [])
    if key in _LIMIT_OF:
        check_limit(_LIMIT_OF[key], len(raw), top.source, key)
    readers = []
    for i, item in enumerate(raw):
        readers.append(_Reader(top.source, item, f"{key}[{i}]"))
    return readers


def capability_rule(key: str) -> dict:
    """The bound a capability value must meet, as keyword flags of ``_Reader.get``.

    ``perception`` is within [0, 1]; the failure rates (per hour) and ``relays`` are
    >= 0; every other capability is > 0. Sweep grid values go through the same rule.
    """
    if key == "perception":
        return {"unit_interval": True}
    if key in FAILURE_RATES or key == "relays":
        return {"nonnegative": True}
    return {"positive": True}


def capability_kind(key: str) -> type:
    """The TOML type of a capability: ``relays`` counts (an integer), the rest are numbers."""
    return int if key == "relays" else float


# The bounds of the scalar fields a sweep grid may set; parse_scenario reads the same.
FIELD_RULES = {"mission.time_limit_s": (float, {"positive": True}),
               "comms.range_m": (float, {"positive": True}),
               "supervisor.capacity": (int, {"positive": True}),
               "supervisor.command_time_s": (float, {"nonnegative": True}),
               "detection.search_probability": (float, {"unit_interval": True}),
               "detection.pass_probability": (float, {"unit_interval": True})}


def check_field(source: str, where: str, dotted: str, value: Any, rules: dict | None = None):
    """``value`` checked as scenario field ``dotted`` (a key of ``rules``, default
    FIELD_RULES, or ``robots.<capability>``); errors name ``where``, e.g.
    ``grid.comms.range_m[2]``."""
    section, _, key = dotted.partition(".")
    kind, rule = (capability_kind(key), capability_rule(key)) if section == "robots" else \
        (rules or FIELD_RULES)[dotted]
    reader = _Reader(source, {key: value}, "")
    reader.path = lambda _key: where
    return reader.get(key, kind, **rule)


def _rule(dotted: str) -> dict:
    return FIELD_RULES[dotted][1]


def parse_robot(source: str, r: _Reader, ids: set[str]) -> RobotSpec:
    """Parse one ``[[robots]]`` table."""
    rid = r.get("id", str)
    if rid == ANY_ROBOT:
        r.fail("id", f"{ANY_ROBOT!r} is reserved (robot = \"any\" in an event means any robot)")
    if rid in ids:
        r.fail("id", f"duplicate robot id {rid!r}")
    ids.add(rid)
    rtype = r.choice("type", ROBOT_TYPES)
    start = r.get("start_s", float, 0.0, nonnegative=True)
    overrides: dict[str, float] = {}
    if "capability" in r.table:
        c = _Reader(source, r.get("capability", dict), r.path("capability"))
        for key in list(c.table):
            if key not in capability_names(rtype):
                c.fail(key, f"unknown capability for a {rtype} robot (known: "
                       f"{', '.join(capability_names(rtype))})")
            overrides[key] = c.get(key, capability_kind(key), **capability_rule(key))
            problem = override_problem(rtype, key, overrides[key])
            if problem:
                c.fail(key, problem)
        c.finish()
    r.finish()
    return RobotSpec(rid, RobotCapability.make(rtype, **overrides), start)


def _team_text(robots) -> str:
    return ", ".join(f"{r.id}:{r.type}" for r in robots) or "no robots"


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _parse_time(r: _Reader) -> tuple[float, str, tuple[float, ...]]:
    """``time_s``: a number, ``{uniform = [lo, hi]}`` or ``{exponential_mean = M}``."""
    forms = "a number of seconds, {uniform = [lo, hi]} or {exponential_mean = M}"
    raw = r.table.get("time_s")
    if not isinstance(raw, dict):
        if raw is not None and not _number(raw):
            r.fail("time_s", f"must be {forms}, got {raw!r}")
        t = r.get("time_s", float, nonnegative=True)
        return t, "fixed", ()
    r.used.add("time_s")
    if len(raw) != 1 or next(iter(raw)) not in ("uniform", "exponential_mean"):
        extra = sorted(set(raw) - {"uniform", "exponential_mean"})
        what = f"unknown key {extra[0]!r}" if extra else "give exactly one distribution"
        r.fail("time_s", f"{what}; must be {forms}")
    if "uniform" in raw:
        pair = raw["uniform"]
        if not (isinstance(pair, list) and len(pair) == 2 and all(map(_number, pair))
                and all(math.isfinite(v) for v in pair)):
            r.fail("time_s", f"uniform must be two finite numbers [lo, hi], got {pair!r}")
        lo, hi = float(pair[0]), float(pair[1])
        if lo < 0:
            r.fail("time_s", f"uniform lo must be >= 0, got {lo:g}")
        if hi < lo:
            r.fail("time_s", f"uniform hi must be >= lo, got [{lo:g}, {hi:g}]")
        return lo, "uniform", (lo, hi)
    mean = raw["exponential_mean"]
    if not _number(mean) or not math.isfinite(mean) or not mean > 0:
        r.fail("time_s", f"exponential_mean must be a finite number > 0, got {mean!r}")
    return 0.0, "exponential", (float(mean),)


def parse_events(source: str, tables: list, scenario_like,
                 label_prefix: str = "") -> tuple[Event, ...]:
    """Validate ``[[events]]`` tables against a scenario's team and map.

    Args:
        source: the file the tables come from (named in errors).
        tables: the raw event tables.
        scenario_like: anything with ``robots``, ``sectors`` and ``passages`` as in
            :class:`Scenario`.
        label_prefix: put before ``events[i]`` in each event's label (e.g. a file name).

    Returns:
        The events in canonical order (:func:`canonical_events`).

    Raises:
        InputError: naming ``source`` and the field, e.g. ``events[3].robot``.
    """
    robots, sectors, passages = scenario_like.robots, scenario_like.sectors, scenario_like.passages
    robot_index = {rb.id: i for i, rb in enumerate(robots)}
    team_types = sorted({rb.type for rb in robots})
    index_of = {s.id: s.index for s in sectors}
    passage_of = {(min(p.a, p.b), max(p.a, p.b)): p.index for p in passages}
    events: list[Event] = []
    if not isinstance(tables, list):
        raise InputError(source, "events", "must be a list of [[events]] tables")
    for i, table in enumerate(tables):
        r = _Reader(source, table, f"events[{i}]")
        label = f"{label_prefix}events[{i}]"
        t, dist, params = _parse_time(r)
        kind = r.choice("kind", EVENT_KINDS)
        common = dict(time_dist=dist, time_params=params, label=label)
        if kind in ROBOT_EVENT_KINDS:
            given = [k for k in ("robot", "type") if k in r.table]
            if len(given) != 1:
                r.fail("robot", f'give exactly one of robot = "<id>", robot = "{ANY_ROBOT}" '
                       'or type = "<robot type>"')
            if given == ["robot"]:
                rid = r.get("robot", str)
                if rid == ANY_ROBOT:
                    events.append(Event(t, kind, any_robot=True, **common))
                elif rid not in robot_index:
                    r.fail("robot", f"unknown robot {rid!r} (team: {_team_text(robots)})")
                else:
                    events.append(Event(t, kind, robot=robot_index[rid], **common))
            else:
                rtype = r.choice("type", ROBOT_TYPES)
                if rtype not in team_types:
                    r.fail("type", f"the team has no {rtype} robot (team: {_team_text(robots)})")
                events.append(Event(t, kind, robot_type=rtype, **common))
        else:
            for key in ("robot", "type"):
                if key in r.table:
                    r.fail(key, f"only for {' and '.join(ROBOT_EVENT_KINDS)} events")
            if kind == "comms_outage":
                duration = r.get("duration_s", float, positive=True)
                factor = r.get("range_factor", float, 1.0, unit_interval=True)
                cut = r.get("sectors", list, [])
                for s in cut:
                    if not isinstance(s, str) or s not in index_of:
                        r.fail("sectors", f"unknown sector {s!r}")
                if factor == 1.0 and not cut:
                    r.fail("range_factor", "a comms outage needs range_factor < 1 or sectors")
                events.append(Event(t, kind, duration_s=duration, range_factor=factor,
                                    sectors=tuple(sorted({index_of[s] for s in cut})), **common))
            else:
                pair = r.get("passage", list)
                if len(pair) != 2 or any(not isinstance(x, str) or x not in index_of
                                         for x in pair):
                    r.fail("passage", f"must be two known sector ids, got {pair!r}")
                a, b = index_of[pair[0]], index_of[pair[1]]
                match = passage_of.get((min(a, b), max(a, b)))
                if match is None:
                    r.fail("passage", f"no passage between {pair[0]} and {pair[1]}")
                events.append(Event(t, kind, passage=match, **common))
        r.finish()
    return canonical_events(events, scenario_like)


def event_sort_key(event: Event, scenario_like) -> tuple:
    """A key that orders events by content only, never by their place in a file.

    (time_dist, time_s, time_params, kind, robot id / type / any, the passage's
    sector ids, the sector ids, duration, range factor).
    """
    sectors = scenario_like.sectors
    if event.robot >= 0:
        who = ("id", scenario_like.robots[event.robot].id)
    elif event.robot_type:
        who = ("type", event.robot_type)
    elif event.any_robot:
        who = ("any", "")
    else:
        who = ("", "")
    passage: tuple[str, ...] = ()
    if event.passage >= 0:
        p = scenario_like.passages[event.passage]
        passage = tuple(sorted((sectors[p.a].id, sectors[p.b].id)))
    cut = tuple(sorted(sectors[k].id for k in event.sectors))
    return (event.time_dist, event.time_s, event.time_params, event.kind, who, passage, cut,
            event.duration_s, event.range_factor)


def canonical_events(events, scenario_like) -> tuple[Event, ...]:
    """``events`` sorted by :func:`event_sort_key`."""
    return tuple(sorted(events, key=lambda e: event_sort_key(e, scenario_like)))


def load_events(path: str | Path) -> list[dict]:
    """Read an events file (``ctaf-events/1``): its raw ``[[events]]`` tables.

    The file holds an optional ``format = "ctaf-events/1"`` and ``[[events]]``
    tables as in a scenario; any other top-level key is an error.
    """
    src = str(path)
    top = _Reader(src, read_toml(path, "events file"), "")
    fmt = top.get("format", str, EVENTS_FORMAT)
    if fmt != EVENTS_FORMAT:
        top.fail("format", f"unsupported version {fmt!r} (this ctaf reads {EVENTS_FORMAT!r})")
    tables = top.get("events", list, [])
    check_limit("events", len(tables), src, "events")
    for i, table in enumerate(tables):
        if not isinstance(table, dict):
            raise InputError(src, f"events[{i}]", "must be a table ([[events]])")
    top.finish()
    return tables


def with_events(scenario: Scenario, path: str | Path) -> Scenario:
    """``scenario`` plus the events of the file at ``path``, checked against its team and map."""
    tables = load_events(path)
    added = parse_events(str(path), tables, scenario, label_prefix=f"{Path(path).name}:")
    return replace(scenario, events=canonical_events(scenario.events + added, scenario))


def _sector_id(sector: Sector) -> str:
    return sector.id


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate parsed TOML ``data`` (from file ``source``) into a :class:`Scenario`."""
    top = _Reader(source, data, "")
    fmt = top.get("format", str)
    if fmt != FORMAT:
        top.fail("format", f"unsupported version {fmt!r} (this ctaf reads {FORMAT!r})")
    name = top.get("name", str)
    if not name.strip():
        top.fail("name", "must not be empty")
    description = top.get("description", str, "")

    mission = _Reader(source, top.get("mission", dict), "mission")
    time_limit = mission.get("time_limit_s", float, **_rule("mission.time_limit_s"))
    horizon = mission.get("planning_horizon", int, 5, positive=True)
    default_search = mission.get("search_time_s", float, 120.0, positive=True)
    stay_time = mission.get("stay_time_s", float, 30.0, positive=True)
    homing_margin = mission.get("homing_margin", float, 0.0, nonnegative=True)
    mission.finish()

    sectors: list[Sector] = []
    index_of: dict[str, int] = {}
    for r in _table_list(top, "sectors", True):
        sid = r.get("id", str)
        if sid in index_of:
            r.fail("id", f"duplicate sector id {sid!r}")
        pos = r.vector("position_m")
        terrain = r.choice("terrain", TERRAINS)
        ext_raw = r.get("extent_m", list, None)
        if ext_raw is None:
            extent = (tuple(v - 1.0 for v in pos), tuple(v + 1.0 for v in pos))
        else:
            ok = (len(ext_raw) == 2 and all(isinstance(c, list) and len(c) == 3 for c in ext_raw)
                  and all(_number(v) and math.isfinite(v) for c in ext_raw for v in c))
            if not ok:
                r.fail("extent_m", "must be [[xmin, ymin, zmin], [xmax, ymax, zmax]] "
                       "(finite numbers)")
            lo, hi = (tuple(float(v) for v in c) for c in ext_raw)
            if any(a > b for a, b in zip(lo, hi)):
                r.fail("extent_m", "min corner must not exceed max corner")
            extent = (lo, hi)
        count = r.get("artifacts", int, None, nonnegative=True)
        prob = r.get("artifact_probability", float, None, unit_interval=True)
        if count is not None and prob is not None:
            r.fail("artifacts", "give either artifacts or artifact_probability, not both")
        if count is None and prob is None:
            count = 0
        search = r.get("search_time_s", float, default_search, positive=True)
        r.finish()
        index_of[sid] = len(sectors)
        sectors.append(Sector(sid, len(sectors), pos, terrain, extent, count, prob, search))
    if len(sectors) < 2:
        top.fail("sectors", "need at least 2 sectors")
    # Sectors are indexed in id order, passages by their sector ids, so that results
    # do not depend on the order the file lists them in.
    sectors = [replace(sec, index=k) for k, sec in enumerate(sorted(sectors, key=_sector_id))]
    index_of = {sec.id: sec.index for sec in sectors}

    passages: list[Passage] = []
    seen_pairs: set[tuple[int, int]] = set()
    for r in _table_list(top, "passages", True):
        between = r.get("between", list)
        if len(between) != 2 or not all(isinstance(b, str) for b in between):
            r.fail("between", "must be two sector ids")
        for b in between:
            if b not in index_of:
                r.fail("between", f"unknown sector {b!r}")
        a, b = index_of[between[0]], index_of[between[1]]
        if a == b:
            r.fail("between", "a passage must join two different sectors")
        pair = (min(a, b), max(a, b))
        if pair in seen_pairs:
            r.fail("between", f"duplicate passage {between[0]}-{between[1]}")
        seen_pairs.add(pair)
        dist = math.dist(sectors[a].position, sectors[b].position)
        length = r.get("length_m", float, max(dist, 1.0), positive=True)
        vis = r.get("visibility_cost", float, 1.0, nonnegative=True)
        hazard = Hazard.make("none")
        if "hazard" in r.table:
            h = _Reader(source, r.get("hazard", dict), r.path("hazard"))
            htype = h.choice("type", tuple(t for t in HAZARD_TYPES if t != "none"))
            params = {}
            for key in HAZARD_PARAMETERS[htype]:
                if key in h.table:
                    unit = key == "density"
                    params[key] = h.get(key, float, unit_interval=unit, positive=not unit)
            h.finish()
            hazard = Hazard.make(htype, **params)
        r.finish()
        passages.append(Passage(len(passages), min(a, b), max(a, b), length, hazard, vis))
    passages = [replace(p, index=k) for k, p in enumerate(sorted(passages, key=lambda p: (
        sectors[p.a].id, sectors[p.b].id)))]

    base = _Reader(source, top.get("base", dict), "base")
    base_id = base.get("sector", str)
    if base_id not in index_of:
        base.fail("sector", f"unknown sector {base_id!r}")
    base_sector = index_of[base_id]
    base_pos = base.vector("position_m", sectors[base_sector].position)
    base.finish()

    c = _Reader(source, top.get("comms", dict, {}), "comms")
    defaults = CommsSpec()
    model = c.choice("model", COMMS_MODELS, "geometric")
    for key in sorted(c.table):
        unused = comms_field_unused(model, key)
        if unused:
            c.fail(key, unused)
    comms = CommsSpec(
        model=model,
        range_m=c.get("range_m", float, defaults.range_m, **_rule("comms.range_m")),
        line_of_sight=c.get("line_of_sight", bool, True),
        tx_power_dbm=c.get("tx_power_dbm", float, defaults.tx_power_dbm),
        noise_floor_dbm=c.get("noise_floor_dbm", float, defaults.noise_floor_dbm),
        max_range_m=c.get("max_range_m", float, defaults.max_range_m, positive=True),
        max_visibility_cost=c.get("max_visibility_cost", float, defaults.max_visibility_cost,
                                  nonnegative=True),
        hop_bonus_m=c.get("hop_bonus_m", float, defaults.hop_bonus_m, nonnegative=True),
        scale=c.get("scale", float, defaults.scale, positive=True),
        fading_exponent=c.get("fading_exponent", float, defaults.fading_exponent,
                              nonnegative=True),
        packet_bytes=c.get("packet_bytes", int, defaults.packet_bytes, positive=True),
        fading_variance_db2=c.get("fading_variance_db2", float, defaults.fading_variance_db2,
                                  nonnegative=True),
        relays=_relay_sectors(c, index_of),
    )
    c.finish()

    sup = _Reader(source, top.get("supervisor", dict, {}), "supervisor")
    capacity = sup.get("capacity", int, 1, **_rule("supervisor.capacity"))
    command_s = sup.get("command_time_s", float, 0.0, **_rule("supervisor.command_time_s"))
    sup.finish()

    autonomy = _Reader(source, top.get("autonomy", dict, {}), "autonomy")
    gap = autonomy.get("gap", float, 1.0)
    if not AUTONOMY_GAP_RANGE[0] <= gap <= AUTONOMY_GAP_RANGE[1]:
        autonomy.fail("gap", "must be within [{:g}, {:g}], got {:g}".format(
            *AUTONOMY_GAP_RANGE, gap))
    autonomy.finish()

    det = _Reader(source, top.get("detection", dict, {}), "detection")
    pass_p = det.get("pass_probability", float, 0.3, **_rule("detection.pass_probability"))
    search_p = det.get("search_probability", float, 0.9,
                       **_rule("detection.search_probability"))
    det.finish()

    robots: list[RobotSpec] = []
    ids: set[str] = set()
    for r in _table_list(top, "robots", True):
        robots.append(parse_robot(source, r, ids))
    if not robots:
        top.fail("robots", "the team needs at least one robot")
    event_tables = top.get("events", list, [])
    check_limit("events", len(event_tables), source, "events")
    top.finish()

    scenario = Scenario(name=name, description=description, source=source,
                        sectors=tuple(sectors), passages=tuple(passages),
                        base_sector=base_sector, base_position=base_pos, comms=comms,
                        supervisor_capacity=capacity, pass_detection=pass_p,
                        search_detection=search_p, robots=tuple(robots),
                        time_limit_s=time_limit, planning_horizon=horizon,
                        stay_time_s=stay_time, events=(),
                        supervisor_command_s=command_s, homing_margin=homing_margin,
                        autonomy_gap=gap)
    return replace(scenario, events=parse_events(source, event_tables, scenario))
