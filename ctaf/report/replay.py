"""The mission replay: an episode log (JSONL) and its scenario in, a timeline out.

An episode log is what ``ctaf simulate --log DIR`` writes (``ctaf.sim.world.write_log``):
one JSON object per line, ``{"t", "robot", "action", "outcome", ...}``, opening with
an ``episode`` header and closing with ``end``. :func:`load_replay` checks every line
(a bad one is an :class:`InputError` naming the file and the line) and turns the log
into a compact, JSON-ready timeline: per robot its motion segments, actions, status
changes and finds; the team's reports; the supervisor's guiding and queue intervals;
timed events; radio coverage per comms condition. :func:`write_replay` writes it as a
self-contained HTML page (``ctaf.report.page``) or an animation (``ctaf.report.animation``).

Positions are top-view map coordinates in metres (sector ``position`` x, y). A move
runs in a straight line from its sector to the next between ``begin`` and ``until``;
a guided move first holds for the supervisor's ``command_time_s``. A failed crossing
ends at the passage's midpoint (the robot is lost there); a robot that loses its
mobility stops where it is.
"""

from __future__ import annotations

import json
import math
import shutil
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from types import SimpleNamespace

from ctaf.capability.model import ROBOT_TYPES
from ctaf.errors import InputError
from ctaf.validation import read_bytes
from ctaf.world.scenario import (Scenario, builtin_names, canonical_events, load_events,
                                 load_scenario, parse_events)

OUTPUT_KINDS = {".html": "html", ".htm": "html", ".gif": "gif", ".mp4": "mp4"}
BEGIN_KINDS = ("stay", "frontier", "guided", "search", "drop-relay")
MAP_EVENTS = ("comms_outage", "collapse")
ROBOT_ACTIONS = ("deploy", "begin", "search", "stay", "supervisor", "drop-relay")
HINT = "is it an episode log from `ctaf simulate --log DIR`?"
HAZARD_WORDS = {"none": "a plain passage", "stairs": "stairs", "rubble": "rubble",
                "shaft": "a vertical shaft", "passage": "a narrow passage", "slope": "a slope"}


@dataclass
class Replay:
    """A checked log with its scenario: ``timeline`` is what the page draws."""

    timeline: dict
    scenario: Scenario
    log_path: str

    @property
    def duration(self) -> float:
        return self.timeline["duration"]


