"""The SubT comms model: the testbed's link rule, breadcrumbs, coverage targets, refusals."""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from conftest import write_toml

from ctaf.cli import main as cli_main
from ctaf.errors import InputError
from ctaf.experiments.sweep import apply_point, load_sweep, point_scenarios
from ctaf.world.comms import CommsModel, connected_sectors
from ctaf.world.coverage import coverage_share, with_coverage
from ctaf.world.link import delivery_probability, delivery_threshold_dbm
from ctaf.world.scenario import load_scenario
from ctaf.world.subt import import_subt, write_scenario


def reference_delivery(mean_dbm: float, noise_dbm: float = -90.0, packet_bytes: int = 100,
                       variance: float = 10.0) -> float:
    """osrf/subt attempt_send, averaged over its fading draw, written out independently.

    rx ~ Normal(mean, sqrt(variance)); BER = erfc(sqrt(P/N)) in watts; drop =
    1 - exp(bytes * log(1 - BER)); received when (rand() % 1000) / 1000 > drop.
    """
    nodes, weights = np.polynomial.hermite_e.hermegauss(160)
    rx = mean_dbm + math.sqrt(variance) * nodes
    p_watt, n_watt = 0.001 * 10 ** (rx / 10.0), 0.001 * 10 ** (noise_dbm / 10.0)
    ber = np.array([math.erfc(math.sqrt(v)) for v in p_watt / n_watt])
    with np.errstate(divide="ignore"):
        drop = 1.0 - np.exp(packet_bytes * np.log1p(-ber))
    received = (999 - np.floor(1000 * drop)) / 1000.0  # draws k/1000, k = 0..999, above drop
    return float(weights @ np.clip(received, 0.0, 1.0) / weights.sum())


@pytest.mark.parametrize("mean_dbm", [-96.0, -90.0, -87.0, -85.0, -84.0, -82.0, -78.0])
def test_delivery_matches_the_testbed_equations(mean_dbm):
    ours = delivery_probability(mean_dbm, -90.0, 100, 10.0)
    assert ours == pytest.approx(reference_delivery(mean_dbm), abs=2e-3)


def test_the_fifty_percent_point():
    threshold = delivery_threshold_dbm(-90.0, 100, 10.0)
    assert -85.0 < threshold < -83.5  # the issue: "its 50% point is near -84 dBm"
    assert reference_delivery(threshold) == pytest.approx(0.5, abs=2e-3)
    assert reference_delivery(-90.0) < 0.06  # the old -90 dBm rule delivered 0-5%
    # larger packets need more power; no fading at all moves the point only a little
    assert delivery_threshold_dbm(-90.0, 1000, 10.0) > threshold
    assert delivery_threshold_dbm(-90.0, 100, 0.0) == pytest.approx(threshold, abs=0.2)


def line_world(spacings: list[float], costs: list[float], comms: str = "",
               relays: str = "") -> str:
    """A straight course: base, then one sector per spacing, joined in a chain."""
    xs = np.cumsum([0.0] + spacings)
    lines = ['format = "ctaf-scenario/1"', 'name = "line"', "[mission]",
             "time_limit_s = 100.0", "[base]", 'sector = "s0"', "[comms]", 'model = "subt"',
             comms, relays]
    for k, x in enumerate(xs):
        lines += ["[[sectors]]", f'id = "s{k}"', f"position_m = [{x}, 0.0, 0.0]",
                  'terrain = "tunnel"']
    for k, c in enumerate(costs):
        lines += ["[[passages]]", f'between = ["s{k}", "s{k + 1}"]', f"visibility_cost = {c}"]
    lines += ["[[robots]]", 'id = "w"', 'type = "wheeled"']
    return "\n".join(lines) + "\n"


def longest_link_m(cost: float, breadcrumbs: int = 0, hop_bonus_m: float = 2.0) -> float:
    """Distance at which the mean power of a link meets the 50% point."""
    threshold = delivery_threshold_dbm(-90.0, 100, 10.0)
    exponent = 1.5 + 0.2 * cost
    return 10 ** ((20.0 - 40.0 - threshold) / (10 * exponent)) / 0.55 - hop_bonus_m * breadcrumbs


def in_comms(tmp_path, text: str, name: str = "s.toml") -> list[str]:
    s = load_scenario(write_toml(tmp_path, text, name))
    return [s.sectors[i].id for i in CommsModel(s).in_comms_sectors()]


