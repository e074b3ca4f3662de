"""Planner benchmark: ctaf MCTS-DPW against pomdp_py's POUCT on the same mission MDP.

Measures, in one run:

* the speed-up: iterations/s at depth 5 from representative root states (belief
  states met by naive episodes) on urban and on an imported 7-robot SubT world
  (final_event_07), for the primitive DPW tree (the MDP pomdp_py sees) against
  pomdp_py's POUCT on the same MDP (an adapter around the ctaf model, same depth,
  naive rollout to the horizon, discount 1). The two planners are interleaved over
  ``--repeats`` pairs (which one goes first alternates); each pair also times one
  raw ``step`` on the (state, action) pairs the searches fed to ``step``. Figures
  are the median over pairs with their range and quartiles: a busy machine slows
  both planners of a pair alike, so the pair's ratio is steadier than either rate;
* the tree overhead: time per iteration / (generative steps per iteration x the
  raw step of the same pair). A generative step is a transition (s', r) the
  search samples: ``step`` computes it, or a draw trie replays it exactly
  (``ctaf.planning.transitions``). ``tree_overhead`` counts both kinds,
  ``tree_overhead_per_step_call`` the ``step`` calls only, and the replay-off
  reading is the same tree stepping every transition;
* (without ``--speed-only``) where an urban iteration goes, the goal-option tree's
  rate, and decision quality at equal time: mean urban reward over N episodes when
  each planner is the policy in the same SimPy world with the same per-decision
  budget.

Usage: python benchmarks/planner.py [--json PATH] [--repeats 5] [--speed-only] [--quick]
Needs the bench extra: pip install -e .[bench]
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import statistics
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

def _subt_data() -> Path:
    """The shared SubT worlds: $CTAF_SUBT_DATA, else ../shared beside the repo, else
    /work/shared (as tests/conftest.py)."""
    if os.environ.get("CTAF_SUBT_DATA"):
        return Path(os.environ["CTAF_SUBT_DATA"])
    repo = Path(__file__).resolve().parents[1]
    for candidate in (repo.parent / "shared/data/subt", Path("/work/shared/data/subt")):
        if candidate.is_dir():
            return candidate
    return repo.parent / "shared/data/subt"


SUBT = _subt_data() / "worlds/final_event/07/final_event_07.dot"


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


def recorded_pairs(model, states, cfg: DPWConfig) -> list:
    """The (view, state, joint) pairs the searches from ``states`` feed to ``step``."""
    views = BeliefModels(model)
    pairs = []
    for k, s in enumerate(states):
        view = views(s.visited)
        rec = []
        orig = view.step

        def recording(state, joint, rng, _orig=orig, _rec=rec):
            _rec.append((state, joint))
            return _orig(state, joint, rng)
        view.step = recording
        DPWPlanner(view, cfg).plan(s, np.random.default_rng(k))
        del view.step
        pairs.extend((view, st, j) for st, j in rec)
    return pairs


def raw_step_us(pairs) -> float:
    """One plain ``step`` over the recorded pairs, in us (a plain Generator)."""
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for view, st, j in pairs:
        view.step(st, j, rng)
    return (time.perf_counter() - t0) / max(1, len(pairs)) * 1e6


def ctaf_pass(model, states, cfg: DPWConfig) -> dict:
    """One iteration-limited search per root (seed = the root's index): the rates."""
    views = BeliefModels(model)
    total_t = total_it = total_steps = total_replayed = 0
    for k, s in enumerate(states):
        planner = DPWPlanner(views(s.visited), cfg)
        t0 = time.perf_counter()
        planner.plan(s, np.random.default_rng(k))
        total_t += time.perf_counter() - t0
        info = planner.last_info
        total_it += info["iterations"]
        total_steps += info["steps"]
        total_replayed += info.get("replayed_transitions", 0)
    return {"iterations_per_s": total_it / total_t,
            "steps_per_iteration": total_steps / total_it,
            "replayed_transitions_per_iteration": total_replayed / total_it,
            "time_per_iteration_us": total_t / total_it * 1e6}


def pouct_pass(model, states, sims: int, depth: int) -> dict:
    """One POUCT search per root: simulations/s and steps/simulation."""
    from ctaf.planning.pomdp_adapter import time_pouct
    views = BeliefModels(model)
    t = n = steps = 0
    for k, s in enumerate(states):
        run = time_pouct(views(s.visited), s, depth, sims, np.random.default_rng(k))
        t += run["time_s"]
        n += run["sims"]
        steps += run["steps"]
    return {"iterations_per_s": n / t, "steps_per_iteration": steps / n,
            "time_per_iteration_us": t / n * 1e6}


def overheads(c: dict, raw_us: float) -> dict:
    """Tree overhead: time per iteration / (generative steps per iteration x raw step),
    per sampled transition (stepped or replayed) and per ``step`` call."""
    per_it = c["time_per_iteration_us"]
    sampled = c["steps_per_iteration"] + c.get("replayed_transitions_per_iteration", 0.0)
    return {"tree_overhead": per_it / (sampled * raw_us),
            "tree_overhead_per_step_call": per_it / (c["steps_per_iteration"] * raw_us)}


def paired_speed(model, states, iterations: int, depth: int, repeats: int,
                 config: DPWConfig | None = None) -> dict:
    """ctaf against pomdp_py, interleaved: ``repeats`` pairs, each a pass of both
    planners over every root (which goes first alternates) and a pass of raw steps
    on the recorded pairs. The speed-up is the median of the pairs' ratios, with
    its spread; so are the raw step and the tree overheads."""
    cfg = (config or DPWConfig()).with_options(depth=depth, n_iterations=iterations)
    pairs = recorded_pairs(model, states, cfg)
    rows = []
    for r in range(repeats):
        gc.collect()
        row = {}
        for who in (("ctaf", "pomdp_py") if r % 2 == 0 else ("pomdp_py", "ctaf")):
            row[who] = ctaf_pass(model, states, cfg) if who == "ctaf" \
                else pouct_pass(model, states, iterations, depth)
        row["raw_step_us"] = raw_step_us(pairs)
        row["speedup"] = row["ctaf"]["iterations_per_s"] / row["pomdp_py"]["iterations_per_s"]
        row.update(overheads(row["ctaf"], row["raw_step_us"]))
        row["pomdp_py_tree_overhead"] = overheads(row["pomdp_py"],
                                                  row["raw_step_us"])["tree_overhead"]
        rows.append(row)
    out = {"pairs": rows}
    for key in ("speedup", "raw_step_us", "tree_overhead", "tree_overhead_per_step_call",
                "pomdp_py_tree_overhead"):
        out[key] = spread([row[key] for row in rows])
    for who in ("ctaf", "pomdp_py"):
        out[who] = {key: statistics.median(row[who][key] for row in rows)
                    for key in rows[0][who]}
    return out


def spread(values: list[float]) -> dict:
    """Median, min, max and the quartiles of ``values``."""
    q = np.percentile(values, [25, 75])
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "q1": float(q[0]), "q3": float(q[1]), "values": values}


