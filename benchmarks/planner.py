"""Planner benchmark: ctaf MCTS-DPW against pomdp_py's POUCT on the same mission MDP.

Measures, in one run:

* iterations/s at depth 5 from representative root states (belief states met by
  naive episodes), on urban and on an imported 7-robot SubT world, for the primitive
  DPW tree (the same MDP pomdp_py sees) and, on urban, for the goal-option tree the
  shipped policy uses there (depth 5 = five completed goals);
* pomdp_py POUCT iterations/s on the same MDP (adapter around the ctaf model,
  same depth, naive rollout to the horizon, discount 1);
* where an iteration's time goes (steps, widening, rollout policy, leaf, nodes, the rest);
* the tree overhead: time per iteration / (generative steps per iteration x the
  time of one raw ``step`` on the same (state, action) pairs). A generative step
  is a transition (s', r) the search samples from the model: ``step`` computes it,
  or a draw trie replays it exactly (the same draws from the same generator, the
  outcome ``step`` would return; ``ctaf.planning.transitions``). ``tree_overhead``
  counts both kinds, so it reads the search's time against what its samples would
  cost stepped plainly. Two more readings are printed beside it:
  ``tree_overhead_per_step_call`` counts the ``step`` calls only (a replay's cost
  is tree work, the step it saves leaves the denominator, so this one rises as
  replay saves more), and ``tree_overhead_replay_off`` is the same tree with
  replay off (every transition a ``step``: the tree's bookkeeping against the model
  it drives). ``tree_overhead_floor`` is the per-step-call reading for a tree whose
  own work cost nothing (the search's steps, traced for the draw tries, against
  raw steps). ``pomdp_py_tree_overhead`` is POUCT's, against the same raw step (it
  steps every transition, so its readings coincide);
* decision quality at equal time: mean urban reward over N episodes when each
  planner is the policy in the same SimPy world with the same per-decision budget.

Usage: python benchmarks/planner.py [--json PATH] [--episodes N] [--budget S] [--quick]
Needs the bench extra: pip install -e .[bench]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

warnings.simplefilter("ignore")

from ctaf.capability.defaults import load_model  # noqa: E402
from ctaf.mission.model import MissionModel  # noqa: E402
from ctaf.planning.belief import BeliefModels  # noqa: E402
from ctaf.planning.config import DPWConfig  # noqa: E402
from ctaf.planning.joint_actions import naive_joint  # noqa: E402
from ctaf.planning.mcts import DPWPlanner  # noqa: E402
from ctaf.world.scenario import load_scenario, parse_scenario  # noqa: E402

SUBT = Path(__file__).resolve().parents[2] / "shared/data/subt/worlds/final_event/07/final_event_07.dot"


def subt_model(team: str = "legged:4,wheeled:2,flying:1"):
    """An imported 7-robot SubT world (final_event_07), or None with the reason."""
    try:
        from ctaf.world.subt import import_subt
        data, _ = import_subt(SUBT, team=team)
        return MissionModel(parse_scenario(data, str(SUBT)), load_model()), "final_event_07"
    except Exception as exc:  # the importer is optional here
        return None, f"SubT import unavailable: {exc}"


def root_states(model: MissionModel, n: int, seed: int = 0) -> list:
    """Belief states met along naive episodes (in the MDP), non-terminal."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        s = model.belief(model.initial_state(rng))
        for _ in range(int(rng.integers(0, 6))):
            if model.is_terminal(s):
                break
            s, _, _ = model.step(s, naive_joint(model, s), rng)
        if not model.is_terminal(s):
            out.append(model.belief(s))
    return out


