"""The paper's Fig. 6: % of artifacts scored against comms coverage, per autonomy level.

Written by a sweep whose grid has ``comms.coverage``: every other grid key (and the
policy) makes one line. The x-axis is the coverage *reached* (the share of sectors in
radio range, :mod:`ctaf.world.coverage`).

**Where the benefit saturates.** For one line, with ``s(c)`` the mean share scored at
coverage ``c``, the benefit is ``s(c) - s(c_min)``; the line saturates at the lowest
coverage whose benefit is at least 90% of the line's largest benefit. A line whose
largest benefit is not above 0 has none.
"""

from __future__ import annotations

from pathlib import Path

from ctaf.experiments.metrics import format_table, write_csv

SATURATION_SHARE = 0.9
HEADERS = ["line", "coverage_target", "coverage_reached", "scored_pct", "scored_lo",
           "scored_hi", "reward", "explored_fraction"]


def coverage_lines(rows: list[dict], keys: list[str], total_artifacts: float) -> dict[str, list]:
    """Per line (other grid settings + policy), its points sorted by coverage reached."""
    others = [k for k in keys if k != "comms.coverage"]
    lines: dict[str, list] = {}
    for r in rows:
        label = ", ".join([f"{k}={r[k]}" for k in others] + [r["policy"]])
        reward = r["_stats"]["reward"]
        lo, hi = reward["ci95"]
        lines.setdefault(label, []).append({
            "line": label, "coverage_target": r["comms.coverage"],
            "coverage_reached": r["comms_coverage"],
            "scored_pct": 100.0 * reward["mean"] / total_artifacts,
            "scored_lo": 100.0 * lo / total_artifacts, "scored_hi": 100.0 * hi / total_artifacts,
            "reward": reward["mean"], "explored_fraction": r["_stats"]["explored_fraction"]["mean"]})
    for points in lines.values():
        points.sort(key=lambda p: (p["coverage_reached"], p["coverage_target"]))
    return lines


def saturation(points: list[dict]) -> float | None:
    """The lowest coverage reached with 90% of the line's largest benefit (None: no benefit)."""
    base = points[0]["scored_pct"]
    gain = max(p["scored_pct"] for p in points) - base
    if gain <= 0:
        return None
    return next(p["coverage_reached"] for p in points
                if p["scored_pct"] - base >= SATURATION_SHARE * gain)


def write_coverage_outputs(rows: list[dict], keys: list[str], out: Path, title: str,
                           total_artifacts: float) -> str:
    """coverage.csv / coverage.md / coverage_lines.png / coverage_heatmap.png; the table."""
    lines = coverage_lines(rows, keys, total_artifacts)
    flat = [p for points in lines.values() for p in points]
    write_csv(out / "coverage.csv", HEADERS, [[p[h] for h in HEADERS] for p in flat])
    body = [[p["line"], f"{p['coverage_target']:.2f}", f"{p['coverage_reached']:.3f}",
             f"{p['scored_pct']:.1f} [{p['scored_lo']:.1f}, {p['scored_hi']:.1f}]",
             f"{p['explored_fraction']:.2f}"] for p in flat]
    heads = ["line", "coverage target", "coverage reached", "% artifacts scored (95% CI)",
             "explored"]
    sat = [[label, "none" if saturation(points) is None else f"{saturation(points):.0%}"]
           for label, points in lines.items()]
    text = format_table(heads, body) + "\n\n" + format_table(["line", "benefit saturates at"], sat)
    (out / "coverage.md").write_text(
        format_table(heads, body, markdown=True) + "\n\nBenefit saturates (90% of the line's "
        "largest gain over its lowest coverage; the paper: ~90%):\n\n"
        + format_table(["line", "benefit saturates at"], sat, markdown=True) + "\n")
    _plot_lines(lines, out / "coverage_lines.png", title)
    _plot_heatmap(lines, out / "coverage_heatmap.png", title)
    return text


def _plot_lines(lines: dict[str, list], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5))
    for label, points in lines.items():
        xs = [100.0 * p["coverage_reached"] for p in points]
        ax.plot(xs, [p["scored_pct"] for p in points], marker="o", label=label)
        ax.fill_between(xs, [p["scored_lo"] for p in points], [p["scored_hi"] for p in points],
                        alpha=0.15)
        knee = saturation(points)
        if knee is not None:
            ax.axvline(100.0 * knee, ls=":", lw=1, color=ax.lines[-1].get_color())
    ax.axvline(90.0, ls="--", color="grey", lw=1, label="paper: saturates near 90%")
    ax.set_xlabel("comms coverage reached (% of sectors in radio range)")
    ax.set_ylabel("% of artifacts scored (mean, 95% CI)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_heatmap(lines: dict[str, list], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    labels = list(lines)
    targets = sorted({p["coverage_target"] for pts in lines.values() for p in pts})
    grid = np.full((len(labels), len(targets)), np.nan)
    for i, label in enumerate(labels):
        for p in lines[label]:
            grid[i, targets.index(p["coverage_target"])] = p["scored_pct"]
    fig, ax = plt.subplots(figsize=(1.2 * len(targets) + 3, 0.6 * len(labels) + 2))
    image = ax.imshow(grid, aspect="auto", cmap="viridis")
    for (i, j), value in np.ndenumerate(grid):
        if np.isfinite(value):
            ax.text(j, i, f"{value:.0f}", ha="center", va="center", color="white", fontsize=8)
    ax.set_xticks(range(len(targets)), [f"{t:.0%}" for t in targets])
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("comms coverage target")
    ax.set_title(title)
    fig.colorbar(image, ax=ax, label="% of artifacts scored")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
