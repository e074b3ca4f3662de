"""Calibration uncertainty: capability models drawn from the calibration's posterior.

:func:`posterior_model` turns a calibrated :class:`CapabilityModel` into one whose
physical source answers with ONE draw from the posterior of the calibration:

- the point model reads every probability off the logistic fit of its proxy x
  hazard, so that is what is drawn: the fit's parameters from a Laplace (normal)
  approximation of their posterior, mean the fit, covariance the inverse Hessian
  of the fit's own objective (binomial likelihood of the entries plus the fit's
  pseudo-counts) at the fit, in the standardized x the fit uses. The drawn curve
  is clamped to the calibrated range as the point fit is. The draws centre on the
  point model.
- each robot-parameter axis fit's (c, d, e) (``ctaf.capability.axes``) is drawn
  from its own Laplace normal (mean the fit, covariance its ``cov``), so a robot
  departing from the reference carries the uncertainty of its shift too. The
  reference fit and the shift are drawn independently (the axis was fitted with the
  reference logit as a fixed offset). A reference robot has no shift, so its draws
  are those of the reference fits alone.
- a per-entry Jeffreys Beta(k + 1/2, n - k + 1/2) is not drawn: it would centre on
  the raw trial rate at that level, not on the fit the point model uses.

A draw is made eagerly when the source is built (every fit's two normals in file
order, then every axis fit's three, in ``table.axes`` order), so
its values do not depend on what is asked or in which order: the same level gives
the same p wherever it is asked, and two scenarios given the same generator share
the same physics. Hazards with no fit
(e.g. a type missing from the file) keep the labelled prior (with the usual fallback warning); plain
passages stay 1.0; the operational factor is unchanged.
"""

from __future__ import annotations

import dataclasses
import math
import weakref

import numpy as np

from ctaf.capability.axes import AxisFit
from ctaf.capability.calibration import FIT_PARAMETER, CalibrationTable
from ctaf.capability.model import CapabilityModel, Hazard, RobotCapability
from ctaf.capability.prior import PriorTable
from ctaf.capability.stats import LogisticFit
from ctaf.errors import InputError
from ctaf.memo import Memo

# Spawn-key head of the posterior draws of a run: episode keys are (k,) with k < 2**31.
DRAW_KEY = 2 ** 31


def draw_rng(seed: int, draw: int) -> np.random.Generator:
    """The generator of posterior draw ``draw`` of a run seeded ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed),
                                                        spawn_key=(DRAW_KEY, int(draw))))


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _levels(table: CalibrationTable) -> dict[tuple[str, str], list[list[float]]]:
    """``{(proxy, hazard): [[x, k, n], ...]}`` sorted by x, duplicate levels pooled."""
    out: dict[tuple[str, str], list[list[float]]] = {}
    for e in table.entries:
        if e.get("axis"):
            continue  # robot-parameter axes: their logit shifts are not drawn
        x = float(e["params"][FIT_PARAMETER[e["hazard"]]])
        rows = out.setdefault((e["proxy"], e["hazard"]), [])
        for row in rows:
            if _same(row[0], x):
                row[1] += e["successes"]
                row[2] += e["trials"]
                break
        else:
            rows.append([x, float(e["successes"]), float(e["trials"])])
    for rows in out.values():
        rows.sort()
    return out


def laplace(fit: LogisticFit, levels: list[list[float]]) -> tuple[float, float, np.ndarray,
                                                                    np.ndarray]:
    """Laplace approximation of a fit's posterior in standardized x.

    Returns ``(mu, sd, theta, chol)``: x is standardized as ``u = (x - mu) / sd``
    (``sd`` 0 for a single level: then only the logit at that level is drawn and the
    slope kept), ``theta``
    the fit's (intercept, slope) in u and ``chol`` a Cholesky factor of their
    covariance (inverse Hessian of the pseudo-count binomial likelihood at theta).
    """
    x = np.array([r[0] for r in levels])
    n = np.array([r[2] for r in levels]) + 2 * fit.pseudo
    mu, sd = float(x.mean()), float(x.std())
    u = (x - mu) / sd if sd > 0 else np.zeros_like(x)
    theta = np.array([fit.intercept + fit.slope * mu, fit.slope * sd])
    z = np.clip(theta[0] + theta[1] * u, -60.0, 60.0)
    p = 1.0 / (1.0 + np.exp(-z))
    w = np.maximum(n * p * (1.0 - p), 1e-12)
    if sd == 0:
        return mu, 0.0, theta, np.array([[1.0 / math.sqrt(w.sum()), 0.0], [0.0, 0.0]])
    hessian = np.array([[w.sum(), (w * u).sum()], [(w * u).sum(), (w * u * u).sum()]])
    return mu, sd, theta, np.linalg.cholesky(np.linalg.inv(hessian))


def _counted_levels(table: CalibrationTable) -> dict[tuple[str, str], list[list[float]]]:
    """:func:`_levels`, checking that every fit has entries (counts) behind it."""
    levels = _levels(table)
    for i, f in enumerate(table.doc["fits"]):
        if (f["proxy"], f["hazard"]) not in levels:
            raise InputError(table.path, f"fits[{i}]",
                             f"--epistemic needs the trial counts behind this fit: no "
                             f"entries for {f['proxy']} x {f['hazard']}")
    return levels


_BASES: "weakref.WeakKeyDictionary[CalibrationTable, tuple]" = weakref.WeakKeyDictionary()


def _basis(table: CalibrationTable) -> tuple[list, list[tuple[AxisFit, np.ndarray]]]:
    """Computed once per table: per fit ``(key, point fit, *laplace(...))``, and per
    axis fit (``table.axes``) the fit and a square root ``R`` of its covariance
    (``R @ R.T == cov``, from the eigenvalues so a singular ``cov`` is fine).
    InputError when a fit has no counts behind it."""
    if table not in _BASES:
        levels = _counted_levels(table)
        fits = []
        for f in table.doc["fits"]:
            key = (f["proxy"], f["hazard"])
            point = LogisticFit.from_dict(f)
            fits.append((key, point, *laplace(point, levels[key])))
        roots = []
        for axes in table.axes.values():
            for axis in axes:
                values, vectors = np.linalg.eigh(np.array(axis.cov))
                roots.append((axis, vectors * np.sqrt(np.clip(values, 0.0, None))))
        _BASES[table] = fits, roots
    return _BASES[table]


def _drawn_axes(roots: list[tuple[AxisFit, np.ndarray]], rng: np.random.Generator
                ) -> dict[tuple[str, str], list[AxisFit]]:
    """One draw of every axis fit's (c, d, e), grouped as ``table.axes`` is."""
    normals = rng.standard_normal((len(roots), 3))
    out: dict[tuple[str, str], list[AxisFit]] = {}
    for (axis, root), z in zip(roots, normals):
        c, d, e = np.array([axis.coef, axis.interaction, axis.curvature]) + root @ z
        drawn = dataclasses.replace(axis, coef=float(c), interaction=float(d), curvature=float(e))
        out.setdefault((axis.proxy, axis.hazard), []).append(drawn)
    return out


