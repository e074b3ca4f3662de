"""Tables (text, CSV, Markdown) and figures (PNG) of the case study
(:mod:`ctaf.experiments.case_study`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctaf.experiments.case_study import (DIFFICULTY, HUMAN, PAPER, Course, headline_table,
                                         read_log, write_headline_csv)
from ctaf.experiments.metrics import fmt_ci, format_table, write_csv

TYPE_ORDER = ("legged", "wheeled", "flying")
ACTIVITY_COLORS = {"frontier": "#1b9e77", "guided": "#d95f02", "search": "#7570b3",
                   "stay": "#cccccc", "queued": "#e6ab02"}


def _types(course: Course) -> list[str]:
    present = set(course.robot_type.values())
    return [t for t in TYPE_ORDER if t in present] + sorted(present - set(TYPE_ORDER))


def _pct(summary: dict) -> str:
    lo, hi = summary["ci95"]
    return f"{summary['mean']:.0%} [{lo:.0%}, {hi:.0%}]"


# --- tables -----------------------------------------------------------------------
def terrain_table(course: Course, results: dict, markdown: bool = False) -> str:
    share = course.course_share()
    headers = ["policy", "robot type", "episodes"] + [f"{f} visits" for f in course.families]
    body = [[p, t, res["terrain"][t]["episodes"]] + [_pct(res["terrain"][t][f])
                                                     for f in course.families]
            for p, res in results.items() for t in _types(course)]
    body.append(["course", "sectors", len(course.family) - 1]
                + [f"{share[f]:.0%}" for f in course.families])
    for t in _types(course):  # what the type can reach at all (crossings it survives)
        own = course.reachable[t]
        mine = course.course_share(own)
        body.append([f"reachable by {t}", "sectors", len(own - {course.base})]
                    + [f"{mine[f]:.0%}" for f in course.families])
    return format_table(headers, body, markdown=markdown)


def deployment_table(course: Course, results: dict, markdown: bool = False) -> str:
    headers = ["policy", "robot", "type", "left the staging area", "first left at (s)"]
    body = []
    for policy, res in results.items():
        dep = res["deployment"]
        for robot in sorted(course.robot_type):
            first = dep["first_leave"][robot]
            when = fmt_ci(first, 0) if first["left"] else "never"
            body.append([policy, robot, course.robot_type[robot], f"{first['left']:.0%}", when])
        body.append([policy, "peak out at once", "", "", fmt_ci(dep["peak_out"], 1)])
    return format_table(headers, body, markdown=markdown)


def returns_table(course: Course, results: dict, markdown: bool = False) -> str:
    headers = ["policy", "robot type", "sector difficulty", "stays out of range", "returns",
               "hours out of range", "returns per hour [95% CI]"]
    body = []
    for policy, res in results.items():
        for row in res["returns"]:
            rate = fmt_ci(row["rate"], 2) if row["hours"] > 0 else "-"
            body.append([policy, row["type"], row["difficulty"], row["stays"],
                         row["returns"], f"{row['hours']:.2f}", rate])
    return format_table(headers, body, markdown=markdown)


def _write_csvs(out: Path, scenario, course: Course, results: dict) -> None:
    write_headline_csv(out / "case_study.csv", scenario, results)
    share = course.course_share()
    body = []
    for policy, res in results.items():
        for t in _types(course):
            for f in course.families:
                s = res["terrain"][t][f]
                body.append([policy, t, f, res["terrain"][t]["episodes"], f"{s['mean']:.4f}",
                             f"{s['ci95'][0]:.4f}", f"{s['ci95'][1]:.4f}", f"{share[f]:.4f}"])
    write_csv(out / "terrain.csv", ["policy", "type", "family", "episodes", "visit_share",
                                    "lo", "hi", "course_share"], body)
    body = []
    for policy, res in results.items():
        dep = res["deployment"]
        for robot in sorted(course.robot_type):
            first = dep["first_leave"][robot]
            body.append([policy, robot, course.robot_type[robot], f"{first['left']:.4f}",
                         f"{first['mean']:.1f}", f"{first['ci95'][0]:.1f}",
                         f"{first['ci95'][1]:.1f}"])
        peak = dep["peak_out"]
        body.append([policy, "peak_out", "", "", f"{peak['mean']:.3f}",
                     f"{peak['ci95'][0]:.3f}", f"{peak['ci95'][1]:.3f}"])
    write_csv(out / "deployment.csv", ["policy", "robot", "type", "left_share",
                                       "first_leave_s", "lo", "hi"], body)
    body = [[policy, r["type"], r["difficulty"], r["stays"], r["returns"],
             f"{r['hours']:.4f}", f"{r['rate']['mean']:.4f}", f"{r['rate']['ci95'][0]:.4f}",
             f"{r['rate']['ci95'][1]:.4f}"]
            for policy, res in results.items() for r in res["returns"]]
    write_csv(out / "returns.csv", ["policy", "type", "difficulty", "stays", "returns",
                                    "hours", "rate_per_hour", "lo", "hi"], body)


def write_outputs(out: Path, scenario, course: Course, results: dict) -> str:
    """Write case_study.csv/.md, terrain/deployment/returns.csv and the figures; return
    the text tables."""
    _write_csvs(out, scenario, course, results)
    bins = ", ".join(f"{name} below {top:.0%}" for name, top in DIFFICULTY[:-1])
    sections = [
        ("Explored and scored", headline_table),
        ("Terrain preference: share of each type's sector visits by tile family; last "
         "rows: the course, and the sectors each type can reach over passages it crosses "
         "with probability >= 50% when guided",
         lambda s, r, markdown=False: terrain_table(course, r, markdown)),
        ("Deployment: first departure from the staging area (mean over the episodes "
         "where the robot left) and robots out at once",
         lambda s, r, markdown=False: deployment_table(course, r, markdown)),
        (f"Returns to radio range (the base reached directly or relayed by robots) per "
         f"hour out of range, by the difficulty of the sector the robot is in (risk = "
         f"worst unsupervised crossing failure out of it; {bins}, else hard)",
         lambda s, r, markdown=False: returns_table(course, r, markdown))]
    md = [f"# Case study: {scenario.name}", "",
          f"{len(scenario.sectors)} sectors, {scenario.total_artifacts_expected:g} artifacts, "
          f"{len(course.in_range)} sectors in radio range, team "
          + ", ".join(f"{r.id} ({r.type})" for r in scenario.robots) + "."]
    text = []
    for title, table in sections:
        md += ["", f"## {title}", "", table(scenario, results, markdown=True)]
        text += [title, table(scenario, results), ""]
    (out / "case_study.md").write_text("\n".join(md) + "\n")
    plot_explored(out / "explored.png", scenario, results)
    plot_terrain(out / "terrain.png", course, results)
    plot_timeline(out / "timeline.png", scenario, course, results)
    plot_returns(out / "returns.png", course, results)
    return "\n".join(text)


# --- figures ----------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _err(summary: dict) -> list[list[float]]:
    lo, hi = summary["ci95"]
    return [[summary["mean"] - lo], [hi - summary["mean"]]]


def plot_explored(path: Path, scenario, results: dict) -> None:
    """Explored % and artifacts per policy, against the paper's and the human team's."""
    plt = _plt()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    names = list(results)
    x = np.arange(len(names))
    for k, name in enumerate(names):
        h = results[name]["headline"]
        e = h["explored_fraction"]
        left.bar(k, 100 * e["mean"], yerr=100 * np.array(_err(e)), color="#4a7ab5", capsize=4)
        right.bar(k - 0.2, h["found"]["mean"], 0.4, yerr=_err(h["found"]), color="#9ecae1",
                  capsize=4, label="found" if k == 0 else None)
        right.bar(k + 0.2, h["reward"]["mean"], 0.4, yerr=_err(h["reward"]), color="#08519c",
                  capsize=4, label="reported" if k == 0 else None)
    for ax, key, scale in ((left, "explored", 100), (right, None, 1)):
        for ref, style in ((PAPER, "--"), (HUMAN, ":")):
            value = ref["explored"] * scale if key else ref.get("found", ref.get("reported"))
            what = "found" if "found" in ref and not key else "reported" if not key else ""
            ax.axhline(value, color="black", ls=style, lw=1,
                       label=f"{ref['source']}: {value:g}{'%' if key else ''} {what}".strip())
        ax.set_xticks(x)
        ax.set_xticklabels(names)
        ax.legend(fontsize=7, loc="upper left")
    total = next(iter(results.values()))["headline"]["total"]
    left.set_ylabel("sectors explored (%)")
    left.set_ylim(0, 100)
    right.set_ylabel(f"artifacts (of {total:g} on this course)")
    fig.suptitle(f"{scenario.name}: explored and scored (95% CI)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_terrain(path: Path, course: Course, results: dict) -> None:
    """Share of visits by tile family per robot type (one panel per policy), with the
    course's share of each family as a line."""
    from ctaf.experiments.figures import TERRAIN_COLORS
    plt = _plt()
    types, families = _types(course), course.families
    share = course.course_share()
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), squeeze=False,
                             sharey=True)
    width = 0.8 / len(families)
    for ax, (policy, res) in zip(axes[0], results.items()):
        for k, fam in enumerate(families):
            xs = np.arange(len(types)) + (k - (len(families) - 1) / 2) * width
            means = [res["terrain"][t][fam]["mean"] for t in types]
            errs = np.array([_err(res["terrain"][t][fam]) for t in types])[:, :, 0].T
            ax.bar(xs, np.nan_to_num(means), width, yerr=np.nan_to_num(errs),
                   color=TERRAIN_COLORS.get(fam, "#999999"), capsize=3, label=fam)
            ax.hlines(share[fam], -0.5, len(types) - 0.5, colors=TERRAIN_COLORS.get(fam),
                      linestyles="--", lw=1)
        ax.set_xticks(range(len(types)))
        ax.set_xticklabels(types)
        ax.set_title(policy)
        ax.set_ylim(0, 1)
    axes[0][0].set_ylabel("share of the type's sector visits\n(dashed: share of the course)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def representative(res: dict) -> int:
    """The episode (position in the rows) with the median reward, lowest index on ties."""
    rewards = [r["reward"] for r in res["rows"]]
    median = float(np.median(rewards))
    return min(range(len(rewards)), key=lambda k: (abs(rewards[k] - median), k))


def activity_bars(log: list[dict]) -> dict:
    """``{robot: [(start, end, activity)]}`` and lost times from one event log."""
    end = next((e["t"] for e in log if e["action"] == "end"), 0.0)
    bars: dict[str, list] = {}
    open_: dict[str, tuple] = {}
    lost: dict[str, float] = {}

    def close(robot: str, t: float) -> None:
        if robot in open_:
            start, until, kind = open_.pop(robot)
            if min(t, until) > start:
                bars.setdefault(robot, []).append((start, min(t, until), kind))

    for e in log:
        robot, t = e["robot"], e["t"]
        if robot == "-":
            continue
        if e["action"] == "supervisor" and e["outcome"] == "queued":
            close(robot, t)
            open_[robot] = (t, end, "queued")
        elif e["action"] == "begin":
            close(robot, t)
            open_[robot] = (t, e["until"], e["outcome"])
        elif ("->" in e["action"] and e["outcome"] == "failed") or e["action"] in (
                "rate:mobility_failure", "event:mobility_failure", "event:battery"):
            close(robot, t)
            if e["outcome"] != "docked":
                lost.setdefault(robot, t)  # a battery deadline also names the already lost
    for robot in list(open_):
        close(robot, end)
    return {"bars": bars, "lost": lost, "end": end}


def plot_timeline(path: Path, scenario, course: Course, results: dict) -> None:
    """A Gantt chart of one episode of the first policy, and robots out at once over
    time (mean over episodes) per policy."""
    plt = _plt()
    policy, res = next(iter(results.items()))
    k = representative(res)
    chart = activity_bars(read_log(res["logs"][k]))
    robots = sorted(course.robot_type, key=lambda r: (_types(course).index(
        course.robot_type[r]), r))
    fig, (gantt, out) = plt.subplots(2, 1, figsize=(11, 2.2 + 0.45 * len(robots) + 2.6),
                                     gridspec_kw={"height_ratios": [len(robots) + 1, 4]})
    for y, robot in enumerate(robots):
        for kind, color in ACTIVITY_COLORS.items():
            spans = [(a, b - a) for a, b, what in chart["bars"].get(robot, []) if what == kind]
            gantt.broken_barh(spans, (y - 0.35, 0.7), facecolors=color)
        if robot in chart["lost"]:
            gantt.plot(chart["lost"][robot], y, "x", color="black", ms=9, mew=2)
    for kind, color in ACTIVITY_COLORS.items():
        gantt.barh(0, 0, color=color, label="waiting for the supervisor"
                   if kind == "queued" else kind)
    gantt.plot([], [], "x", color="black", label="lost")
    gantt.set_yticks(range(len(robots)))
    gantt.set_yticklabels([f"{r} ({course.robot_type[r]})" for r in robots], fontsize=8)
    gantt.invert_yaxis()
    gantt.set_xlim(0, chart["end"])
    gantt.legend(fontsize=7, ncol=6, loc="lower center", bbox_to_anchor=(0.5, 1.0))
    row = res["rows"][k]
    gantt.set_title(f"{scenario.name} / {policy}, episode {row['index']} (median reward "
                    f"{row['reward']}): robot activity", fontsize=9, pad=22)
    for name, r in results.items():
        dep = r["deployment"]
        out.step(dep["grid_s"], dep["mean_out"], where="post", label=name)
    out.set_xlim(0, chart["end"])
    out.set_ylim(0, len(robots) + 0.5)
    out.set_xlabel("mission time (s)")
    out.set_ylabel("robots out of the\nstaging area (mean)")
    out.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_returns(path: Path, course: Course, results: dict) -> None:
    """Returns to radio range per hour out of range, per type and difficulty."""
    plt = _plt()
    types = _types(course)
    levels = [name for name, _ in DIFFICULTY]
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6), squeeze=False,
                             sharey=True)
    width = 0.8 / len(levels)
    colors = ("#a1d99b", "#fdae6b", "#e6550d")
    for ax, (policy, res) in zip(axes[0], results.items()):
        rates = {(r["type"], r["difficulty"]): r for r in res["returns"]}
        for k, level in enumerate(levels):
            xs = np.arange(len(types)) + (k - (len(levels) - 1) / 2) * width
            cells = [rates[(t, level)]["rate"] for t in types]
            ax.bar(xs, np.nan_to_num([c["mean"] for c in cells]), width,
                   yerr=np.nan_to_num(np.array([_err(c) for c in cells])[:, :, 0].T),
                   color=colors[k], capsize=3, label=level)
        ax.set_xticks(range(len(types)))
        ax.set_xticklabels(types)
        ax.set_title(policy)
    axes[0][0].set_ylabel("returns to radio range\nper hour out of range")
    axes[0][0].legend(fontsize=8, title="sector difficulty", title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
