"""Compare policies on one scenario: a table of means with 95% CIs, as text, CSV, Markdown
and a PNG figure.

Episode ``k`` of every policy uses the same seed (the run seed and ``k``), so the
episodes are paired; the reward difference of the first policy to each other one is
reported per episode pair (its interval is usually much narrower than the two CIs).
"""

from __future__ import annotations

from pathlib import Path

from ctaf.experiments.metrics import (METRICS, epistemic_share, fmt_ci, fmt_pct, format_table,
                                      rows_ci, summarize, write_csv)
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import Scenario

HEADERS = ["policy", "reward", "robot_failures", "mission_time_s", "explored_fraction"]
PANELS = (("reward", "reward (artifacts)"), ("robot_failures", "robot failures"),
          ("mission_time_s", "mission time (s)"), ("explored_fraction", "explored fraction"))
PAIRED_HEADERS = ["difference", "reward", "robot_failures", "mission_time_s", "episodes"]


def paired_differences(rows: dict[str, list[dict]], policies: list[str]) -> list[dict]:
    """Per-episode differences of ``policies[0]`` minus each other policy.

    Args:
        rows: result rows per policy, in episode order (episode k of each shares a seed).
        policies: the policies, the first one being the reference.

    Returns:
        One ``{"policy", "against", "episodes", metric: {"mean", "ci95"}}`` per other policy.
    """
    first, out = policies[0], []
    for name in policies[1:]:
        pairs = list(zip(rows[first], rows[name]))
        if len(rows[first]) != len(rows[name]) or any(a["index"] != b["index"] for a, b in pairs):
            raise ValueError(f"episodes of {first} and {name} do not pair up")
        # draws as the units when the rows are nested (epistemic)
        diff = {m: rows_ci([a[m] - b[m] for a, b in pairs], rows[first])
                for m in ("reward", "robot_failures", "mission_time_s")}
        out.append({"policy": first, "against": name, "episodes": len(pairs), **diff})
    return out


def compare_policies(scenario: Scenario, policies: list[str], episodes: int, seed: int,
                     workers: int = 1, out_dir: str | Path | None = None,
                     calibration: str | None = None, prior: bool = False,
                     policy_options: dict[str, dict] | None = None,
                     epistemic: int | None = None) -> tuple[str, dict]:
    """Run each policy for ``episodes`` episodes; return the printed tables and summaries.

    The text holds the table of means and, with two or more policies, the paired
    differences of the first policy to the others (:func:`paired_differences`). With
    ``out_dir``, writes ``compare.csv``, ``compare.md``, ``paired.csv``, ``compare.png``
    (:func:`plot_compare`) and appends the raw rows to ``rows.jsonl`` (rerunning
    resumes from it). With ``epistemic`` (episodes per posterior draw, see
    :func:`run_episodes`) the CIs treat draws as units and a column
    ``reward_calibration_share`` gives the calibration's share of the reward variance
    (``summaries[name]["epistemic"]``, :func:`epistemic_share`).
    """
    summaries, all_rows = {}, {}
    store = Path(out_dir) / "rows.jsonl" if out_dir else None
    for name in policies:
        rows = run_episodes(scenario, name, episodes, seed, workers,
                            policy_options=(policy_options or {}).get(name),
                            calibration=calibration, prior=prior, store=store,
                            epistemic=epistemic)
        all_rows[name] = rows
        summaries[name] = summarize(rows)
        if epistemic is not None:
            summaries[name]["epistemic"] = epistemic_share(rows, "reward")
    body = [[name] + [fmt_ci(summaries[name][m]) for m in METRICS] for name in policies]
    headers = HEADERS
    if epistemic is not None:
        headers = HEADERS + ["reward_calibration_share"]
        body = [row[:len(HEADERS)] + [fmt_pct(summaries[name]["epistemic"]["share"])]
                for row, name in zip(body, policies)]
    table = format_table(headers, body)
    paired = paired_differences(all_rows, policies) if len(policies) > 1 else []
    paired_body = [[f"{d['policy']} - {d['against']}"]
                   + [fmt_ci(d[m]) for m in PAIRED_HEADERS[1:-1]] + [d["episodes"]]
                   for d in paired]
    if paired:
        table += "\npaired by episode (same seeds):\n" + format_table(PAIRED_HEADERS, paired_body)
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        flat = [[name] + [f"{summaries[name][m][k]:.4f}" if k == "mean" else
                          f"{summaries[name][m]['ci95'][0]:.4f}..{summaries[name][m]['ci95'][1]:.4f}"
                          for m in METRICS for k in ("mean", "ci")] for name in policies]
        share_col = []
        if epistemic is not None:
            share_col = ["reward_calibration_share"]
            flat = [row + [f"{summaries[name]['epistemic']['share']:.4f}"]
                    for row, name in zip(flat, policies)]
        write_csv(out / "compare.csv", ["policy"] + [f"{m}_{k}" for m in METRICS
                                                     for k in ("mean", "ci95")] + share_col, flat)
        md = format_table(headers, body, markdown=True) + "\n"
        if paired:
            md += ("\nPaired by episode (same seeds):\n\n"
                   + format_table(PAIRED_HEADERS, paired_body, markdown=True) + "\n")
            write_csv(out / "paired.csv",
                      ["policy", "against", "episodes"] + [f"{m}_{k}" for m in PAIRED_HEADERS[1:-1]
                                                           for k in ("mean", "ci95_lo", "ci95_hi")],
                      [[d["policy"], d["against"], d["episodes"]]
                       + [f"{v:.4f}" for m in PAIRED_HEADERS[1:-1]
                          for v in (d[m]["mean"], *d[m]["ci95"])] for d in paired])
        (out / "compare.md").write_text(md)
        plot_compare(scenario.name, episodes, policies, summaries, paired, out / "compare.png")
    return table, summaries


def plot_compare(title: str, episodes: int, policies: list[str], summaries: dict,
                 paired: list[dict], path: str | Path) -> Path:
    """Bars with 95% CIs per policy for reward, failures, time and exploration, with the
    paired reward differences of the first policy under the title."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(13, 3.6))
    colors = ["#1b9e77", "#d95f02", "#7570b3", "#999999", "#e7298a"]
    for ax, (metric, label) in zip(axes, PANELS):
        means = [summaries[name][metric]["mean"] for name in policies]
        lows = [summaries[name][metric]["ci95"][0] for name in policies]
        highs = [summaries[name][metric]["ci95"][1] for name in policies]
        err = [[m - lo for m, lo in zip(means, lows)], [hi - m for m, hi in zip(means, highs)]]
        ax.bar(policies, means, yerr=err, capsize=4,
               color=[colors[k % len(colors)] for k in range(len(policies))])
        ax.set_title(label)
        ax.tick_params(axis="x", rotation=20)
    heading = f"{title}: {episodes} episodes per policy, mean and 95% CI"
    if paired:
        heading += "\npaired reward: " + "; ".join(
            f"{d['policy']} − {d['against']} {d['reward']['mean']:+.2f} "
            f"[{d['reward']['ci95'][0]:+.2f}, {d['reward']['ci95'][1]:+.2f}]" for d in paired)
    fig.suptitle(heading)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
