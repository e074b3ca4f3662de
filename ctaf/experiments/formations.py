"""Team formation analysis (the paper's Table II): which team to build.

Each formation is a ``--team`` spec; every formation runs the same episodes
(seeds) of one scenario under one policy, and the table reports reward and
robot failures with 95% CIs.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ctaf.experiments.metrics import fmt_ci, format_table, summarize, write_csv  # noqa: E402
from ctaf.experiments.runner import run_episodes  # noqa: E402
from ctaf.world.scenario import Scenario, _Reader, parse_robot  # noqa: E402
from ctaf.world.team import parse_team  # noqa: E402

# The paper's Table II formations on the urban case.
PAPER_FORMATIONS = {
    "multi hybrid": "wheeled:1,legged:1",
    "multi wheeled": "wheeled:2",
    "multi legged": "legged:2",
    "single wheeled": "wheeled:1",
    "single legged": "legged:1",
}
HEADERS = ["formation", "team", "reward", "robot_failures", "mission_time_s"]


def team_scenario(scenario: Scenario, spec: str) -> Scenario:
    """``scenario`` with its team replaced by the robots of ``spec``."""
    robots, ids = [], set()
    for i, raw in enumerate(parse_team(spec)):
        robots.append(parse_robot("--team", _Reader("--team", raw, f"team[{i}]"), ids))
    return scenario.with_team(robots)


def run_formations(scenario: Scenario, formations: dict[str, str], policy: str, episodes: int,
                   seed: int, workers: int = 1, out_dir: str | Path | None = None,
                   policy_options: dict | None = None) -> tuple[str, dict]:
    """Run every formation; return the printed table and the summaries.

    With ``out_dir``, writes formations.csv, formations.md and formations.png, and
    keeps raw rows in one resumable JSONL store per formation.
    """
    summaries = {}
    for name, spec in formations.items():
        store = Path(out_dir) / f"rows-{name.replace(' ', '_')}.jsonl" if out_dir else None
        rows = run_episodes(team_scenario(scenario, spec), policy, episodes, seed, workers,
                            policy_options=policy_options, store=store)
        summaries[name] = summarize(rows, ("reward", "robot_failures", "mission_time_s"))
    body = [[name, formations[name]] + [fmt_ci(summaries[name][m])
                                        for m in ("reward", "robot_failures", "mission_time_s")]
            for name in formations]
    table = format_table(HEADERS, body)
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "formations.csv",
                  ["formation", "team", "reward_mean", "reward_lo", "reward_hi",
                   "failures_mean", "failures_lo", "failures_hi"],
                  [[n, formations[n]] + [f"{v:.4f}" for m in ("reward", "robot_failures")
                                         for v in (summaries[n][m]["mean"],
                                                   *summaries[n][m]["ci95"])]
                   for n in formations])
        (out / "formations.md").write_text(format_table(HEADERS, body, markdown=True) + "\n")
        _plot(summaries, out / "formations.png", f"{scenario.name}: team formations ({policy})")
    return table, summaries


def _plot(summaries: dict, path: Path, title: str) -> None:
    names = list(summaries)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, metric, label in zip(axes, ("reward", "robot_failures"),
                                 ("artifacts reported", "robots lost")):
        means = [summaries[n][metric]["mean"] for n in names]
        errs = [[m - summaries[n][metric]["ci95"][0] for n, m in zip(names, means)],
                [summaries[n][metric]["ci95"][1] - m for n, m in zip(names, means)]]
        ax.bar(range(len(names)), means, yerr=errs, capsize=4, color="#4a7ab5")
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=25, ha="right")
        ax.set_ylabel(label + " (mean, 95% CI)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
