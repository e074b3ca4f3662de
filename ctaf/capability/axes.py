"""Robot-parameter axes of a calibration: p over (hazard parameter, robot parameter).

An *axis entry* is a calibration entry whose capability differs from the reference
robot's in one physical parameter ``y`` (its ``axis`` field names it). For each
(proxy, hazard, y) with axis entries, an :class:`AxisFit` extends the reference fit
``p(x) = sigma(a + b x)`` to

    p(x, y) = sigma(a + b x + (c + d x) (y - y0) + e (y - y0)^2),

a logistic in both parameters with an interaction and a curvature in y, whose
``y = y0`` slice is the reference fit itself (so the reference robots'
probabilities do not move). The curvature lets a robot lose on both sides of the
reference (e.g. a gait tuned for the reference size). (c, d, e) are fitted by maximum
likelihood on the axis entries with the reference logit as an
offset and the fit's ``pseudo`` counts per cell; ``cov`` is the inverse Hessian at
the optimum (Laplace), from which :meth:`AxisFit.interval` gives a 95% band.
x is clamped to the reference fit's range and y to the axis's calibrated range.
Several overridden parameters add their logit shifts (each axis was run with the
others at the reference). y enters through the parameter's ``transform``: itself
("linear"), or ``log(y - 1)`` ("log_excess", for thrust-to-weight, whose margin over
hover is what rejects disturbances).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize, stats

from ctaf.capability.stats import LogisticFit


@dataclass(frozen=True)
class AxisFit:
    """The logit shift of one robot parameter on one (proxy, hazard) pair."""

    proxy: str
    hazard: str
    parameter: str          # the hazard parameter x
    robot_parameter: str    # the robot parameter y
    reference: float        # y0, the reference robot's value
    coef: float             # c
    interaction: float      # d
    curvature: float        # e
    y_min: float
    y_max: float
    cov: tuple[tuple[float, ...], ...]   # 3 x 3, of (c, d, e)
    pseudo: float = 0.1
    transform: str = "linear"

    def delta(self, y: float) -> float:
        """The transformed distance of ``y`` (clamped) from the reference."""
        y = min(self.y_max, max(self.y_min, float(y)))
        return TRANSFORMS[self.transform](y) - TRANSFORMS[self.transform](self.reference)

    def shift(self, x: float, y: float) -> float:
        """Logit shift at hazard value ``x`` (already clamped) and robot value ``y``."""
        dy = self.delta(y)
        return (self.coef + self.interaction * x) * dy + self.curvature * dy * dy

    def shift_sd(self, x: float, y: float) -> float:
        """Standard error of :meth:`shift` (Laplace)."""
        dy = self.delta(y)
        g = np.array([dy, x * dy, dy * dy])
        return float(math.sqrt(max(0.0, g @ np.array(self.cov) @ g)))

    def to_dict(self) -> dict[str, Any]:
        ci = [[round(v - 1.96 * math.sqrt(s), 6), round(v + 1.96 * math.sqrt(s), 6)]
              for v, s in ((self.coef, self.cov[0][0]), (self.interaction, self.cov[1][1]),
                           (self.curvature, self.cov[2][2]))]
        return {"proxy": self.proxy, "hazard": self.hazard, "parameter": self.parameter,
                "robot_parameter": self.robot_parameter, "reference": self.reference,
                "coef": self.coef, "interaction": self.interaction,
                "curvature": self.curvature, "y_min": self.y_min, "y_max": self.y_max,
                "cov": [list(r) for r in self.cov], "pseudo": self.pseudo,
                "transform": self.transform,
                "coef_ci95": ci[0], "interaction_ci95": ci[1], "curvature_ci95": ci[2]}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> AxisFit:
        cov = tuple(tuple(float(v) for v in row) for row in d["cov"])
        return AxisFit(str(d["proxy"]), str(d["hazard"]), str(d["parameter"]),
                       str(d["robot_parameter"]), float(d["reference"]), float(d["coef"]),
                       float(d["interaction"]), float(d["curvature"]), float(d["y_min"]),
                       float(d["y_max"]),
                       cov, float(d.get("pseudo", 0.1)),  # type: ignore[arg-type]
                       str(d.get("transform", "linear")))


TRANSFORMS = {"linear": lambda y: y, "log_excess": lambda y: math.log(y - 1.0)}


def _clamp(fit: LogisticFit, x: float) -> float:
    return min(fit.x_max, max(fit.x_min, float(x)))


def probability(ref: LogisticFit, axes: list[AxisFit], x: float,
                robot: dict[str, float]) -> float:
    """p(x, robot) from the reference fit and the axes the robot departs from."""
    xc = _clamp(ref, x)
    z = ref.intercept + ref.slope * xc
    for axis in axes:
        y = robot.get(axis.robot_parameter, axis.reference)
        if y != axis.reference:
            z += axis.shift(xc, y)
    return float(1.0 / (1.0 + math.exp(-max(-60.0, min(60.0, z)))))


def interval(ref: LogisticFit, axis: AxisFit, x: float, y: float,
             level: float = 0.95) -> tuple[float, float]:
    """A Laplace band of p(x, y) from the axis's (c, d) (the reference fit held fixed)."""
    xc = _clamp(ref, x)
    z = ref.intercept + ref.slope * xc + axis.shift(xc, y)
    half = float(stats.norm.ppf(0.5 + level / 2)) * axis.shift_sd(xc, y)
    return _sigmoid(z - half), _sigmoid(z + half)


