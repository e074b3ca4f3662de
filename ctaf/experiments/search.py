"""Formation search under a budget: every team composition, raced on common seeds.

Every composition of the given robot types with 1..``max_robots`` robots and a cost
within the budget is a candidate. Candidates run in rounds on the same episode seeds
(episodes ``0..n-1`` of the run seed, so episode ``k`` of two teams shares its truth
draw): the first round gives each ``min_episodes``, each later round doubles the
count, up to ``max_episodes``. After each round a team is dropped when the team
that leads (highest mean reward) is significantly better (paired 95% interval,
Bonferroni-corrected over the candidates), so episodes go to the contenders for the
best team. The Pareto front of (reward up, failures down, cost down) and the best
team at each budget are then read from every team's episodes, with their intervals;
a team dropped early has fewer episodes and wider intervals (the table shows how
many each received).

Rows live in one resumable store per team, and every decision is recomputed from
the stored rows, so a killed search resumes where it stopped and gives the same
answer, the same episode counts, for any worker count.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ctaf.capability.model import ROBOT_TYPES
from ctaf.errors import InputError
from ctaf.experiments.formations import formation_scenarios
from ctaf.experiments.metrics import fmt_ci, format_table, rows_ci, write_csv
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import Scenario

METRICS = ("reward", "robot_failures", "mission_time_s", "explored_fraction")


@dataclass(frozen=True)
class Candidate:
    """A team composition: robot counts per type, and its cost."""

    counts: tuple[tuple[str, int], ...]
    cost: float

    @property
    def spec(self) -> str:
        return ",".join(f"{t}:{n}" for t, n in self.counts if n)

    @property
    def size(self) -> int:
        return sum(n for _, n in self.counts)


def parse_costs(text: str, types: Sequence[str], flag: str = "--cost") -> dict[str, float]:
    """``legged=3,wheeled=1`` into ``{type: cost}``; every type of ``types`` needs one."""
    costs: dict[str, float] = {}
    for item in (text or "").split(","):
        name, sep, value = (x.strip() for x in item.partition("="))
        if not sep or not name:
            raise InputError("argument", flag, f"expected TYPE=COST, got {item.strip()!r}")
        if name not in ROBOT_TYPES:
            raise InputError("argument", flag, f"unknown robot type {name!r} "
                             f"(known: {', '.join(ROBOT_TYPES)})")
        if name not in types:
            raise InputError("argument", flag, f"a cost for {name!r}, which is not in --types")
        try:
            cost = float(value)
        except ValueError:
            raise InputError("argument", flag, f"cost of {name} must be a number, "
                             f"got {value!r}") from None
        if not math.isfinite(cost) or cost < 0:
            raise InputError("argument", flag, f"cost of {name} must be >= 0, got {value}")
        costs[name] = cost
    missing = [t for t in types if t not in costs]
    if missing:
        raise InputError("argument", flag, f"no cost for {', '.join(missing)}")
    return costs


def parse_types(text: str, flag: str = "--types") -> list[str]:
    types = [t.strip() for t in (text or "").split(",") if t.strip()]
    if not types:
        raise InputError("argument", flag, "empty (expected e.g. legged,wheeled,flying)")
    for t in types:
        if t not in ROBOT_TYPES:
            raise InputError("argument", flag, f"unknown robot type {t!r} "
                             f"(known: {', '.join(ROBOT_TYPES)})")
    return sorted(set(types))


def candidates(types: Sequence[str], max_robots: int, costs: dict[str, float],
               budget: float | None = None) -> list[Candidate]:
    """Every composition with 1..max_robots robots and cost <= budget, cheapest first."""
    if max_robots < 1:
        raise InputError("argument", "--max-robots", f"must be >= 1, got {max_robots}")
    types = sorted(types)
    out = []
    for counts in itertools.product(range(max_robots + 1), repeat=len(types)):
        if not 1 <= sum(counts) <= max_robots:
            continue
        cost = sum(n * costs[t] for t, n in zip(types, counts))
        if budget is not None and cost > budget + 1e-9:
            continue
        out.append(Candidate(tuple(zip(types, counts)), cost))
    if not out:
        raise InputError("argument", "--budget", f"no team of {', '.join(types)} with at "
                         f"most {max_robots} robots costs {budget:g} or less")
    return sorted(out, key=lambda c: (c.cost, c.size, c.spec))


def _paired(a: list[dict], b: list[dict], metric: str, level: float) -> tuple[float, float]:
    """(lo, hi) of the mean paired difference a - b at confidence ``level``; with
    calibration draws in the rows the draws are the units (:func:`rows_ci`)."""
    if len(a) < 2:
        return -math.inf, math.inf
    ci = rows_ci([x[metric] - y[metric] for x, y in zip(a, b)], a, level)["ci95"]
    return float(ci[0]), float(ci[1])


def leader(teams: Sequence[Candidate], rows: dict) -> Candidate:
    """The team with the highest mean reward (ties: the cheaper, then the smaller)."""
    return max(teams, key=lambda t: (float(np.mean([r["reward"] for r in rows[t]])),
                                     -t.cost, -t.size, t.spec))


def significantly_worse(team: Candidate, best: Candidate, rows: dict, level: float) -> bool:
    """Whether ``best`` earns more than ``team`` on their common episodes (paired)."""
    n = min(len(rows[team]), len(rows[best]))
    lo, _ = _paired(rows[best][:n], rows[team][:n], "reward", level)
    return lo > 0


def _store(out: Path | None, policy: str, team: Candidate) -> Path | None:
    if out is None:
        return None
    slug = re.sub(r"[^A-Za-z0-9]+", "_", team.spec)
    return out / "rows" / f"{policy}-{slug}.jsonl"


def race(scenario: Scenario, teams: list[Candidate], policy: str = "mcts",
         min_episodes: int = 20, max_episodes: int = 320, seed: int = 0, workers: int = 1,
         out_dir: str | Path | None = None, events: Sequence[str] = (),
         policy_options: dict | None = None, backend: str = "loky",
         calibration: str | None = None, prior: bool = False, level: float = 0.95,
         progress: bool | None = None, epistemic: int | None = None
         ) -> tuple[dict, dict, list[dict]]:
    """Race ``teams``; return (rows per team, the round each was dropped in, the rounds).

    The confidence ``level`` is Bonferroni-corrected over the teams.
    """
    out = Path(out_dir) if out_dir is not None else None
    scenarios = formation_scenarios(scenario, {t.spec: t.spec for t in teams}, events)
    corrected = 1 - (1 - level) / max(1, len(teams) - 1)
    alive = list(teams)
    rows: dict[Candidate, list[dict]] = {}
    dropped: dict[Candidate, dict] = {}
    rounds = []
    n = min(min_episodes, max_episodes)
    while True:
        for team in alive:
            rows[team] = run_episodes(scenarios[team.spec], policy, n, seed, workers,
                                      policy_options=policy_options, calibration=calibration,
                                      prior=prior, store=_store(out, policy, team),
                                      progress=progress, backend=backend,
                                      epistemic=epistemic)
        best = leader(alive, rows)
        gone = [t for t in alive if t != best and significantly_worse(t, best, rows, corrected)]
        for team in gone:
            dropped[team] = {"round": len(rounds) + 1, "episodes": n, "by": best.spec}
        alive = [t for t in alive if t not in dropped]
        rounds.append({"round": len(rounds) + 1, "episodes": n, "leader": best.spec,
                       "alive": len(alive), "dropped": [t.spec for t in gone]})
        if n >= max_episodes or len(alive) == 1:
            break
        n = min(2 * n, max_episodes)
    return rows, dropped, rounds


def pareto_front(summaries: list[dict]) -> set[str]:
    """Teams no other team beats on mean reward, failures and cost at once."""
    front = set()
    for s in summaries:
        beaten = any(o is not s and o["cost"] <= s["cost"]
                     and o["reward"]["mean"] >= s["reward"]["mean"]
                     and o["robot_failures"]["mean"] <= s["robot_failures"]["mean"]
                     and (o["cost"] < s["cost"] or o["reward"]["mean"] > s["reward"]["mean"]
                          or o["robot_failures"]["mean"] < s["robot_failures"]["mean"])
                     for o in summaries)
        if not beaten:
            front.add(s["team"])
    return front


def best_per_cost(summaries: list[dict]) -> dict[float, str]:
    """For each cost level c: the team with the highest mean reward among those costing <= c."""
    out = {}
    for c in sorted({s["cost"] for s in summaries}):
        affordable = [s for s in summaries if s["cost"] <= c + 1e-9]
        out[c] = max(affordable, key=lambda s: (s["reward"]["mean"], -s["cost"],
                                                 s["team"]))["team"]
    return out


def stays_best(summary: dict, summaries: list[dict], rows: dict) -> dict:
    """How often ``summary``'s team is the best buy at its cost when the physics is redrawn.

    Over the posterior draws that the team and every team costing no more all ran,
    the share of draws in which its mean reward is the highest of them. Each draw's
    mean is over its few episodes, so episode noise is mixed in: the share is a
    conservative reading of how sure the calibration leaves the answer.
    """
    by_spec = {t.spec: r for t, r in rows.items()}
    rivals = [s["team"] for s in summaries if s["cost"] <= summary["cost"] + 1e-9]
    common = min(len(by_spec[t]) for t in rivals)
    means = {}
    for t in rivals:
        r = by_spec[t][:common]
        _, index = np.unique([x["physics_draw"] for x in r], return_inverse=True)
        means[t] = np.bincount(index, weights=[x["reward"] for x in r]) / np.bincount(index)
    table = np.array([means[t] for t in rivals])
    wins = table.argmax(axis=0) == rivals.index(summary["team"])
    return {"share": float(wins.mean()), "draws": int(len(wins)), "rivals": len(rivals)}


HEADERS = ["team", "cost", "episodes", "reward", "robot failures", "mission time (s)",
           "explored", "Pareto", "dropped"]


def run_search(scenario: Scenario, types: Sequence[str], max_robots: int,
               costs: dict[str, float], budget: float | None = None, policy: str = "mcts",
               min_episodes: int = 20, max_episodes: int = 320, seed: int = 0,
               workers: int = 1, out_dir: str | Path | None = None,
               events: Sequence[str] = (), policy_options: dict | None = None,
               backend: str = "loky", calibration: str | None = None, prior: bool = False,
               progress: bool | None = None, epistemic: int | None = None
               ) -> tuple[str, list[dict], list[dict]]:
    """Enumerate, race and summarise; return (text, one summary per team, the rounds).

    With ``epistemic = E``, episodes come in groups of E per draw of the calibration's
    posterior (the same draws for every team); intervals treat draws as the units,
    and each Pareto team gets the share of draws in which it is the best buy at its
    cost (:func:`stays_best`). With ``out_dir``: search.csv, search.md and search.png,
    and rows under rows/.
    """
    teams = candidates(types, max_robots, costs, budget)
    rows, dropped, rounds = race(scenario, teams, policy, min_episodes, max_episodes, seed,
                                 workers, out_dir, events, policy_options, backend,
                                 calibration, prior, progress=progress, epistemic=epistemic)
    summaries = []
    for team in teams:
        r = rows[team]
        s = {"team": team.spec, "cost": team.cost, "robots": team.size, "episodes": len(r),
             "dropped": dropped.get(team)}
        for m in METRICS:
            s[m] = rows_ci([x[m] for x in r], r)
        summaries.append(s)
    front = pareto_front(summaries)
    best = best_per_cost(summaries)
    for s in summaries:
        s["pareto"] = s["team"] in front
        s["best_at_cost"] = [c for c, t in best.items() if t == s["team"]]
        s["stays_best"] = stays_best(s, summaries, rows) if epistemic and s["pareto"] \
            else None
    headers = HEADERS + (["best at its cost, physics redrawn"] if epistemic else [])
    body = [[s["team"], f"{s['cost']:g}", s["episodes"]] + [fmt_ci(s[m]) for m in METRICS]
            + ["yes" if s["pareto"] else "",
               "" if not s["dropped"] else
               f"round {s['dropped']['round']} (by {s['dropped']['by']})"]
            + ([_fmt_stays(s["stays_best"])] if epistemic else [])
            for s in summaries]
    total = sum(s["episodes"] for s in summaries)
    lines = [format_table(headers, body), "",
             "best team for a budget of: " + "; ".join(f"{c:g}: {t}" for c, t in best.items()),
             f"episodes: {total} in {len(rounds)} rounds (exhaustive at {max_episodes} per "
             f"team: {max_episodes * len(teams)})"]
    text = "\n".join(lines)
    if out_dir is not None:
        _write(Path(out_dir), summaries, rounds, best, text, scenario.name, policy,
               bool(epistemic))
    return text, summaries, rounds


def _fmt_stays(stays: dict | None) -> str:
    if stays is None:
        return ""
    teams = "team" if stays["rivals"] == 1 else "teams"
    return f"{stays['share']:.0%} of {stays['draws']} draws ({stays['rivals']} {teams})"


def _write(out: Path, summaries, rounds, best, text, name, policy, epistemic) -> None:
    flat = ["team", "cost", "robots", "episodes"] + [f"{m}_{k}" for m in METRICS
                                                     for k in ("mean", "lo", "hi")] \
        + ["pareto", "dropped_round", "dropped_by", "stays_best_share"]
    write_csv(out / "search.csv", flat, [
        [s["team"], s["cost"], s["robots"], s["episodes"]]
        + [f"{v:.4f}" for m in METRICS for v in (s[m]["mean"], *s[m]["ci95"])]
        + [int(s["pareto"]), (s["dropped"] or {}).get("round", ""),
           (s["dropped"] or {}).get("by", ""),
           "" if not s.get("stays_best") else f"{s['stays_best']['share']:.4f}"]
        for s in summaries])
    headers = HEADERS + (["best at its cost, physics redrawn"] if epistemic else [])
    body = [[s["team"], f"{s['cost']:g}", s["episodes"]] + [fmt_ci(s[m]) for m in METRICS]
            + ["yes" if s["pareto"] else "", "" if not s["dropped"] else
               f"round {s['dropped']['round']}"]
            + ([_fmt_stays(s["stays_best"])] if epistemic else []) for s in summaries]
    rounds_md = "\n".join(f"- round {r['round']}: {r['episodes']} episodes per team, "
                          f"{r['alive']} left" + (f", dropped {', '.join(r['dropped'])}"
                                                  if r["dropped"] else "") for r in rounds)
    (out / "search.md").write_text(
        f"# Formation search on {name} ({policy})\n\n"
        + format_table(headers, body, markdown=True) + "\n\nBest team for a budget of:\n\n"
        + "\n".join(f"- {c:g}: {t}" for c, t in best.items()) + "\n\nRounds:\n\n"
        + rounds_md + "\n\n" + text.splitlines()[-1] + "\n")
    plot_front(summaries, out / "search.png", f"{name}: formation search ({policy})")


def plot_front(summaries: list[dict], path: Path, title: str) -> Path:
    """Reward and failures against cost; the Pareto teams in colour, the others grey."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, metric, label in zip(axes, ("reward", "robot_failures"),
                                 ("artifacts reported", "robots lost")):
        for s in summaries:
            color = "#d95f02" if s["pareto"] else "#bbbbbb"
            mean = s[metric]["mean"]
            lo, hi = s[metric]["ci95"]
            ax.errorbar([s["cost"]], [mean], yerr=[[mean - lo], [hi - mean]], fmt="o",
                        color=color, capsize=3, zorder=3 if s["pareto"] else 2)
            if s["pareto"]:
                ax.annotate(s["team"], (s["cost"], mean), xytext=(5, 4),
                            textcoords="offset points", fontsize=7)
        front = sorted((s for s in summaries if s["pareto"]), key=lambda s: s["cost"])
        if metric == "reward" and front:
            best = []
            for s in front:  # the best reward affordable at each cost: a staircase
                if not best or s["reward"]["mean"] > best[-1][1]:
                    best.append((s["cost"], s["reward"]["mean"]))
            ax.step([c for c, _ in best], [r for _, r in best], where="post",
                    color="#d95f02", alpha=0.5)
        ax.set_xlabel("team cost")
        ax.set_ylabel(f"{label} (mean, 95% CI)")
        ax.grid(alpha=0.3)
    axes[0].set_title("reward (Pareto teams in colour, dominated grey)")
    axes[1].set_title("robot failures")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
