"""The paper's Table I on urban: mcts, full supervision, naive autonomy, random.

Each policy runs the same episodes (episode ``k`` of seed ``s`` draws the same
ground truth for every policy) in the SimPy world; the table gives the mean and
95% CI of reward, robot failures and mission time, next to the paper's figures.
"""

from __future__ import annotations

import time
from pathlib import Path

from ctaf.experiments.metrics import format_table, mean_ci, write_csv
from ctaf.world.scenario import Scenario, load_scenario

POLICIES = ("mcts", "supervision", "naive", "random")
LABELS = {"mcts": "ours (MCTS-DPW)", "supervision": "full supervision",
          "naive": "naive autonomy", "random": "random"}
# Ginting et al., Table I (mission time there is in the paper's own time steps).
PAPER = {"mcts": (3.58, 0.59, 8.15), "supervision": (3.58, 0.59, 16.57),
         "naive": (2.46, 1.68, 24.23), "random": (1.04, 1.97, 33.71)}
METRICS = (("reward", "reward"), ("robot_failures", "failures"),
           ("mission_time_s", "time_s"))


def summarize_policy(policy: str, rows: list[dict], wall_s: float) -> dict:
    """One table row: mean, CI bounds per metric, plus the paper's figures."""
    out = {"policy": policy, "episodes": len(rows), "wall_s": round(wall_s, 2)}
    for key, short in METRICS:
        s = mean_ci([r[key] for r in rows])
        out[f"{short}_mean"] = s["mean"]
        out[f"{short}_lo"], out[f"{short}_hi"] = s["ci95"]
    paper = PAPER.get(policy, (None, None, None))
    out["paper_reward"], out["paper_failures"], out["paper_time_steps"] = paper
    return out


def format_rows(rows: list[dict], markdown: bool = False) -> str:
    """The table as aligned text (or Markdown): mean [95% CI] and the paper's value."""
    headers = ["policy", "reward", "failures", "time (s)", "paper r / f / t"]
    body = []
    for r in rows:
        def cell(short, digits=2):
            return (f"{r[short + '_mean']:.{digits}f} "
                    f"[{r[short + '_lo']:.{digits}f}, {r[short + '_hi']:.{digits}f}]")
        paper = "" if r["paper_reward"] is None else \
            f"{r['paper_reward']} / {r['paper_failures']} / {r['paper_time_steps']}"
        body.append([LABELS.get(r["policy"], r["policy"]), cell("reward"), cell("failures"),
                     cell("time_s", 0), paper])
    return format_table(headers, body, markdown=markdown)


def plot_rows(rows: list[dict], path: str | Path) -> Path:
    """Bars with 95% CIs for reward, failures and time, one group per policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    path = Path(path)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    names = [r["policy"] for r in rows]
    colors = ["#1b9e77", "#7570b3", "#d95f02", "#999999"]
    for ax, (key, short), title in zip(axes, METRICS, ("reward (artifacts)", "robot failures",
                                                       "mission time (s)")):
        means = [r[f"{short}_mean"] for r in rows]
        err = [[m - r[f"{short}_lo"] for m, r in zip(means, rows)],
               [r[f"{short}_hi"] - m for m, r in zip(means, rows)]]
        ax.bar(names, means, yerr=err, capsize=4, color=colors[:len(names)])
        ax.set_title(title)
        ax.tick_params(axis="x", rotation=20)
    fig.suptitle("Urban case (Table I): mean and 95% CI")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_table1(episodes: int = 1000, workers: int = 1, seed: int = 0,
               out_dir: str | Path = "results/table1", scenario: str | Scenario = "urban",
               policies: tuple[str, ...] = POLICIES, mcts_options: dict | None = None,
               progress: bool | None = None, calibration: str | None = None,
               prior: bool = False) -> list[dict]:
    """Run Table I and write DIR/table1.csv, table1.md and table1.png.

    Args:
        episodes: episodes per policy (the paper: 1000).
        workers: parallel worker processes.
        seed: root seed; every policy sees the same episode seeds.
        out_dir: output folder (created).
        scenario: built-in name, path or a loaded Scenario (default: urban).
        policies: which policies to run, in table order.
        mcts_options: options for the mcts policy (see ``make_policy``).
        progress: progress bars (default: when stderr is a terminal).
        calibration: capability calibration JSON (default: the shipped one).
        prior: use the labelled prior table instead of any calibration.

    Returns:
        One summary row per policy (keys ``policy``, ``episodes``, ``wall_s``,
        ``reward_mean/lo/hi``, ``failures_mean/lo/hi``, ``time_s_mean/lo/hi``,
        ``paper_*``).
    """
    from ctaf.experiments.runner import run_episodes
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for policy in policies:
        options = dict(mcts_options or {}) if policy == "mcts" else {}
        t0 = time.perf_counter()
        results = run_episodes(sc, policy, episodes, seed, workers=workers,
                               policy_options=options, progress=progress,
                               calibration=calibration, prior=prior)
        rows.append(summarize_policy(policy, results, time.perf_counter() - t0))
    headers = list(rows[0].keys())
    write_csv(out / "table1.csv", headers, [[r[h] for h in headers] for r in rows])
    total = sum(r["wall_s"] for r in rows)
    md = [f"# Table I on {sc.name}: {episodes} episodes per policy, seed {seed}, "
          f"{workers} worker(s), {total:.0f} s", "", format_rows(rows, markdown=True), "",
          "Mean [95% CI]. The paper's mission time is in its own time steps, ours in "
          "seconds: compare ratios between policies, not values."]
    (out / "table1.md").write_text("\n".join(md) + "\n")
    plot_rows(rows, out / "table1.png")
    return rows