def test_link_at_the_fifty_percent_point(tmp_path):
    edge = longest_link_m(10.0)  # 125 m; the old -90 dBm rule linked out to 182 m
    assert 120.0 < edge < 130.0
    assert in_comms(tmp_path, line_world([edge - 0.5], [10.0])) == ["s0", "s1"]
    assert in_comms(tmp_path, line_world([edge + 0.5], [10.0]), "b.toml") == ["s0"]
    # more bytes per report: a shorter link
    assert in_comms(tmp_path, line_world([edge - 0.5], [10.0], "packet_bytes = 2000"),
                    "c.toml") == ["s0"]


def test_no_hop_term_per_tile_edge(tmp_path):
    # five tile edges of cost 2 to a sector 0.5 m inside the edge: no breadcrumb is
    # crossed, so nothing is added per edge (the old rule added 2 m per edge: 10 m)
    edge = longest_link_m(10.0)
    spacings = [(edge - 0.5) / 5] * 5
    assert in_comms(tmp_path, line_world(spacings, [2.0] * 5))[-1] == "s5"


def test_breadcrumbs_relay_and_count_in_the_hop_term(tmp_path):
    edge = longest_link_m(10.0)
    # s2 is 20 cost units from the base: out of range without a breadcrumb
    course = line_world([edge - 5.0, edge - 5.0], [10.0, 10.0])
    assert in_comms(tmp_path, course) == ["s0", "s1"]
    relayed = course.replace("[comms]", '[comms]\nrelays = ["s1"]')
    assert in_comms(tmp_path, relayed, "b.toml") == ["s0", "s1", "s2"]
    # hops 1.5 m short of the edge: 2 m for the breadcrumb crossed puts s2 out of reach
    tight = line_world([edge - 1.5, edge - 1.5], [10.0, 10.0]).replace(
        "[comms]", '[comms]\nrelays = ["s1"]')
    assert in_comms(tmp_path, tight, "c.toml") == ["s0", "s1"]
    free = tight.replace('model = "subt"', 'model = "subt"\nhop_bonus_m = 0.0')
    assert in_comms(tmp_path, free, "d.toml") == ["s0", "s1", "s2"]


def test_relays_are_order_free(tmp_path):
    edge = longest_link_m(10.0)
    course = line_world([edge - 10.0] * 4, [10.0] * 4)  # 3 breadcrumbs crossed: +6 m
    a = load_scenario(write_toml(tmp_path, course.replace(
        "[comms]", '[comms]\nrelays = ["s1", "s3", "s2"]'), "a.toml"))
    b = load_scenario(write_toml(tmp_path, course.replace(
        "[comms]", '[comms]\nrelays = ["s3", "s2", "s1"]'), "b.toml"))
    assert a.comms.relays == b.comms.relays
    assert CommsModel(a).tables() == CommsModel(b).tables()
    assert len(CommsModel(a).in_comms_sectors()) == 5


def test_a_geometric_relay_extends_range_like_a_standing_robot(urban):
    placed, reached = with_coverage(urban, 1.0)
    assert reached == 1.0 and len(placed.comms.relays) == 1
    (relay,) = placed.comms.relays
    links, base = CommsModel(urban).tables()
    assert connected_sectors(links, base, 1 << relay) == (1 << len(urban.sectors)) - 1
    assert CommsModel(placed).tables()[1] == connected_sectors(links, base, 1 << relay)


@pytest.fixture(scope="module")
def small_world(tmp_path_factory):
    from conftest import SUBT_DATA, require
    dot = require(SUBT_DATA / "worlds" / "urban_circuit" / "02" / "urban_circuit_02.dot")
    data, _ = import_subt(dot)
    path = tmp_path_factory.mktemp("w") / "uc02.toml"
    write_scenario(data, path)
    return path


def test_coverage_reaches_its_target_within_one_sector(small_world):
    s = load_scenario(small_world)
    n = len(s.sectors)
    floor = coverage_share(s)
    hits = []
    for target in (0.3, 0.5, 0.75, 0.9, 1.0):
        placed, reached = with_coverage(s, target)
        assert reached == coverage_share(placed)
        assert (reached > floor) == bool(placed.comms.relays)
        within = abs(reached - target) <= 1.0 / n + 1e-9
        hits.append(within)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert apply_point(s, {"comms.coverage": target}) == placed
        said = [str(w.message) for w in caught]
        message = (f"comms.coverage = {target:g}: reached {reached:.3f} "
                   f"({len(placed.comms.relays)} relays)")
        assert said == ([] if within else [message])
    assert hits[-1] and sum(hits) >= 3  # full coverage is reachable; most targets are hit


