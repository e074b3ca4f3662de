"""The formation search against exhaustive evaluation: the same best team, fewer episodes.

    python benchmarks/formation_search.py [--scenario urban] [--types legged,wheeled]
        [--max-robots 2] [--cost legged=3,wheeled=1] [--policy mcts] [--episodes 1000]
        [--workers 2] [--out out/bench_search]

Exhaustive evaluation runs every candidate team for ``--episodes`` episodes; the search
races them with ``--max-episodes`` equal to that. ``--search-only`` times the search
alone against the SubT-scale target (its Pareto front in <= 30 min on 2 cores), e.g.
on final_event_07 with 14 teams: ``--scenario out/final_event_07.toml --types
legged,wheeled --max-robots 4 --episodes 320 --search-only``. Target (issue 22): the search finds the
team exhaustive evaluation ranks best with at most 30% of its episodes. Both counts,
both answers and the wall time of each are printed, and the last line checks the target.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ctaf.experiments.formations import formation_scenarios
from ctaf.experiments.runner import run_episodes
from ctaf.experiments.search import candidates, parse_costs, parse_types, run_search
from ctaf.world.scenario import load_scenario


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="urban")
    ap.add_argument("--types", default="legged,wheeled")
    ap.add_argument("--max-robots", type=int, default=2)
    ap.add_argument("--cost", default="legged=3,wheeled=1")
    ap.add_argument("--policy", default="mcts")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/bench_search")
    ap.add_argument("--search-only", action="store_true",
                    help="time the search alone against the 30-minute target (SubT scale)")
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    types = parse_types(args.types)
    costs = parse_costs(args.cost, types)
    teams = candidates(types, args.max_robots, costs)
    out = Path(args.out)

    if args.search_only:
        return search_only(args, scenario, types, costs, teams, out)
    start = time.perf_counter()
    scenarios = formation_scenarios(scenario, {t.spec: t.spec for t in teams})
    exhaustive = {}
    for t in teams:
        rows = run_episodes(scenarios[t.spec], args.policy, args.episodes, args.seed,
                            args.workers, store=out / "exhaustive" / f"{t.spec}.jsonl")
        exhaustive[t.spec] = float(np.mean([r["reward"] for r in rows]))
    exhaustive_s = time.perf_counter() - start
    best_exhaustive = max(exhaustive, key=exhaustive.get)

    start = time.perf_counter()
    _, summaries, rounds = run_search(scenario, types, args.max_robots, costs, None,
                                      args.policy, max_episodes=args.episodes,
                                      seed=args.seed, workers=args.workers,
                                      out_dir=out / "search")
    search_s = time.perf_counter() - start
    best_search = max(summaries, key=lambda s: s["reward"]["mean"])["team"]
    searched = sum(s["episodes"] for s in summaries)
    total = args.episodes * len(teams)

    print(f"{args.scenario}: {len(teams)} teams, policy {args.policy}, seed {args.seed}")
    for s in summaries:
        print(f"  {s['team']:24s} cost {s['cost']:4g}  exhaustive {exhaustive[s['team']]:.3f}"
              f"  search {s['reward']['mean']:.3f} over {s['episodes']} episodes")
    print(f"exhaustive: {total} episodes, {exhaustive_s:.0f} s; best {best_exhaustive}")
    print(f"search:     {searched} episodes in {len(rounds)} rounds, {search_s:.0f} s; "
          f"best {best_search}")
    share = searched / total
    ok = best_search == best_exhaustive and share <= 0.30
    print(f"target: the same best team with <= 30% of the episodes: {share:.0%}, "
          f"{'same' if best_search == best_exhaustive else 'DIFFERENT'} team, "
          f"{'met' if ok else 'MISSED'}")
    (out / "result.json").write_text(json.dumps({
        "teams": len(teams), "exhaustive_episodes": total, "search_episodes": searched,
        "share": share, "best_exhaustive": best_exhaustive, "best_search": best_search,
        "exhaustive_s": exhaustive_s, "search_s": search_s, "rounds": rounds}, indent=2))
    return 0 if ok else 1


def search_only(args, scenario, types, costs, teams, out) -> int:
    """The search alone, timed against the target: its Pareto front in <= 30 min."""
    start = time.perf_counter()
    text, summaries, rounds = run_search(scenario, types, args.max_robots, costs, None,
                                         args.policy, max_episodes=args.episodes,
                                         seed=args.seed, workers=args.workers,
                                         out_dir=out / "search")
    minutes = (time.perf_counter() - start) / 60
    print(text)
    ok = minutes <= 30
    print(f"target: the Pareto front of {len(teams)} teams in <= 30 min on {args.workers} "
          f"workers: {minutes:.1f} min, {'met' if ok else 'MISSED'}")
    (out / "search_only.json").write_text(json.dumps({
        "teams": len(teams), "minutes": minutes, "rounds": rounds,
        "episodes": sum(s["episodes"] for s in summaries)}, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