def _sigmoid(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-max(-60.0, min(60.0, z))))


def fit_axis(ref: LogisticFit, proxy: str, hazard: str, robot_parameter: str,
             reference: float, cells: list[tuple[float, float, int, int]],
             transform: str = "linear") -> AxisFit:
    """Fit (c, d, e) on cells ``(x, y, successes, trials)`` with the reference as offset."""
    u = TRANSFORMS[transform]
    x = np.array([_clamp(ref, c[0]) for c in cells])
    dy = np.array([u(c[1]) - u(reference) for c in cells])
    k = np.array([c[2] for c in cells], dtype=float) + ref.pseudo
    n = np.array([c[3] for c in cells], dtype=float) + 2 * ref.pseudo
    offset = ref.intercept + ref.slope * x
    # Standardized design for conditioning: dy/sy, dy*(x-mx)/(sy*sx), (dy/sy)^2.
    sy = float(np.abs(dy).max()) or 1.0
    mx, sx = float(x.mean()), float(x.std()) or 1.0
    design = np.column_stack([dy / sy, dy * (x - mx) / (sy * sx), (dy / sy) ** 2])

    def nll(theta: np.ndarray) -> float:
        z = offset + design @ theta
        return float(np.sum(n * np.logaddexp(0.0, z) - k * z))

    def grad(theta: np.ndarray) -> np.ndarray:
        pz = 1.0 / (1.0 + np.exp(-np.clip(offset + design @ theta, -60, 60)))
        return design.T @ (n * pz - k)

    theta = optimize.minimize(nll, np.zeros(3), jac=grad, method="BFGS").x
    pz = 1.0 / (1.0 + np.exp(-np.clip(offset + design @ theta, -60, 60)))
    w = n * pz * (1.0 - pz)
    cov_u = np.linalg.pinv(design.T @ (design * w[:, None]))
    # Back to raw units: c = (t0 - t1 mx / sx) / sy, d = t1 / (sx sy), e = t2 / sy^2.
    jac = np.array([[1.0 / sy, -mx / (sx * sy), 0.0], [0.0, 1.0 / (sx * sy), 0.0],
                    [0.0, 0.0, 1.0 / sy ** 2]])
    c, d, e = jac @ theta
    cov = jac @ cov_u @ jac.T
    ys = [cell[1] for cell in cells] + [reference]
    return AxisFit(proxy, hazard, ref.parameter, robot_parameter, float(reference), float(c),
                   float(d), float(e), float(min(ys)), float(max(ys)),
                   tuple(tuple(float(v) for v in row) for row in cov), ref.pseudo, transform)


def _x_name(hazard: str) -> str:
    from ctaf.capability.calibration import FIT_PARAMETER
    return FIT_PARAMETER[hazard]


def _axis_entries(doc: dict[str, Any], fit: dict[str, Any]) -> list[dict[str, Any]]:
    x = _x_name(fit["hazard"])
    return sorted((e for e in doc["entries"] if e.get("axis") == fit["robot_parameter"]
                   and e["proxy"] == fit["proxy"] and e["hazard"] == fit["hazard"]),
                  key=lambda e: (e["capability"][fit["robot_parameter"]], e["params"][x]))


