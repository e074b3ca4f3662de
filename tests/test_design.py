"""ctaf experiment design: the autonomy gap in the rules, the factors, the claims, resume."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import pytest

from ctaf.capability.defaults import load_model
from ctaf.capability.model import CapabilityModel, Hazard, operational_factor
from ctaf.cli import main
from ctaf.experiments.design import (
    RunSettings,
    design_factors,
    mobility_acts,
    mobility_scenario,
    run_design,
    sobol_points,
)
from ctaf.mission.rules import Rules
from ctaf.world.scenario import load_scenario

URBAN = Path(__file__).resolve().parents[1] / "ctaf" / "world" / "builtin" / "urban.toml"


def _urban_with(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "urban.toml"
    path.write_text(URBAN.read_text() + "\n" + extra)
    return path


def test_the_autonomy_gap_moves_unsupervised_crossings_only(tmp_path, prior_model):
    tables = {}
    for gap in (0.0, 1.0, 2.0):
        scenario = load_scenario(_urban_with(tmp_path, f"[autonomy]\ngap = {gap}\n"))
        tables[gap] = Rules(scenario, prior_model).p_cross
    flat = {gap: [pair for row in t for pair in row] for gap, t in tables.items()}
    for zero, one, two in zip(flat[0.0], flat[1.0], flat[2.0]):
        assert zero[1] == one[1] == two[1]             # supervised: unchanged
        assert zero[0] == pytest.approx(zero[1])       # gap 0: as safe as guided
        assert two[0] <= one[0] <= zero[0]
    assert any(two[0] < one[0] for one, two in zip(flat[1.0], flat[2.0]))
    stairs = Hazard.make("stairs")
    assert operational_factor(stairs, False, "urban", 1.0) == operational_factor(stairs, False,
                                                                                   "urban")


def test_an_autonomy_gap_out_of_range_is_one_line_and_exit_2(tmp_path, capsys):
    path = _urban_with(tmp_path, "[autonomy]\ngap = 6.0\n")
    assert main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "autonomy.gap" in err[0] and str(path) in err[0]
    path = _urban_with(tmp_path, "[autonomy]\nlevel = 1.0\n")
    assert main(["scenario", "check", str(path)]) == 2
    assert "autonomy.level" in capsys.readouterr().err


@pytest.mark.parametrize("args, flag", [
    (["--sobol", "3"], "--sobol"),
    (["--policy", "naive", "--mcts", "iterations=5"], "--mcts"),
    (["--team", "legged:0"], "--team"),
    (["--events", "no_such_events.toml"], "no_such_events.toml"),
    (["--calibration", "no_such_table.json"], "no_such_table.json"),
    (["--prior", "--factors", "perception,mobility"], "--factors"),  # the prior: no mobility
])
def test_bad_design_arguments_are_one_line_and_exit_2(tmp_path, capsys, args, flag):
    assert main(["experiment", "design", "urban", "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0]
    assert not (tmp_path / "out" / "points").exists()  # nothing ran


def test_an_unwritable_out_is_refused_before_any_episode(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["experiment", "design", "urban", "--out", str(blocker / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_an_unknown_scenario_is_exit_2(tmp_path, capsys):
    assert main(["experiment", "design", "nowhere.toml", "--out", str(tmp_path)]) == 2
    assert "nowhere.toml" in capsys.readouterr().err


class _WheelSource:
    """A physical source in which the wheel radius decides the stairs (for the switch)."""

    label = "wheel-radius test source"

    def physical_success(self, capability, hazard):
        if hazard.type == "stairs" and capability.type == "wheeled":
            return 1.0 if capability.param("wheel_radius_m") >= 0.2 else 0.0
        return 1.0


def test_the_mobility_factor_is_on_only_where_the_model_uses_the_parameters(urban):
    prior = load_model(None, True)  # the labelled prior knows no robot parameters
    assert not mobility_acts(urban, prior)
    factors, notes = design_factors(urban, prior)
    assert "mobility" not in [f.name for f in factors] and notes[0].startswith("mobility")
    assert mobility_acts(urban, load_model(None, False))  # the shipped axes
    acting = CapabilityModel(_WheelSource())
    assert mobility_acts(urban, acting)
    assert [f.area for f in design_factors(urban, acting)[0]] == [
        "mobility", "perception", "perception", "communication", "autonomy"]
    small, large = mobility_scenario(urban, 0.0), mobility_scenario(urban, 1.0)
    by_type = {r.type: r.capability for r in large.robots}
    assert by_type["wheeled"].param("wheel_radius_m") == 0.21
    assert {r.type: r.capability for r in small.robots}["legged"].param("leg_length_m") == 0.40


def test_each_factor_knows_where_the_scenario_sits_on_its_range(urban, prior_model):
    factors = {f.name: f for f in design_factors(urban, prior_model)[0]}
    assert factors["perception"].own_u(urban) == pytest.approx(0.75)        # 0.9 in 0.6..1
    assert factors["perception_failure_rate_per_h"].own_u(urban) == 1.0      # none: the best
    assert factors["comms.range_m"].own_u(urban) == pytest.approx(30 / 80)  # 40 m in 10..90
    assert factors["autonomy.gap"].own_u(urban) == pytest.approx(0.5)
    mixed = replace(urban, robots=(urban.robots[0], replace(
        urban.robots[1], capability=urban.robots[1].capability.with_params(perception=0.7))))
    assert factors["perception"].own_u(mixed) is None


def test_the_sobol_design_is_seeded_and_every_point_is_its_own_scenario(urban, prior_model):
    factors, _ = design_factors(urban, prior_model)
    u1, p1 = sobol_points(urban, factors, 4, seed=3)
    u2, p2 = sobol_points(urban, factors, 4, seed=3)
    assert (u1 == u2).all() and [pid for pid, _ in p1] == [pid for pid, _ in p2]
    assert len(p1) == 4 * (2 * len(factors) + 2)
    gaps = {s.autonomy_gap for _, s in p1}
    assert len(gaps) > 4 and all(0.0 <= g <= 2.0 for g in gaps)


def _run(scenario, out, workers=1, episodes=6, sobol=0):
    settings = RunSettings("naive", episodes, 0, prior=True)
    return run_design(scenario, settings, out, workers, sobol_samples=sobol, sobol_episodes=2,
                      progress=False)


def test_a_killed_design_resumes_without_losing_or_duplicating_rows(tmp_path, urban):
    first = _run(urban, tmp_path / "a", workers=2)
    oat = (tmp_path / "a" / "oat.csv").read_text()
    stores = sorted((tmp_path / "a" / "points").glob("oat-*.jsonl"))
    assert len(stores) == 1 + 4 * 5
    # a kill: one store cut short mid-line, another lost
    lines = stores[3].read_text().splitlines(keepends=True)
    stores[3].write_text("".join(lines[:2]) + lines[2][:15])
    stores[5].unlink()
    again = _run(urban, tmp_path / "a", workers=1)
    assert (tmp_path / "a" / "oat.csv").read_text() == oat  # workers 2 then 1: the same
    for store in stores:
        assert len(store.read_text().splitlines()) == 6
    assert [r["factor"] for r in again["ranking"]] == [r["factor"] for r in first["ranking"]]


def test_the_design_does_not_depend_on_the_order_of_the_team(tmp_path, urban):
    _run(urban, tmp_path / "a")
    _run(replace(urban, robots=urban.robots[::-1]), tmp_path / "b")
    assert (tmp_path / "a" / "oat.csv").read_text() == (tmp_path / "b" / "oat.csv").read_text()


@pytest.mark.slow
def test_the_design_reproduces_the_papers_claims_on_urban(tmp_path, capsys):
    out = tmp_path / "design"
    assert main(["experiment", "design", "urban", "--policy", "naive", "--episodes", "80",
                 "--sobol", "8", "--sobol-episodes", "6", "--workers", "2",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    claims = (out / "claims.md").read_text()
    assert claims.count("| yes ") == 3, claims  # perception, autonomy, comms' saturation
    for name in ("response.png", "ranking.csv", "ranking.md", "oat.csv", "sobol.csv",
                 "sobol.md", "sobol_pairs.csv", "sobol.png", "provenance.json"):
        assert (out / name).stat().st_size > 0, name
    assert "mobility" in printed and "note: mobility" not in printed  # the shipped axes
    with open(out / "ranking.csv") as fh:
        rows = list(csv.DictReader(fh))
    keys = [float(r["reward_per_10pct_range"]) for r in rows]
    assert keys == sorted(keys, reverse=True)
    by_name = {r["factor"]: r for r in rows}  # urban has no perception failures already
    assert by_name["perception_failure_rate_per_h"]["measured"] == "at the best end already"
    assert float(by_name["perception"]["reward_per_10pct_range"]) > 0


def test_on_a_subt_world_communication_is_the_comms_coverage(subt_worlds):
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.design import design_factors
    from ctaf.world.coverage import coverage_share
    from ctaf.world.scenario import parse_scenario
    from ctaf.world.subt import import_subt
    data, _ = import_subt(subt_worlds / "final_event" / "04" / "final_event_04.dot")
    world = parse_scenario(data, "final_event_04")
    factors, _ = design_factors(world, load_model())
    comms = next(f for f in factors if f.area == "communication")
    assert comms.name == "comms.coverage"
    low, high = comms.apply(world, 0.3), comms.apply(world, 1.0)
    assert comms.read(high) == [coverage_share(high)] == [1.0]
    assert abs(coverage_share(low) - 0.3) <= 1.0 / len(world.sectors) + 1e-9