class PosteriorSource:
    """A :class:`~ctaf.capability.model.PhysicalSource`: one posterior draw of a table.

    Args:
        table: the calibration (its entries must carry the counts behind every fit).
        rng: the draw's generator (all of its draws are made here, see module doc).

    Raises:
        InputError: a fit with no entries (no trial counts) behind it.
    """

    def __init__(self, table: CalibrationTable, rng: np.random.Generator):
        self.table = table
        self.label = f"{table.label} (posterior draw)"
        basis, roots = _basis(table)
        normals = rng.standard_normal((len(basis), 2))
        self.fits: dict[tuple[str, str], LogisticFit] = {}
        for (key, point, mu, sd, theta, chol), z in zip(basis, normals):
            a, b = theta + chol @ z
            slope = b / sd if sd > 0 else point.slope
            self.fits[key] = LogisticFit(point.parameter, float(a - slope * mu), float(slope),
                                         point.x_min, point.x_max, point.pseudo)
        self.axes = _drawn_axes(roots, rng)
        self._success = Memo(limit=None)  # keyed (capability, hazard): a team's few pairs

    def physical_success(self, capability: RobotCapability, hazard: Hazard) -> float:
        """The drawn fit at the hazard's parameter (module doc)."""
        return self._success.get((capability, hazard), self._answer, capability, hazard)

    def _answer(self, capability: RobotCapability, hazard: Hazard) -> float:
        pair = (capability.type, hazard.type)
        fit = self.fits.get(pair)
        if hazard.type == "none" or fit is None:
            return self.table.physical_success(capability, hazard)  # 1.0 or the prior
        return self.table.fitted(fit, capability, hazard, self.axes.get(pair, []))


def check(model: CapabilityModel) -> CalibrationTable:
    """The calibration table behind ``model``, if it can be drawn from (else InputError)."""
    source = model.source
    if isinstance(source, PosteriorSource):
        source = source.table
    if isinstance(source, PriorTable):
        raise InputError("argument", "--epistemic", "the prior table has no trial counts; "
                         "give a calibration (not --prior)")
    if not isinstance(source, CalibrationTable):
        raise InputError("argument", "--epistemic", f"{source.label} has no trial counts")
    _basis(source)
    return source


def posterior_model(model: CapabilityModel, rng: np.random.Generator) -> CapabilityModel:
    """``model`` with its calibration replaced by one posterior draw made with ``rng``.

    Raises:
        InputError: the model is the prior table, or a fit has no trial counts.
    """
    return CapabilityModel(PosteriorSource(check(model), rng))

