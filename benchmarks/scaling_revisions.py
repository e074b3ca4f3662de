"""Two revisions' scaling figures side by side, in one run.

Runs this checkout's ``benchmarks/scaling.py`` alternately with each revision's
checkout first on PYTHONPATH, ``--rounds`` times (old first in odd rounds, new
first in even ones), and prints per robot and sector count each revision's median
ms per decision over the rounds (wall clock and CPU time), the new/old ratios, and
the slopes fitted to the medians. The machine's load moves both alike, so compare
within one run. Both revisions run this checkout's scaling.py: it needs only
``make_policy``, ``MissionModel`` and ``generate_scenario``, which both have.

    git worktree add /tmp/base <commit>
    python benchmarks/scaling_revisions.py --old /tmp/base --new . [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from scaling import slope

BENCH = Path(__file__).resolve().parent / "scaling.py"


def one_run(checkout: Path, extra: list[str]) -> dict:
    """One scaling run with ``checkout`` first on PYTHONPATH."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
        subprocess.run([sys.executable, str(BENCH), "--out", str(out), *extra], env=env,
                       check=True, stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())


def medians(runs: list[dict], axis: str) -> dict[int, float]:
    return {int(k): statistics.median(r[axis][k] for r in runs) for k in runs[0][axis]}


def slopes(robots: dict[int, float], sectors: dict[int, float]) -> tuple[float, ...]:
    large = [n for n in robots if n >= 3]
    return (slope(list(robots), list(robots.values())),
            slope(large, [robots[n] for n in large]),
            slope(list(sectors), list(sectors.values())))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", required=True, help="checkout of the old revision")
    p.add_argument("--new", required=True, help="checkout of the new revision")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--json", help="write the figures here")
    args, extra = p.parse_known_args(argv)  # the rest goes to scaling.py
    revisions = {"old": Path(args.old), "new": Path(args.new)}
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for k in range(args.rounds):
        for name in (("old", "new") if k % 2 == 0 else ("new", "old")):
            runs[name].append(one_run(revisions[name], extra))
            print(f"round {k + 1}/{args.rounds} {name} done", file=sys.stderr, flush=True)
    axes = ("robots", "sectors", "cpu_robots", "cpu_sectors")
    result = {name: {axis: medians(done, axis) for axis in axes} for name, done in runs.items()}
    for axis, label in (("robots", "robots {:4d} (100 sectors)"),
                        ("sectors", "sectors {:5d} (4 robots)")):
        for k, old in result["old"][axis].items():
            new = result["new"][axis][k]
            old_cpu, new_cpu = result["old"]["cpu_" + axis][k], result["new"]["cpu_" + axis][k]
            print(f"{label.format(k)}: old {old * 1000:7.1f} ms, new {new * 1000:7.1f} ms, "
                  f"new/old {new / old:.2f}; CPU old {old_cpu * 1000:6.1f} ms, "
                  f"new {new_cpu * 1000:6.1f} ms, new/old {new_cpu / old_cpu:.2f}")
    for name in runs:
        for prefix, clock in (("", "wall"), ("cpu_", "CPU")):
            overall, large, sectors = slopes(result[name][prefix + "robots"],
                                             result[name][prefix + "sectors"])
            result[name].update({prefix + "robot_slope": overall,
                                 prefix + "large_team_robot_slope": large,
                                 prefix + "sector_slope": sectors})
            print(f"{name} ({clock}): slope in robots {overall:.2f} (goal <= 1: "
                  f"{'met' if overall <= 1 else 'MISSED'}), {large:.2f} over the primitive "
                  f"tree, {sectors:.2f} in sectors (medians of {args.rounds} rounds)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
