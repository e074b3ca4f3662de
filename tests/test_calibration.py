"""Calibration files: schema errors, the table as a PhysicalSource, resume, verify."""

from __future__ import annotations

import copy
import json
import warnings

import pytest

from conftest import require

from ctaf import cli
from ctaf.capability import calibration as cal
from ctaf.capability.defaults import DEFAULT_CALIBRATION, load_model
from ctaf.capability.model import Hazard, RobotCapability
from ctaf.capability.prior import PriorTable
from ctaf.errors import InputError


def _doc():
    entries = []
    for rise, k in ((0.05, 20), (0.10, 18), (0.15, 1), (0.20, 0)):
        outcomes = ["success"] * k + ["stuck"] * (20 - k)
        entries.append(cal.summarize_entry("wheeled", "stairs", {"rise_m": rise, "run_m": 0.3,
                                                                 "steps": 6},
                                           {"wheel_radius_m": 0.165}, 7, outcomes))
    for w, k in ((0.3, 0), (0.6, 12), (1.5, 20)):
        outcomes = ["success"] * k + ["collision"] * (20 - k)
        entries.append(cal.summarize_entry("flying", "shaft", {"width_m": w, "height_m": 4.0},
                                           {"span_m": 0.32}, 9, outcomes))
    return cal.make_table(entries, {"pybullet": "3.2.7", "seed": 0, "date": "today",
                                    "git_commit": "abc"})


def test_summarize_entry_counts_and_interval():
    e = cal.summarize_entry("wheeled", "stairs", {"rise_m": 0.1}, {}, 1,
                            ["success"] * 18 + ["stuck", "flipped"])
    assert (e["trials"], e["successes"], e["p"]) == (20, 18, 0.9)
    assert e["failures"] == {"flipped": 1, "stuck": 1}
    assert e["ci95"][0] == pytest.approx(0.716, abs=2e-3)


def test_roundtrip(tmp_path):
    doc = _doc()
    path = cal.save(doc, tmp_path / "c.json")
    assert cal.load(path) == json.loads(json.dumps(doc))


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d.update(format=99), "format"),
    (lambda d: d.pop("format"), "format"),
    (lambda d: d.pop("entries"), "entries"),
    (lambda d: d["entries"][0].pop("seed"), "entries[0].seed"),
    (lambda d: d["entries"][1].update(successes=99), "entries[1].successes"),
    (lambda d: d["entries"][0].update(proxy="tracked"), "entries[0].proxy"),
    (lambda d: d["entries"][0].update(hazard="lava"), "entries[0].hazard"),
    (lambda d: d["entries"][3]["params"].pop("rise_m"), "entries[3].params.rise_m"),
    (lambda d: d["entries"][2]["failures"].update(stuck="many"), "entries[2].failures.stuck"),
    (lambda d: d["entries"][2]["failures"].update(exploded=1), "entries[2].failures.exploded"),
    (lambda d: d["fits"][0].pop("slope"), "fits[0].slope"),
])
def test_load_rejects_bad_fields(tmp_path, mutate, field):
    doc = copy.deepcopy(_doc())
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as err:
        cal.load(path)
    assert err.value.field == field and err.value.source == str(path)
    assert "\n" not in str(err.value)


