"""Simulation throughput per core (CPU time): episodes/s (urban and a >=100-sector SubT world)
and raw MDP steps/s.

Targets (issue 2): urban >= 1000 episodes/s per core; a SubT-size world (>= 100
sectors, 7 robots) >= 50 episodes/s per core; both under the naive policy.

Large maps (issue 26): load-and-check time (parse, comms link tables, V_o) and
naive episodes/s on generated geometric courses of 100, 1000 and 5000 sectors, with
line of sight on, and the fitted log-log growth of each. Target: 1000 sectors load
in <= 2 s.

Usage: python benchmarks/sim_throughput.py [--subt PATH.dot] [--episodes N]
       [--sizes 100,1000,5000] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from ctaf.capability.defaults import load_model
from ctaf.mission.model import MissionModel
from ctaf.planning.baselines import NaiveAutonomy
from ctaf.planning.policy import joint_action
from ctaf.sim.world import run_episode
from ctaf.world.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
_WORLD = "data/subt/worlds/final_event/07/final_event_07.dot"
DEFAULT_SUBT = next((p for p in (REPO.parent / "shared" / _WORLD, Path("/work/shared") / _WORLD)
                     if p.exists()), REPO.parent / "shared" / _WORLD)


def episodes_per_s(model: MissionModel, episodes: int) -> float:
    """Episodes per CPU-second of this process: a per-core rate that other load on the
    machine does not distort (wall-clock rates are printed alongside)."""
    start = time.process_time()
    for k in range(episodes):
        run_episode(model, NaiveAutonomy(), np.random.default_rng(k))
    return episodes / (time.process_time() - start)


def wall_episodes_per_s(model: MissionModel, episodes: int) -> float:
    start = time.perf_counter()
    for k in range(episodes):
        run_episode(model, NaiveAutonomy(), np.random.default_rng(k))
    return episodes / (time.perf_counter() - start)


def mdp_steps_per_s(model: MissionModel, steps: int) -> float:
    rng = np.random.default_rng(0)
    policy = NaiveAutonomy()
    policy.reset(model, rng)
    state = model.initial_state(rng)
    joints = []
    states = []
    for _ in range(steps):  # record (state, joint) pairs, then time the steps alone
        if model.is_terminal(state):
            state = model.initial_state(rng)
        joint = joint_action(policy, model, model.belief(state), rng)
        states.append(state)
        joints.append(joint)
        state = model.step(state, joint, rng)[0]
    start = time.process_time()
    for s, a in zip(states, joints):
        model.step(s, a, rng)
    return steps / (time.process_time() - start)


def large_maps(sizes: list[int], capability) -> dict[str, float]:
    """Load time and naive episodes/s on generated geometric courses, with their growth."""
    from ctaf.world.comms import CommsModel
    from ctaf.world.generate import generate_scenario
    from ctaf.world.subt import write_scenario
    figures: dict[str, float] = {}
    loads, rates = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            data = generate_scenario(n, {"stairs": 0.1, "rubble": 0.1, "shaft": 0.05}, 20, seed=1)
            data["comms"]["line_of_sight"] = True
            path = Path(tmp) / f"g{n}.toml"
            write_scenario(data, path)
            start = time.perf_counter()
            scenario = load_scenario(path)
            CommsModel(scenario).in_comms_sectors()
            loads.append(time.perf_counter() - start)
            model = MissionModel(scenario, capability)
            rates.append(episodes_per_s(model, max(3, 300 // n)))
            figures[f"load_s_{n}_sectors"] = loads[-1]
            figures[f"episodes_per_s_{n}_sectors"] = rates[-1]
    logs = np.log(np.asarray(sizes, dtype=float))
    figures["load_growth_slope"] = float(np.polyfit(logs, np.log(loads), 1)[0])
    figures["episode_cost_growth_slope"] = float(np.polyfit(logs, -np.log(rates), 1)[0])
    if 1000 in sizes:
        figures["load_1000_vs_target_2s"] = loads[sizes.index(1000)] / 2.0
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subt", default=str(DEFAULT_SUBT))
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--sizes", default="100,1000,5000",
                        help="generated course sizes for the large-map figures ('' to skip)")
    parser.add_argument("--json")
    args = parser.parse_args()
    sizes = [int(x) for x in args.sizes.split(",") if x]
    capability = load_model(prior=True)
    urban = MissionModel(load_scenario("urban"), capability)
    from ctaf.world.subt import import_subt, write_scenario
    from ctaf.world.team import parse_team
    data, _ = import_subt(args.subt, team=parse_team("legged:4,wheeled:2,flying:1"))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "world.toml"
        write_scenario(data, path)
        subt = MissionModel(load_scenario(path), capability)
    episodes_per_s(urban, 50)  # warm-up
    figures = {
        "urban_episodes_per_s": episodes_per_s(urban, args.episodes),
        "urban_wall_episodes_per_s": wall_episodes_per_s(urban, args.episodes // 4),
        "subt_sectors": subt.rules.n_sectors,
        "subt_episodes_per_s": episodes_per_s(subt, max(20, args.episodes // 20)),
        "subt_wall_episodes_per_s": wall_episodes_per_s(subt, max(10, args.episodes // 80)),
        "urban_mdp_steps_per_s": mdp_steps_per_s(urban, 20000),
        "subt_mdp_steps_per_s": mdp_steps_per_s(subt, 5000),
    }
    if sizes:
        figures.update(large_maps(sizes, capability))
    figures["urban_vs_target"] = figures["urban_episodes_per_s"] / 1000.0
    figures["subt_vs_target"] = figures["subt_episodes_per_s"] / 50.0
    for key, value in figures.items():
        print(f"{key:30s} {value:12.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
