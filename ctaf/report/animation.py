"""The replay as an animation (GIF with Pillow, MP4 with ffmpeg) for slides.

The same timeline as the HTML page (``ctaf.report.replay``), drawn with matplotlib:
the map with hazards and radio coverage, robots moving, losses, reports and events,
sampled at ``fps`` frames per second over ``seconds`` of film.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctaf.report.page import HAZARD_STYLE, ROBOT_COLOUR
from ctaf.report.replay import segment_position

MARKER = {"wheeled": "s", "legged": "^", "flying": "D"}


def _last(items: list, t: float) -> int:
    k = -1
    for i, item in enumerate(items):
        if item[0] <= t:
            k = i
        else:
            break
    return k


def _clock(t: float) -> str:
    t = int(round(t))
    return f"{t // 60}:{t % 60:02d}"


def write_animation(tl: dict, path: str | Path, seconds: float = 10.0, fps: int = 10) -> int:
    """Render timeline ``tl`` to ``path`` (.gif or .mp4); returns the number of frames."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    m = tl["map"]
    sectors, passages = m["sectors"], m["passages"]
    xy = np.array([[s[1], s[2]] for s in sectors], dtype=float)
    fig = Figure(figsize=(8.0, 6.0), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.01, 0.02, 0.78, 0.86))
    ax.set_aspect("equal")
    ax.axis("off")
    segs = [[xy[a], xy[b]] for a, b, _, _ in passages]
    colours = [HAZARD_STYLE[h][0] if h in HAZARD_STYLE else "#b8bec6" for _, _, h, _ in passages]
    widths = [2.2 if h in HAZARD_STYLE else 1.2 for _, _, h, _ in passages]
    ax.add_collection(LineCollection(segs, colors=colours, linewidths=widths, zorder=1))
    collapsed = LineCollection([], colors="#111", linewidths=2.5, linestyles="dashed", zorder=2)
    ax.add_collection(collapsed)
    halo = ax.scatter([], [], s=180, c="#cfe8ff", edgecolors="#69b4ff", zorder=0)
    ax.scatter(xy[:, 0], xy[:, 1], s=18, c="white", edgecolors="#7f8c99", zorder=3)
    for h, (colour, glyph, _) in HAZARD_STYLE.items():
        mids = [(xy[a] + xy[b]) / 2 for a, b, ht, _ in passages if ht == h]
        if mids:
            pts = np.array(mids)
            ax.scatter(pts[:, 0], pts[:, 1], s=30, c=colour, marker="o", zorder=4)
    bx, by = m["base"]
    ax.scatter([bx], [by], s=160, c="#1d2330", marker="p", zorder=5)
    ax.annotate("base", (bx, by), textcoords="offset points", xytext=(0, -14), ha="center",
                fontsize=8, weight="bold")
    robots = tl["robots"]
    marks, crosses, labels = [], [], []
    for r in robots:
        colour = ROBOT_COLOUR[r["type"]]
        marks.append(ax.scatter([r["start"][0]], [r["start"][1]], s=70, c=colour,
                                marker=MARKER[r["type"]], edgecolors="white", zorder=7))
        crosses.append(ax.scatter([], [], s=110, c="#d10000", marker="x", linewidths=2.5, zorder=8))
        labels.append(ax.text(r["start"][0], r["start"][1], " " + r["id"], fontsize=7,
                              color=colour, weight="bold", zorder=9))
    link_lines = LineCollection([], colors="#0ea5e9", linewidths=1.8, linestyles="dotted", zorder=6)
    ax.add_collection(link_lines)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = max(0.06 * float(max(hi - lo)), 3.0)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    handles = [Line2D([], [], marker=MARKER[t], ls="", color=c, label=t)
               for t, c in ROBOT_COLOUR.items()]
    handles += [Line2D([], [], color=c, lw=2.5, label=name) for c, _, name in HAZARD_STYLE.values()]
    handles += [Line2D([], [], marker="o", ls="", color="#cfe8ff", markeredgecolor="#69b4ff",
                       label="radio range"),
                Line2D([], [], marker="x", ls="", color="#d10000", label="lost / stopped")]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8,
              frameon=False)
    title = fig.text(0.02, 0.95, "", fontsize=12, weight="bold")
    info = fig.text(0.02, 0.905, "", fontsize=9, color="#b42318")
    duration = tl["duration"]
    link_dur = max(15.0, duration / 60.0)
    banner_dur = max(20.0, duration / 40.0)
    frames = max(2, int(round(seconds * fps)))
    times = np.linspace(0.0, duration, frames)

    def draw(t: float):
        radio = tl["radio"]["changes"][_last(tl["radio"]["changes"], t)][1]
        on = tl["radio"]["sets"][radio]
        halo.set_offsets(xy[on] if on else np.empty((0, 2)))
        gone = [segs[p] for tc, p in tl["collapses"] if tc <= t]
        collapsed.set_segments(gone)
        links = []
        for r, mark, cross, label in zip(robots, marks, crosses, labels):
            x, y = segment_position(r["segs"], r["start"], t)
            mark.set_offsets([[x, y]])
            label.set_position((x, y))
            status = r["status"][_last(r["status"], t)][1]
            cross.set_offsets([[x, y]] if status in ("lost", "immobile") else np.empty((0, 2)))
            mark.set_alpha(0.35 if status == "pending" else 1.0)
        for lt, rid, x, y in tl["links"]:
            if lt <= t < lt + link_dur:
                links.append([[x, y], [bx, by]])
        link_lines.set_segments(links)
        k = _last(tl["reports"], t)
        reported = tl["reports"][k][1] if k >= 0 else 0
        title.set_text(f"{tl['scenario']} ({tl['policy']})   t = {_clock(t)} / {_clock(duration)}"
                       f"   reported {reported}")
        notes = [e for e in tl["events"] if e[1] != "report" and e[0] <= t < e[0] + banner_dur]
        outage = [o for o in tl["radio"]["outages"] if o[0] <= t < o[1]]
        text = "; ".join([f"{_clock(e[0])} {e[2]}" for e in notes[-2:]]
                         + (["COMMS OUTAGE"] if outage and not notes else []))
        info.set_text(text)
        return []

    anim = FuncAnimation(fig, draw, frames=times, blit=False, cache_frame_data=False)
    if Path(path).suffix.lower() == ".mp4":
        import matplotlib

        from ctaf.report.replay import ffmpeg_path
        matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg_path()
        writer = FFMpegWriter(fps=fps)
    else:
        writer = PillowWriter(fps=fps)
    anim.save(str(path), writer=writer)
    return frames
