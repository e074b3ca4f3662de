"""Fuzzing every input kind through ``ctaf`` itself (issue 26, part 3).

Hypothesis writes malformed scenario TOML, events files, calibration JSON, SubT
.dot/.sdf pairs, sweep files and argument lists; each case runs in this process
through :func:`ctaf.cli.main` (tests/cli_harness.py) with a time limit (20 s of CPU,
180 s of wall time), and must end in exit 0 or exit 2 with one line: never a
traceback, another exit code or a hang. ``CTAF_FUZZ_CASES`` sets the cases per kind
(default 1000); the draws are derandomized, so CI runs the same cases every time.
Each test prints its counts.
"""

from __future__ import annotations

import copy
import itertools
import json
import os
from collections import Counter
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cli_harness import assert_clean, run_cli
from conftest import MINIMAL, REPO, SUBT_DATA, require
from ctaf.validation import tomllib

CASES = int(os.environ.get("CTAF_FUZZ_CASES", "1000"))
TIMEOUT_S = 20.0
pytestmark = pytest.mark.slow


def fuzz_settings(cases: int = CASES):
    return settings(max_examples=cases, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


class Cases:
    """A scratch folder per kind, the outcome counts and the check of every case."""

    def __init__(self, root: Path, kind: str):
        self.root, self.kind, self.counts = root, kind, Counter()
        self.serial = itertools.count()

    def path(self, name: str) -> Path:
        return self.root / name

    def fresh_dir(self) -> Path:
        return self.root / f"run{next(self.serial)}"

    def run(self, argv: list[str]) -> None:
        outcome = run_cli([str(a) for a in argv], TIMEOUT_S)
        assert_clean(outcome)
        self.counts[outcome.code] += 1

    def report(self) -> None:
        total = sum(self.counts.values())
        print(f"\nfuzz {self.kind}: {total} cases, {self.counts[0]} exit 0, "
              f"{self.counts[2]} exit 2")
        assert total >= CASES


@pytest.fixture
def cases(tmp_path_factory, request, monkeypatch):
    kind = request.node.name.removeprefix("test_fuzz_")
    c = Cases(tmp_path_factory.mktemp(kind), kind)
    monkeypatch.chdir(c.root)  # default outputs (map.png, out/NAME) land here
    (c.root / "min.toml").write_text(MINIMAL)
    yield c
    c.report()


# --- shared strategies -------------------------------------------------------------
NASTY_TEXT = st.sampled_from(["", " ", "../../x", "a/b", "..", ".hidden", "\u00b2", "nan",
                              "-1", "1e999", "a" * 300, "legged:²", "any", "w1", "b", "c",
                              "\u202e", "\\", "con", "x\ty"])
SCALARS = st.one_of(st.booleans(), st.integers(-3, 5), st.integers(-2**70, 2**70),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
                    NASTY_TEXT)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=6)


def corrupt(draw, text: str) -> str:
    """Sometimes cut, splice or garble the serialized text."""
    how = draw(st.sampled_from(["none"] * 6 + ["cut", "insert", "dup_line", "drop_line"]))
    lines = text.splitlines(keepends=True)
    if how == "cut":
        return text[:draw(st.integers(0, len(text)))]
    if how == "insert":
        at = draw(st.integers(0, len(text)))
        return text[:at] + draw(st.text(max_size=8)) + text[at:]
    if how in ("dup_line", "drop_line") and lines:
        k = draw(st.integers(0, len(lines) - 1))
        return "".join(lines[:k] + ([lines[k]] * 2 if how == "dup_line" else []) + lines[k + 1:])
    return text


def leaf_paths(node, prefix=()):
    """Every path into a nested dict/list document."""
    yield prefix
    children = node.items() if isinstance(node, dict) else \
        enumerate(node) if isinstance(node, list) else ()
    for key, child in children:
        yield from leaf_paths(child, prefix + (key,))


def mutate(doc, path, value, delete: bool):
    """A copy of ``doc`` with ``path`` set to ``value`` (or deleted); ``doc`` itself
    when an earlier mutation removed the path."""
    if not path:
        return value
    new = copy.deepcopy(doc)
    node = new
    try:
        for key in path[:-1]:
            node = node[key]
        if delete and isinstance(node, dict):
            node.pop(path[-1])
        else:
            node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        return doc
    return new


def leaf(doc, path):
    """The value at ``path`` (None when it is gone)."""
    try:
        for key in path:
            doc = doc[key]
    except (KeyError, IndexError, TypeError):
        return None
    return doc