def ctaf_rate(model, states, iterations: int, depth: int, config: DPWConfig | None = None,
              repeats: int = 1):
    """Iterations/s, steps/iteration, and the raw step time on the same pairs.

    Each root's search is timed ``repeats`` times (the same search: iteration-limited,
    same seed) and the fastest counts, which damps noise from the machine; so is the
    pass of raw steps over the pairs the searches fed to ``step``.
    """
    views = BeliefModels(model)
    cfg = (config or DPWConfig()).with_options(depth=depth, n_iterations=iterations)
    total_t = total_it = total_steps = total_replayed = 0
    pairs = []
    for k, s in enumerate(states):
        view = views(s.visited)
        best = math.inf
        for _ in range(repeats):
            planner = DPWPlanner(view, cfg)
            t0 = time.perf_counter()
            planner.plan(s, np.random.default_rng(k))
            best = min(best, time.perf_counter() - t0)
        total_t += best
        total_it += planner.last_info["iterations"]
        total_steps += planner.last_info["steps"]
        total_replayed += planner.last_info["replayed_transitions"]
        # record the (state, action) pairs the same search feeds to step
        rec = []
        orig = view.step

        def recording(state, joint, rng, _orig=orig, _rec=rec):
            _rec.append((state, joint))
            return _orig(state, joint, rng)
        view.step = recording
        DPWPlanner(view, cfg).plan(s, np.random.default_rng(k))
        del view.step
        pairs.extend((view, st, j) for st, j in rec)
    raw = math.inf  # timed as the searches are: the fastest of ``repeats`` passes
    for _ in range(repeats):
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        for view, st, j in pairs:
            view.step(st, j, rng)
        raw = min(raw, (time.perf_counter() - t0) / max(1, len(pairs)))
    per_it = total_t / total_it
    steps_per_it = total_steps / total_it
    replayed_per_it = total_replayed / total_it
    return {"iterations_per_s": total_it / total_t, "steps_per_iteration": steps_per_it,
            "replayed_transitions_per_iteration": replayed_per_it,
            "raw_step_us": raw * 1e6, "time_per_iteration_us": per_it * 1e6,
            "tree_overhead": per_it / ((steps_per_it + replayed_per_it) * raw),
            "tree_overhead_per_step_call": per_it / (steps_per_it * raw)}


def iteration_breakdown(model, states, iterations: int, depth: int) -> dict:
    """Where an iteration's time goes (us per iteration), from timers around the parts.

    Parts: generative steps (in the tree and in rollouts), draw-trie replays
    (fresh draws answered without a step), action widening, the
    rollout policy (rollout time less its steps), leaf values, node creation, and
    the rest (descent, selection, state widening, backup). Timers add a little.
    """
    views = BeliefModels(model)
    cfg = DPWConfig().with_options(depth=depth, n_iterations=iterations)
    import ctaf.planning.mcts as mcts_module
    spent = dict.fromkeys(("steps", "rollout_steps", "widening", "rollout", "leaf",
                           "nodes", "replay"), 0.0)
    clock = time.perf_counter
    total = its = 0

    def timed(fn, key):
        def run(*a, **k):
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += clock() - t0
        return run

    for k, s in enumerate(states):
        view = views(s.visited)
        planner = DPWPlanner(view, cfg)
        in_rollout = [False]
        step = view.step

        def counted_step(state, joint, rng, _step=step):
            t0 = clock()
            try:
                return _step(state, joint, rng)
            finally:
                dt = clock() - t0
                spent["steps"] += dt
                if in_rollout[0]:
                    spent["rollout_steps"] += dt

        def rollout(state, steps, rng, seed_node=None, _rollout=planner.rollout):
            in_rollout[0] = True
            try:
                return _rollout(state, steps, rng, seed_node)
            finally:
                in_rollout[0] = False

        view.step = counted_step
        planner.rollout = timed(rollout, "rollout")
        planner._widen_actions = timed(planner._widen_actions, "widening")
        planner.leaf = timed(planner.leaf, "leaf")
        planner._new_state_node = timed(planner._new_state_node, "nodes")
        plain_replay = mcts_module.replay
        mcts_module.replay = timed(plain_replay, "replay")
        try:
            t0 = clock()
            planner.plan(s, np.random.default_rng(k))
            total += clock() - t0
        finally:
            mcts_module.replay = plain_replay
        its += planner.last_info["iterations"]
        del view.step
    us = {key: v / its * 1e6 for key, v in spent.items()}
    out = {"steps": us["steps"], "replay": us["replay"], "widening": us["widening"],
           "rollout_policy": us["rollout"] - us["rollout_steps"], "leaf": us["leaf"],
           "nodes": us["nodes"], "instrumented_total": total / its * 1e6}
    out["descent_and_backup"] = out["instrumented_total"] - sum(
        out[key] for key in ("steps", "replay", "widening", "rollout_policy", "leaf",
                             "nodes"))
    return out


