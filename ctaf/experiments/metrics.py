"""Summaries of result rows: means with 95% confidence intervals, and tables."""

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


def summarize(rows: Iterable[dict], metrics: Sequence[str] = METRICS) -> dict:
    """``{metric: {"mean", "ci95"}}`` over result rows."""
    rows = list(rows)
    return {m: mean_ci([r[m] for r in rows]) for m in metrics}


def paired_diff(rows: Sequence[dict], reference: Sequence[dict], metric: str = "reward") -> dict:
    """Mean and 95% CI of the per-episode differences ``rows - reference``.

    Episode ``k`` of both lists must share its seed and index (the same truth draw);
    otherwise ``ValueError``.
    """
    if len(rows) != len(reference) or any((a["seed"], a["index"]) != (b["seed"], b["index"])
                                          for a, b in zip(rows, reference)):
        raise ValueError("episodes do not pair up (different seeds, indices or counts)")
    return mean_ci([a[metric] - b[metric] for a, b in zip(rows, reference)])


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
