"""Physics benchmark: proxy step rates, trial throughput, calibration time.

Measures, on this machine:

1. steps/s of each proxy on each hazard (middle level), against the rate of the
   bare ``stepSimulation`` calls of the *same* trials (time inside stepSimulation
   only, same states), and against a bare scene (terrain + body, no controller).
   A step is one 1/240 s physics step on every side of the comparison: a proxy
   with ``substeps`` > 1 advances that many steps per stepSimulation call (its
   controller runs once per call), and its bare runs use the same setting;
2. trials/s of a fixed mixed batch with 1 and with 2 workers;
3. wall time per trial of every robot-parameter axis (``Proxy.parameters``): the
   proxy at the lowest and highest level of the parameter on the middle hazard
   value of the axis;
4. the time of the full default calibration (reference entries, slopes and
   axes), estimated from the measured per-trial wall times times the planned
   trial counts, divided by the measured 2-worker speed-up (stated as an estimate);
5. the same step rates for the robots of robot files (default: the shipped
   ``calibration/robots/*.toml``), and each one's rate against the built-in proxy
   of its type on the same hazard, measured in the same run.

Usage: ``python benchmarks/physics.py [--trials N] [--json out.json] [--proxies ...]
[--robots FILE,...]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ctaf.physics.registry import PROXIES, ProxyUnavailable, proxy_class  # noqa: E402
from ctaf.physics.runner import plan, run_entries  # noqa: E402
from ctaf.physics.trial import run_trial  # noqa: E402
from ctaf.terrain.levels import HAZARDS, LEVEL_SPECS, levels  # noqa: E402

ROBOT_FILES = sorted((Path(__file__).resolve().parents[1] / "calibration" / "robots")
                     .glob("*.toml"))


def step_rates(proxy: str, hazard: str, trials: int, robot=None) -> dict:
    """Proxy loop rate vs its own stepSimulation time vs a bare scene.

    ``robot``: a RobotFile whose body the ``proxy`` type's controller drives.
    """
    lv = levels(hazard, 5)[2]
    loop = steps = inside = 0.0
    wall = 0.0
    for i in range(trials):
        t0 = time.perf_counter()
        r = run_trial(proxy, hazard, lv, 12345, i, profile=True, robot_file=robot)
        wall += time.perf_counter() - t0
        loop += r["loop_s"]
        inside += r["step_s"]
        steps += r["steps"]
    b = run_trial(proxy, hazard, lv, 12345, 0, profile=True, bare=True, robot_file=robot)
    return {"proxy": proxy, "hazard": hazard, "params": lv,
            **({"robot": robot.name} if robot is not None else {}),
            "substeps": int(getattr(proxy_class(proxy), "substeps", 1)),
            "proxy_steps_per_s": steps / loop, "stepsim_steps_per_s": steps / inside,
            "ratio": inside / loop, "bare_scene_steps_per_s": b["steps"] / b["loop_s"],
            "wall_per_trial_s": wall / trials}


def axis_costs(proxy: str, trials: int) -> list[dict]:
    """Wall s/trial of each parameter axis at its lowest and highest level."""
    out = []
    for name, spec in sorted(proxy_class(proxy).parameters.items()):
        for hazard, values in sorted(spec.axes.items()):
            lv = {**LEVEL_SPECS[hazard].fixed,
                  LEVEL_SPECS[hazard].parameter: values[len(values) // 2]}
            t0 = time.perf_counter()
            for y in (spec.lo, spec.hi):
                for i in range(trials):
                    run_trial(proxy, hazard, lv, 4242, i, capability={name: y})
            out.append({"proxy": proxy, "parameter": name, "hazard": hazard, "params": lv,
                        "wall_per_trial_s": (time.perf_counter() - t0) / (2 * trials)})
    return out


def flyer_call_floor(hazard: str, calls: int = 3000) -> dict:
    """The ratio ceiling any flyer controller has in pybullet, measured.

    In the flyer's own scene (same terrain, body and substeps, hovering 0.8 m above
    the start so nothing touches), one control period needs at least a state read
    (pose, velocity) and the wrench it applies (force, torque): the four pybullet
    calls of a controller that does no arithmetic at all. Times those calls beside
    the stepSimulation call they go with; the ratio stepSim / (stepSim + calls)
    bounds what any Python controller can reach.
    """
    from ctaf.physics.pb import p
    from ctaf.physics.quiet import quiet
    from ctaf.physics.registry import make_proxy
    from ctaf.physics.trial import DT, build_world, trial_rng
    from ctaf.terrain import generate

    rng = trial_rng(12345, 0)
    terrain = generate(hazard, levels(hazard, 5)[2], int(rng.integers(0, 2**31 - 1)))
    robot = make_proxy("flying")
    with quiet():
        client = p.connect(p.DIRECT)
    try:
        build_world(client, terrain, 0.9)
        body = robot.spawn(client, terrain.course, rng)
        sub = robot.substeps
        p.setPhysicsEngineParameter(fixedTimeStep=DT * sub, numSubSteps=sub,
                                    physicsClientId=client)
        # Hold it in the air, clear of the terrain (no contacts), as in flight.
        x, y, z = terrain.course.start_xyz
        p.resetBasePositionAndOrientation(body, (x, y, z + 0.8), (0.0, 0.0, 0.0, 1.0),
                                          physicsClientId=client)
        hover = (0.0, 0.0, robot.mass * 9.81)
        clock = time.perf_counter
        step_s = call_s = 0.0
        for _ in range(calls):
            t0 = clock()
            # the cheapest form of each call: the client id by position, not keyword
            p.getBasePositionAndOrientation(body, client)
            p.getBaseVelocity(body, client)
            p.applyExternalForce(body, -1, hover, (0.0, 0.0, 0.0), p.LINK_FRAME, client)
            p.applyExternalTorque(body, -1, (0.0, 0.0, 0.0), p.WORLD_FRAME, client)
            t1 = clock()
            p.stepSimulation(physicsClientId=client)
            t2 = clock()
            call_s += t1 - t0
            step_s += t2 - t1
    finally:
        p.disconnect(client)
    return {"hazard": hazard, "substeps": sub, "stepsim_us_per_call": step_s / calls * 1e6,
            "four_calls_us": call_s / calls * 1e6,
            "ratio_ceiling": step_s / (step_s + call_s)}


def robot_rates(files: list[str], builtin: list[dict], trials: int) -> list[dict]:
    """Step rates of robot-file robots, each against the built-in proxy of its type."""
    from ctaf.physics.robot_file import load_robot

    ref = {(r["proxy"], r["hazard"]): r for r in builtin}
    out = []
    if files:
        print(f"{'robot':8s} {'hazard':8s} {'type':8s} {'robot steps/s':>13s} {'ratio':>6s} "
              f"{'vs built-in':>11s} {'s/trial':>8s}")
    for path in files:
        robot = load_robot(path)
        for hazard in HAZARDS:
            r = step_rates(robot.type, hazard, trials, robot)
            base = ref.get((robot.type, hazard))
            r["vs_builtin"] = (r["proxy_steps_per_s"] / base["proxy_steps_per_s"]
                               if base else None)
            out.append(r)
            vs = f"{r['vs_builtin']:11.2f}" if base else f"{'-':>11s}"
            print(f"{robot.name:8s} {hazard:8s} {robot.type:8s} {r['proxy_steps_per_s']:13.0f} "
                  f"{r['ratio']:6.2f} {vs} {r['wall_per_trial_s']:8.3f}")
    return out


def throughput(proxies: list[str], workers: int, n: int) -> float:
    """Trials/s of a fixed batch (n trials per proxy on the reference stairs and a shaft)."""
    entries = plan(proxies, ["stairs", "shaft"], 1, n, 777)
    with tempfile.TemporaryDirectory() as tmp:
        # Warm the worker pool so start-up is not counted.
        run_entries(entries[:1], Path(tmp) / "warm.jsonl", workers, progress=False)
        t0 = time.perf_counter()
        st = run_entries(entries, Path(tmp) / "log.jsonl", workers, progress=False)
        return st.ran / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3, help="trials per proxy x hazard")
    ap.add_argument("--proxies", default=",".join(PROXIES))
    ap.add_argument("--throughput-trials", type=int, default=4)
    ap.add_argument("--calibration-trials", type=int, default=40)
    ap.add_argument("--calibration-levels", type=int, default=5)
    ap.add_argument("--axis-trials", type=int, default=20, help="planned trials per axis cell")
    ap.add_argument("--robots", default=",".join(str(p) for p in ROBOT_FILES),
                    help="robot files whose robots to measure too ('' for none)")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    proxies = []
    for name in args.proxies.split(","):
        try:
            proxy_class(name)
            proxies.append(name)
        except ProxyUnavailable as exc:
            print(f"skipping {name}: {exc}")
    print(f"cpus: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    rows = []
    print("steps = 1/240 s physics steps on both sides; sub = physics steps per "
          "stepSimulation call (controller rate 240/sub Hz), same in the bare runs")
    print(f"{'proxy':8s} {'hazard':8s} {'sub':>3s} {'proxy steps/s':>13s} "
          f"{'stepSim steps/s':>15s} {'ratio':>6s} {'bare scene':>10s} {'s/trial':>8s}")
    for proxy in proxies:
        for hazard in HAZARDS:
            if hazard in proxy_class(proxy).unsupported_hazards:
                continue
            r = step_rates(proxy, hazard, args.trials)
            rows.append(r)
            print(f"{proxy:8s} {hazard:8s} {r['substeps']:3d} {r['proxy_steps_per_s']:13.0f} "
                  f"{r['stepsim_steps_per_s']:15.0f} {r['ratio']:6.2f} "
                  f"{r['bare_scene_steps_per_s']:10.0f} {r['wall_per_trial_s']:8.3f}")
    robot_rows = robot_rates([f for f in args.robots.split(",") if f], rows, args.trials)
    floors = []
    if "flying" in proxies:
        print("flyer ceiling: the four pybullet calls every control period needs (pose and "
              "velocity read, force, torque) beside its stepSimulation call:")
        for hazard in HAZARDS:
            f = flyer_call_floor(hazard)
            floors.append(f)
            print(f"  flying   {hazard:8s} stepSimulation {f['stepsim_us_per_call']:5.1f} us, "
                  f"four calls {f['four_calls_us']:4.1f} us -> ratio at most "
                  f"{f['ratio_ceiling']:.2f} with no controller arithmetic at all")
    axis_rows = [a for proxy in proxies for a in axis_costs(proxy, max(1, args.trials // 2))]
    print("robot-parameter axes (lowest and highest level, middle hazard value):")
    for a in axis_rows:
        print(f"  {a['proxy']:8s} {a['parameter']:16s} {a['hazard']:8s} "
              f"{a['wall_per_trial_s']:6.3f} s/trial")
    tput = {w: throughput(proxies, w, args.throughput_trials) for w in (1, 2)}
    print(f"trials/s: 1 worker {tput[1]:.2f}, 2 workers {tput[2]:.2f} "
          f"(speed-up {tput[2] / tput[1]:.2f}x)")
    entries = plan(proxies, list(HAZARDS), args.calibration_levels, args.calibration_trials, 0,
                   args.axis_trials)
    per = {(r["proxy"], None, r["hazard"]): r["wall_per_trial_s"] for r in rows}
    per.update({(a["proxy"], a["parameter"], a["hazard"]): a["wall_per_trial_s"]
                for a in axis_rows})
    cpu_s = sum(per[(e.proxy, e.axis, e.hazard)] * e.trials for e in entries)
    axis_s = sum(per[(e.proxy, e.axis, e.hazard)] * e.trials for e in entries if e.axis)
    speedup = tput[2] / tput[1]
    est = cpu_s / speedup
    n_trials = sum(e.trials for e in entries)
    print(f"full calibration ({len(proxies)} proxies x {len(HAZARDS)} hazards, "
          f"{len(entries)} entries, {n_trials} trials): estimated {est / 60:.1f} min on 2 workers "
          f"({cpu_s / 60:.1f} min of 1-worker trial time / measured speed-up {speedup:.2f}; "
          f"estimate from the measured per-trial times above; axes {axis_s / 60:.1f} min of "
          f"it at 1 worker; load average now {os.getloadavg()[0]:.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "step_rates": rows, "axis_costs": axis_rows, "robot_step_rates": robot_rows,
            "flyer_ceiling": floors, "trials_per_s": tput,
            "calibration_estimate_s": est,
            "calibration_trials": n_trials, "proxies": proxies,
            "load_average": os.getloadavg()[0]}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
