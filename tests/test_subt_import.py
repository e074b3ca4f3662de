"""Tests for the SubT world importer (ctaf.world.subt) and the --team parser."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest

from ctaf.cli import main as cli_main
from ctaf.errors import InputError
from ctaf.validation import tomllib
from ctaf.world.subt import import_subt, write_scenario
from ctaf.world.team import parse_team

from conftest import SUBT_DATA as DATA
WORLDS = DATA / "worlds"
needs_data = pytest.mark.usefixtures("subt_worlds")  # fails, never skips, without the data

ARTIFACT_WORDS = ("backpack", "rescue_randy", "phone", "extinguisher", "drill", "vent", "gas",
                  "helmet", "rope", "cube", "electrical_box", "radio", "toolbox", "valve")

# (relative .dot path, short name) for the worlds checked in detail.
CHOSEN = {
    "final_event_07": "final_event/07/final_event_07.dot",     # tunnel+urban+cave, 107 tiles
    "tunnel_circuit_01": "tunnel_circuit/01/tunnel_circuit_01.dot",  # old lower-case names
    "urban_circuit_01": "urban_circuit/01/urban_circuit_01.dot",
    "cave_circuit_07": "cave_circuit/07/cave_circuit_07.dot",
    "finals_systems_prize": "finals_systems_prize.dot",        # mesh-based, no tile poses
    "final_event_04": "final_event/04/final_event_04.dot",     # mesh, mismatched labels
    "tunnel_qual_ign": "tunnel_qual_ign.dot",                  # base is vertex 4
}

ALLOWED_TOP = {"format", "name", "description", "mission", "base", "comms", "supervisor",
               "detection", "sectors", "passages", "robots", "events"}
ALLOWED_SECTOR = {"id", "position_m", "terrain", "extent_m", "artifacts",
                  "artifact_probability", "search_time_s"}
ALLOWED_PASSAGE = {"between", "length_m", "visibility_cost", "hazard"}
HAZARD_KEYS = {"stairs": {"rise_m", "run_m", "steps"}, "rubble": {"height_m", "density"},
               "shaft": {"width_m", "height_m"}, "passage": {"width_m", "height_m"},
               "slope": {"angle_deg"}}


# ----------------------------------------------------------------- independent parsing

def simple_dot(path: Path):
    """Vertices {id: (tile type, model)} and edge set, by plain regular expressions."""
    text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
    vertices = {int(m.group(1)): (m.group(3), m.group(4)) for m in re.finditer(
        r'^\s*(\d+)\s*\[label="([^:"]*)::([^:"]*)::([^"]*)"\]', text, re.M)}
    edges = {tuple(sorted((int(a), int(b))))
             for a, b in re.findall(r"^\s*(\d+)\s*--\s*(\d+)", text, re.M)}
    return vertices, edges


def simple_artifacts(path: Path) -> int:
    text = re.sub(r"<!--.*?-->", "", path.read_text(), flags=re.S)
    names = re.findall(r"<name>\s*([^<\s]+)\s*</name>", text)
    pattern = re.compile(r"^(%s)_?\d+[a-z]?$" % "|".join(ARTIFACT_WORDS))
    return sum(1 for n in names if pattern.match(n))


def connected_to(vertices, edges, start):
    adj = {v: set() for v in vertices}
    for a, b in edges:
        adj[a].add(b)
        adj[b].add(a)
    seen, todo = {start}, [start]
    while todo:
        for u in adj[todo.pop()] - seen:
            seen.add(u)
            todo.append(u)
    return seen


def base_vertex(vertices):
    return next(v for v, (tile, _) in vertices.items() if tile == "base_station")


@pytest.fixture(scope="module")
def imported():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = import_subt(WORLDS / CHOSEN[name])
        return cache[name]
    return get


def sector_of(vid, base):
    return "base" if vid == base else f"t{vid}"


# ----------------------------------------------------------------- shared worlds

@needs_data
@pytest.mark.parametrize("name", sorted(CHOSEN))
def test_counts_match_files(imported, name):
    dot = WORLDS / CHOSEN[name]
    vertices, edges = simple_dot(dot)
    base = base_vertex(vertices)
    keep = connected_to(vertices, edges, base)
    data, _ = imported(name)
    assert len(data["sectors"]) == len(keep)
    assert len(data["passages"]) == sum(1 for a, b in edges if a in keep)
    assert sum(s["artifacts"] for s in data["sectors"]) == simple_artifacts(dot.with_suffix(".sdf"))
    ids = {s["id"] for s in data["sectors"]}
    assert ids == {sector_of(v, base) for v in keep}
    # Every .dot edge within the kept component is a passage with the dot's cost.
    text = re.sub(r"/\*.*?\*/", "", dot.read_text(), flags=re.S)
    costs = {tuple(sorted((int(a), int(b)))): float(c) for a, b, c in
             re.findall(r"^\s*(\d+)\s*--\s*(\d+)\s*\[label=(\d+)\]", text, re.M)}
    got = {tuple(sorted(p["between"])): p["visibility_cost"] for p in data["passages"]}
    for (a, b), cost in costs.items():
        if a in keep:
            assert got[tuple(sorted((sector_of(a, base), sector_of(b, base))))] == cost


@needs_data
def test_final_event_07_isolated_vertex_dropped(imported):
    data, warnings = imported("final_event_07")
    ids = {s["id"] for s in data["sectors"]}
    assert "t44" not in ids and len(ids) == 106
    assert any("not connected to the base" in w and "44" in w for w in warnings)
    terrains = Counter(s["terrain"] for s in data["sectors"])
    assert set(terrains) == {"tunnel", "urban", "cave"}


@needs_data
def test_terrain_follows_circuit(imported):
    for name, terrain in (("tunnel_circuit_01", "tunnel"), ("urban_circuit_01", "urban"),
                          ("cave_circuit_07", "cave")):
        data, _ = imported(name)
        assert {s["terrain"] for s in data["sectors"]} == {terrain}


@needs_data
def test_old_lower_case_names_match_tile_types(imported):
    data, warnings = imported("tunnel_circuit_01")
    assert not any("missing from tile_types.csv" in w for w in warnings)
    # Real geometry gives every tile a free-space extent.
    assert all("extent_m" in s for s in data["sectors"])


def _touching(data, sector_ids):
    return [p for p in data["passages"] if set(p["between"]) & sector_ids]


@needs_data
def test_hazards_where_tile_types_say(imported):
    # Constrained tunnel tiles: every passage into one is a narrow passage
    # (unless a more severe hazard of the neighbour took the slot).
    dot = WORLDS / CHOSEN["tunnel_circuit_01"]
    vertices, _ = simple_dot(dot)
    data, _ = imported("tunnel_circuit_01")
    constrained = {f"t{v}" for v, (tile, _) in vertices.items() if "constrained" in tile}
    assert constrained
    for p in _touching(data, constrained):
        assert p.get("hazard", {}).get("type") in ("passage", "shaft", "stairs")
    # Urban stairwells and two-storey tiles: a stairs passage with a ~10 m climb.
    vertices, _ = simple_dot(WORLDS / CHOSEN["urban_circuit_01"])
    data, _ = imported("urban_circuit_01")
    stair_tiles = {f"t{v}" for v, (tile, _) in vertices.items()
                   if "Stairwell" in tile or "2 Story" in tile}
    assert stair_tiles
    stairs = [p["hazard"] for p in _touching(data, stair_tiles)
              if p.get("hazard", {}).get("type") == "stairs"]
    assert stairs
    for h in stairs:
        climb = h["rise_m"] * h["steps"]
        assert 9.0 <= climb <= 12.0 and 0.15 <= h["rise_m"] <= 0.2
    # Cave vertical shafts: a shaft passage; elevation tiles: slopes.
    vertices, _ = simple_dot(WORLDS / CHOSEN["cave_circuit_07"])
    data, _ = imported("cave_circuit_07")
    shafts = {f"t{v}" for v, (tile, _) in vertices.items() if "Shaft" in tile}
    assert any(p.get("hazard", {}).get("type") == "shaft" for p in _touching(data, shafts))
    types = Counter(p["hazard"]["type"] for p in data["passages"] if "hazard" in p)
    assert types["slope"] > 0 and types["rubble"] > 0
    for p in data["passages"]:
        h = p.get("hazard")
        if h:
            assert set(h) - {"type"} == HAZARD_KEYS[h["type"]]
            if h["type"] == "slope":
                assert 0 < h["angle_deg"] <= 60


@needs_data
def test_rubble_near_rock_models(imported):
    data, _ = imported("cave_circuit_07")
    sdf = (WORLDS / CHOSEN["cave_circuit_07"]).with_suffix(".sdf").read_text()
    rocks = [tuple(float(x) for x in m.split()[:3]) for m in re.findall(
        r"<name>dynamic_rocks_\w+</name>\s*<pose>([^<]*)</pose>", sdf)]
    assert rocks
    pos = {s["id"]: s["position_m"] for s in data["sectors"]}
    rubble = [p for p in data["passages"] if p.get("hazard", {}).get("type") == "rubble"]
    assert len(rubble) == len(rocks)
    for p in rubble:
        near = min(math.dist(pos[s], r) for s in p["between"] for r in rocks)
        assert near < 60.0


@needs_data
def test_mesh_world_positions_derived(imported):
    data, warnings = imported("finals_systems_prize")
    assert any("derived" in w for w in warnings)
    positions = [tuple(s["position_m"]) for s in data["sectors"]]
    assert len(set(positions)) == len(positions)
    again, _ = import_subt(WORLDS / CHOSEN["finals_systems_prize"])
    assert again == data                        # deterministic
    assert sum(s["artifacts"] for s in data["sectors"]) == 40
    assert data["sectors"][[s["id"] for s in data["sectors"]].index("base")]["artifacts"] == 0


@needs_data
def test_label_mismatch_uses_vertex_id(imported):
    data, warnings = imported("final_event_04")
    assert any("first field differs" in w for w in warnings)
    ids = {s["id"] for s in data["sectors"]}
    assert {f"t{v}" for v in range(1, 19)} <= ids


@needs_data
def test_base_is_base_station_vertex(imported):
    data, _ = imported("tunnel_qual_ign")
    ids = {s["id"] for s in data["sectors"]}
    assert "base" in ids and "t0" in ids and "t4" not in ids
    assert data["base"]["sector"] == "base"


@needs_data
def test_output_has_only_documented_keys(imported, tmp_path):
    data, _ = imported("final_event_07")
    assert set(data) <= ALLOWED_TOP
    assert data["format"] == "ctaf-scenario/1" and data["comms"]["model"] == "subt"
    for s in data["sectors"]:
        assert set(s) <= ALLOWED_SECTOR
    for p in data["passages"]:
        assert set(p) <= ALLOWED_PASSAGE and p["length_m"] > 0
    out = tmp_path / "fe07.toml"
    write_scenario(data, out)
    assert tomllib.loads(out.read_text()) == data


def _all_dots():
    # without the data, one placeholder case that fails in the subt_worlds fixture (an
    # empty parameter set would be skipped)
    return sorted(WORLDS.rglob("*.dot")) if WORLDS.is_dir() else [WORLDS / "missing.dot"]


@needs_data
@pytest.mark.parametrize("dot", _all_dots(), ids=lambda p: p.stem)
def test_every_shared_world_loads(dot, tmp_path):
    import ctaf.world.scenario as scenario_mod
    data, _ = import_subt(dot)
    out = tmp_path / f"{dot.stem}.toml"
    write_scenario(data, out)
    scenario = scenario_mod.load_scenario(out)
    assert len(scenario.sectors) == len(data["sectors"])
    assert len(scenario.passages) == len(data["passages"])
    assert len(scenario.robots) == 7


# ----------------------------------------------------------------- synthetic worlds

TILE_CSV = """tile_type,connection_type,circuit_type,connection_points_local_xyz_m
Tunnel Tile 5,STRAIGHT,TUNNEL,0 -10 0;0 10 0
Tunnel Tile 6,STRAIGHT,TUNNEL,0 -10 0;0 10 5
Constrained Tunnel Tile Short,STRAIGHT,TUNNEL,0 -10 0;0 10 0
subt_tunnel_staging_area,STRAIGHT,TUNNEL,10 0 0
"""


def write_world(folder: Path, vertices, edges, poses, extra_sdf="", csv=True, name="w"):
    """Write a small world: vertices [(id, tile type, model)], edges [(a, b, cost)]."""
    folder.mkdir(parents=True, exist_ok=True)
    if csv:
        (folder / "tile_types.csv").write_text(TILE_CSV)
    lines = ["/* test */", "graph {"]
    lines += [f'  {v} [label="{v}::{t}::{m}"];' for v, t, m in vertices]
    lines += [f"  {a} -- {b} [label={c}];" for a, b, c in edges]
    lines.append("}")
    dot = folder / f"{name}.dot"
    dot.write_text("\n".join(lines) + "\n")
    incs = "".join(f"<include><name>{n}</name><uri>https://x/models/{u}</uri>"
                   f"<pose>{p}</pose></include>\n" for n, u, p in poses)
    (folder / f"{name}.sdf").write_text(f"<sdf><world name='w'>\n{incs}{extra_sdf}"
                                        "</world></sdf>\n")
    return dot


def line_world(tmp_path, with_unknown=False, isolated=False):
    vertices = [(0, "base_station", "BaseStation"), (1, "tunnel_tile_5", "tile_1"),
                (2, "tunnel_tile_6", "tile_2"),
                (3, "Mystery Tile 9" if with_unknown else "constrained_tunnel_tile_short",
                 "tile_3")]
    if isolated:
        vertices.append((4, "tunnel_tile_5", "tile_4"))
    edges = [(0, 1, 1), (1, 2, 1), (2, 3, 1)]
    poses = [("staging_area", "subt_tunnel_staging_area", "-20 0 0 0 0 -1.5708"),
             ("base_station", "Base Station", "-25 0 0 0 0 0"),
             ("tile_1", "Tunnel Tile 5", "0 0 0 0 0 1.5708"),
             ("tile_2", "Tunnel Tile 6", "20 0 0 0 0 -1.5708"),
             ("tile_3", "Whatever", "40 0 5 0 0 1.5708"),
             ("tile_4", "Tunnel Tile 5", "100 100 0 0 0 0"),
             ("backpack_1", "Backpack", "1 0 0 0 0 0"),
             ("phone_1", "Phone", "39 0 5 0 0 0"),
             ("rescue_randy_2", "Rescue Randy", "41 1 5 0 0 0")]
    rocks = ("<include><name>dynamic_rocks_1</name><uri>https://x/models/Medium Rock Fall"
             "</uri><pose>10 0 0 0 0 0</pose></include>\n"
             "<!-- <include><name>phone_9</name><pose>0 0 0 0 0 0</pose></include> -->\n")
    sub = tmp_path / "worlds" / "mine"
    return write_world(sub, vertices, edges, poses, rocks, csv=False), tmp_path


def test_synthetic_world(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)   # found in an ancestor directory
    dot, _ = line_world(tmp_path)
    data, warnings = import_subt(dot, team="legged:1,flying:1")
    sectors = {s["id"]: s for s in data["sectors"]}
    assert set(sectors) == {"base", "t1", "t2", "t3"}
    assert sectors["t1"]["artifacts"] == 1 and sectors["t3"]["artifacts"] == 2
    assert sectors["t1"]["position_m"] == [0.0, 0.0, 0.0]
    passages = {tuple(p["between"]): p for p in data["passages"]}
    # The ramp's upper end (slope) meets the constrained tile (passage): the more
    # severe hazard is kept, with a warning.
    assert passages[("t2", "t3")]["hazard"] == {"type": "passage", "width_m": 1.0,
                                                "height_m": 1.2}
    assert passages[("t1", "t2")]["hazard"]["type"] == "rubble"       # the rock at x=10
    assert passages[("t1", "t2")]["length_m"] == pytest.approx(20.0, abs=0.5)
    assert [r["id"] for r in data["robots"]] == ["legged1", "flying1"]
    assert len(warnings) == 1 and "more than one hazard" in warnings[0]


def test_synthetic_ramp_slope(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path, with_unknown=True)
    data, _ = import_subt(dot)
    passages = {tuple(p["between"]): p for p in data["passages"]}
    # Tunnel Tile 6 climbs 5 m over 20 m: a slope on the passage at its upper end.
    assert passages[("t2", "t3")]["hazard"] == {"type": "slope", "angle_deg": 14.04}
    assert "hazard" not in passages[("base", "t1")]


def test_missing_tile_type_warns_and_falls_back(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path, with_unknown=True)
    data, warnings = import_subt(dot)
    assert any("missing from tile_types.csv" in w and "Mystery Tile 9" in w for w in warnings)
    t3 = next(s for s in data["sectors"] if s["id"] == "t3")
    assert t3["terrain"] == "tunnel"            # from its neighbours
    assert t3["position_m"] == [40.0, 0.0, 5.0]  # pose, no connection geometry


def test_isolated_vertex_dropped(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path, isolated=True)
    data, warnings = import_subt(dot)
    assert "t4" not in {s["id"] for s in data["sectors"]}
    assert any("not connected to the base" in w for w in warnings)


def test_no_tile_types_csv_warns(tmp_path):
    dot, _ = line_world(tmp_path)
    if any((folder / "tile_types.csv").exists() for folder in dot.resolve().parents):
        pytest.skip("a tile_types.csv exists above the temporary directory")
    data, warnings = import_subt(dot)
    assert any("no tile_types.csv" in w for w in warnings)
    assert len(data["sectors"]) == 4


def test_no_poses_derives_layout(tmp_path):
    vertices = [(0, "base_station", "BaseStation")] + [(i, f"cave_mesh_{i}", f"m{i}")
                                                       for i in range(1, 6)]
    edges = [(0, 1, 1), (1, 2, 3), (2, 3, 3), (3, 4, 6), (2, 5, 3)]
    poses = [("staging_area", "Finals Staging Area", "-13 0 0 0 0 0"),
             ("backpack_1", "Backpack", "300 0 0 0 0 0"), ("cube_1", "Cube", "5 0 0 0 0 0")]
    dot = write_world(tmp_path, vertices, edges, poses)
    data, warnings = import_subt(dot)
    assert any("derived" in w for w in warnings)
    assert {s["terrain"] for s in data["sectors"]} == {"cave"}    # from the name keyword
    counts = {s["id"]: s["artifacts"] for s in data["sectors"]}
    assert sum(counts.values()) == 2 and counts["base"] == 0
    # Rank rule: tiles by cost from the base are t1(1) t2(4) t3(7) t5(7) t4(13); the
    # i-th of n=2 artifacts (near one first) goes to tile floor((i + 0.5) / 2 * 5).
    assert counts["t2"] == 1 and counts["t5"] == 1
    assert import_subt(dot)[0] == data


# ----------------------------------------------------------------- malformed input

@pytest.mark.parametrize("body, field", [
    ("graph {\n  0 [label=\"0::base_station::BaseStation\"];\n  what is this\n}\n", "line 3"),
    ("graph {\n  0 [label=\"0::base_station\"];\n  1 [label=\"1::a::b\"];\n}\n", "line 2.label"),
    ("graph {\n  0 [label=\"0::base_station::B\"];\n  1 [label=\"1::a::b\"];\n"
     "  0 -- 1 [label=x];\n}\n", "line 4.label"),
    ("graph {\n  0 [label=\"0::base_station::B\"];\n  1 [label=\"1::a::b\"];\n"
     "  0 -- 7 [label=1];\n}\n", "line 4"),
    ("graph {\n  0 [label=\"0::base_station::B\"];\n  1 [label=\"1::a::b\"];\n", "graph"),
    ("nonsense\n", "line 1"),
])
def test_malformed_dot(tmp_path, body, field):
    dot = tmp_path / "bad.dot"
    dot.write_text(body)
    with pytest.raises(InputError) as err:
        import_subt(dot)
    assert err.value.source == str(dot)
    assert err.value.field == field


def test_malformed_sdf(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path)
    sdf = dot.with_suffix(".sdf")
    sdf.write_text("<sdf><world><include><name>tile_1</name></world></sdf>")
    with pytest.raises(InputError) as err:
        import_subt(dot)
    assert err.value.source == str(sdf) and err.value.field.startswith("line ")
    sdf.write_text("<sdf><world><include><name>tile_1</name><pose>1 two 3</pose>"
                   "</include></world></sdf>")
    with pytest.raises(InputError) as err:
        import_subt(dot)
    assert err.value.field == "include tile_1.pose"


def test_sdf_comments_with_double_hyphen(tmp_path):
    # Gazebo (TinyXML2) accepts "--" inside a comment; a strict XML parser does not.
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path)
    sdf = dot.with_suffix(".sdf")
    clean, _ = import_subt(dot)
    text = sdf.read_text()
    sdf.write_text(text.replace("<sdf>", "<sdf>\n<!-- tiles -- placed by hand ---->\n", 1)
                   .replace("</world>", "<!--\n <include><name>phone_7</name>"
                            "<pose>0 0 0</pose></include> -- old\n--></world>"))
    with pytest.raises(ET.ParseError):
        ET.parse(sdf)  # the file really is not strict XML
    data, warnings = import_subt(dot)
    assert data == clean  # the commented-out artifact stays out
    assert any("2 comment(s) hold '--'" in w for w in warnings)


@pytest.mark.parametrize("content", [b"<sdf><world><!-- cut off", b"<sdf><world><include>",
                                     b"\x89PNG\r\n\x1a\n\x00\x00", b"<sdf>\xff\xfe</sdf>"])
def test_truncated_or_binary_sdf_exits_2(tmp_path, content, capsys):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path)
    dot.with_suffix(".sdf").write_bytes(content)
    assert cli_main(["scenario", "import-subt", str(dot), "-o", str(tmp_path / "o.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(dot.with_suffix(".sdf")) in err[0]
    assert not (tmp_path / "o.toml").exists()


def test_malformed_tile_types(tmp_path):
    dot, _ = line_world(tmp_path)
    bad = tmp_path / "types.csv"
    bad.write_text("tile_type,connection_type,circuit_type,connection_points_local_xyz_m\n"
                   "Tunnel Tile 5,STRAIGHT,TUNNEL,0 -10;0 10 0\n")
    with pytest.raises(InputError) as err:
        import_subt(dot, tile_types_path=bad)
    assert err.value.source == str(bad)
    assert err.value.field == "line 2.connection_points_local_xyz_m"
    bad.write_text("name,x\nfoo,1\n")
    with pytest.raises(InputError) as err:
        import_subt(dot, tile_types_path=bad)
    assert err.value.field == "header"


def test_missing_files(tmp_path):
    with pytest.raises(InputError) as err:
        import_subt(tmp_path / "nope.dot")
    assert err.value.field == "file"
    dot, _ = line_world(tmp_path)
    with pytest.raises(InputError):
        import_subt(dot, sdf_path=tmp_path / "nope.sdf")


# ----------------------------------------------------------------- --team

def test_parse_team():
    robots = parse_team("legged:2,wheeled:1, flying:1")
    assert [r["id"] for r in robots] == ["legged1", "legged2", "wheeled1", "flying1"]
    assert [r["type"] for r in robots] == ["legged", "legged", "wheeled", "flying"]
    assert [r["id"] for r in parse_team("wheeled,wheeled:2")] == ["wheeled1", "wheeled2",
                                                                   "wheeled3"]


@pytest.mark.parametrize("spec", ["", "legged:0", "legged:-1", "legged:x", "tank:2",
                                  "legged:2,,wheeled:1", "legged:1.5", ":3"])
def test_parse_team_errors(spec):
    with pytest.raises(InputError) as err:
        parse_team(spec)
    assert err.value.source == "--team"


def test_import_team_spec_error(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot, _ = line_world(tmp_path)
    with pytest.raises(InputError) as err:
        import_subt(dot, team="robot:2")
    assert err.value.source == "--team"


def test_dot_extra_attributes_and_digraph(tmp_path):
    (tmp_path / "tile_types.csv").write_text(TILE_CSV)
    dot = tmp_path / "g.dot"
    dot.write_text('digraph G {\n  0 [label="0::base_station::BaseStation", shape=box];\n'
                   '  1 [shape=box, label="1::tunnel_tile_5::tile_1"]\n'
                   '  0 -> 1 [label=3, color=red];  // comment\n}\n')
    data, warnings = import_subt(dot)
    assert [p["visibility_cost"] for p in data["passages"]] == [3.0]
    assert any("directed" in w for w in warnings)
    assert any("no w.sdf" in w or "no g.sdf" in w for w in warnings)
