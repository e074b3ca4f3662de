"""Team formation analysis (the paper's Table II): which team to build.

Each formation is a ``--team`` spec (or ``scenario``: the scenario's own robots as
written). Every (policy, formation) runs the same episode seeds ``0..N-1`` of one
scenario, so episode ``k`` of two teams shares its truth draw; the table reports
reward, robot failures, mission time and explored fraction with 95% CIs, and the
paired reward difference of each team to the best team of its policy.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path
from typing import Iterable, Sequence

from ctaf.errors import InputError
from ctaf.validation import safe_name
from ctaf.experiments.metrics import (epistemic_share, fmt_ci, fmt_pct, format_table,
                                      paired_diff, summarize, write_csv)
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import Scenario, _Reader, parse_robot, with_events
from ctaf.world.team import parse_team, team_counts, team_spec

# The paper's Table II formations on the urban case.
PAPER_FORMATIONS = {
    "multi hybrid": "wheeled:1,legged:1",
    "multi wheeled": "wheeled:2",
    "multi legged": "legged:2",
    "single wheeled": "wheeled:1",
    "single legged": "legged:1",
}
SCENARIO_TEAM = "scenario team"
SCENARIO_SPEC = "scenario"  # a formation spec meaning: the scenario's robots as written
METRICS = ("reward", "robot_failures", "mission_time_s", "explored_fraction")
HEADERS = ["policy", "formation", "team", "reward", "robot failures", "mission time (s)",
           "explored fraction", "reward - best (paired)"]


def team_scenario(scenario: Scenario, spec: str, source: str = "--team") -> Scenario:
    """``scenario`` with its team replaced by the robots of ``spec``.

    Events follow :meth:`Scenario.with_team`. ``spec == "scenario"`` returns the
    scenario unchanged.
    """
    if spec.strip() == SCENARIO_SPEC:
        return scenario
    robots, ids = [], set()
    for i, raw in enumerate(parse_team(spec, source)):
        robots.append(parse_robot(source, _Reader(source, raw, f"team[{i}]"), ids))
    return scenario.with_team(robots)


def parse_teams(text: str, source: str = "--teams") -> dict[str, str]:
    """Parse ``NAME=SPEC,NAME=SPEC`` (``;`` also separates teams) into ``{name: spec}``.

    A SPEC may hold commas: an item without ``=`` continues the previous SPEC, so
    ``hybrid=wheeled:1,legged:1,legged=legged:2`` gives two teams. Each SPEC is
    checked with :func:`parse_team` (or is ``scenario``).
    """
    if not isinstance(text, str) or not text.strip():
        raise InputError(source, "teams", "empty (expected NAME=SPEC,NAME=SPEC)")
    parts: dict[str, list[str]] = {}
    for group in text.split(";"):
        current = None
        for raw in group.split(","):
            item = raw.strip()
            if not item:
                raise InputError(source, "teams", f"empty item in {text!r}")
            if "=" not in item:
                if current is None:
                    raise InputError(source, "teams", f"{item!r} has no NAME= "
                                     "(expected NAME=SPEC,NAME=SPEC)")
                parts[current].append(item)
                continue
            name, _, spec = (x.strip() for x in item.partition("="))
            if not name:
                raise InputError(source, "teams", f"{item!r} has an empty team name")
            safe_name(name, source, "teams")  # it names the team's rows file
            if not spec:
                raise InputError(source, name, "empty team spec")
            if name in parts:
                raise InputError(source, name, "team named twice")
            parts[name] = [spec]
            current = name
    teams = {name: ",".join(items) for name, items in parts.items()}
    for name, spec in teams.items():
        if spec == SCENARIO_SPEC:
            continue
        try:
            parse_team(spec, source)
        except InputError as exc:
            raise InputError(source, f"{name} {exc.field}", exc.reason) from None
    return teams


def _default_robots(scenario: Scenario) -> bool:
    from ctaf.capability.model import RobotCapability
    return all(r.start_s == 0.0 and r.capability == RobotCapability.make(r.type)
               for r in scenario.robots)


def default_formations(scenario: Scenario) -> dict[str, str]:
    """The paper's five formations plus the scenario's own team.

    The scenario team is left out when it is one of the five (same multiset of
    types, default capabilities and start times); with capability overrides or
    staggered starts it is a different team and is kept.
    """
    formations = dict(PAPER_FORMATIONS)
    own = team_counts(scenario.robots)
    same = any(team_counts(r["type"] for r in parse_team(spec)) == own
               for spec in PAPER_FORMATIONS.values())
    if not (same and _default_robots(scenario)):
        formations[SCENARIO_TEAM] = SCENARIO_SPEC
    return formations


def formation_scenarios(scenario: Scenario, formations: dict[str, str],
                        events: Iterable[str] = (), source: str = "--teams"
                        ) -> dict[str, Scenario]:
    """Each formation's scenario: team set (:func:`team_scenario`), then ``events`` files added."""
    events = list(events)
    out = {}
    for name, spec in formations.items():
        sc = team_scenario(scenario, spec, source)
        for path in events:
            sc = with_events(sc, path)
        out[name] = sc
    return out