# ---------------------------------------------------------------------------
# Reading and checking the log
# ---------------------------------------------------------------------------
def read_log(path: str | Path) -> list[tuple[int, dict]]:
    """The log's entries with their line numbers; one bad line is an InputError."""
    src = str(path)
    raw = read_bytes(path, "log file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(src, "file", f"not a text file; {HINT}") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not any(line.strip() for line in lines):
        raise InputError(src, "line 1", f"empty log; {HINT}")
    entries = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            last = n == len(lines) and not text.endswith("\n")
            why = "truncated line (the log was cut off)" if last else \
                f"not JSON ({exc.msg} at column {exc.colno}); {HINT}"
            raise InputError(src, f"line {n}", why) from None
        if not isinstance(entry, dict):
            raise InputError(src, f"line {n}", f"not a JSON object; {HINT}")
        _check_common(src, n, entry)
        entries.append((n, entry))
    return entries


def _check_common(src: str, n: int, entry: dict) -> None:
    for key, kind, name in (("t", (int, float), "number"), ("robot", str, "string"),
                            ("action", str, "string"), ("outcome", str, "string")):
        if key not in entry:
            raise InputError(src, f"line {n}.{key}", f"missing; {HINT}")
        value = entry[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            raise InputError(src, f"line {n}.{key}", f"must be a {name}, got {value!r}")
    if not math.isfinite(entry["t"]) or entry["t"] < 0:
        raise InputError(src, f"line {n}.t", f"must be a finite time >= 0, got {entry['t']!r}")


def _number(src: str, n: int, entry: dict, key: str, integer: bool = False,
            lo: float = 0.0) -> float:
    value = entry.get(key)
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(value) or value < lo:
        what = "an integer" if integer else "a number"
        raise InputError(src, f"line {n}.{key}", f"must be {what} >= {lo:g}, got {value!r}")
    return value


def _header(src: str, entries: list[tuple[int, dict]]) -> dict:
    n, head = entries[0]
    if head["action"] != "episode":
        raise InputError(src, f"line {n}", f"missing the episode header (first entry is "
                         f"{head['action']!r}); {HINT}")
    robots = head.get("robots")
    if not isinstance(robots, dict) or not robots:
        raise InputError(src, f"line {n}.robots", "must be a non-empty {id: type} table")
    for rid, rtype in robots.items():
        if rtype not in ROBOT_TYPES:
            raise InputError(src, f"line {n}.robots.{rid}",
                             f"unknown robot type {rtype!r} (choose from {', '.join(ROBOT_TYPES)})")
    for key in ("scenario", "policy"):
        if not isinstance(head.get(key), str):
            raise InputError(src, f"line {n}.{key}", "missing (a string)")
    return head


def _load_map(spec: str | Path) -> Scenario:
    """A scenario file, a built-in name, or a SubT ``.dot`` world (imported on the fly)."""
    if str(spec).endswith(".dot") and Path(spec).is_file():
        from ctaf.world.scenario import parse_scenario
        from ctaf.world.subt import import_subt
        data, _ = import_subt(spec)
        return parse_scenario(data, str(spec))
    return load_scenario(spec)


def _scenario_for(src: str, head: dict, given: str | None) -> Scenario:
    """The scenario named by ``--scenario``, else by the header (path, else built-in name)."""
    if given is not None:
        scenario = _load_map(given)
    else:
        path = Path(head["scenario"])
        candidates = [path] if path.is_absolute() else [path, Path(src).parent / path]
        found = next((c for c in candidates if c.is_file()), None)
        if found is not None:
            scenario = _load_map(found)
        elif head["outcome"] in builtin_names():
            scenario = load_scenario(head["outcome"])
        else:
            raise InputError(src, "line 1.scenario", f"scenario file {head['scenario']} not "
                             "found (give it with --scenario)")
    return scenario


def _add_events(scenario: Scenario, robots: dict, paths) -> Scenario:
    """The scenario with its and the events files' map events (outages, collapses).

    The files are checked against the log's team; robot events are left out, as the
    log names the robot they struck and their indices would mix two teams.
    """
    events = scenario.events
    team = SimpleNamespace(robots=tuple(SimpleNamespace(id=rid, type=rtype)
                                        for rid, rtype in robots.items()),
                           sectors=scenario.sectors, passages=scenario.passages)
    for path in paths or ():
        events += parse_events(str(path), load_events(path), team,
                               label_prefix=f"{Path(path).name}:")
    kept = [e for e in events if e.kind in MAP_EVENTS]
    return replace(scenario, events=canonical_events(kept, team))


# ---------------------------------------------------------------------------
# The timeline
# ---------------------------------------------------------------------------
def _r(x: float) -> float:
    return round(float(x), 3)


class _Robot:
    """One robot's timeline while the log is read."""

    def __init__(self, rid: str, rtype: str, base: str, start: tuple[float, float]):
        self.id, self.type, self.start = rid, rtype, start
        self.last_at = base              # the sector it is in (or leaving)
        self.blind: float | None = None  # when its sensors failed
        self.segs: list[list] = []       # [t0, t1, x0, y0, x1, y1, act]
        self.acts: list[str] = []
        self.status: list[list] = [[0.0, "pending", "not deployed"]]
        self.found: list[list] = [[0.0, 0, 0]]
        self.history: list[list] = []
        self.n_found = self.carrying = 0
        self.move: tuple | None = None   # (at, to, kind) of the move under way

    def act(self, label: str) -> int:
        if not self.acts or self.acts[-1] != label:
            self.acts.append(label)
        return len(self.acts) - 1

    def seg(self, t0, t1, p0, p1, label) -> None:
        self.segs.append([_r(t0), _r(max(t0, t1)), _r(p0[0]), _r(p0[1]), _r(p1[0]), _r(p1[1]),
                          self.act(label)])

    def at(self, t: float) -> tuple[float, float]:
        return segment_position(self.segs, self.start, t)

    def cut(self, t: float) -> None:
        """End the action under way at ``t`` where the robot is then (later parts dropped)."""
        while self.segs and self.segs[-1][0] > t:
            self.segs.pop()
        if self.segs and self.segs[-1][0] <= t < self.segs[-1][1]:
            x, y = self.at(t)
            self.segs[-1][1:6] = [_r(t), self.segs[-1][2], self.segs[-1][3], _r(x), _r(y)]

    def set_status(self, t: float, code: str, text: str) -> None:
        self.status.append([_r(t), code, text])

    def count(self, t: float) -> None:
        self.found.append([_r(t), self.n_found, self.carrying])

    def as_dict(self) -> dict:
        return {"id": self.id, "type": self.type, "start": [_r(self.start[0]), _r(self.start[1])],
                "segs": self.segs, "acts": self.acts, "status": self.status,
                "found": self.found, "history": self.history, "blind": self.blind}


def segment_position(segs: list[list], start, t: float) -> tuple[float, float]:
    """Position at time ``t`` along segments ``[t0, t1, x0, y0, x1, y1, ...]`` (sorted by t0)."""
    lo, hi, k = 0, len(segs) - 1, -1
    while lo <= hi:
        mid = (lo + hi) // 2
        if segs[mid][0] <= t:
            k, lo = mid, mid + 1
        else:
            hi = mid - 1
    if k < 0:
        return float(start[0]), float(start[1])
    t0, t1, x0, y0, x1, y1 = segs[k][:6]
    if t >= t1 or t1 <= t0:
        return float(x1), float(y1)
    f = (t - t0) / (t1 - t0)
    return x0 + f * (x1 - x0), y0 + f * (y1 - y0)


def position_at(timeline: dict, robot: str, t: float) -> tuple[float, float]:
    """Robot ``robot``'s map position (x, y metres) at mission time ``t`` (clamped)."""
    t = min(max(t, 0.0), timeline["duration"])
    for r in timeline["robots"]:
        if r["id"] == robot:
            return segment_position(r["segs"], r["start"], t)
    raise KeyError(robot)


def _describe(entry: dict) -> str:
    extra = {k: v for k, v in entry.items() if k not in ("t", "robot", "action", "outcome")}
    action, outcome = entry["action"], entry["outcome"]
    if action == "begin":
        where = entry.get("at", "?") if entry.get("to") == entry.get("at") else \
            f"{entry.get('at', '?')} → {entry.get('to', '?')}"
        return f"begin {outcome} {where} until {entry.get('until', '?')} s"
    text = f"{action}: {outcome}"
    if extra:
        text += " (" + ", ".join(f"{k}={json.dumps(v)}" for k, v in extra.items()) + ")"
    return text


class _Builder:
    """Turns checked entries into the timeline (one pass over the log)."""

    def __init__(self, src: str, scenario: Scenario, head: dict):
        from ctaf.world.comms import CommsModel
        self.src, self.scenario, self.log_name = src, scenario, head["outcome"]
        self.sector = {s.id: s for s in scenario.sectors}
        self.passage = {}
        for p in scenario.passages:
            self.passage[(p.a, p.b)] = self.passage[(p.b, p.a)] = p
        base = scenario.sectors[scenario.base_sector]
        self.base_xy = base.position[:2]
        self.robots = {rid: _Robot(rid, rtype, base.id, self.base_xy)
                       for rid, rtype in head["robots"].items()}
        self.comms = CommsModel(scenario)
        self.conditions = {(0, 0): 0}  # (comms condition, dropped relays) -> radio set
        self.condition, self.relay_mask = 0, 0
        self.radio_sets = [self.comms.in_comms_sectors(0)]
        self.radio_changes = [[0.0, 0]]
        self.relays: list[list] = []  # [t, sector index, robot] per relay dropped
        self.outages: list[list] = []
        self.collapses: list[list] = []
        self.explore: list[list] = []
        self.explored: dict[int, int] = {}
        self.events: list[list] = []
        self.reports: list[list] = []
        self.links: list[list] = []
        self.guiding: list[list] = []   # [t0, t1, robot, target]
        self.queued: list[list] = []    # [t0, t1, robot]
        self.open_guiding: dict[str, list] = {}
        self.open_queue: dict[str, list] = {}
        self.used_events: set[int] = set()
        self.end: dict | None = None

    # -- helpers ------------------------------------------------------------
    def xy(self, n: int, key: str, entry: dict) -> tuple[float, float]:
        sid = entry.get(key)
        if not isinstance(sid, str) or sid not in self.sector:
            raise InputError(self.src, f"line {n}.{key}",
                             f"unknown sector {sid!r} in scenario {self.scenario.name}"
                             + (f" (the log is of scenario {self.log_name!r})"
                                if self.log_name != self.scenario.name else ""))
        return self.sector[sid].position[:2]

    def visit(self, t: float, sid: str, level: int) -> None:
        i = self.sector[sid].index
        if self.explored.get(i, 0) < level:
            self.explored[i] = level
            self.explore.append([_r(t), i, level])

    def close_supervisor(self, rid: str, t: float) -> None:
        for table in (self.open_guiding, self.open_queue):
            interval = table.pop(rid, None)
            if interval is not None:
                interval[1] = _r(t)

    def match_event(self, kind: str, t: float):
        """The scenario event a logged ``event:kind`` at ``t`` most likely is (or None)."""
        for k, e in enumerate(self.scenario.events):
            if k in self.used_events or e.kind != kind:
                continue
            if e.time_dist == "fixed" and abs(e.time_s - t) > 1e-3:
                continue
            if e.time_dist == "uniform" and not \
                    e.time_params[0] - 1e-3 <= t <= e.time_params[1] + 1e-3:
                continue
            self.used_events.add(k)
            return e
        return None

    def stop(self, robot: _Robot, t: float, code: str, text: str) -> None:
        robot.cut(t)
        robot.move = None
        robot.set_status(t, code, text)
        self.close_supervisor(robot.id, t)

    # -- entries ------------------------------------------------------------
    def robot_of(self, n: int, entry: dict) -> _Robot:
        rid = entry["robot"]
        if rid not in self.robots:
            raise InputError(self.src, f"line {n}.robot", f"unknown robot {rid!r} (the header "
                             f"lists {', '.join(self.robots)})")
        return self.robots[rid]

    def add(self, n: int, entry: dict) -> None:
        action, t = entry["action"], float(entry["t"])
        if self.end is not None:
            raise InputError(self.src, f"line {n}", "entry after the `end` entry")
        if action == "episode":
            raise InputError(self.src, f"line {n}", "a second episode header (one episode per log)")
        robot = None
        if entry["robot"] != "-" or action in ROBOT_ACTIONS or "->" in action \
                or action.startswith("rate:"):
            robot = self.robot_of(n, entry)
            robot.history.append([_r(t), _describe(entry)])
        if action == "deploy":
            robot.set_status(t, "ok", "operating")
            self.visit(t, self.scenario.sectors[self.scenario.base_sector].id, 1)
        elif action == "begin":
            self.begin(n, entry, robot, t)
        elif "->" in action:
            self.finish_move(n, entry, robot, t, action)
        elif action == "search":
            found = entry["outcome"].split()
            if len(found) != 2 or found[0] != "found" or not found[1].isdigit():
                raise InputError(self.src, f"line {n}.outcome", f"expected 'found N', got "
                                 f"{entry['outcome']!r}")
            robot.cut(t)
            robot.n_found += int(found[1])
            robot.carrying += int(found[1])
            robot.count(t)
            self.visit(t, robot.last_at, 2)
        elif action == "stay":
            robot.cut(t)
        elif action == "drop-relay":
            self.drop_relay(n, entry, robot, t)
        elif action == "supervisor":
            self.supervisor(n, entry, robot, t)
        elif action == "report":
            self.report(n, entry, t)
        elif action == "end":
            self.end = {"t": t, "reason": entry["outcome"],
                        "reward": int(_number(self.src, n, entry, "reward", integer=True)),
                        "failures": int(_number(self.src, n, entry, "failures", integer=True))}
        elif action.startswith("event:") or action.startswith("rate:"):
            self.event(n, entry, robot, t, action)
        else:
            raise InputError(self.src, f"line {n}.action", f"unknown action {action!r}; {HINT}")

    def begin(self, n: int, entry: dict, robot: _Robot, t: float) -> None:
        kind = entry["outcome"]
        if kind not in BEGIN_KINDS:
            raise InputError(self.src, f"line {n}.outcome",
                             f"unknown action kind {kind!r} (choose from {', '.join(BEGIN_KINDS)})")
        p0, p1 = self.xy(n, "at", entry), self.xy(n, "to", entry)
        until = _number(self.src, n, entry, "until")
        if until < t - 1e-6:
            raise InputError(self.src, f"line {n}.until", f"ends ({until}) before it begins ({t})")
        robot.cut(t)
        robot.last_at = at = entry["at"]
        to = entry["to"]
        if kind == "stay":
            robot.seg(t, until, p0, p0, "stay (hold)" if robot.id not in self.open_guiding
                      else "stay (no target)")
            if robot.id in self.open_guiding:  # a guided move without a passage: freed at once
                self.close_supervisor(robot.id, t)
        elif kind == "search":
            robot.seg(t, until, p0, p0, f"search {at}")
        elif kind == "drop-relay":
            robot.seg(t, until, p0, p0, f"drop a relay in {at}")
        elif kind == "frontier":
            robot.seg(t, until, p0, p1, f"frontier → {to}")
            robot.move = (at, to, kind)
        else:
            command = min(self.scenario.supervisor_command_s, until - t)
            if command > 0:
                robot.seg(t, t + command, p0, p0, f"guided → {to}: awaiting waypoints")
            robot.seg(t + command, until, p0, p1, f"guided → {to}")
            robot.move = (at, to, kind)
            if robot.id in self.open_guiding:
                self.open_guiding[robot.id][3] = to

    def finish_move(self, n: int, entry: dict, robot: _Robot, t: float, action: str) -> None:
        name, _, target = action.partition("->")
        if name not in ("frontier", "guided") or target not in self.sector:
            raise InputError(self.src, f"line {n}.action", f"unknown move {action!r}")
        outcome = entry["outcome"]
        if outcome not in ("arrived", "failed"):
            raise InputError(self.src, f"line {n}.outcome",
                             f"expected arrived or failed, got {outcome!r}")
        move, robot.move = robot.move, None
        if name == "guided":
            self.close_supervisor(robot.id, t)
        if outcome == "arrived":
            robot.cut(t)
            robot.last_at = target
            self.visit(t, target, 1)
            return
        at = move[0] if move else robot.last_at
        a, b = self.sector[at], self.sector[target]
        passage = self.passage.get((a.index, b.index))
        hazard = passage.hazard.type if passage is not None else "none"
        what = HAZARD_WORDS.get(hazard, hazard)
        mid = ((a.position[0] + b.position[0]) / 2, (a.position[1] + b.position[1]) / 2)
        if move is not None and robot.segs:  # the crossing ends on the passage: lost there
            seg = robot.segs[-1]
            seg[1] = max(seg[0], min(seg[1], _r(t)))
            seg[4], seg[5] = _r(mid[0]), _r(mid[1])
        lost = robot.carrying
        robot.carrying = 0
        robot.count(t)
        text = f"lost crossing {what} ({at}–{target}, {name})"
        robot.set_status(t, "lost", text + (f"; {lost} artifact(s) lost with it" if lost else ""))
        self.events.append([_r(t), "loss", f"{robot.id} {text}"])

    def supervisor(self, n: int, entry: dict, robot: _Robot, t: float) -> None:
        outcome = entry["outcome"]
        if outcome == "queued":
            self.open_queue[robot.id] = interval = [_r(t), None, robot.id]
            self.queued.append(interval)
        elif outcome == "guiding":
            queued = self.open_queue.pop(robot.id, None)
            if queued is not None:
                queued[1] = _r(t)
            self.open_guiding[robot.id] = interval = [_r(t), None, robot.id, ""]
            self.guiding.append(interval)
        else:
            raise InputError(self.src, f"line {n}.outcome",
                             f"expected queued or guiding, got {outcome!r}")

    def report(self, n: int, entry: dict, t: float) -> None:
        by = entry.get("by")
        if not isinstance(by, dict):
            raise InputError(self.src, f"line {n}.by", "must be a {robot id: artifacts} table")
        total = int(_number(self.src, n, entry, "total", integer=True))
        parts = []
        for rid, count in by.items():
            if rid not in self.robots:
                raise InputError(self.src, f"line {n}.by.{rid}", f"unknown robot {rid!r}")
            if isinstance(count, bool) or not isinstance(count, int) or count < 0:
                raise InputError(self.src, f"line {n}.by.{rid}", f"must be a count, got {count!r}")
            robot = self.robots[rid]
            if count > robot.carrying:  # found on the way through (the log names search finds)
                robot.n_found += count - robot.carrying
            robot.carrying = 0
            robot.count(t)
            robot.history.append([_r(t), f"reported {count} artifact(s) to the base"])
            x, y = robot.at(t)
            self.links.append([_r(t), rid, _r(x), _r(y)])
            parts.append(f"{rid}: {count}")
        self.reports.append([_r(t), total])
        self.events.append([_r(t), "report", f"report {entry['outcome']} ({', '.join(parts)}); "
                            f"total {total}"])

    def radio(self, t: float, factor: float, sectors: tuple[int, ...]) -> None:
        self.condition = self.comms.condition(factor, sectors)
        self.radio_change(t)

    def radio_change(self, t: float) -> None:
        """The radio range from ``t``: the base's under the current condition, extended
        through the relays dropped so far (as the rules count them)."""
        from ctaf.world.comms import connected_sectors
        key = (self.condition, self.relay_mask)
        if key not in self.conditions:
            self.conditions[key] = len(self.radio_sets)
            links, base = self.comms.tables(self.condition)
            reach = connected_sectors(links, base, self.relay_mask)
            self.radio_sets.append([i for i in range(self.comms.n) if reach >> i & 1])
        self.radio_changes.append([_r(t), self.conditions[key]])

    def drop_relay(self, n: int, entry: dict, robot: _Robot, t: float) -> None:
        if entry["outcome"] not in ("placed", "not placed"):
            raise InputError(self.src, f"line {n}.outcome",
                             f"expected placed or not placed, got {entry['outcome']!r}")
        robot.cut(t)
        if entry["outcome"] == "placed":
            self.xy(n, "at", entry)
            sector = self.sector[entry["at"]].index
            self.relays.append([_r(t), sector, robot.id])
            self.relay_mask |= 1 << sector
            self.radio_change(t)
            self.events.append([_r(t), "event", f"{robot.id} dropped a relay in {entry['at']}"])

    def event(self, n: int, entry: dict, robot: _Robot | None, t: float, action: str) -> None:
        kind = action.partition(":")[2]
        who = robot.id if robot is not None else entry["outcome"]
        random = action.startswith("rate:")
        text = kind.replace("_", " ")
        if kind == "comms_outage" and "range_factor" in entry:  # the log says it all
            index = {sec.id: sec.index for sec in self.scenario.sectors}
            cut_ids = [x for x in entry.get("sectors", []) if x in index]
            cut = ", ".join(cut_ids)
            text = f"comms outage for {entry.get('duration_s', 0):g} s (range × " \
                f"{entry['range_factor']:g}" + (f"; cut off: {cut})" if cut else ")")
            self.radio(t, entry["range_factor"], tuple(sorted(index[x] for x in cut_ids)))
            for o in self.outages:
                if o[1] is None:
                    o[1] = _r(t)
            self.outages.append([_r(t), None, text])
        elif kind == "comms_outage":
            e = self.match_event(kind, t)
            if e is not None:
                cut = ", ".join(self.scenario.sectors[i].id for i in e.sectors)
                text = f"comms outage for {e.duration_s:g} s (range × {e.range_factor:g}" + \
                    (f"; cut off: {cut})" if cut else ")")
                self.radio(t, e.range_factor, e.sectors)
            else:
                text = "comms outage (its parameters are not in the scenario: nominal " \
                       "coverage shown; pass --events FILE)"
                self.condition = 0
                self.radio_change(t)
            for o in self.outages:
                if o[1] is None:
                    o[1] = _r(t)
            self.outages.append([_r(t), None, text])
        elif kind == "comms_restored":
            self.condition = 0
            self.radio_change(t)
            for o in self.outages:
                if o[1] is None:
                    o[1] = _r(t)
        elif kind == "collapse" and "passage" in entry:
            a, b = entry["passage"]
            index = {sec.id: sec.index for sec in self.scenario.sectors}
            pair = (min(index[a], index[b]), max(index[a], index[b])) \
                if a in index and b in index else None
            match = [p.index for p in self.scenario.passages if (p.a, p.b) == pair]
            text = f"collapse of passage {a}–{b}"
            if match:
                self.collapses.append([_r(t), match[0]])
        elif kind == "collapse":
            e = self.match_event(kind, t)
            if e is not None:
                p = self.scenario.passages[e.passage]
                a, b = self.scenario.sectors[p.a].id, self.scenario.sectors[p.b].id
                text = f"collapse of passage {a}–{b}"
                self.collapses.append([_r(t), p.index])
        elif robot is not None and kind in ("perception_failure", "mobility_failure"):
            text = ("random " if random else "") + f"{text}: {robot.id}"
            if kind == "perception_failure":
                robot.blind = _r(t) if robot.blind is None else robot.blind
            else:
                self.stop(robot, t, "immobile", "immobile (mobility failure)")
        elif kind == "battery" and robot is not None:
            if robot.status[-1][1] != "ok":  # already stopped: the landing changes nothing
                return
            docked = entry["outcome"] == "docked"
            lost = 0 if docked else robot.carrying
            robot.carrying -= lost
            robot.count(t)
            self.stop(robot, t, "docked" if docked else "lost",
                      "battery out: landed at the base" if docked else
                      "battery out: lost away from the base"
                      + (f"; {lost} artifact(s) lost with it" if lost else ""))
            text = f"battery out: {robot.id} {'docked' if docked else 'lost'}"
        elif who != "-":
            text += f": {who}"
        self.events.append([_r(t), "event", text])

    def timeline(self, head: dict, log_path: str) -> dict:
        end = self.end
        duration = end["t"]
        for interval in self.guiding + self.queued + self.outages:
            if interval[1] is None:
                interval[1] = _r(duration)
        sc = self.scenario
        sectors = [[s.id, _r(s.position[0]), _r(s.position[1]), s.terrain] for s in sc.sectors]
        passages = []
        for p in sc.passages:
            h = p.hazard
            detail = ", ".join(f"{k} {v:g}" for k, v in h.params)
            passages.append([p.a, p.b, h.type, f"{h.type} ({detail})" if detail else h.type])
        return {
            "format": "ctaf-replay/1",
            "log": Path(log_path).name, "scenario": sc.name, "source": sc.source,
            "policy": head["policy"], "duration": _r(duration), "time_limit": sc.time_limit_s,
            "end": end, "command_time": sc.supervisor_command_s,
            "map": {"sectors": sectors, "passages": passages, "base_sector": sc.base_sector,
                    "base": [_r(sc.base_position[0]), _r(sc.base_position[1])]},
            "radio": {"sets": self.radio_sets, "changes": self.radio_changes,
                      "outages": self.outages, "model": sc.comms.model},
            "collapses": self.collapses, "explore": self.explore, "relays": self.relays,
            "robots": [r.as_dict() for r in self.robots.values()],
            "reports": self.reports, "links": self.links, "events": self.events,
            "supervisor": {"guiding": self.guiding, "queued": self.queued,
                           "capacity": sc.supervisor_capacity},
        }


def load_replay(log_path: str | Path, scenario: str | None = None,
                events: list[str] | None = None) -> Replay:
    """Read and check an episode log and its scenario; build the replay timeline.

    Args:
        log_path: the episode's JSONL log.
        scenario: a built-in name or a path; default: the header's ``scenario``.
        events: events files the episode ran with (for the outages' coverage).

    Raises:
        InputError: naming the file and the line (or the field) that is wrong.
    """
    src = str(log_path)
    entries = read_log(log_path)
    head = _header(src, entries)
    scen = _add_events(_scenario_for(src, head, scenario), head["robots"], events)
    builder = _Builder(src, scen, head)
    last_t = 0.0
    for n, entry in entries[1:]:
        if entry["t"] < last_t - 1e-9:
            raise InputError(src, f"line {n}.t",
                             f"time goes backwards ({entry['t']} after {last_t})")
        last_t = entry["t"]
        builder.add(n, entry)
    if builder.end is None:
        raise InputError(src, f"line {entries[-1][0] + 1}",
                         "no `end` entry: the log is incomplete (truncated?)")
    if scen.name != head["outcome"]:
        warnings.warn(f"{src}: the log is of scenario {head['outcome']!r}, drawn on "
                      f"{scen.source} ({scen.name!r})")
    return Replay(builder.timeline(head, src), scen, src)


# ---------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------
def ffmpeg_path() -> str | None:
    """An ffmpeg binary: the system's, else the one imageio-ffmpeg ships (None: neither)."""
    found = shutil.which("ffmpeg")
    if found is None:
        try:
            import imageio_ffmpeg
            found = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            return None
    return found


def check_output(path: str | Path, flag: str = "-o") -> str:
    """Check ``path`` before any work: its kind (html, gif, mp4), folder and tools."""
    from ctaf.world.generate import check_output as check_writable
    kind = OUTPUT_KINDS.get(Path(path).suffix.lower())
    if kind is None:
        raise InputError("argument", flag, f"unsupported output {Path(path).name!r} "
                         f"(use .html, .gif or .mp4)")
    check_writable(path, flag)
    if kind == "mp4" and ffmpeg_path() is None:
        raise InputError("argument", flag, "writing .mp4 needs ffmpeg, which is not installed "
                         "(pip install imageio-ffmpeg, or write a .gif instead)")
    return kind


def write_replay(log_path: str | Path, out: str | Path, scenario: str | None = None,
                 events: list[str] | None = None) -> Replay:
    """Write the replay of ``log_path`` to ``out`` (.html page, .gif or .mp4 animation)."""
    kind = check_output(out)
    replay = load_replay(log_path, scenario, events)
    if kind == "html":
        from ctaf.report.page import write_page
        write_page(replay.timeline, out)
    else:
        from ctaf.report.animation import write_animation
        write_animation(replay.timeline, out)
    return replay