def plausible(original, words):
    """A value of the original's kind: often valid, sometimes just out of range."""
    if isinstance(original, bool):
        return st.booleans()
    if isinstance(original, int):
        return st.integers(-1, 4)
    if isinstance(original, float):
        return st.one_of(st.floats(0, 2 * abs(original) + 1), st.floats(-1, 0))
    if isinstance(original, str):
        return st.sampled_from(words + [original])
    return VALUES


@st.composite
def mutated(draw, base, paths, words, values):
    """``base`` with 0-3 mutations, each a plausible or a wild value, or a deletion."""
    doc = base
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.sampled_from(paths))
        wild = draw(st.integers(0, 2)) == 0
        # plausible for the base's value there (an earlier mutation may have left nan)
        value = draw(values if wild else plausible(leaf(base, path), words))
        doc = mutate(doc, path, value, delete=draw(st.integers(0, 5)) == 0)
    return doc


def toml_text(draw, doc) -> str:
    """``doc`` as TOML (a non-table top level is wrapped), sometimes corrupted."""
    try:
        text = tomli_w.dumps(doc if isinstance(doc, dict) else {"value": doc})
    except (TypeError, ValueError):  # a value TOML cannot hold
        text = ""
    return corrupt(draw, text)


# --- 1. scenario TOML ----------------------------------------------------------------
SCENARIO = tomllib.loads(MINIMAL + '''
[supervisor]
capacity = 1
[detection]
pass_probability = 0.3
[[events]]
time_s = 100.0
kind = "comms_outage"
duration_s = 50.0
sectors = ["b"]
[[events]]
time_s = {uniform = [10.0, 20.0]}
kind = "mobility_failure"
robot = "w1"
''')
SCENARIO["passages"][0]["hazard"] = {"type": "stairs", "rise_m": 0.1}
SCENARIO_PATHS = list(leaf_paths(SCENARIO))


SCENARIO_WORDS = ["a", "b", "c", "w1", "tunnel", "urban", "stairs", "rubble", "legged",
                  "wheeled", "geometric", "subt", "comms_outage", "collapse"]


@st.composite
def scenario_texts(draw):
    return toml_text(draw, draw(mutated(SCENARIO, SCENARIO_PATHS, SCENARIO_WORDS, VALUES)))


def test_fuzz_scenario(cases):
    @fuzz_settings()
    @given(scenario_texts(), st.sampled_from([[], ["--team", "legged:2,wheeled:1"],
                                              ["--team", ""]]))
    def case(text, extra):
        path = cases.path("s.toml")
        path.write_text(text)
        cases.run(["scenario", "check", path, *extra])
    case()


# --- 2. events files -------------------------------------------------------------------
TIMES = st.one_of(st.floats(-10, 1e4), VALUES, st.builds(lambda a, b: {"uniform": [a, b]},
                  st.floats(-5, 100), st.floats(-5, 100)),
                  st.builds(lambda m: {"exponential_mean": m}, st.floats(-5, 100)))
SECTOR_IDS = st.sampled_from(["a", "b", "c", "zz", ""])


@st.composite
def event_tables(draw):
    table = {"time_s": draw(TIMES),
             "kind": draw(st.sampled_from(["perception_failure", "mobility_failure",
                                           "comms_outage", "collapse", "flood"]))}
    optional = {
        "robot": st.one_of(st.sampled_from(["w1", "any", "ghost"]), VALUES),
        "type": st.one_of(st.sampled_from(["wheeled", "legged", "boat"]), VALUES),
        "duration_s": st.one_of(st.floats(-5, 500), VALUES),
        "range_factor": st.one_of(st.floats(-1, 2), VALUES),
        "sectors": st.one_of(st.lists(SECTOR_IDS, max_size=3), VALUES,
                             st.lists(st.lists(SECTOR_IDS, max_size=2), max_size=2)),
        "passage": st.one_of(st.lists(SECTOR_IDS, min_size=2, max_size=2), VALUES),
        "colour": VALUES}
    for key in draw(st.sets(st.sampled_from(sorted(optional)), max_size=4)):
        table[key] = draw(optional[key])
    return table


@st.composite
def events_texts(draw):
    doc = {"events": draw(st.lists(event_tables(), max_size=4))}
    if draw(st.booleans()):
        doc["format"] = draw(st.sampled_from(["ctaf-events/1", "ctaf-events/2", 1]))
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.text(max_size=5))] = draw(VALUES)
    return toml_text(draw, doc)


