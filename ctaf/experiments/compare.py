"""Compare policies on one scenario: a table of means with 95% CIs, as text, CSV and Markdown."""

from __future__ import annotations

from pathlib import Path

from ctaf.experiments.metrics import METRICS, fmt_ci, format_table, summarize, write_csv
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import Scenario

HEADERS = ["policy", "reward", "robot_failures", "mission_time_s", "explored_fraction"]


def compare_policies(scenario: Scenario, policies: list[str], episodes: int, seed: int,
                     workers: int = 1, out_dir: str | Path | None = None,
                     calibration: str | None = None, prior: bool = False,
                     policy_options: dict[str, dict] | None = None) -> tuple[str, dict]:
    """Run each policy for ``episodes`` episodes; return the printed table and summaries.

    With ``out_dir``, writes ``compare.csv``, ``compare.md`` and appends the raw rows to
    ``rows.jsonl`` (rerunning resumes from it).
    """
    summaries = {}
    store = Path(out_dir) / "rows.jsonl" if out_dir else None
    for name in policies:
        rows = run_episodes(scenario, name, episodes, seed, workers,
                            policy_options=(policy_options or {}).get(name),
                            calibration=calibration, prior=prior, store=store)
        summaries[name] = summarize(rows)
    body = [[name] + [fmt_ci(summaries[name][m]) for m in METRICS] for name in policies]
    table = format_table(HEADERS, body)
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        flat = [[name] + [f"{summaries[name][m][k]:.4f}" if k == "mean" else
                          f"{summaries[name][m]['ci95'][0]:.4f}..{summaries[name][m]['ci95'][1]:.4f}"
                          for m in METRICS for k in ("mean", "ci")] for name in policies]
        write_csv(out / "compare.csv", ["policy"] + [f"{m}_{k}" for m in METRICS
                                                     for k in ("mean", "ci95")], flat)
        (out / "compare.md").write_text(format_table(HEADERS, body, markdown=True) + "\n")
    return table, summaries
