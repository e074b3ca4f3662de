"""Summaries of result rows: means with 95% confidence intervals, and tables.

Rows of a nested (``--epistemic``) run carry ``physics_draw``: episodes of one
posterior draw of the calibration are not independent, so their intervals treat
the draws as the units (:func:`nested_ci`), and :func:`epistemic_share` splits the
variance into the calibration's part and the episodes' part.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from scipy import stats

METRICS = ("reward", "robot_failures", "mission_time_s", "explored_fraction", "found_unreported")


def mean_ci(values: Sequence[float], level: float = 0.95) -> dict:
    """Mean and Student-t confidence interval of ``values``."""
    x = np.asarray(values, dtype=float)
    n = len(x)
    if n == 0:
        return {"mean": math.nan, "ci95": [math.nan, math.nan]}
    mean = float(x.mean())
    if n == 1:
        return {"mean": mean, "ci95": [mean, mean]}
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "ci95": [mean - half, mean + half]}


def nested_ci(values: Sequence[float], groups: Sequence, level: float = 0.95) -> dict:
    """Mean and t interval of ``values`` with the ``groups`` (posterior draws) as units.

    The mean is over all values; its variance is the cluster-sample one,
    ``sum_j n_j^2 (m_j - mean)^2 / (J (J - 1) nbar^2)`` (for equal group sizes the
    variance of the group means over J), with J - 1 degrees of freedom.
    """
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return {"mean": math.nan, "ci95": [math.nan, math.nan]}
    labels, index = np.unique(np.asarray(groups), return_inverse=True)
    j = len(labels)
    n = np.bincount(index).astype(float)
    means = np.bincount(index, weights=x) / n
    mean = float(x.mean())
    if j < 2:
        return {"mean": mean, "ci95": [math.nan, math.nan]}
    var = float(np.sum((n * (means - mean)) ** 2) / (j * (j - 1) * n.mean() ** 2))
    half = float(stats.t.ppf(0.5 + level / 2, j - 1) * math.sqrt(var))
    return {"mean": mean, "ci95": [mean - half, mean + half]}


def rows_ci(values: Sequence[float], rows: Sequence[dict], level: float = 0.95) -> dict:
    """:func:`nested_ci` by ``physics_draw`` if the rows carry it, else :func:`mean_ci`."""
    if rows and all("physics_draw" in r for r in rows):
        return nested_ci(values, [r["physics_draw"] for r in rows], level)
    return mean_ci(values, level)


def summarize(rows: Iterable[dict], metrics: Sequence[str] = METRICS) -> dict:
    """``{metric: {"mean", "ci95"}}`` over result rows (draws as units when nested)."""
    rows = list(rows)
    return {m: rows_ci([r[m] for r in rows], rows) for m in metrics}


def epistemic_share(rows: Sequence[dict], metric: str = "reward", level: float = 0.95) -> dict:
    """Mean, CI and the calibration's share of the variance of ``metric`` (nested rows).

    One-way random-effects ANOVA over the posterior draws (``physics_draw``):
    ``MSB`` and ``MSW`` the between- and within-draw mean squares, ``n0`` the
    (unbalanced-design) draw size, between-draw component ``(MSB - MSW) / n0``
    (at least 0) and share = between / (between + MSW), clipped to [0, 1]; NaN with
    fewer than 2 draws, one episode per draw, or no variance at all. The CI is
    :func:`nested_ci`.

    Returns:
        ``{"mean", "ci95", "share", "between_var", "within_var", "draws",
        "episodes_per_draw", "episodes"}``.
    """
    if not rows or any("physics_draw" not in r for r in rows):
        raise ValueError("rows carry no physics_draw (run them with epistemic=E)")
    x = np.asarray([r[metric] for r in rows], dtype=float)
    draws = [r["physics_draw"] for r in rows]
    out = nested_ci(x, draws, level)
    _, index = np.unique(np.asarray(draws), return_inverse=True)
    n = np.bincount(index).astype(float)
    j, total = len(n), len(x)
    means = np.bincount(index, weights=x) / n
    between = within = share = math.nan
    if j >= 2 and total > j:
        msb = float(np.sum(n * (means - x.mean()) ** 2) / (j - 1))
        msw = float(np.sum((x - means[index]) ** 2) / (total - j))
        n0 = (total - float(np.sum(n * n)) / total) / (j - 1)
        between, within = max(0.0, (msb - msw) / n0), msw
        if between + within > 0:
            share = min(1.0, max(0.0, between / (between + within)))
    per_draw = int(n[0]) if np.all(n == n[0]) else float(n.mean())
    out.update({"share": share, "between_var": between, "within_var": within, "draws": j,
                "episodes_per_draw": per_draw, "episodes": total})
    return out


def fmt_pct(fraction: float) -> str:
    """``0.23`` as ``23%``; NaN as ``n/a``."""
    return "n/a" if math.isnan(fraction) else f"{fraction:.0%}"


def fmt_share(share: dict) -> str:
    """One line: total CI and the calibration's share of the variance."""
    lo, hi = share["ci95"]
    return (f"total CI [{lo:.2f}, {hi:.2f}], from the calibration: {fmt_pct(share['share'])} "
            "of the variance "
            f"({share['draws']} draws x {share['episodes_per_draw']} episodes)")


def paired_diff(rows: Sequence[dict], reference: Sequence[dict], metric: str = "reward") -> dict:
    """Mean and 95% CI of the per-episode differences ``rows - reference``.

    Episode ``k`` of both lists must share its seed and index (the same truth draw);
    otherwise ``ValueError``.
    """
    if len(rows) != len(reference) or any((a["seed"], a["index"]) != (b["seed"], b["index"])
                                          for a, b in zip(rows, reference)):
        raise ValueError("episodes do not pair up (different seeds, indices or counts)")
    return rows_ci([a[metric] - b[metric] for a, b in zip(rows, reference)], rows)


def format_table(headers: Sequence[str], body: Sequence[Sequence], markdown=False) -> str:
    """Render a table as aligned text or as Markdown."""
    cells = [list(map(str, headers))] + [[str(c) for c in row] for row in body]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    if markdown:
        lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(cells[0], widths)) + " |",
                 "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        lines += ["| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |"
                  for r in cells[1:]]
        return "\n".join(lines)
    lines = ["  ".join(c.ljust(w) for c, w in zip(cells[0], widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in cells[1:]]
    return "\n".join(lines)


def fmt_ci(summary: dict, digits: int = 2) -> str:
    lo, hi = summary["ci95"]
    return f"{summary['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def write_csv(path: str | Path, headers: Sequence[str], body: Sequence[Sequence]) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(headers)
        writer.writerows(body)
