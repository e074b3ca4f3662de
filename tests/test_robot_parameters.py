"""Robot parameters through the physics: overrides, axis fits, the shipped axes, contrasts."""

from __future__ import annotations

import collections
import math
import warnings

import numpy as np
import pytest
from conftest import MINIMAL, require, write_toml

from ctaf import cli
from ctaf.capability import axes
from ctaf.capability import calibration as cal
from ctaf.capability.defaults import DEFAULT_CALIBRATION
from ctaf.capability.model import CapabilityModel, Hazard, RobotCapability
from ctaf.capability.stats import LogisticFit
from ctaf.physics.parameters import ROBOT_PARAMETERS, UNMODELLED, override_problem
from ctaf.physics.registry import default_capability, proxy_class
from ctaf.world.scenario import load_scenario

STAIRS = '''
[passages.hazard]
type = "stairs"
rise_m = 0.10
'''


def _scenario(tmp_path, rtype: str, overrides: dict[str, float], hazard: str = STAIRS):
    text = MINIMAL.replace('[[passages]]\nbetween = ["a", "b"]\n',
                           '[[passages]]\nbetween = ["a", "b"]\n' + hazard)
    text = text.replace('type = "wheeled"', f'type = "{rtype}"')
    if overrides:
        text += "[robots.capability]\n" + "".join(f"{k} = {v}\n" for k, v in overrides.items())
    return write_toml(tmp_path, text)


def _shipped() -> cal.CalibrationTable:
    require(DEFAULT_CALIBRATION, "the shipped calibration table")
    return cal.CalibrationTable.load(DEFAULT_CALIBRATION)


# --- the parameter interface ----------------------------------------------------------

@pytest.mark.parametrize("proxy", ["wheeled", "legged", "flying"])
def test_proxies_expose_their_parameters_with_reference_defaults(proxy):
    params = proxy_class(proxy).parameters
    assert params is ROBOT_PARAMETERS[proxy] and params
    for name, spec in params.items():
        # legged width_m is the one parameter the reference entries were keyed without
        # (docs/calibration.md); tests/test_legged_width.py checks its default.
        if (proxy, name) != ("legged", "width_m"):
            assert spec.default == default_capability(proxy)[name]
        assert spec.lo < spec.default < spec.hi
        assert spec.axes and spec.default not in spec.levels


def test_override_problems_name_the_reason():
    assert override_problem("wheeled", "wheel_radius_m", 0.19) is None
    assert "outside the calibrated range" in override_problem("wheeled", "wheel_radius_m", 0.5)
    assert override_problem("legged", "width_m", 0.4) is None
    assert "outside the calibrated range" in override_problem("legged", "width_m", 0.5)
    assert "span_m" in override_problem("flying", "width_m", 0.4)
    assert override_problem("wheeled", "speed_mps", 3.0) is None   # not physical: no range


# --- scenario overrides: refused with one line, exit 2 --------------------------------

