"""Physics calibration tables: schema, load/save, summaries and the PhysicalSource.

A calibration file (JSON, ``format`` 1; see docs/calibration.md) holds:

- ``provenance``: pybullet version, root seed, date, git commit, command;
- ``entries``: one per (proxy, hazard, level): ``{proxy, hazard, params, capability,
  seed, trials, successes, p, ci95, failures}``;
- ``fits``: one logistic fit of success against the varied hazard parameter per
  (proxy, hazard type), over the reference robot's entries;
- ``axis_fits``: per (proxy, hazard type, robot parameter) with axis entries (an
  entry's ``axis`` names the robot parameter it varies), the logit shift of that
  parameter (:mod:`ctaf.capability.axes`).

:class:`CalibrationTable` answers ``physical_success(capability, hazard)`` from the
fit of (robot type, hazard type), shifted by the axis fits of the robot's
parameters that differ from the reference robot's. The uncalibrated-hazard rule: a plain passage
("none") is 1.0; a (robot type, hazard type) pair with no fit in the file (e.g.
slope) falls back to the labelled prior table, with a one-time warning per pair,
and the table lists such pairs in :attr:`CalibrationTable.fallbacks`. Parameter
values outside the calibrated range are clamped to it.
"""

from __future__ import annotations

import json
import math
import warnings
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

from ctaf.capability import axes as axis_model
from ctaf.capability.model import ROBOT_TYPES, Hazard, RobotCapability
from ctaf.capability.prior import PriorTable
from ctaf.capability.stats import LogisticFit, fit_logistic, jeffreys_interval
from ctaf.errors import InputError
from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.validation import read_json

FORMAT = 1
HAZARD_NAMES = ("stairs", "rubble", "shaft", "passage", "slope")
FAILURE_REASONS = ("flipped", "stuck", "fell", "collision", "timeout")
# The hazard parameter each fit is made against (the one the levels vary).
FIT_PARAMETER = {"stairs": "rise_m", "rubble": "height_m", "shaft": "width_m",
                 "passage": "width_m", "slope": "angle_deg"}
_ENTRY_FIELDS = ("proxy", "hazard", "params", "capability", "seed", "trials", "successes",
                 "p", "ci95", "failures")


class CalibrationFallbackWarning(UserWarning):
    """A hazard was not calibrated for a robot type; the labelled prior is used."""


def summarize_entry(proxy: str, hazard: str, params: dict[str, float],
                    capability: dict[str, float], seed: int,
                    outcomes: Iterable[str], axis: str | None = None) -> dict[str, Any]:
    """Build one table entry from trial outcomes (a Jeffreys 95% interval).

    ``axis`` names the robot parameter an axis entry varies (None: the reference robot).
    """
    counts = Counter(outcomes)
    n = sum(counts.values())
    k = counts.get("success", 0)
    lo, hi = jeffreys_interval(k, n)
    failures = {r: counts[r] for r in sorted(counts) if r != "success"}
    return {"proxy": proxy, "hazard": hazard, "params": dict(sorted(params.items())),
            "capability": dict(sorted(capability.items())), "seed": int(seed), "trials": n,
            "successes": k, "p": round(k / n, 6) if n else None,
            "ci95": [round(lo, 6), round(hi, 6)], "ci_method": "jeffreys",
            "failures": failures, **({"axis": axis} if axis else {})}