def store_path(out_dir: str | Path, policy: str, formation: str) -> Path:
    """The resumable JSONL store of one (policy, formation)."""
    slug = re.sub(r"[^A-Za-z0-9]+", "_", formation).strip("_") or "team"
    tag = hashlib.sha1(formation.encode()).hexdigest()[:6]
    return Path(out_dir) / "rows" / f"{policy}-{slug}-{tag}.jsonl"


def check_writable(out_dir: str | Path, flag: str = "--out", stores: str | None = "rows") -> Path:
    """Create ``out_dir`` (and its ``stores`` folder, if any) and make sure a file can be
    written there (else InputError)."""
    out = Path(out_dir)
    try:
        (out / stores if stores else out).mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError("argument", flag, f"cannot write to {out} ({exc.strerror or exc})") \
            from None
    return out


def run_formations(scenario: Scenario, formations: dict[str, str] | None = None,
                   policies: str | Sequence[str] = ("mcts",), episodes: int = 1000,
                   seed: int = 0, workers: int = 1, out_dir: str | Path | None = None,
                   policy_options: dict[str, dict] | None = None,
                   events: Iterable[str] = (), backend: str = "loky",
                   calibration: str | None = None, prior: bool = False,
                   progress: bool | None = None,
                   epistemic: int | None = None) -> tuple[str, list[dict]]:
    """Run every (policy, formation); return the printed table and one summary per row.

    Args:
        scenario: the base scenario (its map, events and limits).
        formations: ``{name: spec}``; default :func:`default_formations`.
        policies: policy names (a single name is accepted).
        episodes, seed: every formation runs episodes ``0..episodes-1`` of ``seed``.
        workers, backend: as :func:`ctaf.experiments.runner.run_episodes`.
        out_dir: write formations.csv/.md/.png there and keep one resumable JSONL
            store per (policy, formation) under ``out_dir/rows``.
        policy_options: ``{policy: options}``, e.g. ``{"mcts": {"iterations": 200}}``.
        events: events files added to every formation's scenario after its team.
        epistemic: episodes per posterior draw of the calibration (nested design of
            :func:`run_episodes`; episode k of every team shares its draw): CIs treat
            draws as units and ``reward_calibration_share`` (a column, and a key of
            each summary) is :func:`epistemic_share` of the reward.

    Returns:
        The text table and dicts ``{"policy", "formation", "team", "episodes", "best",
        <metric>: {"mean", "ci95"}, "paired_diff": {"mean", "ci95"}}``; the best team
        of a policy (highest mean reward) has ``best`` True and a zero difference.
    """
    policies = [policies] if isinstance(policies, str) else list(policies)
    formations = default_formations(scenario) if formations is None else dict(formations)
    scenarios = formation_scenarios(scenario, formations, events)  # all checked up front
    out = check_writable(out_dir) if out_dir is not None else None
    summaries: list[dict] = []
    for policy in policies:
        rows = {}
        for name, sc in scenarios.items():
            rows[name] = run_episodes(
                sc, policy, episodes, seed, workers,
                policy_options=(policy_options or {}).get(policy), calibration=calibration,
                prior=prior, store=store_path(out, policy, name) if out else None,
                progress=progress, backend=backend, epistemic=epistemic)
        stats = {name: summarize(r, METRICS) for name, r in rows.items()}
        shares = ({name: epistemic_share(r, "reward")["share"] for name, r in rows.items()}
                  if epistemic is not None else {})
        best = min(scenarios, key=lambda n: (-stats[n]["reward"]["mean"],
                                             team_counts(scenarios[n].robots), n))
        for name, sc in scenarios.items():
            diff = ({"mean": 0.0, "ci95": [0.0, 0.0]} if name == best
                    else paired_diff(rows[name], rows[best]))
            summaries.append({"policy": policy, "formation": name,
                              "team": team_spec(sc.robots), "episodes": episodes,
                              "best": name == best, **stats[name], "paired_diff": diff})
            if epistemic is not None:
                summaries[-1]["reward_calibration_share"] = shares[name]
    body = [[s["policy"], s["formation"], s["team"]] + [fmt_ci(s[m]) for m in METRICS]
            + ["best" if s["best"] else fmt_ci(s["paired_diff"])] for s in summaries]
    headers = HEADERS
    if epistemic is not None:
        headers = HEADERS + ["reward_calibration_share"]
        body = [row + [fmt_pct(s["reward_calibration_share"])] for row, s in zip(body, summaries)]
    table = format_table(headers, body)
    if out is not None:
        flat = ["policy", "formation", "team"] + [f"{m}_{k}" for m in METRICS + ("paired_diff",)
                                                  for k in ("mean", "lo", "hi")] + ["best"]
        share_col = ["reward_calibration_share"] if epistemic is not None else []
        write_csv(out / "formations.csv", flat + share_col,
                  [[s["policy"], s["formation"], s["team"]]
                   + [f"{v:.4f}" for m in METRICS + ("paired_diff",)
                      for v in (s[m]["mean"], *s[m]["ci95"])] + [int(s["best"])]
                   + [f"{s[c]:.4f}" for c in share_col]
                   for s in summaries])
        (out / "formations.md").write_text(
            f"{scenario.name}: {episodes} paired episodes per team and policy, seed {seed}\n\n"
            + format_table(headers, body, markdown=True) + "\n")
        plot_formations(summaries, out / "formations.png",
                        f"{scenario.name}: team formations, {episodes} episodes each "
                        "(mean, 95% CI)")
    return table, summaries