def test_fuzz_events(cases):
    @fuzz_settings()
    @given(events_texts(), st.integers(0, 4))
    def case(text, mode):
        path = cases.path("e.toml")
        path.write_text(text)
        if mode == 0:  # the events also run in the SimPy world
            cases.run(["simulate", cases.path("min.toml"), "--episodes", "1",
                       "--events", path])
        else:
            cases.run(["scenario", "check", cases.path("min.toml"), "--events", path])
    case()


# --- 3. calibration JSON -----------------------------------------------------------------
CALIBRATION = json.loads((REPO / "calibration" / "default.json").read_text())
CALIBRATION_PATHS = list(leaf_paths(CALIBRATION))
JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-5, 50), st.integers(-2**70, 2**70),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=6),
              NASTY_TEXT, st.sampled_from(["stairs", "legged", "rise_m", "collision"])),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=5)


CALIBRATION_WORDS = ["stairs", "rubble", "shaft", "passage", "legged", "wheeled", "flying",
                     "rise_m", "width_m", "collision", "stuck"]


@st.composite
def calibration_texts(draw):
    wild = st.one_of(JSON_VALUES, st.floats(allow_nan=True, allow_infinity=True))
    doc = draw(mutated(CALIBRATION, CALIBRATION_PATHS, CALIBRATION_WORDS, wild))
    text = corrupt(draw, json.dumps(doc))
    return text.encode() if draw(st.integers(0, 19)) else b"\xff\xfe" + text.encode("utf-16")


def test_fuzz_calibration(cases):
    @fuzz_settings()
    @given(calibration_texts(), st.integers(0, 4))
    def case(data, mode):
        path = cases.path("cal.json")
        path.write_bytes(data)
        if mode == 0:  # the table also answers the mission model's questions
            cases.run(["simulate", cases.path("min.toml"), "--episodes", "1",
                       "--calibration", path])
        else:
            cases.run(["calibration", "show", path])
    case()


# --- 4. SubT .dot / .sdf ----------------------------------------------------------------------
TILES = ["Urban Straight", "Urban Bend Right", "Urban 2 Story Lights", "Tunnel Tile 1",
         "Cave Corner 01 Type A", "Urban Stairwell Platform Centered Lights", "Not A Tile"]
ARTIFACTS = ["JanSport Backpack Red", "Gas", "Rescue Randy Sitting", "Black and Decker Cordless Drill"]
POSE = st.one_of(st.tuples(*[st.floats(-200, 200)] * 6).map(lambda t: " ".join(f"{v:g}" for v in t)),
                 st.sampled_from(["", "1 2", "nan 0 0 0 0 0", "1e999 0 0 0 0 0", "a b c d e f"]))


@st.composite
def subt_worlds(draw):
    tiles = draw(st.lists(st.sampled_from(TILES), min_size=1, max_size=5))
    dot = ['graph {', '  0 [label="0::base_station::BaseStation"];']
    sdf = ["<?xml version='1.0'?>", "<sdf version='1.6'>", "<world name='fuzz'>",
           "<include><name>base_station</name><pose>0 0 0 0 0 0</pose>"
           "<uri>https://fuel/models/Fiducial</uri></include>"]
    for k, tile in enumerate(tiles, start=1):
        dot.append(f'  {k} [label="{k}::{tile}::tile_{k}"];')
        sdf.append(f"<include><name>tile_{k}</name><pose>{draw(POSE)}</pose>"
                   f"<uri>https://fuel/models/{tile}</uri></include>")
    n = len(tiles) + 1
    cost = st.sampled_from(["1", "6"] * 5 + ["0", "-3", "x", "nan", "1e999"])
    for k in range(1, n):  # a chain from the base, then random extra edges
        dot.append(f"  {draw(st.integers(0, k - 1))} -- {k} [label={draw(cost)}];")
    for a, b in draw(st.lists(st.tuples(st.integers(0, n), st.integers(0, n)), max_size=3)):
        dot.append(f"  {a} -- {b} [label={draw(cost)}];")
    for k, art in enumerate(draw(st.lists(st.sampled_from(ARTIFACTS), max_size=3))):
        sdf.append(f"<include><name>{art.split()[0].lower()}_{k}</name><pose>{draw(POSE)}"
                   f"</pose><uri>https://fuel/models/{art}</uri></include>")
    dot.append("}")
    sdf += ["</world>", "</sdf>"]
    return corrupt(draw, "\n".join(dot) + "\n"), corrupt(draw, "\n".join(sdf) + "\n")