def fmt_spread(d: dict, unit: str = "", digits: int = 2) -> str:
    return (f"{d['median']:.{digits}f}{unit} (range {d['min']:.{digits}f}-"
            f"{d['max']:.{digits}f}, IQR {d['q1']:.{digits}f}-{d['q3']:.{digits}f})")


def iteration_breakdown(model, states, iterations: int, depth: int) -> dict:
    """Where an iteration's time goes (us per iteration), from timers around the parts.

    Parts: generative steps (in the tree and in rollouts), draw-trie replays
    (fresh draws answered without a step), action widening, the
    rollout policy (rollout time less its steps), leaf values, node creation, and
    the rest (descent, selection, state widening, backup). Timers add a little.
    """
    views = BeliefModels(model)
    cfg = DPWConfig().with_options(depth=depth, n_iterations=iterations)
    import ctaf.planning.outcomes as outcomes_module
    from ctaf.planning.tree import DPWTree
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

        def rollout(state, steps, rng, from_node=None, _rollout=planner.rollout):
            in_rollout[0] = True
            try:
                return _rollout(state, steps, rng, from_node)
            finally:
                in_rollout[0] = False

        view.step = counted_step
        planner.rollout = timed(rollout, "rollout")
        planner._widen_actions = timed(planner._widen_actions, "widening")
        planner.leaf = timed(planner.leaf, "leaf")
        plain_add = DPWTree.add_state_node
        DPWTree.add_state_node = timed(plain_add, "nodes")
        plain_replay = outcomes_module.replay
        outcomes_module.replay = timed(plain_replay, "replay")
        try:
            t0 = clock()
            planner.plan(s, np.random.default_rng(k))
            total += clock() - t0
        finally:
            outcomes_module.replay = plain_replay
            DPWTree.add_state_node = plain_add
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
    ap.add_argument("--repeats", type=int, default=5,
                    help="paired repeats of both planners per world (>= 5 for the median)")
    ap.add_argument("--speed-only", action="store_true",
                    help="only the paired speed figures (no breakdown, no equal-time run)")
    ap.add_argument("--quick", action="store_true", help="few states, 20 episodes")
    args = ap.parse_args(argv)
    if args.quick:
        args.states, args.episodes = 5, 20
    depth = 5
    urban = MissionModel(load_scenario("urban"), load_model())
    states = root_states(urban, args.states)
    res: dict = {"depth": depth, "iterations_per_plan": args.iterations,
                 "repeats": args.repeats}
    u = res["urban"] = paired_speed(urban, states, args.iterations, depth, args.repeats)
    big, name = subt_model()
    if big is not None:
        bstates = root_states(big, max(3, args.states // 4))
        res["subt7"] = paired_speed(big, bstates, args.iterations, depth, args.repeats)
        res["subt7"].update(world=name, robots=big.n_robots, sectors=big.rules.n_sectors,
                            note="pomdp_py is offered a fixed sample of 64 joint actions "
                                 "per node (it has no action widening)")
    else:
        res["subt7"] = {"world": None, "note": name}
    print(f"depth {depth}, {args.iterations} iterations per plan, {len(states)} urban roots, "
          f"{args.repeats} paired repeats (ctaf and pomdp_py interleaved, order alternating, "
          "raw step timed inside each pair); median (range, IQR)")
    for label, r in (("urban", u), (name, res["subt7"])):
        if "pairs" not in r:
            print(f"  SubT: {name}")
            continue
        print(f"  {label}: speed-up {fmt_spread(r['speedup'], 'x')}")
        print(f"  {label}: ctaf {r['ctaf']['iterations_per_s']:.0f} it/s "
              f"({r['ctaf']['steps_per_iteration']:.2f} steps/it + "
              f"{r['ctaf']['replayed_transitions_per_iteration']:.2f} replayed/it), "
              f"pomdp_py {r['pomdp_py']['iterations_per_s']:.0f} it/s "
              f"({r['pomdp_py']['steps_per_iteration']:.2f} steps/it); raw step "
              f"{fmt_spread(r['raw_step_us'], ' us', 1)}")
        print(f"  {label}: tree overhead per sampled transition "
              f"{fmt_spread(r['tree_overhead'])}, per step call "
              f"{r['tree_overhead_per_step_call']['median']:.2f}; pomdp_py "
              f"{r['pomdp_py_tree_overhead']['median']:.2f}")
    if not args.speed_only:
        extra_figures(res, urban, states, args, depth)
    res["targets"] = targets(res)
    print("  targets: " + "; ".join(
        f"{t['name']} {t['value']} {'met' if t['met'] else 'MISSED'}" for t in res["targets"]))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


def extra_figures(res: dict, urban, states, args, depth: int) -> None:
    """Replay-off overhead, the iteration breakdown, the goal-option rate, equal time."""
    raw = res["urban"]["raw_step_us"]["median"]
    off = DPWConfig(replay_transitions=False).with_options(depth=depth,
                                                           n_iterations=args.iterations)
    c_off = ctaf_pass(urban, states, off)
    res["urban"]["ctaf_replay_off"] = dict(c_off, **overheads(c_off, raw))
    b = res["urban_iteration_breakdown_us"] = iteration_breakdown(urban, states,
                                                                  args.iterations, depth)
    steps = res["urban"]["ctaf"]["steps_per_iteration"]
    res["tree_overhead_floor"] = b["steps"] / (steps * raw)
    g = res["urban"]["ctaf_goal_options"] = goal_option_rate(urban, states, args.iterations,
                                                             depth)
    e = res["equal_time_reward"] = equal_time(args.episodes, args.budget, args.workers)
    print(f"  urban  replay off: {c_off['iterations_per_s']:.0f} it/s, tree overhead "
          f"{res['urban']['ctaf_replay_off']['tree_overhead']:.2f} (every transition a step)")
    print(f"  urban  where an iteration goes (us, instrumented {b['instrumented_total']:.0f}): "
          f"steps {b['steps']:.0f}, draw-trie replays {b['replay']:.0f}, "
          f"widening {b['widening']:.0f}, rollout policy {b['rollout_policy']:.0f}, "
          f"leaf values {b['leaf']:.0f}, node creation {b['nodes']:.0f}, "
          f"descent/selection/backup {b['descent_and_backup']:.0f}; overhead floor "
          f"{res['tree_overhead_floor']:.2f}")
    print(f"  urban  ctaf goal options (the shipped urban planner) "
          f"{g['iterations_per_s']:.0f} it/s ({g['primitive_steps_per_iteration']:.1f} "
          f"primitive steps/it, {depth} goals deep)")
    print(f"  equal time ({e['budget_s']} s/decision, {e['episodes']} urban episodes): "
          f"ctaf {e['ctaf']:.2f} {np.round(e['ctaf_ci95'], 2).tolist()}  "
          f"ctaf plain DPW {e['ctaf_plain']:.2f} {np.round(e['ctaf_plain_ci95'], 2).tolist()}  "
          f"pomdp_py {e['pomdp_py']:.2f} {np.round(e['pomdp_py_ci95'], 2).tolist()}")
    print(f"  paired (same episodes) ctaf - pomdp_py: {e['ctaf_minus_pomdp_py']:+.2f} "
          f"{np.round(e['ctaf_minus_pomdp_py_ci95'], 2).tolist()}")


def targets(res: dict) -> list[dict]:
    """The issue's planner targets, each with its measured value and whether it is met:
    a median speed-up of at least 2.5x pomdp_py on each world, and at equal time a
    reward no lower than pomdp_py's."""
    out = []
    for key in ("urban", "subt7"):
        r = res[key]
        if "pairs" not in r:
            continue
        world = "urban" if key == "urban" else r["world"]
        speedup = r["speedup"]["median"]
        out.append({"name": f"{world} median speed-up >= 2.5x", "value": f"{speedup:.2f}x",
                    "met": speedup >= 2.5})
    e = res.get("equal_time_reward")
    if e is not None:
        out.append({"name": "equal-time reward ctaf >= pomdp_py",
                    "value": f"{e['ctaf']:.2f} vs {e['pomdp_py']:.2f}",
                    "met": e["ctaf"] >= e["pomdp_py"]})
    return out


if __name__ == "__main__":
    sys.exit(main())
