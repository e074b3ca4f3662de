"""Two revisions' planner speed side by side, in one run.

Runs ``benchmarks/planner.py --speed-only --repeats 1`` (one interleaved ctaf /
pomdp_py pair per world) alternately with each revision's checkout first on
PYTHONPATH, ``--rounds`` times, and prints each revision's median speed-up over
pomdp_py per world with its range, and the median new/old ratio of ctaf's rate
over the rounds. The benchmark script itself is this checkout's for both (it uses
only ``DPWPlanner(model, config).plan`` and ``last_info``, which both revisions
have), so only the planner differs.

    git worktree add /tmp/base <commit>
    python benchmarks/compare_revisions.py --old /tmp/base --new . [--rounds 5]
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

BENCH = Path(__file__).resolve().parent / "planner.py"
WORLDS = ("urban", "subt7")


def one_run(checkout: Path, extra: list[str]) -> dict:
    """One speed-only benchmark run with ``checkout`` first on PYTHONPATH."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
        subprocess.run([sys.executable, str(BENCH), "--speed-only", "--repeats", "1",
                        "--json", str(out), *extra], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", required=True, help="checkout of the old revision")
    p.add_argument("--new", required=True, help="checkout of the new revision")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--states", type=int, default=20, help="urban roots (passed on)")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args(argv)
    revisions = {"old": Path(args.old), "new": Path(args.new)}
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for k in range(args.rounds):
        for name in (("old", "new") if k % 2 == 0 else ("new", "old")):
            runs[name].append(one_run(revisions[name], ["--states", str(args.states)]))
            print(f"round {k + 1}/{args.rounds} {name} done", file=sys.stderr)
    result = {}
    for world in WORLDS:
        if "pairs" not in runs["old"][0][world]:
            continue
        row = {}
        for name, done in runs.items():
            ratios = [r[world]["speedup"]["median"] for r in done]
            rates = [r[world]["ctaf"]["iterations_per_s"] for r in done]
            row[name] = {"speedup_median": statistics.median(ratios), "speedups": ratios,
                         "ctaf_iterations_per_s": rates}
        row["new_over_old_rate"] = statistics.median(
            n / o for n, o in zip(row["new"]["ctaf_iterations_per_s"],
                                  row["old"]["ctaf_iterations_per_s"]))
        result[world] = row
        print(f"{world}: speed-up over pomdp_py, old {row['old']['speedup_median']:.2f}x "
              f"(range {min(row['old']['speedups']):.2f}-{max(row['old']['speedups']):.2f}), "
              f"new {row['new']['speedup_median']:.2f}x "
              f"(range {min(row['new']['speedups']):.2f}-{max(row['new']['speedups']):.2f}); "
              f"ctaf rate new/old {row['new_over_old_rate']:.3f} (median of {args.rounds} "
              "rounds)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