def test_load_rejects_missing_and_garbage(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        cal.load(tmp_path / "nope.json")
    bad = tmp_path / "garbage.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        cal.load(bad)


def test_cli_bad_file_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "v2.json"
    bad.write_text(json.dumps({**_doc(), "format": 2}))
    assert cli.main(["calibration", "show", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "format" in err[0] and "unknown version" in err[0]
    assert cli.main(["calibrate", "--proxies", "wheeled,hovercraft"]) == 2
    assert "--proxies" in capsys.readouterr().err


def test_table_uses_fits_and_documented_fallback(tmp_path):
    path = cal.save(_doc(), tmp_path / "c.json")
    table = cal.CalibrationTable.load(path)
    assert table.label == f"calibration {path}"
    wheeled, flying = RobotCapability.make("wheeled"), RobotCapability.make("flying")
    low = table.physical_success(wheeled, Hazard.make("stairs", rise_m=0.05))
    ref = table.physical_success(wheeled, Hazard.make("stairs", rise_m=0.15))
    assert low > 0.9 and ref < 0.2 and low > ref
    assert table.physical_success(flying, Hazard.make("shaft", width_m=1.5)) > \
        table.physical_success(flying, Hazard.make("shaft", width_m=0.4))
    assert table.physical_success(wheeled, Hazard.make("none")) == 1.0
    slope = Hazard.make("slope", angle_deg=20)
    with pytest.warns(cal.CalibrationFallbackWarning, match="not calibrated"):
        p = table.physical_success(wheeled, slope)
    assert p == PriorTable().physical_success(wheeled, slope) and p != 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # second time: no warning
        table.physical_success(wheeled, slope)
    assert ("wheeled", "slope") in table.fallbacks


def test_load_model_default_and_opt_in_prior(tmp_path):
    assert "prior" in load_model(prior=True).label
    path = cal.save(_doc(), tmp_path / "c.json")
    assert load_model(str(path)).label == f"calibration {path}"
    with pytest.raises(InputError):
        load_model(str(path), prior=True)
    with pytest.raises(InputError):
        load_model(str(tmp_path / "missing.json"))
    if DEFAULT_CALIBRATION.exists():
        assert load_model().label == f"calibration {DEFAULT_CALIBRATION}"


def _reference_only(doc):
    """The shipped table without its robot-parameter axis entries."""
    return {**doc, "entries": [e for e in doc["entries"] if not e.get("axis")]}


def test_shipped_default_table_is_valid_and_complete():
    require(DEFAULT_CALIBRATION, "the shipped calibration table")
    doc = _reference_only(cal.load(DEFAULT_CALIBRATION))
    pairs = {(e["proxy"], e["hazard"]) for e in doc["entries"]}
    proxies = {p for p, _ in pairs}
    assert {"wheeled", "flying"} <= proxies
    from ctaf.physics.registry import proxy_class
    for proxy in proxies:
        for hazard in cal.HAZARD_NAMES:
            unsupported = hazard in proxy_class(proxy).unsupported_hazards
            assert ((proxy, hazard) in pairs) != unsupported
            assert not unsupported or any(f"{proxy} x {hazard}" in n for n in doc["notes"])
    assert all(e["trials"] >= 40 for e in doc["entries"])
    for proxy in proxies:
        for hazard in ("stairs", "rubble", "shaft"):
            assert sum(e["proxy"] == proxy and e["hazard"] == hazard for e in doc["entries"]) >= 5
    ref = [e for e in doc["entries"] if e["hazard"] == "stairs" and e["params"]["rise_m"] == 0.15
           and e["params"]["run_m"] == 0.3 and e["params"]["steps"] == 6]
    assert {e["proxy"] for e in ref} == proxies
    for key in ("pybullet", "seed", "date", "git_commit"):
        assert key in doc["provenance"]


def _shipped_entry(doc, proxy, hazard, x):
    param = cal.FIT_PARAMETER[hazard]
    return min((e for e in doc["entries"] if e["proxy"] == proxy and e["hazard"] == hazard),
               key=lambda e: abs(e["params"][param] - x))


def test_shipped_table_contrasts():
    require(DEFAULT_CALIBRATION, "the shipped calibration table")
    doc = _reference_only(cal.load(DEFAULT_CALIBRATION))
    proxies = {e["proxy"] for e in doc["entries"]}
    stairs = sorted((e for e in doc["entries"] if e["proxy"] == "wheeled"
                     and e["hazard"] == "stairs"), key=lambda e: e["params"]["rise_m"])
    assert stairs[0]["p"] > 0.8 and _shipped_entry(doc, "wheeled", "stairs", 0.15)["p"] <= 0.2
    assert all(a["p"] >= b["p"] - 0.1 for a, b in zip(stairs, stairs[1:]))
    for ground in proxies & {"wheeled", "legged"}:
        assert all(e["successes"] == 0 for e in doc["entries"]
                   if e["proxy"] == ground and e["hazard"] == "shaft")
    assert _shipped_entry(doc, "flying", "shaft", 1.5)["p"] > \
        _shipped_entry(doc, "flying", "shaft", 0.45)["p"] + 0.3
    assert min(e["p"] for e in doc["entries"]
               if e["proxy"] == "flying" and e["hazard"] == "rubble") >= 0.8
    assert _shipped_entry(doc, "legged", "stairs", 0.15)["p"] >= 0.8


def test_shipped_table_rubble_hurts_wheeled_more_than_legged():
    require(DEFAULT_CALIBRATION, "the shipped calibration table")
    doc = _reference_only(cal.load(DEFAULT_CALIBRATION))
    rubble = {(e["proxy"], e["params"]["height_m"]): e["p"] for e in doc["entries"]
              if e["hazard"] == "rubble" and e["proxy"] in ("wheeled", "legged")}
    heights = sorted({h for _, h in rubble})
    # over the calibrated range, and on the high debris where it matters
    assert sum(rubble["wheeled", h] for h in heights) < sum(rubble["legged", h] for h in heights)
    assert all(rubble["wheeled", h] < rubble["legged", h] for h in heights[-2:])


# --- runs with real (short) physics trials --------------------------------------
from ctaf.physics import runner  # noqa: E402


def _small_entries(trials=3):
    cap = runner.default_capability("flying")  # the cheapest proxy (~0.05 s a trial)
    out = []
    for w in (0.5, 1.5):
        params = {"width_m": w, "height_m": 1.2}
        key = runner.entry_key("flying", "passage", params, cap)
        out.append(runner.Entry("flying", "passage", params, cap, runner.entry_seed(5, key),
                                trials, runner.proxy_source("flying")))
    return out


class _Kill(Exception):
    pass


def test_resume_from_killed_log_without_duplicates(tmp_path):
    entries = _small_entries()
    log = tmp_path / "trials.jsonl"
    seen = []

    def kill_after_two(rec):
        seen.append(rec)
        if len(seen) == 2:
            raise _Kill

    with pytest.raises(_Kill):
        runner.run_entries(entries, log, workers=1, on_result=kill_after_two)
    with log.open("a") as fh:  # a write torn by the kill
        fh.write('{"key": "half a li')
    st = runner.run_entries(entries, log, workers=1)
    assert (st.skipped, st.ran) == (2, 4)
    recs = [json.loads(line) for line in log.read_text().splitlines()
            if line.strip() and line.endswith("}") and line.startswith('{"')
            and '"outcome"' in line]
    keys = [(r["key"], r["trial"]) for r in recs]
    assert len(keys) == len(set(keys)) == 6
    # Same counts as a run that was never interrupted.
    fresh = tmp_path / "fresh.jsonl"
    runner.run_entries(entries, fresh, workers=1)
    assert runner.summarize(entries, log) == runner.summarize(entries, fresh)
    # Rerunning a complete log does nothing.
    assert runner.run_entries(entries, log, workers=1).ran == 0


def test_verify_detects_tampering(tmp_path, capsys):
    entries = _small_entries(2)
    log = tmp_path / "t.jsonl"
    runner.run_entries(entries, log, workers=1)
    doc = cal.make_table(runner.summarize(entries, log), runner.provenance(5))
    rows = runner.verify(doc, workers=1)
    assert all(r["match"] for r in rows) and len(rows) == 2
    path = cal.save(doc, tmp_path / "ok.json")
    assert cli.main(["calibration", "verify", str(path), "--workers", "1"]) == 0
    bad = copy.deepcopy(doc)
    e = next(e for e in bad["entries"] if e["successes"] > 0)
    e["successes"] -= 1
    e["failures"]["collision"] = e["failures"].get("collision", 0) + 1
    path = cal.save(bad, tmp_path / "bad.json")
    assert cli.main(["calibration", "verify", str(path), "--workers", "1"]) == 1
    assert "MISMATCH" in capsys.readouterr().out


@pytest.mark.slow
def test_results_independent_of_worker_count(tmp_path):
    entries = _small_entries(3)
    runner.run_entries(entries, tmp_path / "w1.jsonl", workers=1)
    runner.run_entries(entries, tmp_path / "w2.jsonl", workers=2)
    a = runner.read_log(tmp_path / "w1.jsonl")
    b = runner.read_log(tmp_path / "w2.jsonl")
    strip = lambda r: {k: v for k, v in r.items() if k != "wall_s"}  # noqa: E731
    assert a.keys() == b.keys() and all(strip(a[k]) == strip(b[k]) for k in a)


@pytest.mark.slow
def test_killed_cli_run_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out, log = tmp_path / "c.json", tmp_path / "c.trials.jsonl"
    cmd = [sys.executable, "-m", "ctaf.cli", "calibrate", "--proxies", "flying",
           "--hazards", "passage", "--levels", "2", "--trials", "20", "--axis-trials", "0",
           "--workers", "1",
           "--out", str(out), "--log", str(log)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and (not log.exists() or
                                      log.read_text().count("\n") < 3):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = log.read_text().count("\n")
    assert 3 <= before < 40 and not out.exists()
    done = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert f"resumed from {log}" in done.stdout
    recs = runner.read_log(log)
    assert len(recs) == 40
    lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
    assert len(lines) - (lines[-1] == "") <= 41  # at most one torn line from the kill
    doc = cal.load(out)
    assert sum(e["trials"] for e in doc["entries"]) == 40


def test_records_of_changed_proxy_code_are_not_reused(tmp_path):
    import dataclasses

    entries = _small_entries(2)
    log = tmp_path / "t.jsonl"
    assert runner.run_entries(entries, log, workers=1).ran == 4
    assert runner.run_entries(entries, log, workers=1).ran == 0
    # Records made by other proxy code (another source hash) are not reused ...
    old = [json.loads(line) for line in log.read_text().splitlines()]
    log.write_text("".join(json.dumps({**r, "source": "old"}) + "\n" for r in old))
    assert runner.run_entries(entries, log, workers=1).ran == 4
    assert entries[0].source == runner.proxy_source("flying") != ""
    # ... and a proxy edited during a run stops it.
    edited = [dataclasses.replace(e, source="edited") for e in entries]
    with pytest.raises(RuntimeError, match="source changed"):
        runner.run_entries(edited, tmp_path / "other.jsonl", workers=1)
    doc = {"provenance": {"proxy_sources": {"flying": "0" * 16}}}
    assert runner.source_changes(doc) and "flying" in runner.source_changes(doc)[0]


def _abort_on_trial_one(entry, trial):
    """A trial function whose worker dies on trial 1 of the first entry (os.abort)."""
    import os
    if trial == 1 and entry.params["width_m"] == 0.5:
        os.abort()
    return _REAL_RUN_ONE(entry, trial)


_REAL_RUN_ONE = runner._run_one


@pytest.mark.slow
def test_a_dying_worker_errs_one_trial_the_rest_run_and_a_rerun_retries(tmp_path, monkeypatch):
    entries = _small_entries(3)
    # the workers import this module by name (sys.path is the parent's), so they abort too
    monkeypatch.setattr(runner, "_run_one", _abort_on_trial_one)
    log = tmp_path / "trials.jsonl"
    st = runner.run_entries(entries, log, workers=2)
    assert [(e["seed"], e["trial"]) for e in st.errors] == [(entries[0].seed, 1)]
    assert "worker died" in st.errors[0]["error"]
    assert st.ran == sum(e.trials for e in entries) - 1
    with pytest.raises(runner.TrialErrors, match="a rerun retries them"):
        st.raise_errors(log)
    monkeypatch.setattr(runner, "_run_one", _REAL_RUN_ONE)
    again = runner.run_entries(entries, log, workers=2)
    assert (again.ran, again.errors) == (1, [])
    fresh = tmp_path / "fresh.jsonl"
    runner.run_entries(entries, fresh, workers=1)
    assert runner.summarize(entries, log) == runner.summarize(entries, fresh)


def test_a_trial_that_raises_is_logged_as_an_error_and_retried(tmp_path, monkeypatch):
    from ctaf.physics import trial
    entries = _small_entries(2)
    real = trial.run_trial

    def flaky(proxy, hazard, params, seed, i, **kw):
        if i == 0 and params == entries[1].params:
            raise RuntimeError("pybullet said no")
        return real(proxy, hazard, params, seed, i, **kw)
    monkeypatch.setattr(trial, "run_trial", flaky)
    log = tmp_path / "t.jsonl"
    st = runner.run_entries(entries, log, workers=1)
    assert len(st.errors) == 1 and "pybullet said no" in st.errors[0]["traceback"]
    monkeypatch.setattr(trial, "run_trial", real)
    assert runner.run_entries(entries, log, workers=1).ran == 1