def fit_entries(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One logistic fit per (proxy, hazard type) over the reference robot's levels."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for e in entries:
        if e.get("axis"):
            continue
        groups.setdefault((e["proxy"], e["hazard"]), []).append(e)
    fits = []
    for (proxy, hazard), group in sorted(groups.items()):
        param = FIT_PARAMETER[hazard]
        group = sorted(group, key=lambda e: e["params"][param])
        fit = fit_logistic(param, [e["params"][param] for e in group],
                           [e["successes"] for e in group], [e["trials"] for e in group])
        fits.append({"proxy": proxy, "hazard": hazard, "levels": len(group), **fit.to_dict()})
    return fits


def fit_axes(entries: list[dict[str, Any]], fits: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One axis fit per (proxy, hazard type, robot parameter) with axis entries."""
    refs = {(f["proxy"], f["hazard"]): LogisticFit.from_dict(f) for f in fits}
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for e in entries:
        if e.get("axis") and (e["proxy"], e["hazard"]) in refs:
            groups.setdefault((e["proxy"], e["hazard"], e["axis"]), []).append(e)
    out = []
    for (proxy, hazard, name), group in sorted(groups.items()):
        x = FIT_PARAMETER[hazard]
        cells = [(e["params"][x], e["capability"][name], e["successes"], e["trials"])
                 for e in sorted(group, key=lambda e: (e["capability"][name], e["params"][x]))]
        reference = ROBOT_PARAMETERS[proxy][name].default
        fit = axis_model.fit_axis(refs[(proxy, hazard)], proxy, hazard, name, reference, cells,
                                  ROBOT_PARAMETERS[proxy][name].transform)
        out.append({**fit.to_dict(), "cells": len(cells)})
    return out


def _entry_order(e: dict[str, Any]) -> tuple:
    axis = e.get("axis") or ""
    return (e["proxy"], e["hazard"], axis, e["capability"].get(axis, 0.0),
            e["params"].get(FIT_PARAMETER[e["hazard"]], 0.0))


def make_table(entries: list[dict[str, Any]], provenance: dict[str, Any],
               notes: list[str] | None = None) -> dict[str, Any]:
    """Assemble a calibration document (entries sorted, fits and axis fits computed)."""
    entries = sorted(entries, key=_entry_order)
    fits = fit_entries(entries)
    return {"format": FORMAT, "kind": "ctaf-calibration", "provenance": provenance,
            "entries": entries, "fits": fits, "axis_fits": fit_axes(entries, fits),
            "notes": list(notes or [])}


def save(doc: dict[str, Any], path: str | Path) -> Path:
    """Write ``doc`` as JSON (validated first)."""
    validate(doc, str(path))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return out


def load(path: str | Path) -> dict[str, Any]:
    """Read and validate a calibration file; any problem raises :class:`InputError`."""
    src = str(path)
    doc = read_json(path, "calibration file")
    validate(doc, src)
    return doc


def _num(src: str, field: str, value: Any, lo: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(src, field, f"expected a finite number, got {value!r}")
    if lo is not None and value < lo:
        raise InputError(src, field, f"must be >= {lo:g}, got {value!r}")
    return float(value)


def _count(src: str, field: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise InputError(src, field, f"expected an integer >= {lo}, got {value!r}")
    return value


def validate(doc: Any, src: str) -> None:
    """Check a calibration document against format 1 (raises :class:`InputError`)."""
    if not isinstance(doc, dict):
        raise InputError(src, "(top level)", "expected a JSON object")
    if "format" not in doc:
        raise InputError(src, "format", "missing (expected 1)")
    if doc["format"] != FORMAT:
        raise InputError(src, "format", f"unknown version {doc['format']!r} (expected {FORMAT})")
    for key in ("provenance", "entries", "fits"):
        if key not in doc:
            raise InputError(src, key, "missing")
    if not isinstance(doc["provenance"], dict):
        raise InputError(src, "provenance", "expected an object")
    if not isinstance(doc["entries"], list):
        raise InputError(src, "entries", "expected a list")
    for i, e in enumerate(doc["entries"]):
        f = f"entries[{i}]"
        if not isinstance(e, dict):
            raise InputError(src, f, "expected an object")
        for key in _ENTRY_FIELDS:
            if key not in e:
                raise InputError(src, f"{f}.{key}", "missing")
        if e["proxy"] not in ROBOT_TYPES:
            raise InputError(src, f"{f}.proxy", f"unknown proxy {e['proxy']!r}")
        if e["hazard"] not in HAZARD_NAMES:
            raise InputError(src, f"{f}.hazard", f"unknown hazard {e['hazard']!r}")
        for key in ("params", "capability", "failures"):
            if not isinstance(e[key], dict):
                raise InputError(src, f"{f}.{key}", "expected an object")
        for k, v in e["params"].items():
            _num(src, f"{f}.params.{k}", v)
        if FIT_PARAMETER[e["hazard"]] not in e["params"]:
            raise InputError(src, f"{f}.params.{FIT_PARAMETER[e['hazard']]}", "missing")
        n = _count(src, f"{f}.trials", e["trials"], 1)
        k = _count(src, f"{f}.successes", e["successes"], 0)
        if k > n:
            raise InputError(src, f"{f}.successes", "must be an integer <= trials")
        p = _num(src, f"{f}.p", e["p"], 0)
        if p > 1:
            raise InputError(src, f"{f}.p", f"must be within [0, 1], got {p!r}")
        if not isinstance(e["seed"], int) or isinstance(e["seed"], bool):
            raise InputError(src, f"{f}.seed", f"expected an integer, got {e['seed']!r}")
        for reason, count in e["failures"].items():
            if reason not in FAILURE_REASONS:
                raise InputError(src, f"{f}.failures.{reason}", "unknown failure reason")
            _count(src, f"{f}.failures.{reason}", count, 0)
        if sum(e["failures"].values()) + k != n:
            raise InputError(src, f"{f}.failures", "successes + failures != trials")
        if "axis" in e:
            if not isinstance(e["axis"], str):
                raise InputError(src, f"{f}.axis", f"expected a string, got {e['axis']!r}")
            spec = ROBOT_PARAMETERS.get(e["proxy"], {}).get(e["axis"])
            if spec is None:
                raise InputError(src, f"{f}.axis", f"unknown {e['proxy']} parameter {e['axis']!r}")
            _num(src, f"{f}.capability.{e['axis']}", e["capability"].get(e["axis"]))
        ci = e["ci95"]
        if not (isinstance(ci, list) and len(ci) == 2):
            raise InputError(src, f"{f}.ci95", "expected [low, high]")
        lo, hi = _num(src, f"{f}.ci95[0]", ci[0], 0), _num(src, f"{f}.ci95[1]", ci[1], 0)
        if not lo <= hi <= 1:
            raise InputError(src, f"{f}.ci95", f"must be [low, high] within [0, 1], got {ci!r}")
    if not isinstance(doc["fits"], list):
        raise InputError(src, "fits", "expected a list")
    for i, fit in enumerate(doc["fits"]):
        f = f"fits[{i}]"
        if not isinstance(fit, dict):
            raise InputError(src, f, "expected an object")
        for key in ("proxy", "hazard", "parameter", "intercept", "slope", "x_min", "x_max"):
            if key not in fit:
                raise InputError(src, f"{f}.{key}", "missing")
        if fit["proxy"] not in ROBOT_TYPES:
            raise InputError(src, f"{f}.proxy", f"unknown proxy {fit['proxy']!r}")
        if fit["hazard"] not in HAZARD_NAMES:
            raise InputError(src, f"{f}.hazard", f"unknown hazard {fit['hazard']!r}")
        if fit["parameter"] != FIT_PARAMETER[fit["hazard"]]:
            raise InputError(src, f"{f}.parameter", f"must be "
                             f"{FIT_PARAMETER[fit['hazard']]!r} for {fit['hazard']}, "
                             f"got {fit['parameter']!r}")
        for key in ("intercept", "slope", "x_min", "x_max"):
            _num(src, f"{f}.{key}", fit[key])
        if fit["x_min"] > fit["x_max"]:
            raise InputError(src, f"{f}.x_min", "must not exceed x_max")
        for key in ("pseudo", "x50"):
            if fit.get(key) is not None:
                _num(src, f"{f}.{key}", fit[key])
    notes = doc.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise InputError(src, "notes", "expected a list of strings")
    _validate_axis_fits(doc, src)


def _validate_axis_fits(doc: dict[str, Any], src: str) -> None:
    axis_fits = doc.get("axis_fits", [])
    if not isinstance(axis_fits, list):
        raise InputError(src, "axis_fits", "expected a list")
    refs = {(f["proxy"], f["hazard"]) for f in doc["fits"]}
    for i, fit in enumerate(axis_fits):
        f = f"axis_fits[{i}]"
        if not isinstance(fit, dict):
            raise InputError(src, f, "expected an object")
        for key in ("proxy", "hazard", "parameter", "robot_parameter", "reference", "coef",
                    "interaction", "curvature", "y_min", "y_max", "cov"):
            if key not in fit:
                raise InputError(src, f"{f}.{key}", "missing")
        for key in ("proxy", "hazard", "robot_parameter"):
            if not isinstance(fit[key], str):
                raise InputError(src, f"{f}.{key}", f"expected a string, got {fit[key]!r}")
        if (fit["proxy"], fit["hazard"]) not in refs:
            raise InputError(src, f, f"no reference fit for {fit['proxy']} x {fit['hazard']}")
        if ROBOT_PARAMETERS.get(fit["proxy"], {}).get(fit["robot_parameter"]) is None:
            raise InputError(src, f"{f}.robot_parameter",
                             f"unknown {fit['proxy']} parameter {fit['robot_parameter']!r}")
        for key in ("reference", "coef", "interaction", "curvature", "y_min", "y_max"):
            _num(src, f"{f}.{key}", fit[key])
        if fit["y_min"] > fit["y_max"]:
            raise InputError(src, f"{f}.y_min", "must not exceed y_max")
        for key in ("coef_ci95", "interaction_ci95", "curvature_ci95"):
            ci = fit.get(key)
            if not (isinstance(ci, list) and len(ci) == 2):
                raise InputError(src, f"{f}.{key}", f"expected [low, high], got {ci!r}")
            if _num(src, f"{f}.{key}[0]", ci[0]) > _num(src, f"{f}.{key}[1]", ci[1]):
                raise InputError(src, f"{f}.{key}", "low must not exceed high")
        if fit.get("transform", "linear") not in axis_model.TRANSFORMS:
            raise InputError(src, f"{f}.transform", f"unknown transform {fit['transform']!r} "
                             f"(known: {', '.join(axis_model.TRANSFORMS)})")
        cov = fit["cov"]
        if not (isinstance(cov, list) and len(cov) == 3
                and all(isinstance(r, list) and len(r) == 3 for r in cov)):
            raise InputError(src, f"{f}.cov", "expected a 3 x 3 list")
        for r, row in enumerate(cov):
            for c, v in enumerate(row):
                _num(src, f"{f}.cov[{r}][{c}]", v)


class CalibrationTable:
    """A :class:`~ctaf.capability.model.PhysicalSource` backed by a calibration file.

    Args:
        doc: a validated calibration document.
        path: where it came from (for the label).
    """

    def __init__(self, doc: dict[str, Any], path: str | Path = "<memory>"):
        self.doc = doc
        self.path = str(path)
        self.label = f"calibration {self.path}"
        self.fits: dict[tuple[str, str], LogisticFit] = {
            (f["proxy"], f["hazard"]): LogisticFit.from_dict(f) for f in doc["fits"]}
        self.axes: dict[tuple[str, str], list[axis_model.AxisFit]] = {}
        for f in doc.get("axis_fits", []):
            self.axes.setdefault((f["proxy"], f["hazard"]), []).append(
                axis_model.AxisFit.from_dict(f))
        self._prior = PriorTable()
        self.fallbacks: set[tuple[str, str]] = set()
        self.reference_only: set[tuple[str, str, str]] = set()

    @staticmethod
    def load(path: str | Path) -> "CalibrationTable":
        """Load and validate ``path``."""
        return CalibrationTable(load(path), path)

    @property
    def entries(self) -> list[dict[str, Any]]:
        return self.doc["entries"]

    def physical_success(self, capability: RobotCapability, hazard: Hazard) -> float:
        """Fit of (robot type, hazard type) at the hazard's parameter; see module doc."""
        if hazard.type == "none":
            return 1.0
        fit = self.fits.get((capability.type, hazard.type))
        if fit is None:
            pair = (capability.type, hazard.type)
            if pair not in self.fallbacks:
                self.fallbacks.add(pair)
                warnings.warn(
                    f"{self.label}: {capability.type} x {hazard.type} is not calibrated; "
                    f"using the labelled prior table for it", CalibrationFallbackWarning,
                    stacklevel=2)
            return self._prior.physical_success(capability, hazard)
        return self.fitted(fit, capability, hazard)

    def fitted(self, fit: LogisticFit, capability: RobotCapability, hazard: Hazard,
               axes: list[axis_model.AxisFit] | None = None) -> float:
        """``fit`` (the reference curve, or a draw of it) shifted by the robot's axes
        (``axes``: a draw of this pair's axis fits; default the table's own)."""
        if axes is None:
            axes = self.axes.get((capability.type, hazard.type), [])
        self._warn_reference_only(capability, hazard, axes)
        robot = capability.as_dict()
        return axis_model.probability(fit, axes, hazard.param(fit.parameter), robot)

    def _warn_reference_only(self, capability: RobotCapability, hazard: Hazard,
                             axes: list[axis_model.AxisFit]) -> None:
        """Warn once per (type, hazard, parameter) a robot departs from with no axis here."""
        covered = {a.robot_parameter for a in axes}
        for name, spec in ROBOT_PARAMETERS.get(capability.type, {}).items():
            key = (capability.type, hazard.type, name)
            if (name in covered or key in self.reference_only
                    or capability.param(name) == spec.default):
                continue
            self.reference_only.add(key)
            warnings.warn(
                f"{self.label}: {name} is not calibrated on {hazard.type} for {capability.type}; "
                f"that hazard uses the reference robot's curve", CalibrationFallbackWarning,
                stacklevel=3)

    def rows(self) -> list[dict[str, Any]]:
        """Entries as flat rows for printing."""
        out = []
        for e in self.entries:
            x = FIT_PARAMETER[e["hazard"]]
            out.append({"proxy": e["proxy"], "hazard": e["hazard"], "parameter": x,
                        "value": e["params"][x], "successes": e["successes"],
                        "trials": e["trials"], "p": e["p"], "ci95": e["ci95"],
                        "failures": e["failures"],
                        "axis": {e["axis"]: e["capability"][e["axis"]]} if e.get("axis") else {}})
        return out


def format_table(doc: dict[str, Any]) -> str:
    """The entries and fits as an aligned text table."""
    prov = doc["provenance"]
    lines = [f"calibration format {doc['format']}: pybullet {prov.get('pybullet')}, seed "
             f"{prov.get('seed')}, {prov.get('date')}, commit {str(prov.get('git_commit'))[:10]}"]
    head = f"{'proxy':8s} {'hazard':8s} {'parameter':>16s} {'succ/n':>7s} {'p':>5s} " \
           f"{'95% CI':>13s}  failures"
    lines += [head, "-" * len(head)]
    for e in sorted(doc["entries"], key=_entry_order):
        if e.get("axis"):
            continue   # listed with the axis fits below
        x = FIT_PARAMETER[e["hazard"]]
        fails = ", ".join(f"{k} {v}" for k, v in sorted(e["failures"].items())) or "-"
        lines.append(f"{e['proxy']:8s} {e['hazard']:8s} {x + '=' + format(e['params'][x], 'g'):>16s}"
                     f" {e['successes']:>3d}/{e['trials']:<3d} {e['p']:5.2f} "
                     f"[{e['ci95'][0]:.2f}, {e['ci95'][1]:.2f}]  {fails}")
    lines.append("")
    lines.append("logistic fits p(x) = 1/(1+exp(-(a+b x))), x clamped to the calibrated range:")
    for f in doc["fits"]:
        x50 = f.get("x50")
        x50s = "-" if x50 is None or not f["x_min"] <= x50 <= f["x_max"] else f"{x50:.3f}"
        lines.append(f"  {f['proxy']:8s} {f['hazard']:8s} {f['parameter']:9s} a={f['intercept']:9.3f}"
                     f" b={f['slope']:10.3f}  x50={x50s}  range [{f['x_min']:g}, {f['x_max']:g}]")
    lines += axis_model.format_axes(doc)
    for note in doc.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)


def plot_curves(doc: dict[str, Any], path: str | Path) -> Path:
    """Success against the hazard parameter, with 95% bands and fits, one panel per hazard."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    hazards = [h for h in HAZARD_NAMES if any(e["hazard"] == h for e in doc["entries"])]
    fig, axes = plt.subplots(1, max(1, len(hazards)), figsize=(4.2 * max(1, len(hazards)), 3.6),
                             squeeze=False)
    colors = {"wheeled": "tab:blue", "legged": "tab:green", "flying": "tab:orange"}
    fits = {(f["proxy"], f["hazard"]): LogisticFit.from_dict(f) for f in doc["fits"]}
    for ax, hazard in zip(axes[0], hazards):
        x = FIT_PARAMETER[hazard]
        for proxy in ROBOT_TYPES:
            es = sorted((e for e in doc["entries"] if e["proxy"] == proxy and e["hazard"] == hazard
                         and not e.get("axis")),
                        key=lambda e: e["params"][x])
            if not es:
                continue
            xs = np.array([e["params"][x] for e in es])
            ps = np.array([e["p"] for e in es])
            lo = np.array([e["ci95"][0] for e in es])
            hi = np.array([e["ci95"][1] for e in es])
            c = colors.get(proxy, "k")
            ax.fill_between(xs, lo, hi, color=c, alpha=0.2, linewidth=0)
            ax.plot(xs, ps, "o", color=c, label=f"{proxy} (n={es[0]['trials']})")
            fit = fits.get((proxy, hazard))
            if fit is not None:
                grid = np.linspace(xs.min(), xs.max(), 200)
                ax.plot(grid, [fit(g) for g in grid], "-", color=c, linewidth=1.2)
        ax.set_title(hazard)
        ax.set_xlabel(x)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("P(success), 95% Jeffreys band")
    axes[0][-1].legend(loc="best", fontsize=8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
