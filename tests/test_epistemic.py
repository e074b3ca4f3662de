"""Calibration uncertainty (--epistemic): posterior draws, the nested design, the share."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from ctaf import cli
from ctaf.capability import calibration as cal
from ctaf.capability.defaults import DEFAULT_CALIBRATION, load_model
from ctaf.capability.epistemic import DRAW_KEY, PosteriorSource, draw_rng, posterior_model
from ctaf.capability.model import CapabilityModel, Hazard, RobotCapability
from ctaf.capability.prior import PriorTable
from ctaf.capability.stats import jeffreys_interval
from ctaf.errors import InputError
from ctaf.experiments.metrics import epistemic_share, mean_ci, nested_ci, summarize
from ctaf.experiments.runner import run_episodes, run_fingerprint
from ctaf.mission.model import MissionModel

LEGGED = RobotCapability.make("legged")
STAIRS_ENTRY = Hazard.make("stairs", rise_m=0.2)  # a calibrated level: 23/40 in the shipped file
STAIRS_FIT = Hazard.make("stairs", rise_m=0.18)   # between levels: the logistic fit


def _scaled(trials: int, path) -> str:
    """The shipped calibration with every entry at ``trials`` trials, same rates."""
    doc = cal.load(DEFAULT_CALIBRATION)
    entries = []
    for e in doc["entries"]:
        k = round(e["successes"] / e["trials"] * trials)
        entries.append({**e, "trials": trials, "successes": k, "p": k / trials,
                        "ci95": list(jeffreys_interval(k, trials)),
                        "failures": {"stuck": trials - k} if k < trials else {}})
    cal.save(cal.make_table(entries, {"synthetic": f"{trials} trials per entry"}), path)
    return str(path)


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


def test_draws_at_a_calibrated_level_centre_on_the_point_model():
    """The point model reads the fit at every level, so the draws centre there too
    (not on the raw trial rate of that level's entry)."""
    model = load_model()
    point = _logit(model.source.physical_success(LEGGED, STAIRS_ENTRY))
    logits = np.array([_logit(posterior_model(model, draw_rng(0, j)).source
                              .physical_success(LEGGED, STAIRS_ENTRY)) for j in range(3000)])
    assert len(np.unique(logits)) == len(logits) and np.all(logits != point)
    assert logits.mean() == pytest.approx(point, abs=4 * logits.std() / math.sqrt(3000))


def test_fit_draws_centre_on_the_fit_and_shrink_with_trials(tmp_path):
    sds = {}
    for trials in (40, 10000):
        model = load_model(_scaled(trials, tmp_path / f"c{trials}.json"))
        point = _logit(model.source.physical_success(LEGGED, STAIRS_FIT))
        logits = np.array([_logit(posterior_model(model, draw_rng(1, j)).source
                                  .physical_success(LEGGED, STAIRS_FIT)) for j in range(2000)])
        sds[trials] = logits.std()
        assert logits.mean() == pytest.approx(point, abs=4 * sds[trials] / math.sqrt(2000))
        assert sds[trials] > 0
    # Laplace: sd ~ 1/sqrt(n), so 250x the trials gives ~1/16 the spread
    assert 10 < sds[40] / sds[10000] < 25
    # next to a level (23/40 at 0.2 m) the fit is about as uncertain as that entry's Beta
    model = load_model()
    near = Hazard.make("stairs", rise_m=0.2 + 1e-6)
    logits = [_logit(posterior_model(model, draw_rng(2, j)).source.physical_success(LEGGED, near))
              for j in range(2000)]
    assert 0.6 < np.std(logits) / math.sqrt(1 / 23.5 + 1 / 17.5) < 1.3


def test_axis_shifts_are_drawn_with_their_laplace_spread():
    """A robot departing from the reference (a 0.21 m wheel) gets its own shift drawn:
    logit(p_robot) - logit(p_reference) within a draw spreads as the axis fit's
    standard error, around the point shift; the reference robot has no shift."""
    model = load_model()
    wheeled, big = RobotCapability.make("wheeled"), RobotCapability.make("wheeled",
                                                                        wheel_radius_m=0.21)
    stairs = Hazard.make("stairs", rise_m=0.1)
    axis = next(a for a in model.source.axes[("wheeled", "stairs")]
                if a.robot_parameter == "wheel_radius_m")
    shifts = []
    for j in range(2000):
        source = posterior_model(model, draw_rng(4, j)).source
        shifts.append(_logit(source.physical_success(big, stairs))
                      - _logit(source.physical_success(wheeled, stairs)))
    shifts = np.array(shifts)
    point, sd = axis.shift(0.1, 0.21), axis.shift_sd(0.1, 0.21)
    assert sd > 0.05
    assert shifts.mean() == pytest.approx(point, abs=4 * sd / math.sqrt(2000))
    assert 0.9 < shifts.std() / sd < 1.1
    # the reference robot's draws are those of the reference fits alone
    ref = posterior_model(model, draw_rng(4, 0)).source
    assert ref.physical_success(wheeled, stairs) == ref.table.fitted(
        ref.fits[("wheeled", "stairs")], wheeled, stairs)


def test_a_draw_is_consistent_and_the_operational_factor_is_kept():
    model = load_model()
    a = posterior_model(model, draw_rng(3, 0))
    b = posterior_model(model, draw_rng(3, 0))
    c = posterior_model(model, draw_rng(3, 1))
    hazards = [STAIRS_ENTRY, STAIRS_FIT, Hazard.make("rubble", height_m=0.2)]
    first = [a.source.physical_success(LEGGED, h) for h in hazards]
    # asked again, in another order, or by a second source of the same generator: the same
    assert [a.source.physical_success(LEGGED, h) for h in hazards[::-1]] == first[::-1]
    assert [b.source.physical_success(LEGGED, h) for h in hazards[::-1]] == first[::-1]
    assert [c.source.physical_success(LEGGED, h) for h in hazards] != first
    assert a.source.physical_success(LEGGED, Hazard.make("none")) == 1.0
    for h in hazards:
        ratio = model.success_probability(LEGGED, h, True) / \
            model.source.physical_success(LEGGED, h)
        assert a.success_probability(LEGGED, h, True) == pytest.approx(
            ratio * a.source.physical_success(LEGGED, h))


def test_mission_model_of_a_draw_has_other_crossing_probabilities(urban):
    point = MissionModel(urban, load_model()).rules.p_cross
    drawn = MissionModel(urban, posterior_model(load_model(), draw_rng(0, 0))).rules.p_cross
    assert point != drawn
    assert all(0.0 <= p <= 1.0 for row in drawn for pair in row for p in pair)


def test_prior_and_count_free_fits_are_input_errors(tmp_path):
    with pytest.raises(InputError) as exc:
        posterior_model(CapabilityModel(PriorTable()), np.random.default_rng(0))
    assert exc.value.field == "--epistemic" and "prior table has no trial counts" in str(exc.value)
    doc = cal.load(DEFAULT_CALIBRATION)
    path = tmp_path / "fits-only.json"
    path.write_text(json.dumps({**doc, "entries": [
        e for e in doc["entries"] if (e["proxy"], e["hazard"]) != ("legged", "stairs")]}))
    table = cal.CalibrationTable.load(path)
    with pytest.raises(InputError) as exc:
        PosteriorSource(table, np.random.default_rng(0))
    assert exc.value.source == str(path) and exc.value.field.startswith("fits[")
    assert "legged x stairs" in exc.value.reason


def test_runs_are_the_same_for_any_worker_count_and_chunking(urban):
    one = run_episodes(urban, "naive", 48, 5, workers=1, progress=False, epistemic=6)
    two = run_episodes(urban, "naive", 48, 5, workers=2, progress=False, epistemic=6,
                       chunk_size=5)
    assert one == two
    assert [r["physics_draw"] for r in one] == [k // 6 for k in range(48)]
    point = run_episodes(urban, "naive", 48, 5, progress=False)
    assert "physics_draw" not in point[0]
    assert run_fingerprint(urban, "naive", (), None, False) == \
        run_fingerprint(urban, "naive", (), None, False, None)
    assert len({run_fingerprint(urban, "naive", (), None, False, e) for e in (None, 5, 6)}) == 3
    assert one[0]["run"] != point[0]["run"]
    # the draw's generator comes from the run seed alone
    assert draw_rng(5, 2).bit_generator.seed_seq.spawn_key == (DRAW_KEY, 2)


def test_share_and_ci_track_the_number_of_trials(urban, tmp_path):
    """Same seeds: 10 000 trials per entry ~ the point CI; 4 trials: wider, larger share."""
    out = {}
    for trials in (10000, 4):
        path = _scaled(trials, tmp_path / f"c{trials}.json")
        point = summarize(run_episodes(urban, "supervision", 300, 0, calibration=path,
                                       progress=False))["reward"]
        nested = epistemic_share(run_episodes(urban, "supervision", 300, 0, calibration=path,
                                              progress=False, epistemic=10), "reward")
        out[trials] = (np.diff(point["ci95"])[0], np.diff(nested["ci95"])[0], nested)
        assert nested["draws"] == 30 and nested["episodes_per_draw"] == 10
        if trials == 10000:  # nearly the point physics: nearly the same episodes
            assert nested["mean"] == pytest.approx(point["mean"], abs=0.05)
    wp, we, big = out[10000]
    assert 0.6 < we / wp < 1.5 and big["share"] < 0.06
    wp4, we4, small = out[4]
    assert we4 > 1.3 * wp4 and we4 > 1.2 * we
    assert small["share"] > big["share"] + 0.05


def test_epistemic_share_recovers_known_components():
    rng = np.random.default_rng(0)
    draws, per, between, within = 400, 10, 1.0, 2.0
    effects = rng.normal(0.0, between, draws)
    rows = [{"physics_draw": j, "x": effects[j] + rng.normal(0.0, within)}
            for j in range(draws) for _ in range(per)]
    s = epistemic_share(rows, "x")
    assert s["share"] == pytest.approx(between ** 2 / (between ** 2 + within ** 2), abs=0.04)
    assert (s["draws"], s["episodes_per_draw"], s["episodes"]) == (draws, per, draws * per)
    means = [np.mean([r["x"] for r in rows if r["physics_draw"] == j]) for j in range(draws)]
    assert s["ci95"] == pytest.approx(mean_ci(means)["ci95"])  # draws are the units
    flat = [{"physics_draw": j, "x": float(rng.normal())} for j in range(50) for _ in range(4)]
    assert epistemic_share(flat, "x")["share"] < 0.1
    one_each = [{"physics_draw": j, "x": float(j)} for j in range(4)]
    assert math.isnan(epistemic_share(one_each, "x")["share"])  # no within-draw variance
    assert epistemic_share(one_each, "x")["ci95"] == pytest.approx(mean_ci([0, 1, 2, 3])["ci95"])
    unbalanced = nested_ci([1.0, 2.0, 3.0, 5.0, 6.0], [0, 0, 0, 1, 1])
    assert unbalanced["mean"] == pytest.approx(3.4) and unbalanced["ci95"][0] < 3.4
    with pytest.raises(ValueError, match="physics_draw"):
        epistemic_share([{"x": 1.0}], "x")


def test_cli_simulate_prints_the_share(capsys):
    assert cli.main(["simulate", "urban", "--episodes", "40", "--epistemic", "4"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("reward: total CI ["))
    assert "from the calibration:" in line and "(10 draws x 4 episodes)" in line
    assert cli.main(["simulate", "urban", "--episodes", "20", "--epistemic"]) == 0
    assert "(2 draws x 10 episodes)" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--epistemic", "--prior"], ["--epistemic", "prior table has no trial counts"]),
    (["--epistemic", "7"], ["--epistemic", "divide --episodes (20)"]),
    (["--epistemic", "20"], ["--epistemic", "at least 2 draws"]),
])
def test_cli_bad_epistemic_exits_2_with_one_line(argv, words, capsys):
    assert cli.main(["simulate", "urban", "--episodes", "20"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words)


def test_cli_calibration_without_counts_exits_2_with_one_line(tmp_path, capsys):
    doc = cal.load(DEFAULT_CALIBRATION)
    handmade = tmp_path / "handmade.json"
    handmade.write_text(json.dumps({**doc, "entries": [
        {k: v for k, v in e.items() if k not in ("trials", "successes")}
        for e in doc["entries"]]}))
    fits_only = tmp_path / "fits-only.json"
    fits_only.write_text(json.dumps({**doc, "entries": []}))
    base = ["simulate", "urban", "--episodes", "20"]
    assert cli.main(base + ["--calibration", str(handmade), "--epistemic"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(handmade) in err[0] and ".trials" in err[0]
    assert cli.main(base + ["--calibration", str(fits_only)]) == 0  # fine without --epistemic
    capsys.readouterr()
    assert cli.main(base + ["--calibration", str(fits_only), "--epistemic"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(fits_only) in err[0] and "fits[0]" in err[0]
    assert "--epistemic needs the trial counts" in err[0]


def test_compare_and_formations_write_the_share_column(tmp_path, capsys):
    assert cli.main(["compare", "urban", "--policies", "naive,random", "--episodes", "20",
                     "--epistemic", "5", "--out", str(tmp_path / "cmp")]) == 0
    out = capsys.readouterr().out
    assert "reward_calibration_share" in out.splitlines()[1]
    rows = list(csv.DictReader((tmp_path / "cmp" / "compare.csv").read_text().splitlines()))
    assert [r["policy"] for r in rows] == ["naive", "random"]
    assert all(0.0 <= float(r["reward_calibration_share"]) <= 1.0 for r in rows)
    stored = [json.loads(x) for x in (tmp_path / "cmp" / "rows.jsonl").read_text().splitlines()]
    assert sorted({r["physics_draw"] for r in stored}) == [0, 1, 2, 3]
    assert cli.main(["experiment", "formations", "urban", "--policy", "naive", "--teams",
                     "hybrid=wheeled:1,legged:1,legged=legged:2", "--episodes", "20",
                     "--epistemic", "5", "--out", str(tmp_path / "form")]) == 0
    assert "reward_calibration_share" in capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "form" / "formations.csv").read_text().splitlines()))
    assert [r["formation"] for r in rows] == ["hybrid", "legged"]
    assert all(0.0 <= float(r["reward_calibration_share"]) <= 1.0 for r in rows)