def goal_option_rate(model, states, iterations: int, depth: int) -> dict:
    """The shipped urban planner (goal options): iterations/s and primitive steps/it."""
    from ctaf.planning.options import GoalSampler, OptionModel
    from ctaf.planning.registry import DEFAULT_MCTS
    cfg = DEFAULT_MCTS.with_options(depth=depth, n_iterations=iterations)
    views = BeliefModels(model)
    total_t = total_it = 0
    steps = [0]
    for k, s in enumerate(states):
        view = views(s.visited)
        orig = view.step

        def counting(state, joint, rng, _orig=orig):
            steps[0] += 1
            return _orig(state, joint, rng)
        view.step = counting
        options = OptionModel.for_config(view, cfg)
        planner = DPWPlanner(options, cfg, GoalSampler(cfg.prior_weight))
        t0 = time.perf_counter()
        planner.plan(s, np.random.default_rng(k))
        total_t += time.perf_counter() - t0
        total_it += planner.last_info["iterations"]
        del view.step
    return {"iterations_per_s": total_it / total_t,
            "primitive_steps_per_iteration": steps[0] / total_it}


def pouct_rate(model, states, sims: int, depth: int, repeats: int = 1):
    """POUCT simulations/s and steps/simulation; the fastest of ``repeats`` per root."""
    from ctaf.planning.pomdp_adapter import time_pouct
    views = BeliefModels(model)
    t = n = steps = 0
    for k, s in enumerate(states):
        runs = [time_pouct(views(s.visited), s, depth, sims, np.random.default_rng(k))
                for _ in range(repeats)]
        r = min(runs, key=lambda run: run["time_s"] / run["sims"])
        t += r["time_s"]
        n += r["sims"]
        steps += r["steps"]
    return {"iterations_per_s": n / t, "steps_per_iteration": steps / n}


def peer_overhead(peer: dict, raw_step_us: float) -> float:
    """A peer's tree overhead by the same definition, against the same raw step.

    POUCT steps the model for every transition it samples, so its per-call and
    per-transition readings are one number.
    """
    return 1e6 / peer["iterations_per_s"] / (peer["steps_per_iteration"] * raw_step_us)


def _episode(policy_kind: str, budget: float, k: int, seed: int):
    from ctaf.planning.mcts import MCTSPolicy
    from ctaf.planning.pomdp_adapter import POUCTPolicy
    from ctaf.seeding import episode_rng
    from ctaf.sim.world import run_episode
    from ctaf.planning.registry import make_policy
    model = MissionModel(load_scenario("urban"), load_model())
    if policy_kind == "ctaf":  # the shipped mcts policy, time-limited
        policy = make_policy("mcts", iterations=10 ** 9, max_time=budget)
    elif policy_kind == "ctaf_plain":  # plain DPW: no pruning, no macro action
        policy = MCTSPolicy(DPWConfig(n_iterations=10 ** 9, max_time=budget))
    else:
        policy = POUCTPolicy(max_time=budget)
    return run_episode(model, policy, episode_rng(seed, k)).reward


def _ci95(x: np.ndarray) -> list[float]:
    half = 1.96 * x.std(ddof=1) / math.sqrt(len(x))
    return [float(x.mean() - half), float(x.mean() + half)]


