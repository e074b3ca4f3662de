"""The planner's cost per decision against team size and course size, at a fixed budget.

    python benchmarks/scaling.py [--iterations 100] [--roots 5] [--out out/scaling.json]

Courses come from ``ctaf scenario generate`` (seed 0, stairs 0.1, rubble 0.1, shaft
0.05, one artifact per ten sectors). Robots 1, 2, 4, 8, 16 (half legged, half
wheeled, a lone robot legged) on a 100-sector course; sectors 10, 100, 1000 with 4
robots. Each figure is the median over ``--roots`` decision roots (the start, then
states a few naive steps in) of one ``decide`` call of the shipped mcts policy with
``--iterations`` iterations, on a fresh policy. The fitted log-log slopes are printed
against the goal: no worse than linear in robots (slope <= 1). Teams of up to two
robots plan over goal options, larger ones over primitive joint actions
(docs/planner-history.md), so the slope is also given over the large teams alone.
The same figures in CPU time (``time.process_time``) follow: on a shared machine
they move less with the load than the wall-clock ones the goal is set on.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ctaf.capability.defaults import load_model
from ctaf.mission.model import MissionModel
from ctaf.planning.joint_actions import naive_joint
from ctaf.planning.registry import make_policy
from ctaf.world.generate import generate_scenario
from ctaf.world.scenario import load_scenario
from ctaf.world.subt import write_scenario

HAZARDS = {"stairs": 0.1, "rubble": 0.1, "shaft": 0.05}


def team(n: int) -> str:
    legged = max(1, (n + 1) // 2)
    return f"legged:{legged}" + (f",wheeled:{n - legged}" if n > legged else "")


def course(sectors: int, robots: int, folder: Path):
    data = generate_scenario(sectors, HAZARDS, max(1, sectors // 10), 0, team=team(robots))
    path = folder / f"s{sectors}-r{robots}.toml"
    write_scenario(data, path)
    return load_scenario(path)


def roots(model: MissionModel, count: int) -> list:
    """The start and states a few naive MDP steps in (all seeded), with every robot's
    own sector searched, so that the policy's search-here shortcut does not answer
    and the tree runs."""
    rng = np.random.default_rng(0)
    state = model.initial_state(rng)
    out = []
    while len(out) < count and not model.is_terminal(state):
        coverage = list(state.coverage)
        for r in state.robots:
            coverage[r.location] = 2
        out.append(state._replace(coverage=tuple(coverage)))
        for _ in range(2):
            state, _, _ = model.step(state, naive_joint(model, state), rng)
    return out


def cost_per_decision(scenario, iterations: int, count: int) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one decision, each the median over the roots."""
    model = MissionModel(scenario, load_model())
    times = []
    cpu_times = []
    for k, state in enumerate(roots(model, count)):
        policy = make_policy("mcts", iterations=iterations)
        rng = np.random.default_rng(k)
        policy.reset(model, rng)
        belief = model.belief(state)
        idle = [i for i in range(model.n_robots)
                if state.tasks[i] is None and model.rules.is_active(state, i)]
        committed = model.rules.busy_actions(state)
        start, cpu_start = time.perf_counter(), time.process_time()
        policy.decide(belief, idle or [0], committed, rng)
        times.append(time.perf_counter() - start)
        cpu_times.append(time.process_time() - cpu_start)
    return float(np.median(times)), float(np.median(cpu_times))


def slope(xs, ys) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--roots", type=int, default=5)
    ap.add_argument("--robots", default="1,2,4,8,16")
    ap.add_argument("--sectors", default="10,100,1000")
    ap.add_argument("--out", default="out/scaling.json")
    args = ap.parse_args(argv)
    robots = [int(x) for x in args.robots.split(",")]
    sectors = [int(x) for x in args.sectors.split(",")]
    result = {"iterations": args.iterations, "robots": {}, "sectors": {},
              "cpu_robots": {}, "cpu_sectors": {}}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for axis, counts, label in (("robots", robots, "robots {:3d} (100 sectors):"),
                                    ("sectors", sectors, "sectors {:5d} (4 robots):  ")):
            for k in counts:
                scenario = course(100, k, folder) if axis == "robots" else course(k, 4, folder)
                wall, cpu = cost_per_decision(scenario, args.iterations, args.roots)
                result[axis][k], result["cpu_" + axis][k] = wall, cpu
                print(f"{label.format(k)} {wall * 1000:8.1f} ms/decision "
                      f"({cpu * 1000:.1f} ms CPU)", flush=True)
    large = [n for n in robots if n >= 3]  # the primitive tree (goal options below 3)
    for prefix, name in (("", "log-log slope"), ("cpu_", "CPU-time slope")):
        r_slope = slope(robots, [result[prefix + "robots"][n] for n in robots])
        l_slope = slope(large, [result[prefix + "robots"][n] for n in large]) \
            if len(large) > 1 else None
        s_slope = slope(sectors, [result[prefix + "sectors"][m] for m in sectors])
        result.update({prefix + "robot_slope": r_slope,
                       prefix + "large_team_robot_slope": l_slope,
                       prefix + "sector_slope": s_slope})
        print(f"{name} in robots {r_slope:.2f} over {robots} (goal <= 1: "
              f"{'met' if r_slope <= 1 else 'MISSED'})"
              + (f"; {l_slope:.2f} over {large}, the primitive tree" if l_slope is not None
                 else "") + f"; in sectors {s_slope:.2f}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