def plot_formations(summaries: list[dict], path: str | Path, title: str) -> Path:
    """Reward and robot failures with 95% CI bars per team, one bar colour per policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    names = list(dict.fromkeys(s["formation"] for s in summaries))
    policies = list(dict.fromkeys(s["policy"] for s in summaries))
    by = {(s["policy"], s["formation"]): s for s in summaries}
    teams = {s["formation"]: s["team"] for s in summaries}
    colors = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#999999"]
    width = 0.8 / len(policies)
    fig, axes = plt.subplots(1, 2, figsize=(max(9.0, 1.6 * len(names) + 3), 4.8))
    for ax, metric, label in zip(axes, ("reward", "robot_failures"),
                                 ("artifacts reported", "robots lost")):
        for k, policy in enumerate(policies):
            xs = [i - 0.4 + width * (k + 0.5) for i in range(len(names))]
            means = [by[policy, n][metric]["mean"] for n in names]
            err = [[m - by[policy, n][metric]["ci95"][0] for n, m in zip(names, means)],
                   [by[policy, n][metric]["ci95"][1] - m for n, m in zip(names, means)]]
            ax.bar(xs, means, width=width * 0.95, yerr=err, capsize=3,
                   color=colors[k % len(colors)], label=policy)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels([f"{n}\n{teams[n]}" for n in names], rotation=30, ha="right",
                           fontsize=8)
        ax.set_ylabel(f"{label} (mean, 95% CI)")
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    axes[-1].legend(title="policy", fontsize=8, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def ranking_shift(nominal: list[dict], under_events: list[dict]) -> list[dict]:
    """Per (policy, formation): reward and rank nominal and under events (1 = best)."""
    def ranks(summaries):
        out = {}
        for policy in dict.fromkeys(s["policy"] for s in summaries):
            mine = [s for s in summaries if s["policy"] == policy]
            order = sorted(mine, key=lambda s: (-s["reward"]["mean"], s["formation"]))
            out.update({(policy, s["formation"]): (k + 1, s) for k, s in enumerate(order)})
        return out
    before, after = ranks(nominal), ranks(under_events)
    return [{"policy": p, "formation": f, "team": s["team"],
             "nominal_rank": before[p, f][0], "nominal_reward": before[p, f][1]["reward"],
             "events_rank": rank, "events_reward": s["reward"]}
            for (p, f), (rank, s) in after.items() if (p, f) in before]


def write_ranking(shift: list[dict], out_dir: str | Path, title: str) -> Path:
    """ranking.md and ranking.png: how each team's rank and reward move under events."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out_dir)
    headers = ["policy", "formation", "team", "nominal rank", "nominal reward",
               "rank under events", "reward under events"]
    body = [[r["policy"], r["formation"], r["team"], r["nominal_rank"],
             fmt_ci(r["nominal_reward"]), r["events_rank"], fmt_ci(r["events_reward"])]
            for r in sorted(shift, key=lambda r: (r["policy"], r["events_rank"]))]
    (out / "ranking.md").write_text(format_table(headers, body, markdown=True) + "\n")
    policies = list(dict.fromkeys(r["policy"] for r in shift))
    fig, axes = plt.subplots(1, len(policies), figsize=(5.2 * len(policies), 4.8),
                             squeeze=False)
    for ax, policy in zip(axes[0], policies):
        mine = sorted((r for r in shift if r["policy"] == policy),
                      key=lambda r: r["nominal_rank"])
        gap = 0.045 * max(max(r[k]["mean"] for r in mine for k in ("nominal_reward",
                                                                   "events_reward")), 1.0)
        label_y = {side: _spread([r[f"{side}_reward"]["mean"] for r in mine], gap)
                   for side in ("nominal", "events")}
        for k, r in enumerate(mine):
            ys = [r["nominal_reward"]["mean"], r["events_reward"]["mean"]]
            errs = [[y - c["ci95"][0] for y, c in zip(ys, (r["nominal_reward"],
                                                           r["events_reward"]))],
                    [c["ci95"][1] - y for y, c in zip(ys, (r["nominal_reward"],
                                                           r["events_reward"]))]]
            line = ax.errorbar([0, 1], ys, yerr=errs, marker="o", capsize=3)
            color = line[0].get_color()
            ax.annotate(f"{r['nominal_rank']}. {r['formation']}",
                        (-0.08, label_y["nominal"][k]), ha="right", va="center",
                        fontsize=8, color=color)
            ax.annotate(f"{r['events_rank']}. {r['formation']}",
                        (1.08, label_y["events"][k]), ha="left", va="center",
                        fontsize=8, color=color)
        ax.set_xlim(-0.9, 1.9)
        ax.set_xticks([0, 1])
        ax.set_xticklabels(["nominal", "under events"])
        ax.set_ylabel("artifacts reported (mean, 95% CI)")
        ax.set_title(policy)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    path = out / "ranking.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _spread(ys: list[float], gap: float) -> list[float]:
    """Label heights near ``ys`` kept at least ``gap`` apart (same order as ``ys``)."""
    order = sorted(range(len(ys)), key=ys.__getitem__)
    out = list(ys)
    for a, b in zip(order, order[1:]):
        out[b] = max(out[b], out[a] + gap)
    return out
