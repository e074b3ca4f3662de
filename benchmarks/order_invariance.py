"""Order invariance: the same team listed in two orders, paired episodes, per policy.

    python benchmarks/order_invariance.py [--scenario urban] [--episodes 1000] [--workers 2]
        [--teams wheeled:1,legged:1 legged:1,wheeled:1] [--policies naive,supervision,mcts]
        [--out out/order_invariance.json]

For each policy both listings run the same episode seeds; the table gives the paired
difference (second listing minus first) of reward, robot failures and mission time
with its 95% t interval, and how many episodes differ at all. A team's result is a
property of the team: every interval must contain 0.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ctaf.experiments.formations import team_scenario
from ctaf.experiments.metrics import mean_ci
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import load_scenario

METRICS = ("reward", "robot_failures", "mission_time_s")


def measure(scenario: str, teams: list[str], policies: list[str], episodes: int,
            workers: int, seed: int = 0) -> list[dict]:
    """One row per policy: the paired differences between the two listings."""
    base = load_scenario(scenario)
    out = []
    for policy in policies:
        first, second = (run_episodes(team_scenario(base, t), policy, episodes, seed, workers)
                         for t in teams)
        row = {"policy": policy, "episodes": episodes,
               "episodes_differing": sum(any(a[m] != b[m] for m in METRICS)
                                         for a, b in zip(first, second))}
        for m in METRICS:
            ci = mean_ci([b[m] - a[m] for a, b in zip(first, second)])
            mean, (lo, hi) = ci["mean"], ci["ci95"]
            row[m] = {"mean": mean, "ci95": [lo, hi], "contains_0": lo <= 0 <= hi}
        out.append(row)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="urban")
    ap.add_argument("--teams", nargs=2, default=["wheeled:1,legged:1", "legged:1,wheeled:1"])
    ap.add_argument("--policies", default="naive,supervision,mcts")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/order_invariance.json")
    args = ap.parse_args(argv)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    rows = measure(args.scenario, args.teams, args.policies.split(","), args.episodes,
                   args.workers, args.seed)
    print(f"{args.scenario}: ({args.teams[1]}) - ({args.teams[0]}), {args.episodes} paired "
          f"episodes, seed {args.seed}")
    for r in rows:
        cells = [f"{m} {r[m]['mean']:+.3f} [{r[m]['ci95'][0]:+.3f}, {r[m]['ci95'][1]:+.3f}]"
                 for m in METRICS]
        print(f"{r['policy']:12s} " + "; ".join(cells)
              + f"; episodes differing {r['episodes_differing']}")
    Path(args.out).write_text(json.dumps({"scenario": args.scenario, "teams": args.teams,
                                          "seed": args.seed, "rows": rows}, indent=2))
    ok = all(r[m]["contains_0"] for r in rows for m in METRICS)
    print(f"every interval contains 0: {'yes' if ok else 'NO'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