def test_fuzz_subt(cases):
    tile_types = require(SUBT_DATA / "tile_types.csv")

    @fuzz_settings()
    @given(subt_worlds(), st.sampled_from([[], ["--team", "legged:2"], ["--team", "boat:1"]]))
    def case(world, extra):
        dot, sdf = world
        cases.path("w.dot").write_text(dot)
        cases.path("w.sdf").write_text(sdf)
        cases.run(["scenario", "import-subt", cases.path("w.dot"), "--sdf", cases.path("w.sdf"),
                   "--tile-types", tile_types, "-o", cases.path("w.toml"), *extra])
    case()


# --- 5. sweep files ------------------------------------------------------------------------
GRID_KEYS = ["team", "comms.range_m", "supervisor.capacity", "supervisor.command_time_s",
             "mission.time_limit_s", "detection.search_probability",
             "detection.pass_probability", "robots.perception", "robots.speed_mps",
             "robots.endurance_s", "robots.mobility_failure_rate_per_h", "robots.colour"]
GRID_VALUES = st.one_of(st.floats(-2, 100), st.integers(-1, 3),
                        st.sampled_from(["legged:1", "wheeled:1,flying:1", "", "boat:2"]),
                        SCALARS)


@st.composite
def sweep_texts(draw, scenario: str, events: str):
    doc = {"format": draw(st.sampled_from(["ctaf-sweep/1"] * 8 + ["ctaf-sweep/2", ""])),
           "name": draw(st.one_of(st.sampled_from(["fuzz", "a.b-c"]), NASTY_TEXT)),
           "scenario": draw(st.sampled_from([scenario] * 6 + ["urban", "nope.toml", ""])),
           "policies": draw(st.one_of(
               st.lists(st.sampled_from(["naive", "random", "supervision"]), min_size=1,
                        max_size=2),
               st.lists(st.one_of(st.sampled_from(["mcts2", ""]), VALUES), max_size=2))),
           "episodes": draw(st.sampled_from([1, 2, 0, -3, 2.5, "3", 10**13])),
           "grid": {key: draw(st.lists(GRID_VALUES, min_size=0, max_size=2))
                    for key in draw(st.sets(st.sampled_from(GRID_KEYS), max_size=2))}}
    for key, choices in (("seed", [0, 7, -1, 2**64, "x"]), ("workers", [1, 0, -5, 1.5, 10**9]),
                         ("events", [events, "missing.toml", "", 3])):
        if draw(st.integers(0, 3)) == 0:
            doc[key] = draw(st.sampled_from(choices))
    return toml_text(draw, doc)


def test_fuzz_sweep(cases):
    events = cases.path("e.toml")
    events.write_text('[[events]]\ntime_s = 50.0\nkind = "perception_failure"\nrobot = "any"\n')

    @fuzz_settings()
    @given(sweep_texts(str(cases.path("min.toml")), events.name))
    def case(text):
        path = cases.path("sweep.toml")
        path.write_text(text)
        cases.run(["sweep", path, "--out", cases.fresh_dir()])
    case()


# --- 6. argument lists -----------------------------------------------------------------------
INTS = st.sampled_from(["1", "2", "0", "-1", "x", "1.5", "", "²", "1e3", "99999999999999",
                        "9" * 40])
FLOATS = st.sampled_from(["0.5", "0", "-1", "nan", "inf", "x", "1e308"])
TEAMS = st.sampled_from(["legged:1", "wheeled:1,flying:1", "", ",", "legged:²", "boat:1",
                         "legged:100000", "legged:0", "w1"])
POLICY = st.sampled_from(["naive", "random", "supervision", "mcts", "", "bogus"])