def x50(ref: LogisticFit, axis: AxisFit, y: float) -> float | None:
    """Hazard value where p(x, y) = 0.5 (None if outside the calibrated x range)."""
    dy = axis.delta(y)
    slope = ref.slope + axis.interaction * dy
    if abs(slope) < 1e-12:
        return None
    x = -(ref.intercept + axis.coef * dy + axis.curvature * dy * dy) / slope
    return x if ref.x_min <= x <= ref.x_max else None


def _x50_text(ref: LogisticFit, axis: AxisFit, y: float) -> str:
    value = x50(ref, axis, y)
    return f"x50({axis.robot_parameter}={y:g}) = " + ("-" if value is None else f"{value:.3f}")


def format_axes(doc: dict[str, Any]) -> list[str]:
    """The axis entries and fits as text lines (empty without axes)."""
    if not doc.get("axis_fits"):
        return []
    refs = {(f["proxy"], f["hazard"]): LogisticFit.from_dict(f) for f in doc["fits"]}
    head = ("robot-parameter axes: logit shift (c + d x)(y - y0) + e (y - y0)^2 on the "
            "reference fit (95% CIs):")
    lines = ["", head]
    for f in doc["axis_fits"]:
        axis, ref = AxisFit.from_dict(f), refs[(f["proxy"], f["hazard"])]
        c_lo, c_hi = f["coef_ci95"]
        d_lo, d_hi = f["interaction_ci95"]
        e_lo, e_hi = f["curvature_ci95"]
        ends = ", ".join(_x50_text(ref, axis, y) for y in (axis.y_min, axis.reference, axis.y_max))
        lines.append(f"  {f['proxy']:8s} {f['hazard']:8s} {f['robot_parameter']:16s} "
                     f"c={f['coef']:9.2f} [{c_lo:.2f}, {c_hi:.2f}]  d={f['interaction']:9.2f} "
                     f"[{d_lo:.2f}, {d_hi:.2f}]  e={f['curvature']:9.1f} [{e_lo:.1f}, {e_hi:.1f}]"
                     f"\n    {ends}")
        x = _x_name(f["hazard"])
        cells = "; ".join(f"{e['capability'][axis.robot_parameter]:g}@{e['params'][x]:g} "
                          f"{e['successes']}/{e['trials']}" for e in _axis_entries(doc, f))
        lines.append(f"    cells ({axis.robot_parameter}@{x} succ/n): {cells}")
    return lines


def plot_axes(doc: dict[str, Any], path: str) -> str:
    """One panel per axis fit: p against the hazard parameter, one curve per level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fits = doc.get("axis_fits", [])
    refs = {(f["proxy"], f["hazard"]): LogisticFit.from_dict(f) for f in doc["fits"]}
    fig, axs = plt.subplots(1, max(1, len(fits)), figsize=(4.2 * max(1, len(fits)), 3.6),
                            squeeze=False)
    for ax, f in zip(axs[0], fits):
        axis, ref = AxisFit.from_dict(f), refs[(f["proxy"], f["hazard"])]
        x = _x_name(f["hazard"])
        entries = _axis_entries(doc, f)
        ys = sorted({e["capability"][axis.robot_parameter] for e in entries} | {axis.reference})
        grid = np.linspace(ref.x_min, ref.x_max, 200)
        colors = plt.cm.viridis(np.linspace(0, 0.9, len(ys)))
        for y, col in zip(ys, colors):
            robot = {axis.robot_parameter: y}
            ax.plot(grid, [probability(ref, [axis], g, robot) for g in grid], "-", color=col,
                    label=f"{axis.robot_parameter}={y:g}" + (" (ref)" if y == axis.reference else ""))
            pts = [(e["params"][x], e["p"]) for e in entries
                   if e["capability"][axis.robot_parameter] == y]
            if pts:
                ax.plot(*zip(*pts), "o", color=col, markersize=4)
        ax.set_title(f"{f['proxy']} {f['hazard']}")
        ax.set_xlabel(x)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axs[0][0].set_ylabel("P(success): fit (lines), 20-trial cells (dots)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