def test_coverage_below_the_base_range_raises_the_path_loss(small_world):
    s = load_scenario(small_world)
    low = coverage_share(s) / 2  # below what the base covers on its own
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lossy = apply_point(s, {"comms.coverage": low})
    assert abs(coverage_share(lossy) - low) <= 1.0 / len(s.sectors) + 1e-9
    assert lossy.comms.fading_exponent > s.comms.fading_exponent and not lossy.comms.relays


def test_sweep_says_what_coverage_it_reached(urban):
    # relays cannot remove coverage, and the geometric model has no path-loss exponent
    with pytest.warns(UserWarning, match=r"comms.coverage = 0.1: reached 0.857 \(0 relays\)"):
        placed = apply_point(urban, {"comms.coverage": 0.1})
    assert placed == urban


def test_range_m_on_a_visibility_world_exits_2(tmp_path, small_world, capsys):
    text = small_world.read_text().replace('model = "subt"', 'model = "subt"\nrange_m = 10.0')
    bad = write_toml(tmp_path, text, "bad.toml")
    assert cli_main(["scenario", "check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "comms.range_m" in err[0]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'format = "ctaf-sweep/1"\nname = "x"\nscenario = "{small_world}"\n'
                     '[grid]\n"comms.range_m" = [10.0, 1000.0]\n')
    assert cli_main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.comms.range_m" in err[0]
    assert not (tmp_path / "out" / "summary.csv").exists()


def test_subt_fields_on_a_geometric_world_are_refused(tmp_path):
    text = line_world([10.0], [1.0]).replace('model = "subt"',
                                             'model = "geometric"\nmax_visibility_cost = 5.0')
    with pytest.raises(InputError) as err:
        load_scenario(write_toml(tmp_path, text))
    assert err.value.field == "comms.max_visibility_cost"


def test_unknown_relay_sector_refused(tmp_path):
    course = line_world([10.0], [1.0]).replace("[comms]", '[comms]\nrelays = ["s9"]')
    with pytest.raises(InputError) as err:
        load_scenario(write_toml(tmp_path, course))
    assert err.value.field == "comms.relays[0]"


def test_fading_exponent_sets_coverage(tmp_path, small_world):
    s = load_scenario(small_world)
    spec = load_sweep(write_toml(tmp_path, f'format = "ctaf-sweep/1"\nname = "x"\n'
                                 f'scenario = "{small_world}"\n[grid]\n'
                                 '"comms.fading_exponent" = [1.5, 4.0]\n', "sw.toml"))
    (_, nominal), (_, lossy) = point_scenarios(spec)
    assert nominal == s
    assert coverage_share(lossy) < coverage_share(nominal)
    assert lossy == replace(s, comms=replace(s.comms, fading_exponent=4.0))


@pytest.mark.slow
def test_coverage_sweep_writes_fig6(tmp_path, small_world):
    from ctaf.experiments.coverage_figure import saturation
    from ctaf.experiments.sweep import run_sweep
    sweep = write_toml(tmp_path, f'format = "ctaf-sweep/1"\nname = "fig6"\n'
                       f'scenario = "{small_world}"\npolicies = ["naive"]\nepisodes = 2\n'
                       '[grid]\n"comms.coverage" = [0.5, 1.0]\n'
                       '"robots.mobility_failure_rate_per_h" = [0.0, 4.0]\n', "sw.toml")
    table, rows = run_sweep(load_sweep(sweep), tmp_path / "out", progress=False)
    assert [r["comms_coverage"] for r in rows][::2] == [pytest.approx(0.5, abs=1 / 21),
                                                        1.0]
    for name in ("coverage.csv", "coverage.md", "coverage_lines.png", "coverage_heatmap.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    with open(tmp_path / "out" / "coverage.csv") as fh:
        lines = list(csv.DictReader(fh))
    assert len(lines) == 4 and "benefit saturates at" in table
    total = load_scenario(small_world).total_artifacts_expected
    scored = [float(line["scored_pct"]) for line in lines]
    assert scored == pytest.approx([100 * r["reward_mean"] / total for r in
                                    sorted(rows, key=lambda r: (r["robots.mobility_failure_rate_per_h"],
                                                                r["comms_coverage"]))])
    points = [{"coverage_reached": c, "scored_pct": s}
              for c, s in ((0.1, 10.0), (0.5, 30.0), (0.9, 48.0), (1.0, 50.0))]
    assert saturation(points) == 0.9  # 38 of 40 points gained: the first at >= 90% of the gain
    assert saturation([{"coverage_reached": 0.1, "scored_pct": 5.0},
                       {"coverage_reached": 1.0, "scored_pct": 4.0}]) is None