@pytest.mark.parametrize("rtype,key,value,words", [
    ("wheeled", "wheel_radius_m", 0.5, "outside the calibrated range"),
    ("legged", "leg_length_m", 0.2, "outside the calibrated range"),
    ("flying", "thrust_to_weight", 1.0, "outside the calibrated range"),
    ("wheeled", "height_m", 0.5, "not modelled"),
    ("legged", "width_m", 0.5, "outside the calibrated range"),
    ("legged", "width_m", 0.2, "outside the calibrated range"),
])
def test_bad_override_exits_2_with_one_line(tmp_path, capsys, rtype, key, value, words):
    path = _scenario(tmp_path, rtype, {key: value})
    assert cli.main(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and key in err[0] and words in err[0]


def test_every_unmodelled_capability_is_a_default_one():
    from ctaf.capability.model import DEFAULT_CAPABILITIES
    for rtype, names in UNMODELLED.items():
        assert set(names) <= set(DEFAULT_CAPABILITIES[rtype])


# --- the axis fit ---------------------------------------------------------------------

def test_axis_fit_recovers_a_planted_shift_and_keeps_the_reference_slice():
    ref = LogisticFit("rise_m", 12.0, -100.0, 0.05, 0.25)
    c_true, d_true, e_true, rng = 40.0, 100.0, -1000.0, np.random.default_rng(3)

    def shift(x, y):
        return (c_true + d_true * x) * (y - 0.165) + e_true * (y - 0.165) ** 2

    cells = []
    for y in (0.12, 0.14, 0.19, 0.21):
        for x in (0.075, 0.10, 0.125, 0.15):
            z = ref.intercept + ref.slope * x + shift(x, y)
            cells.append((x, y, int(rng.binomial(400, 1 / (1 + math.exp(-z)))), 400))
    fit = axes.fit_axis(ref, "wheeled", "stairs", "wheel_radius_m", 0.165, cells)
    assert (fit.y_min, fit.y_max) == (0.12, 0.21)
    for key, true in (("coef_ci95", c_true), ("curvature_ci95", e_true)):
        lo, hi = fit.to_dict()[key]
        assert lo < true < hi, key
    for x in (0.08, 0.12):   # the fitted shift is close where the data are
        for y in (0.12, 0.21):
            assert fit.shift(x, y) == pytest.approx(shift(x, y), abs=0.4)
    assert axes.probability(ref, [fit], 0.12, {"wheel_radius_m": 0.165}) == ref(0.12)
    lo_p, hi_p = axes.interval(ref, fit, 0.1, 0.21)
    assert lo_p < axes.probability(ref, [fit], 0.1, {"wheel_radius_m": 0.21}) < hi_p


def test_axis_entries_do_not_move_the_reference_fit():
    ref_entries = [cal.summarize_entry("wheeled", "stairs", {"rise_m": r}, {"wheel_radius_m": 0.165},
                                       1, ["success"] * k + ["stuck"] * (20 - k))
                   for r, k in ((0.05, 20), (0.10, 19), (0.15, 2), (0.20, 0))]
    axis = [cal.summarize_entry("wheeled", "stairs", {"rise_m": r}, {"wheel_radius_m": 0.21},
                                2, ["success"] * k + ["stuck"] * (20 - k), "wheel_radius_m")
            for r, k in ((0.10, 20), (0.15, 9))]
    base = cal.make_table(ref_entries, {})
    both = cal.make_table(ref_entries + axis[::-1], {})
    assert both["fits"] == base["fits"] and base["axis_fits"] == []
    assert [f["robot_parameter"] for f in both["axis_fits"]] == ["wheel_radius_m"]
    assert cal.make_table(axis + ref_entries, {}) == both          # order-free
    table = cal.CalibrationTable(both)
    stairs = Hazard.make("stairs", rise_m=0.15)
    big = RobotCapability.make("wheeled", wheel_radius_m=0.21)
    assert table.physical_success(big, stairs) > table.physical_success(
        RobotCapability.make("wheeled"), stairs)


def test_a_parameter_without_an_axis_on_a_hazard_warns_once():
    doc = cal.make_table([cal.summarize_entry("wheeled", "rubble", {"height_m": h, "density": 0.3},
                                              {}, 1, ["success"] * k + ["stuck"] * (10 - k))
                          for h, k in ((0.05, 10), (0.3, 2))], {})
    table = cal.CalibrationTable(doc)
    robot = RobotCapability.make("wheeled", wheel_radius_m=0.19)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            table.physical_success(robot, Hazard.make("rubble", height_m=0.2))
    assert len([w for w in caught if issubclass(w.category, cal.CalibrationFallbackWarning)]) == 1


# --- the shipped table ----------------------------------------------------------------

def _p(table, rtype, hazard, **robot):
    return CapabilityModel(table).source.physical_success(RobotCapability.make(rtype, **robot),
                                                          hazard)


def test_shipped_table_has_every_axis_and_slopes():
    table = _shipped()
    have = {(f["proxy"], f["hazard"], f["robot_parameter"]) for f in table.doc["axis_fits"]}
    want = {(proxy, hazard, name) for proxy, params in ROBOT_PARAMETERS.items()
            for name, spec in params.items() for hazard in spec.axes}
    assert have == want
    for f in table.doc["axis_fits"]:
        spec = ROBOT_PARAMETERS[f["proxy"]][f["robot_parameter"]]
        assert (f["y_min"], f["y_max"]) == (spec.lo, spec.hi)
        assert f["transform"] == spec.transform
    assert {("wheeled", "slope"), ("flying", "slope")} <= set(table.fits)


@pytest.mark.parametrize("rtype,hazard,name,values", [
    ("wheeled", Hazard.make("stairs", rise_m=0.11), "wheel_radius_m", (0.12, 0.165, 0.21)),
    ("legged", Hazard.make("stairs", rise_m=0.20), "leg_length_m", (0.40, 0.5, 0.60)),
    ("flying", Hazard.make("shaft", width_m=0.55), "span_m", (0.48, 0.32, 0.22)),
    ("flying", Hazard.make("shaft", width_m=0.6708), "thrust_to_weight", (1.1, 1.2, 2.25)),
    ("wheeled", Hazard.make("passage", width_m=0.80), "width_m", (0.95, 0.67, 0.58)),
    ("legged", Hazard.make("passage", width_m=0.45), "width_m", (0.42, 0.321, 0.27)),
])
def test_shipped_override_moves_p_the_way_the_physics_says(tmp_path, rtype, hazard, name,
                                                           values):
    table = _shipped()
    ps = [_p(table, rtype, hazard, **{name: v}) for v in values]
    assert ps[0] < ps[1] < ps[2], ps
    # The same through a scenario file's override.
    s = _scenario(tmp_path, rtype, {name: values[2]})
    robot = load_scenario(str(s)).robots[0].capability
    assert table.physical_success(robot, hazard) == pytest.approx(ps[2])


def test_shipped_reference_robots_use_the_reference_fit():
    table = _shipped()
    for (proxy, hazard), fit in table.fits.items():
        x = (fit.x_min + fit.x_max) / 2
        h = Hazard.make(hazard, **{fit.parameter: x})
        assert _p(table, proxy, h) == fit(x)


def test_subt_hazards_need_no_fallback_for_wheeled_and_flying_slopes():
    table = _shipped()
    with warnings.catch_warnings():
        warnings.simplefilter("error", cal.CalibrationFallbackWarning)
        for rtype in ("wheeled", "flying"):
            for angle in (5.0, 15.0, 30.0):
                table.physical_success(RobotCapability.make(rtype),
                                       Hazard.make("slope", angle_deg=angle))


# --- contrasts on real physics, few trials --------------------------------------------

def _successes(proxy, hazard, params, capability, n, seed=11):
    from ctaf.physics.trial import run_trial
    return collections.Counter(run_trial(proxy, hazard, params, seed, i,
                                         capability=capability)["outcome"]
                               for i in range(n))["success"]


STAIRS_PARAMS = {"run_m": 0.30, "steps": 6}


@pytest.mark.slow
def test_larger_wheel_climbs_higher_stairs():
    params = {**STAIRS_PARAMS, "rise_m": 0.10}
    small = _successes("wheeled", "stairs", params, {"wheel_radius_m": 0.12}, 4)
    large = _successes("wheeled", "stairs", params, {"wheel_radius_m": 0.21}, 4)
    assert large >= small + 3


@pytest.mark.slow
def test_shorter_legs_climb_less():
    params = {**STAIRS_PARAMS, "rise_m": 0.20}
    short = _successes("legged", "stairs", params, {"leg_length_m": 0.40}, 3)
    long = _successes("legged", "stairs", params, {"leg_length_m": 0.60}, 3)
    assert long >= short + 2


@pytest.mark.slow
def test_wider_flyer_needs_a_wider_shaft():
    params = {"height_m": 4.0, "roughness_m": 0.02, "width_m": 0.55}
    narrow = _successes("flying", "shaft", params, {"span_m": 0.22}, 6)
    wide = _successes("flying", "shaft", params, {"span_m": 0.48}, 6)
    assert narrow >= wide + 3


@pytest.mark.slow
def test_weaker_flyer_fails_more_in_gusts():
    params = {"height_m": 4.0, "roughness_m": 0.02, "width_m": 0.6708}
    weak = _successes("flying", "shaft", params, {"thrust_to_weight": 1.1}, 6)
    strong = _successes("flying", "shaft", params, {"thrust_to_weight": 3.0}, 6)
    assert strong >= weak + 3


@pytest.mark.slow
def test_slope_steepness_stops_the_wheeled_robot_not_the_flyer():
    gentle, steep = {"angle_deg": 10.0, "length_m": 2.0}, {"angle_deg": 40.0, "length_m": 2.0}
    assert _successes("wheeled", "slope", gentle, None, 3) == 3
    assert _successes("wheeled", "slope", steep, None, 3) == 0
    assert _successes("flying", "slope", steep, None, 3) == 3


@pytest.mark.slow
def test_verify_reproduces_shipped_axis_entries():
    from ctaf.physics import runner
    doc = _shipped().doc
    picks = [next(e for e in doc["entries"] if e.get("axis") == name and e["proxy"] == proxy)
             for proxy, name in (("wheeled", "width_m"), ("flying", "thrust_to_weight"))]
    rows = runner.verify({**doc, "entries": picks}, workers=1)
    assert [r["match"] for r in rows] == [True, True]
    assert rows[0]["axis"] == {"width_m": picks[0]["capability"]["width_m"]}


def test_scenario_format_documents_exactly_the_calibrated_parameters():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "scenario-format.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 5 and cells[0] in ROBOT_PARAMETERS and cells[1].startswith("`"):
            lo, hi = (float(v) for v in cells[3].split("-"))
            rows[(cells[0], cells[1].split("`")[1])] = (float(cells[2]), (lo, hi))
    want = {(t, n): (s.default, (s.lo, s.hi)) for t, ps in ROBOT_PARAMETERS.items()
            for n, s in ps.items()}
    assert rows == want


def test_axis_plan_and_reuse(tmp_path, monkeypatch):
    from ctaf.physics import parameters, runner
    # One small flyer axis: two span levels at one passage width, 2 trials a cell.
    small = parameters.RobotParameter("span_m", 0.32, (0.22, 0.48), {"passage": (0.5566,)})
    monkeypatch.setitem(parameters.ROBOT_PARAMETERS["flying"], "span_m", small)
    monkeypatch.delitem(parameters.ROBOT_PARAMETERS["flying"], "thrust_to_weight")
    entries = runner.plan(["flying"], ["passage"], 2, 2, 0, axis_trials=2)
    axis = [e for e in entries if e.axis]
    assert [(e.capability["span_m"], e.trials) for e in axis] == [(0.22, 2), (0.48, 2)]
    assert len({e.seed for e in entries}) == len(entries)
    doc, st = runner.calibrate(["flying"], ["passage"], 2, 2, 0, tmp_path / "a.json",
                               tmp_path / "a.jsonl", axis_trials=2)
    assert st.ran == 8 and [f["robot_parameter"] for f in doc["axis_fits"]] == ["span_m"]
    again, st2 = runner.calibrate(["flying"], ["passage"], 2, 2, 0, tmp_path / "b.json",
                                  tmp_path / "b.jsonl", axis_trials=2, reuse=[doc])
    assert st2.ran == 0 and again["entries"] == doc["entries"]
    assert any(n.startswith("4 entries copied") for n in again["notes"])


def test_reuse_of_two_tables_copies_their_union_and_refuses_a_disagreement(tmp_path, capsys):
    from ctaf.physics import runner
    doc, _ = runner.calibrate(["flying"], ["passage"], 2, 2, 0, tmp_path / "a.json",
                              tmp_path / "a.jsonl")
    first, second = doc["entries"][:1], doc["entries"][1:]
    halves = [cal.make_table(part, {**doc["provenance"], "git_commit": name}) for part, name in
              ((first, "c1"), (first + second, "c2"))]
    union, st = runner.calibrate(["flying"], ["passage"], 2, 2, 0, tmp_path / "b.json",
                                 tmp_path / "b.jsonl", reuse=halves[::-1])
    assert st.ran == 0 and union["entries"] == doc["entries"]
    assert [n.split(" (")[0] for n in union["notes"] if "copied" in n] == [
        "1 entries copied from a table of commit c1", "2 entries copied from a table of commit c2"]
    wrong = {**first[0], "successes": first[0]["trials"] - first[0]["successes"],
             "failures": {"collision": first[0]["successes"]} if first[0]["successes"] else {},
             "p": 1.0 - first[0]["p"]}
    paths = []
    for name, entries in (("one", first), ("other", [wrong])):
        paths.append(tmp_path / f"{name}.json")
        cal.save(cal.make_table(entries, doc["provenance"]), paths[-1])
    code = cli.main(["calibrate", "--proxies", "flying", "--hazards", "passage", "--levels", "2",
                     "--trials", "2", "--axis-trials", "0", "--workers", "1",
                     "--out", str(tmp_path / "c.json"),
                     "--reuse", str(paths[0]), "--reuse", str(paths[1])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--reuse" in err[0] and "disagree" in err[0]
