"""Comms: range, line of sight, relays, and the derived V_o."""

from __future__ import annotations

from ctaf.world.comms import CommsModel, connected_sectors
from ctaf.world.scenario import load_scenario

from conftest import write_toml

CORNER = '''
format = "ctaf-scenario/1"
name = "corner"
[mission]
time_limit_s = 100.0
[base]
sector = "a"
[comms]
range_m = 100.0
[[sectors]]
id = "a"
position_m = [0.0, 0.0, 1.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, 0.0], [22.0, 2.0, 3.0]]
[[sectors]]
id = "corner"
position_m = [20.0, 0.0, 1.0]
terrain = "tunnel"
extent_m = [[18.0, -2.0, 0.0], [22.0, 22.0, 3.0]]
[[sectors]]
id = "around"
position_m = [20.0, 20.0, 1.0]
terrain = "tunnel"
extent_m = [[18.0, -2.0, 0.0], [22.0, 22.0, 3.0]]
[[passages]]
between = ["a", "corner"]
[[passages]]
between = ["corner", "around"]
[[robots]]
id = "w"
type = "wheeled"
'''


def test_urban_vo_is_derived_m0_to_m5(urban):
    vo = [urban.sectors[i].id for i in CommsModel(urban).in_comms_sectors()]
    assert vo == ["m0", "m1", "m2", "m3", "m4", "m5"]


def test_line_of_sight_blocked_around_corner(tmp_path):
    s = load_scenario(write_toml(tmp_path, CORNER))
    comms = CommsModel(s)
    ids = [s.sectors[i].id for i in comms.in_comms_sectors()]
    assert ids == ["a", "corner"]  # "around" is within range but not in sight
    no_los = load_scenario(write_toml(tmp_path, CORNER.replace(
        "range_m = 100.0", "range_m = 100.0\nline_of_sight = false"), "b.toml"))
    assert len(CommsModel(no_los).in_comms_sectors()) == 3


def test_relay_chain_extends_coverage(tmp_path, urban):
    comms = CommsModel(urban)
    links, base = comms.tables(0)
    m5, m6 = urban.sector_index("m5"), urban.sector_index("m6")
    assert not connected_sectors(links, base, 0) >> m6 & 1
    assert connected_sectors(links, base, 1 << m5) >> m6 & 1
    # corner world: a robot at the corner relays the sector around it
    s = load_scenario(write_toml(tmp_path, CORNER))
    links, base = CommsModel(s).tables(0)
    assert connected_sectors(links, base, 1 << 1) >> 2 & 1


def test_outage_shrinks_coverage(urban):
    comms = CommsModel(urban)
    reduced = comms.condition(range_factor=0.5)
    assert len(comms.in_comms_sectors(reduced)) < len(comms.in_comms_sectors(0))
    cut = comms.condition(cut=(urban.sector_index("m5"),))
    assert urban.sector_index("m5") not in comms.in_comms_sectors(cut)
