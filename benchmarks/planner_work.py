"""The planner's work per iteration in executed Python bytecodes: a load-free reading.

Wall-clock rates on a shared machine move with the load (the paired ratios of
``benchmarks/planner.py`` less so, but they still do). The number of bytecodes the
interpreter executes per iteration does not move at all: the same seed gives the
same searches and the same count, so two revisions' counts differ only by their
code. It misses work done in C (hashing, numpy, the dictionaries themselves), so
read it beside the paired speed-up, not instead of it.

Counts the same primitive DPW searches as ``benchmarks/planner.py`` (depth 5, 300
iterations per plan) from its first ``--states`` urban roots and the first two
final_event_07 roots, under ``sys.settrace`` (slow: a few seconds per root).

    python benchmarks/planner_work.py                      # this checkout
    python benchmarks/planner_work.py --old /tmp/base --new .   # two revisions
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def opcodes_per_iteration(model, states) -> float:
    """Bytecodes executed per iteration over one search per root (seed: its index)."""
    import numpy as np

    from ctaf.planning.belief import BeliefModels
    from ctaf.planning.config import DPWConfig
    from ctaf.planning.mcts import DPWPlanner
    cfg = DPWConfig().with_options(depth=5, n_iterations=300)
    views = BeliefModels(model)
    count = 0
    iterations = 0

    def tracer(frame, event, arg):
        nonlocal count
        frame.f_trace_opcodes = True
        frame.f_trace_lines = False
        if event == "opcode":
            count += 1
        return tracer

    for k, s in enumerate(states):
        planner = DPWPlanner(views(s.visited), cfg)
        sys.settrace(tracer)
        try:
            planner.plan(s, np.random.default_rng(k))
        finally:
            sys.settrace(None)
        iterations += planner.last_info["iterations"]
    return count / iterations


def measure(n_states: int) -> dict:
    """This interpreter's checkout: bytecodes per iteration per world."""
    sys.path.insert(0, str(HERE))
    import planner as bench

    from ctaf.capability.defaults import load_model
    from ctaf.mission.model import MissionModel
    from ctaf.world.scenario import load_scenario
    urban = MissionModel(load_scenario("urban"), load_model())
    out = {"urban": opcodes_per_iteration(urban, bench.root_states(urban, 20)[:n_states])}
    big, name = bench.subt_model()
    if big is not None:
        out["final_event_07"] = opcodes_per_iteration(big, bench.root_states(big, 5)[:2])
    return out


def in_checkout(checkout: Path, n_states: int) -> dict:
    """:func:`measure` in a fresh interpreter with ``checkout`` first on PYTHONPATH."""
    env = dict(os.environ, PYTHONPATH=str(checkout.resolve()))
    done = subprocess.run([sys.executable, __file__, "--states", str(n_states), "--emit"],
                          env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", help="checkout of the old revision (with --new)")
    p.add_argument("--new", help="checkout of the new revision (with --old)")
    p.add_argument("--states", type=int, default=6, help="urban roots (default 6)")
    p.add_argument("--json", help="write the counts here")
    p.add_argument("--emit", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if bool(args.old) != bool(args.new):
        p.error("--old and --new go together")
    if args.emit:
        print(json.dumps(measure(args.states)))
        return 0
    if args.old:
        result = {name: in_checkout(Path(path), args.states)
                  for name, path in (("old", args.old), ("new", args.new))}
        for world in result["old"]:
            old, new = result["old"][world], result["new"][world]
            print(f"{world}: bytecodes per iteration, old {old:.0f}, new {new:.0f} "
                  f"(new/old {new / old:.3f})")
    else:
        result = measure(args.states)
        for world, value in result.items():
            print(f"{world}: {value:.0f} bytecodes per iteration")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
