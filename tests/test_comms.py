"""Comms: range, line of sight, relays, and the derived V_o."""

from __future__ import annotations

import numpy as np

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


def _all_pairs_tables(model: CommsModel, condition: int):
    """The reference: every pair tested, as the link tables were first computed."""
    factor, cut, _relays = model.conditions[condition]
    masks = [0] * model.n
    for i in range(model.n):
        if i in cut:
            continue
        for j in range(i + 1, model.n):
            p, q = model._positions[i], model._positions[j]
            if j not in cut and np.linalg.norm(p - q) <= model.scenario.comms.range_m * factor \
                    and (not model.scenario.comms.line_of_sight
                         or _sampled_line_of_sight(model, p, q)):
                masks[i] |= 1 << j
                masks[j] |= 1 << i
        masks[i] |= 1 << i
    return tuple(masks)


def test_spatial_index_gives_the_all_pairs_tables():
    import dataclasses

    from ctaf.world.generate import generate_scenario
    from ctaf.world.scenario import parse_scenario
    scenarios = [load_scenario("urban")]
    generated = parse_scenario(generate_scenario(120, {"stairs": 0.1}, 5, seed=3), "generated")
    for los in (False, True):
        comms = dataclasses.replace(generated.comms, line_of_sight=los)
        scenarios.append(dataclasses.replace(generated, comms=comms))
    for scenario in scenarios:
        model = CommsModel(scenario)
        for condition in (0, model.condition(0.5), model.condition(1.0, (1, 2))):
            assert model.tables(condition)[0] == _all_pairs_tables(model, condition)


def _sampled_line_of_sight(model: CommsModel, p, q) -> bool:
    """The reference: every sample point tested against every box."""
    import math

    import numpy as np

    from ctaf.world.comms import LOS_STEP_M
    n = max(2, int(math.ceil(float(np.linalg.norm(q - p)) / LOS_STEP_M)) + 1)
    points = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
    inside = np.all((points[:, None, :] >= model._lo[None] - 1e-9)
                    & (points[:, None, :] <= model._hi[None] + 1e-9), axis=2)
    return bool(np.all(inside.any(axis=1)))


def test_vectorized_line_of_sight_matches_sampling():
    import numpy as np
    model = CommsModel(load_scenario("urban"))
    rng = np.random.default_rng(7)
    pos = model._positions
    pairs = [(pos[i], pos[j]) for i in range(model.n) for j in range(model.n)]
    lo, hi = model._lo.min(axis=0) - 2, model._hi.max(axis=0) + 2
    pairs += [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(400)]
    snapped = rng.integers(0, model.n, size=(200, 2))   # corners and faces: boundary cases
    pairs += [(model._lo[a].copy(), model._hi[b].copy()) for a, b in snapped]
    p = np.array([a for a, _ in pairs])
    q = np.array([b for _, b in pairs])
    expected = [_sampled_line_of_sight(model, a, b) for a, b in pairs]
    assert model.line_of_sight_many(p, q, chunk=97).tolist() == expected
    assert 0 < sum(expected) < len(expected)
