"""Figures a person would rather look at than read (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ctaf.world.comms import CommsModel  # noqa: E402
from ctaf.world.scenario import Scenario  # noqa: E402

TERRAIN_COLORS = {"tunnel": "#8c6d46", "urban": "#4a7ab5", "cave": "#6b8e4e"}
HAZARD_STYLES = {"none": ("#999999", "-"), "stairs": ("#d62728", "-"),
                 "rubble": ("#ff7f0e", "--"), "shaft": ("#9467bd", ":"),
                 "passage": ("#e377c2", "-."), "slope": ("#17becf", "--")}


def draw_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Draw the map: sectors by terrain, hazards on passages, comms coverage, the base."""
    comms = CommsModel(scenario)
    in_comms = set(comms.in_comms_sectors())
    fig, ax = plt.subplots(figsize=(9, 7))
    pos = {s.index: (s.position[0], s.position[1]) for s in scenario.sectors}
    labelled = set()
    for p in scenario.passages:
        color, style = HAZARD_STYLES[p.hazard.type]
        (x0, y0), (x1, y1) = pos[p.a], pos[p.b]
        label = p.hazard.type if p.hazard.type not in labelled else None
        labelled.add(p.hazard.type)
        ax.plot([x0, x1], [y0, y1], color=color, ls=style,
                lw=2.5 if p.hazard.type != "none" else 1.2, label=label, zorder=1)
    small = len(scenario.sectors) <= 40
    for s in scenario.sectors:
        x, y = pos[s.index]
        ax.scatter([x], [y], s=160 if small else 40, color=TERRAIN_COLORS[s.terrain],
                   edgecolors="#2ca02c" if s.index in in_comms else "black",
                   linewidths=3 if s.index in in_comms else 0.5, zorder=2)
        if small:
            n = s.artifacts if s.artifacts is not None else s.artifact_probability
            ax.annotate(f"{s.id}\nz={s.position[2]:.0f} a={n:g}", (x, y), fontsize=8,
                        xytext=(6, 6), textcoords="offset points")
    bx, by = scenario.base_position[:2]
    ax.scatter([bx], [by], marker="*", s=400, color="gold", edgecolors="black", zorder=3,
               label="base station")
    for terrain, color in TERRAIN_COLORS.items():
        if any(s.terrain == terrain for s in scenario.sectors):
            ax.scatter([], [], color=color, label=f"{terrain} sector")
    ax.scatter([], [], facecolors="none", edgecolors="#2ca02c", linewidths=3,
               label=f"in comms with base ({len(in_comms)}/{len(scenario.sectors)})")
    ax.set_title(f"{scenario.name}: {len(scenario.sectors)} sectors, "
                 f"{len(scenario.passages)} passages, {len(scenario.robots)} robots")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