def equal_time(episodes: int, budget: float, workers: int, seed: int = 2024) -> dict:
    """Mean reward per planner on the same episodes (seeds), and ctaf - pomdp_py paired."""
    from joblib import Parallel, delayed
    out = {"budget_s": budget, "episodes": episodes}
    rewards = {}
    for kind in ("ctaf", "ctaf_plain", "pomdp_py"):
        r = np.asarray(Parallel(n_jobs=workers)(delayed(_episode)(kind, budget, k, seed)
                                                for k in range(episodes)), float)
        rewards[kind] = r
        out[kind] = float(r.mean())
        out[f"{kind}_ci95"] = _ci95(r)
    diff = rewards["ctaf"] - rewards["pomdp_py"]  # episode k: the same truth drawn for both
    out["ctaf_minus_pomdp_py"] = float(diff.mean())
    out["ctaf_minus_pomdp_py_ci95"] = _ci95(diff)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures to this JSON file")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--budget", type=float, default=0.02, help="seconds per decision")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--states", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3,
                    help="time each root's search this many times, keep the fastest")
    ap.add_argument("--quick", action="store_true", help="few states, 20 episodes")
    args = ap.parse_args(argv)
    if args.quick:
        args.states, args.episodes = 5, 20
    depth = 5
    urban = MissionModel(load_scenario("urban"), load_model())
    states = root_states(urban, args.states)
    res: dict = {"depth": depth, "iterations_per_plan": args.iterations,
                 "repeats": args.repeats}
    c = ctaf_rate(urban, states, args.iterations, depth, repeats=args.repeats)
    p = pouct_rate(urban, states, args.iterations, depth, repeats=args.repeats)
    res["ctaf_iterations_per_s"] = c["iterations_per_s"]
    res["pomdp_py_iterations_per_s"] = p["iterations_per_s"]
    res["speedup"] = c["iterations_per_s"] / p["iterations_per_s"]
    res["tree_overhead"] = c["tree_overhead"]
    res["tree_overhead_per_step_call"] = c["tree_overhead_per_step_call"]
    off = DPWConfig(replay_transitions=False)
    c_off = ctaf_rate(urban, states, args.iterations, depth, off, repeats=args.repeats)
    res["tree_overhead_replay_off"] = c_off["tree_overhead"]
    p["tree_overhead"] = res["pomdp_py_tree_overhead"] = peer_overhead(p, c["raw_step_us"])
    b = iteration_breakdown(urban, states, args.iterations, depth)
    res["urban_iteration_breakdown_us"] = b
    # The per-step-call reading if the tree's own work cost nothing: the search's
    # steps (traced, on the draw tries' generators) against raw steps.
    res["tree_overhead_floor"] = b["steps"] / (c["steps_per_iteration"] * c["raw_step_us"])
    g = goal_option_rate(urban, states, args.iterations, depth)
    res["urban"] = {"ctaf": c, "pomdp_py": p, "ctaf_goal_options": g, "ctaf_replay_off": c_off}
    big, name = subt_model()
    if big is not None:
        bstates = root_states(big, max(3, args.states // 4))
        cb = ctaf_rate(big, bstates, args.iterations, depth, repeats=args.repeats)
        pb = pouct_rate(big, bstates, args.iterations, depth, repeats=args.repeats)
        cb_off = ctaf_rate(big, bstates, args.iterations, depth, off, repeats=args.repeats)
        pb["tree_overhead"] = peer_overhead(pb, cb["raw_step_us"])
        res["subt7"] = {"world": name, "robots": big.n_robots,
                        "sectors": big.rules.n_sectors, "ctaf": cb, "pomdp_py": pb,
                        "speedup": cb["iterations_per_s"] / pb["iterations_per_s"],
                        "ctaf_replay_off": cb_off,
                        "note": "pomdp_py is offered a fixed sample of 64 joint actions "
                                "per node (it has no action widening)"}
    else:
        res["subt7"] = {"world": None, "note": name}
    res["equal_time_reward"] = equal_time(args.episodes, args.budget, args.workers)
    print(f"depth {depth}, {args.iterations} iterations per plan, {len(states)} urban roots, "
          f"each search timed {args.repeats}x (fastest kept, both planners)")
    print(f"  urban  ctaf     {c['iterations_per_s']:9.0f} it/s  "
          f"({c['steps_per_iteration']:.2f} steps/it + "
          f"{c['replayed_transitions_per_iteration']:.2f} replayed transitions/it, "
          f"raw step {c['raw_step_us']:.1f} us)")
    print(f"  urban  tree overhead {c['tree_overhead']:.2f} per sampled transition "
          f"(stepped or replayed), {c['tree_overhead_per_step_call']:.2f} per step call; "
          f"{c_off['tree_overhead']:.2f} with replay off (every transition a step, "
          f"{c_off['iterations_per_s']:.0f} it/s)")
    print(f"  urban  pomdp_py {p['iterations_per_s']:9.0f} it/s  "
          f"({p['steps_per_iteration']:.2f} steps/it, tree overhead "
          f"{res['pomdp_py_tree_overhead']:.2f})   speed-up {res['speedup']:.2f}x")
    print(f"  urban  where an iteration goes (us, instrumented {b['instrumented_total']:.0f} "
          f"against {c['time_per_iteration_us']:.0f} plain): steps {b['steps']:.0f}, "
          f"draw-trie replays {b['replay']:.0f}, "
          f"widening {b['widening']:.0f}, rollout policy {b['rollout_policy']:.0f}, "
          f"leaf values {b['leaf']:.0f}, node creation {b['nodes']:.0f}, "
          f"descent/selection/backup {b['descent_and_backup']:.0f}")
    print(f"  urban  tree overhead floor {res['tree_overhead_floor']:.2f}: the per-step-call "
          f"figure if the tree's own work cost nothing (its steps alone, "
          f"{b['steps'] / c['steps_per_iteration']:.1f} us each against "
          f"{c['raw_step_us']:.1f} raw)")
    print(f"  urban  ctaf goal options (the shipped urban planner) "
          f"{g['iterations_per_s']:.0f} it/s ({g['primitive_steps_per_iteration']:.1f} "
          f"primitive steps/it, {depth} goals deep)")
    if big is not None:
        print(f"  {name} ({big.n_robots} robots, {big.rules.n_sectors} sectors): ctaf "
              f"{cb['iterations_per_s']:.0f} it/s (overhead {cb['tree_overhead']:.2f} per "
              f"transition, {cb['tree_overhead_per_step_call']:.2f} per step call, "
              f"{cb_off['tree_overhead']:.2f} with replay off), "
              f"pomdp_py {pb['iterations_per_s']:.0f} it/s (overhead {pb['tree_overhead']:.2f})")
    else:
        print(f"  SubT: {name}")
    e = res["equal_time_reward"]
    print(f"  equal time ({e['budget_s']} s/decision, {e['episodes']} urban episodes): "
          f"ctaf {e['ctaf']:.2f} {np.round(e['ctaf_ci95'], 2).tolist()}  "
          f"ctaf plain DPW {e['ctaf_plain']:.2f} {np.round(e['ctaf_plain_ci95'], 2).tolist()}  "
          f"pomdp_py {e['pomdp_py']:.2f} {np.round(e['pomdp_py_ci95'], 2).tolist()}")
    print(f"  paired (same episodes) ctaf - pomdp_py: {e['ctaf_minus_pomdp_py']:+.2f} "
          f"{np.round(e['ctaf_minus_pomdp_py_ci95'], 2).tolist()}")
    res["targets"] = targets(res)
    print("  targets: " + "; ".join(
        f"{t['name']} {t['value']} {'met' if t['met'] else 'MISSED'}" for t in res["targets"]))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


def targets(res: dict) -> list[dict]:
    """The issue's planner targets, each with its measured value and whether it is met."""
    worlds = [("urban", res["speedup"], res["tree_overhead"])]
    big = res["subt7"]
    if big.get("world"):
        worlds.append((big["world"], big["speedup"], big["ctaf"]["tree_overhead"]))
    out = []
    for world, speedup, overhead in worlds:
        out += [{"name": f"{world} speed-up >= 2x", "value": f"{speedup:.2f}x",
                 "met": speedup >= 2.0},
                {"name": f"{world} tree overhead <= 1.5", "value": f"{overhead:.2f}",
                 "met": overhead <= 1.5}]
    e = res["equal_time_reward"]
    out.append({"name": "equal-time reward ctaf >= pomdp_py",
                "value": f"{e['ctaf']:.2f} vs {e['pomdp_py']:.2f}",
                "met": e["ctaf"] >= e["pomdp_py"]})
    return out

if __name__ == "__main__":
    sys.exit(main())
