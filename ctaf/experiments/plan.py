"""``ctaf plan``: the nominal deployment plan and the contingency for each robot's loss.

The plan is what the receding-horizon MCTS policy does in the SimPy world:

* **nominal**: the first episode (seeds ``seed, seed+1, ...``) in which no robot
  fails; per robot, its sequence of actions and sectors, marking the steps the
  supervisor guides. A large team in a hazardous world may lose a robot in every
  episode: after ``tries`` seeds the nominal is the episode with the fewest
  failures (then the most reward), and the plan says so;
* **contingency for robot r**: the same episode seed with robot r's mobility
  forced to fail right after its first move (a timed ``mobility_failure`` event),
  so the policy re-plans; per surviving robot, what it does after the loss (the
  paper's example: the wheeled robot fails, the legged one takes the upper floor).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path


from ctaf.capability.defaults import load_model
from ctaf.mission.model import MissionModel
from ctaf.seeding import episode_rng
from ctaf.world.scenario import Event, Scenario, load_scenario


def _steps(scenario: Scenario, log: list[dict]) -> dict[str, list[dict]]:
    """Per robot, its actions from an event log: time, action, sector, supervised, outcome."""
    base = scenario.sectors[scenario.base_sector].id
    where = {r.id: base for r in scenario.robots}
    steps: dict[str, list[dict]] = {r.id: [] for r in scenario.robots}
    for e in log:
        rid, action = e["robot"], e["action"]
        if rid not in steps:
            continue
        if "->" in action:
            kind, target = action.split("->")
            step = {"t": e["t"], "action": "guided-exploration" if kind == "guided"
                    else "frontier-seeking", "from": where[rid], "sector": target,
                    "supervised": kind == "guided", "outcome": e["outcome"]}
            if e["outcome"] == "arrived":
                where[rid] = target
        elif action in ("search", "stay"):
            step = {"t": e["t"], "action": "local-search" if action == "search" else "stay",
                    "sector": where[rid], "supervised": False, "outcome": e["outcome"]}
        elif action.startswith("event:mobility_failure"):
            step = {"t": e["t"], "action": "LOST (forced failure)", "sector": where[rid],
                    "supervised": False, "outcome": "failed"}
        else:
            continue
        steps[rid].append(step)
    # drop trailing holds: they are the team waiting for the end of the mission
    for rid, seq in steps.items():
        while seq and seq[-1]["action"] == "stay":
            seq.pop()
    return steps


def _run(scenario: Scenario, seed: int, policy_options: dict):
    import warnings

    from ctaf.planning.registry import make_policy
    from ctaf.sim.world import run_episode
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = MissionModel(scenario, load_model())
    policy = make_policy("mcts", **policy_options)
    return run_episode(model, policy, episode_rng(seed, 0), record=True)


def _episodes(jobs: list[tuple[Scenario, int]], options: dict, workers: int, bar):
    """Run (scenario, seed) jobs on ``workers`` processes, in order; ticks ``bar``."""
    from joblib import Parallel, delayed
    if workers <= 1:
        results = (_run(sc, seed, options) for sc, seed in jobs)
    else:
        results = Parallel(n_jobs=workers, return_as="generator")(
            delayed(_run)(sc, seed, options) for sc, seed in jobs)
    out = []
    for result in results:
        out.append(result)
        bar.update(1)
    return out


def deployment_plan(scenario: str | Scenario = "urban", seed: int = 0,
                    policy_options: dict | None = None, tries: int = 50, workers: int = 1,
                    progress: bool | None = None) -> dict:
    """Compute the nominal plan and one contingency per robot.

    Seeds are tried in batches of ``workers``; the nominal is the first failure-free
    seed, so the plan is the same for any worker count.

    Args:
        scenario: built-in name, path or Scenario.
        seed: first episode seed tried for the nominal run.
        policy_options: mcts options (iterations, depth, max_time, seed).
        tries: seeds tried to find an episode without failures.
        workers: parallel episodes.
        progress: show a progress bar (default: when stderr is a terminal).

    Returns:
        ``{"scenario", "seed", "tried", "failure_free", "nominal": {"reward", "failures",
        "time_s", "steps": {robot: [...]}}, "contingencies": {robot: {"failed_at_s",
        "reward", "failures", "time_s", "steps"}}}``.
    """
    import sys

    from tqdm import tqdm
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    options = dict(policy_options or {})
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=tries + len(sc.robots), desc=f"plan {sc.name}", unit="ep",
               disable=not show)
    tried: list = []
    chosen = None
    while len(tried) < tries and chosen is None:
        batch = range(len(tried), min(tries, len(tried) + max(1, workers)))
        tried += _episodes([(sc, seed + k) for k in batch], options, workers, bar)
        chosen = next((k for k, r in enumerate(tried) if r.robot_failures == 0), None)
    failure_free = chosen is not None
    if not failure_free:  # fewest robots lost, then the most reward, then the first seed
        chosen = min(range(len(tried)),
                     key=lambda k: (tried[k].robot_failures, -tried[k].reward, k))
    bar.total = len(tried) + len(sc.robots)
    bar.refresh()
    nominal_seed, nominal = seed + chosen, tried[chosen]
    steps = _steps(sc, nominal.log)
    searched = chosen + 1 if failure_free else len(tried)  # seeds a sequential search needs
    plan = {"scenario": sc.name, "seed": nominal_seed, "tried": searched,
            "failure_free": failure_free,
            "nominal": {"reward": nominal.reward, "failures": nominal.robot_failures,
                        "time_s": nominal.mission_time_s, "steps": steps},
            "contingencies": {}}
    forced = []
    for index, robot in enumerate(sc.robots):
        moves = [s for s in steps[robot.id]
                 if s["action"] in ("guided-exploration", "frontier-seeking")
                 and s["outcome"] == "arrived"]
        t_fail = (moves[0]["t"] if moves else 0.0) + 1e-3
        event = Event(time_s=t_fail, kind="mobility_failure", robot=index)
        forced.append((t_fail, dataclasses.replace(sc, events=tuple(sc.events) + (event,))))
    results = _episodes([(f, nominal_seed) for _, f in forced], options, workers, bar)
    bar.close()
    for robot, (t_fail, f), result in zip(sc.robots, forced, results):
        plan["contingencies"][robot.id] = {
            "failed_at_s": round(t_fail, 3), "reward": result.reward,
            "failures": result.robot_failures, "time_s": result.mission_time_s,
            "steps": _steps(f, result.log)}
    return plan


def format_plan(plan: dict) -> str:
    """The plan as text: one line per step, ``*`` marking supervised steps."""
    lines = [f"Deployment plan on {plan['scenario']} (episode seed {plan['seed']}); "
             "* = guided by the supervisor"]
    if not plan.get("failure_free", True):
        lines.append(f"(no episode without a robot lost in {plan['tried']} seeds: the "
                     "nominal is the one with the fewest failures, then the most reward)")

    def block(title, case):
        lines.append("")
        lines.append(f"{title}: reward {case['reward']}, failures {case['failures']}, "
                     f"time {case['time_s']:.0f} s")
        for rid, seq in case["steps"].items():
            lines.append(f"  {rid}:")
            for s in seq:
                mark = "*" if s["supervised"] else " "
                where = f"{s['from']} -> {s['sector']}" if "from" in s else f"at {s['sector']}"
                lines.append(f"   {mark} t={s['t']:7.1f}  {s['action']:<20} {where:<12} "
                             f"{s['outcome']}")
    block("NOMINAL", plan["nominal"])
    for rid, case in plan["contingencies"].items():
        block(f"CONTINGENCY: {rid} fails at t={case['failed_at_s']:.0f} s", case)
    return "\n".join(lines)


def draw_plan(plan: dict, scenario: str | Scenario, path: str | Path) -> Path:
    """Draw the nominal plan and each contingency: paths per robot on the map.

    Supervised moves are solid, autonomous ones dashed; searched sectors are ringed.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    ids = {s.id: s for s in sc.sectors}
    cases = [("nominal", plan["nominal"])] + [
        (f"{rid} fails at {c['failed_at_s']:.0f} s", c)
        for rid, c in plan["contingencies"].items()]
    fig, axes = plt.subplots(1, len(cases), figsize=(5 * len(cases), 4.6), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    zs = sorted({s.position[2] for s in sc.sectors})
    for ax, (title, case) in zip(axes[0], cases):
        for p in sc.passages:
            a, b = sc.sectors[p.a].position, sc.sectors[p.b].position
            hazard = p.hazard.type if p.hazard is not None else "none"
            ax.plot([a[0], b[0]], [a[1], b[1]], color="#bbbbbb", lw=3, zorder=0)
            if hazard not in ("none", None):
                ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, hazard, fontsize=7,
                        color="#a33", ha="center")
        for s in sc.sectors:
            filled = s.position[2] == zs[-1]
            ax.scatter([s.position[0]], [s.position[1]], s=120, zorder=2,
                       facecolor="white" if not filled else "#dddddd", edgecolor="k")
            ax.annotate(s.id, s.position[:2], xytext=(4, 6), textcoords="offset points",
                        fontsize=8)
        for k, (rid, seq) in enumerate(case["steps"].items()):
            color = colors[k % len(colors)]
            off = (k - 0.5) * 1.2
            for st in seq:
                sec = ids[st["sector"]].position
                if "from" in st:
                    src = ids[st["from"]].position
                    ax.annotate("", xy=(sec[0] + off, sec[1] + off),
                                xytext=(src[0] + off, src[1] + off),
                                arrowprops=dict(arrowstyle="->", color=color,
                                                lw=2.2 if st["supervised"] else 1.2,
                                                ls="-" if st["supervised"] else "--"))
                    if st["outcome"] == "failed":
                        ax.scatter([sec[0]], [sec[1]], marker="x", s=150, color=color)
                elif st["action"] == "local-search":
                    ax.scatter([sec[0] + off], [sec[1] + off], s=260, facecolor="none",
                               edgecolor=color, lw=1.5)
                elif st["action"].startswith("LOST"):
                    ax.scatter([sec[0]], [sec[1]], marker="X", s=200, color=color)
            ax.plot([], [], color=color, label=rid)
        ax.set_title(f"{title}: reward {case['reward']}", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle("MCTS deployment plan (solid: supervised, dashed: autonomous, "
                 "ring: search; grey sectors: upper floor)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_plan(scenario: str = "urban", seed: int = 0, out: str | Path | None = "plan.png",
             policy_options: dict | None = None, tries: int = 50,
             workers: int = 1) -> tuple[dict, str]:
    """Compute, print-format and (if ``out``) draw the plan; returns (plan, text)."""
    plan = deployment_plan(scenario, seed, policy_options, tries, workers)
    if out:
        draw_plan(plan, scenario, out)
    return plan, format_plan(plan)