@st.composite
def argument_lists(draw, c: Cases):
    scen = draw(st.sampled_from([str(c.path("min.toml"))] * 3 + ["urban", "nope.toml", "",
                                                                  "/dev/null", str(c.root)]))
    out_file = draw(st.sampled_from([str(c.path("o.png")), str(c.root), str(c.path("no/x.json")),
                                     ""]))
    out_dir = draw(st.sampled_from([str(c.fresh_dir())] * 3 + [str(c.path("min.toml"))]))
    common = {"--seed": st.sampled_from(["0", "3", "-1", "x", str(2**64)]),
              "--team": TEAMS, "--events": st.sampled_from([str(c.path("e.toml")), "nope"]),
              "--calibration": st.sampled_from([str(REPO / "calibration/default.json"),
                                                str(c.path("min.toml"))])}
    commands = {
        ("scenario", "check", scen): {"--team": TEAMS, "--events": common["--events"]},
        ("scenario", "show", scen): {"-o": st.just(out_file)},
        ("scenario", "generate"): {
            "--sectors": st.sampled_from(["2", "6", "1", "0", "x", "100000"]),
            "--hazards": st.sampled_from(["stairs:0.1", "none", "", "stairs:2", "lava:0.1",
                                          "stairs:nan"]),
            "--artifacts": INTS, "--seed": common["--seed"], "--team": TEAMS,
            "--name": NASTY_TEXT, "-o": st.just(str(c.path("g.toml")))},
        ("simulate", scen): {
            "--policy": POLICY, "--episodes": INTS, "--workers": st.sampled_from(["1", "0", "x"]),
            "--mcts": st.sampled_from(["iterations=5", "bogus=1", "exploration_constant=nan",
                                       "depth=2.5", "novalue"]),
            "--iterations": st.sampled_from(["5", "0", "x"]), "--max-time": FLOATS,
            "--json": st.just(out_file), "--epistemic": INTS, "--prior": st.none(), **common},
        ("compare", scen): {"--episodes": INTS, "--out": st.just(out_dir),
                            "--policies": st.sampled_from(["naive", ",", "naive,bogus", ""]),
                            **common},
        ("calibration", "show"): {"": st.sampled_from([str(REPO / "calibration/default.json"),
                                                       str(c.path("min.toml")), "/dev/zero"]),
                                  "-o": st.just(out_file)},
        ("experiment", "formation-search", scen): {
            "--types": st.sampled_from(["legged,wheeled", "", "boat"]),
            "--max-robots": st.sampled_from(["2", "2", "0", "x", "100000"]),
            "--cost": st.sampled_from(["legged=1,wheeled=1", "legged=nan", ""]),
            "--budget": FLOATS, "--out": st.just(out_dir)},
        ("experiment", "formations", scen): {
            "--teams": st.sampled_from(["a=legged:1", "../x=legged:1", "a=", "=legged:1", ""]),
            "--out": st.just(out_dir)},
        ("report",): {"": st.sampled_from([str(c.root), "nope", "/dev/null"]),
                      "-o": st.just(out_file)},
        ("replay",): {"": st.sampled_from([str(c.path("min.toml")), "nope"]),
                      "-o": st.just(out_file)},
    }
    command = draw(st.sampled_from(sorted(commands)))
    flags = commands[command]
    argv = list(command)
    # keep every valid run short: a few episodes; compare, formations and the search
    # always hold one value refused late, after the other inputs are checked (their
    # valid runs take seconds and have their own tests)
    if command[0] == "simulate":
        argv += ["--episodes", draw(st.sampled_from(["1", "2"]))]
    elif command[0] == "compare" or command[:2] == ("experiment", "formations"):
        argv += ["--epistemic", "7"]  # 7 does not divide the episodes into >= 2 draws
    elif command[:2] == ("experiment", "formation-search"):
        argv += ["--min-episodes", "3", "--max-episodes", "2"]
    if draw(st.integers(0, 9)) == 0:
        argv = ["--limit", draw(st.sampled_from(["episodes=5", "robots=x", "file_mb=0", "x"]))] + argv
    for flag in draw(st.sets(st.sampled_from(sorted(flags)), max_size=4)):
        value = draw(flags[flag])
        if command[0] == "simulate" and flag == "--policy" and value == "mcts":
            argv += ["--iterations", "5", "--depth", "2"]  # a planner, not a long search
        argv += ([flag] if flag else []) + ([] if value is None else [value])
    if draw(st.integers(0, 9)) == 0:
        argv.insert(draw(st.integers(0, len(argv))), draw(st.sampled_from(
            ["--bogus", "-o", "--", "--episodes", "--help-me", "\u00b2"])))
    return argv


def test_fuzz_arguments(cases):
    cases.path("e.toml").write_text('[[events]]\ntime_s = 5.0\nkind = "mobility_failure"\n'
                                    'robot = "any"\n')

    @fuzz_settings()
    @given(st.data())
    def case(data):
        cases.run(data.draw(argument_lists(cases)))
    case()
