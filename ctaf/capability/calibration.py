"""Physics calibration tables: schema, load/save, summaries and the PhysicalSource.

A calibration file (JSON, ``format`` 1; see docs/calibration.md) holds:

- ``provenance``: pybullet version, root seed, date, git commit, command;
- ``entries``: one per (proxy, hazard, level): ``{proxy, hazard, params, capability,
  seed, trials, successes, p, ci95, failures}``;
- ``fits``: one logistic fit of success against the varied hazard parameter per
  (proxy, hazard type).

:class:`CalibrationTable` answers ``physical_success(capability, hazard)`` from the
fit of (robot type, hazard type). The uncalibrated-hazard rule: a plain passage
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

from ctaf.capability.model import ROBOT_TYPES, Hazard, RobotCapability
from ctaf.capability.prior import PriorTable
from ctaf.capability.stats import LogisticFit, fit_logistic, jeffreys_interval
from ctaf.errors import InputError
from ctaf.validation import read_json

FORMAT = 1
HAZARD_NAMES = ("stairs", "rubble", "shaft", "passage")
FAILURE_REASONS = ("flipped", "stuck", "fell", "collision", "timeout")
# The hazard parameter each fit is made against (the one the levels vary).
FIT_PARAMETER = {"stairs": "rise_m", "rubble": "height_m", "shaft": "width_m",
                 "passage": "width_m"}
_ENTRY_FIELDS = ("proxy", "hazard", "params", "capability", "seed", "trials", "successes",
                 "p", "ci95", "failures")


class CalibrationFallbackWarning(UserWarning):
    """A hazard was not calibrated for a robot type; the labelled prior is used."""


def summarize_entry(proxy: str, hazard: str, params: dict[str, float],
                    capability: dict[str, float], seed: int,
                    outcomes: Iterable[str]) -> dict[str, Any]:
    """Build one table entry from trial outcomes (a Jeffreys 95% interval)."""
    counts = Counter(outcomes)
    n = sum(counts.values())
    k = counts.get("success", 0)
    lo, hi = jeffreys_interval(k, n)
    failures = {r: counts[r] for r in sorted(counts) if r != "success"}
    return {"proxy": proxy, "hazard": hazard, "params": dict(sorted(params.items())),
            "capability": dict(sorted(capability.items())), "seed": int(seed), "trials": n,
            "successes": k, "p": round(k / n, 6) if n else None,
            "ci95": [round(lo, 6), round(hi, 6)], "ci_method": "jeffreys",
            "failures": failures}


def fit_entries(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One logistic fit per (proxy, hazard type) over that pair's levels."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for e in entries:
        groups.setdefault((e["proxy"], e["hazard"]), []).append(e)
    fits = []
    for (proxy, hazard), group in sorted(groups.items()):
        param = FIT_PARAMETER[hazard]
        group = sorted(group, key=lambda e: e["params"][param])
        fit = fit_logistic(param, [e["params"][param] for e in group],
                           [e["successes"] for e in group], [e["trials"] for e in group])
        fits.append({"proxy": proxy, "hazard": hazard, "levels": len(group), **fit.to_dict()})
    return fits


def make_table(entries: list[dict[str, Any]], provenance: dict[str, Any],
               notes: list[str] | None = None) -> dict[str, Any]:
    """Assemble a calibration document (entries sorted, fits computed)."""
    entries = sorted(entries, key=lambda e: (e["proxy"], e["hazard"],
                                             e["params"].get(FIT_PARAMETER[e["hazard"]], 0.0)))
    return {"format": FORMAT, "kind": "ctaf-calibration", "provenance": provenance,
            "entries": entries, "fits": fit_entries(entries), "notes": list(notes or [])}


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
        self._prior = PriorTable()
        self.fallbacks: set[tuple[str, str]] = set()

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
        return fit(hazard.param(fit.parameter))

    def rows(self) -> list[dict[str, Any]]:
        """Entries as flat rows for printing."""
        out = []
        for e in self.entries:
            x = FIT_PARAMETER[e["hazard"]]
            out.append({"proxy": e["proxy"], "hazard": e["hazard"], "parameter": x,
                        "value": e["params"][x], "successes": e["successes"],
                        "trials": e["trials"], "p": e["p"], "ci95": e["ci95"],
                        "failures": e["failures"]})
        return out


def format_table(doc: dict[str, Any]) -> str:
    """The entries and fits as an aligned text table."""
    prov = doc["provenance"]
    lines = [f"calibration format {doc['format']}: pybullet {prov.get('pybullet')}, seed "
             f"{prov.get('seed')}, {prov.get('date')}, commit {str(prov.get('git_commit'))[:10]}"]
    head = f"{'proxy':8s} {'hazard':8s} {'parameter':>16s} {'succ/n':>7s} {'p':>5s} " \
           f"{'95% CI':>13s}  failures"
    lines += [head, "-" * len(head)]
    for e in sorted(doc["entries"], key=lambda e: (e["proxy"], e["hazard"],
                                                   e["params"][FIT_PARAMETER[e["hazard"]]])):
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
            es = sorted((e for e in doc["entries"] if e["proxy"] == proxy and e["hazard"] == hazard),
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
