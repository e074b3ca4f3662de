"""Binomial intervals and logistic fits of success against a hazard parameter."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize, stats


def jeffreys_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Jeffreys interval: quantiles of Beta(k + 1/2, n - k + 1/2).

    The lower bound is 0 when ``k == 0`` and the upper bound 1 when ``k == n``.
    """
    _check(k, n)
    if n == 0:
        return 0.0, 1.0
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k + 0.5, n - k + 0.5))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 0.5, n - k + 0.5))
    return lo, hi


def wilson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for ``k`` successes in ``n`` trials."""
    _check(k, n)
    if n == 0:
        return 0.0, 1.0
    z = float(stats.norm.ppf(1 - (1 - level) / 2))
    phat = k / n
    den = 1 + z * z / n
    centre = (phat + z * z / (2 * n)) / den
    half = z * math.sqrt(phat * (1 - phat) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def clopper_pearson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (conservative) Clopper-Pearson interval."""
    _check(k, n)
    if n == 0:
        return 0.0, 1.0
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def _check(k: int, n: int) -> None:
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")


@dataclass(frozen=True)
class LogisticFit:
    """``p(x) = 1 / (1 + exp(-(intercept + slope * x)))`` on ``[x_min, x_max]``.

    Outside the calibrated range, x is clamped to it (no extrapolation).

    Args:
        parameter: the hazard parameter x (e.g. ``rise_m``).
        intercept: a.
        slope: b.
        x_min: smallest calibrated x.
        x_max: largest calibrated x.
        pseudo: pseudo-count added to successes and failures at each level.
    """

    parameter: str
    intercept: float
    slope: float
    x_min: float
    x_max: float
    pseudo: float = 0.1

    def __call__(self, x: float) -> float:
        x = min(self.x_max, max(self.x_min, float(x)))
        z = self.intercept + self.slope * x
        return float(1.0 / (1.0 + math.exp(-max(-60.0, min(60.0, z)))))

    def x50(self) -> float | None:
        """Parameter value at p = 0.5 (None for a flat fit)."""
        return None if abs(self.slope) < 1e-12 else -self.intercept / self.slope

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "intercept": self.intercept, "slope": self.slope,
                "x_min": self.x_min, "x_max": self.x_max, "pseudo": self.pseudo,
                "x50": self.x50()}

    @staticmethod
    def from_dict(d: dict) -> "LogisticFit":
        return LogisticFit(str(d["parameter"]), float(d["intercept"]), float(d["slope"]),
                           float(d["x_min"]), float(d["x_max"]), float(d.get("pseudo", 0.1)))


def fit_logistic(parameter: str, x: Sequence[float], successes: Sequence[int],
                 trials: Sequence[int], pseudo: float = 0.1) -> LogisticFit:
    """Maximum-likelihood logistic fit of binomial counts at levels ``x``.

    Each level gets ``pseudo`` extra successes and failures (a weak prior), which
    keeps the fit finite under complete separation (e.g. 40/40 then 0/40) and
    never returns exactly 0 or 1. x is standardized internally.

    Args:
        parameter: name of x.
        x: level values.
        successes: successes per level.
        trials: trials per level.
        pseudo: pseudo-count per outcome and level.
    """
    xs = np.asarray(x, dtype=float)
    k = np.asarray(successes, dtype=float) + pseudo
    n = np.asarray(trials, dtype=float) + 2 * pseudo
    if xs.size == 0 or xs.shape != k.shape or xs.shape != n.shape:
        raise ValueError("x, successes and trials must be non-empty and of equal length")
    mu, sd = float(xs.mean()), float(xs.std())
    if sd == 0:
        p = float(k.sum() / n.sum())
        return LogisticFit(parameter, math.log(p / (1 - p)), 0.0, float(xs.min()),
                           float(xs.max()), pseudo)
    u = (xs - mu) / sd

    def nll(theta: np.ndarray) -> float:
        z = theta[0] + theta[1] * u
        return float(np.sum(n * np.logaddexp(0.0, z) - k * z))

    def grad(theta: np.ndarray) -> np.ndarray:
        pz = 1.0 / (1.0 + np.exp(-(theta[0] + theta[1] * u)))
        r = n * pz - k
        return np.array([r.sum(), (r * u).sum()])

    res = optimize.minimize(nll, np.zeros(2), jac=grad, method="BFGS")
    a, b = float(res.x[0]), float(res.x[1])
    slope = b / sd
    intercept = a - slope * mu
    return LogisticFit(parameter, intercept, slope, float(xs.min()), float(xs.max()), pseudo)
