"""Which capability to improve first: the mission reward's response to each area.

The paper's four design areas become factors, each a capability of the scenario's
team varied over a documented range from its worst to its best end
(:func:`design_factors`, docs/design.md):

* mobility: every robot's own physical parameter (wheel radius, leg length,
  thrust-to-weight), through the capability model; left out, with a note, while
  the calibration gives the same crossing probabilities at both ends;
* perception: the failure rate (``perception_failure_rate_per_h``) and the
  detection quality (``perception``) of every robot;
* communication: the radio range of a geometric comms model;
* autonomy: the scenario's ``[autonomy] gap`` (unsupervised crossings relative
  to supervised ones, :func:`ctaf.capability.model.operational_factor`).

Two designs run over the same ranges, on the same episode seeds at every point
(common random numbers, so differences between points are paired):

* one factor at a time (OAT): each factor at :data:`LEVELS` points of its range,
  the others at the scenario's own settings; the response curves, the ranking of
  the reward each range buys, and the paper's qualitative claims;
* a Sobol' design (SALib: Saltelli sampling, Sobol' indices) over all factors at
  once; first-order, total and second-order indices give the interactions.

Every point's rows go to its own JSONL store, ``points/oat-<id>.jsonl`` and
``points/sobol-<id>.jsonl``; a rerun resumes.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

from ctaf.capability.defaults import load_model
from ctaf.capability.model import CapabilityModel
from ctaf.errors import InputError
from ctaf.experiments.metrics import fmt_ci, format_table, mean_ci, paired_diff, write_csv
from ctaf.experiments.runner import run_episodes
from ctaf.experiments.sweep import placed_for_coverage, point_id
from ctaf.physics.parameters import ROBOT_PARAMETERS
from ctaf.world.coverage import coverage_share
from ctaf.world.scenario import Scenario

LEVELS = 5  # OAT points per factor, evenly spaced from the worst to the best end
SOBOL_KEY = 0x50B01  # spawn key of the Sobol' design's own random stream
CHUNK = 50  # episodes of a point stored at once (a kill loses at most these)

# Mobility: the physical parameter of each robot type, over the range the physics
# calibration's robot-parameter axes cover (smallest first).
MOBILITY_PARAMETERS = {rtype: (name, ROBOT_PARAMETERS[rtype][name].lo,
                               ROBOT_PARAMETERS[rtype][name].hi)
                       for rtype, name in (("wheeled", "wheel_radius_m"),
                                           ("legged", "leg_length_m"),
                                           ("flying", "thrust_to_weight"))}


@dataclass(frozen=True)
class Factor:
    """One design factor: a capability varied from ``worst`` to ``best``.

    ``apply(scenario, value)`` returns the scenario with the factor at ``value``;
    ``read(scenario)`` the values the scenario has (one per robot, or one);
    ``unit`` and ``per`` name the native step the ranking's slope is given per.
    """

    name: str
    area: str
    label: str
    worst: float
    best: float
    apply: Callable[[Scenario, float], Scenario]
    read: Callable[[Scenario], list[float]]
    unit: str
    per: float

    def own_u(self, scenario: Scenario) -> float | None:
        """Where the scenario sits on the range (0..1), or None when its robots
        differ or it lies outside the range."""
        values = {round(v, 9) for v in self.read(scenario)}
        if len(values) != 1:
            return None
        u = (values.pop() - self.worst) / (self.best - self.worst)
        return min(1.0, max(0.0, u)) if -1e-9 <= u <= 1 + 1e-9 else None

    def value(self, u: float) -> float:
        """The native value at ``u`` (0 = the worst end, 1 = the best end)."""
        return self.worst + float(u) * (self.best - self.worst)

    def levels(self) -> list[float]:
        return [self.value(k / (LEVELS - 1)) for k in range(LEVELS)]


def _set_on_robots(scenario: Scenario, name: str, value: float) -> Scenario:
    robots = tuple(replace(r, capability=r.capability.with_params(**{name: value}))
                   for r in scenario.robots)
    return replace(scenario, robots=robots)


def _set_range(scenario: Scenario, value: float) -> Scenario:
    return replace(scenario, comms=replace(scenario.comms, range_m=float(value)))


def _set_autonomy(scenario: Scenario, value: float) -> Scenario:
    return replace(scenario, autonomy_gap=float(value))


def _robot_values(name: str) -> Callable[[Scenario], list[float]]:
    return lambda s: [r.capability.param(name) for r in s.robots]


def _mobility_u(scenario: Scenario) -> list[float]:
    """Each robot's mobility parameter as its share of its type's range."""
    out = []
    for r in scenario.robots:
        name, worst, best = MOBILITY_PARAMETERS[r.type]
        out.append((r.capability.param(name) - worst) / (best - worst))
    return out


def mobility_scenario(scenario: Scenario, u: float) -> Scenario:
    """Every robot's mobility parameter at ``u`` of its type's range (the overrides
    a scenario's ``[robots.capability]`` takes), so the capability model decides."""
    robots = []
    for r in scenario.robots:
        name, worst, best = MOBILITY_PARAMETERS[r.type]
        value = worst + float(u) * (best - worst)
        robots.append(replace(r, capability=r.capability.with_params(**{name: value})))
    return replace(scenario, robots=tuple(robots))


def crossing_table(scenario: Scenario, capability: CapabilityModel) -> list[list[tuple]]:
    """Every robot's (unsupervised, supervised) success on every passage."""
    from ctaf.mission.rules import Rules
    return Rules(scenario, capability).p_cross


def mobility_acts(scenario: Scenario, capability: CapabilityModel) -> bool:
    """Whether the robot parameters change any crossing probability of this team.

    This is the switch of the mobility factor: while the calibration models the
    hazard only (every robot of a type is its one calibrated proxy), both ends of
    the range give the same table and the factor is left out with a note.
    """
    return crossing_table(mobility_scenario(scenario, 0.0), capability) != \
        crossing_table(mobility_scenario(scenario, 1.0), capability)


def design_factors(scenario: Scenario, capability: CapabilityModel) -> tuple[list[Factor],
                                                                             list[str]]:
    """The factors this scenario and capability model support, and notes on the rest."""
    factors, notes = [], []
    if mobility_acts(scenario, capability):
        factors.append(Factor("mobility", "mobility", "robot parameters (0 = smallest, "
                              "1 = largest of the range)", 0.0, 1.0, mobility_scenario,
                              _mobility_u, "10% of the range", 0.1))
    else:
        notes.append(f"mobility: left out: capability {capability.label} gives the same "
                     "crossing probabilities over the robot parameters' range "
                     "(the calibration does not model them)")
    factors.append(Factor("perception_failure_rate_per_h", "perception",
                          "perception failures per hour", 4.0, 0.0,
                          lambda s, v: _set_on_robots(s, "perception_failure_rate_per_h", v),
                          _robot_values("perception_failure_rate_per_h"), "1/h fewer", 1.0))
    factors.append(Factor("perception", "perception", "detection quality (perception)",
                          0.6, 1.0, lambda s, v: _set_on_robots(s, "perception", v),
                          _robot_values("perception"), "0.1", 0.1))
    if scenario.comms.model == "geometric":
        factors.append(Factor("comms.range_m", "communication", "radio range (m)", 10.0, 90.0,
                              _set_range, lambda s: [s.comms.range_m], "10 m", 10.0))
    else:  # the SubT model: coverage set through its own relays (ctaf.world.coverage)
        factors.append(Factor("comms.coverage", "communication",
                              "comms coverage (share of sectors in radio range)", 0.1, 1.0,
                              placed_for_coverage, lambda s: [coverage_share(s)],
                              "10 points", 0.1))
    factors.append(Factor("autonomy.gap", "autonomy", "autonomy gap (1 = today, "
                          "0 = as safe as supervised)", 2.0, 0.0, _set_autonomy,
                          lambda s: [s.autonomy_gap], "0.1 less", 0.1))
    return factors, notes


def select_factors(factors: list[Factor], names: Sequence[str] | None) -> list[Factor]:
    """The factors named (all when ``names`` is None); an unknown name is bad input."""
    if names is None:
        return factors
    known = {f.name: f for f in factors}
    for name in names:
        if name not in known:
            raise InputError("argument", "--factors", f"unknown or left-out factor {name!r} "
                             f"(this run has: {', '.join(known)})")
    return [f for f in factors if f.name in set(names)]


@dataclass(frozen=True)
class RunSettings:
    """How each point's episodes run."""

    policy: str
    episodes: int
    seed: int
    policy_options: tuple = ()
    calibration: str | None = None
    prior: bool = False


def _point_rewards(scenario: Scenario, settings: RunSettings, episodes: int,
                   store: Path) -> list[dict]:
    rows = run_episodes(scenario, settings.policy, episodes, settings.seed, 1,
                        dict(settings.policy_options), settings.calibration, settings.prior,
                        store=store, progress=False, chunk_size=min(episodes, CHUNK))
    return [{"seed": r["seed"], "index": r["index"], "reward": r["reward"]} for r in rows]


def run_points(points: Sequence[tuple[str, Scenario]], settings: RunSettings, episodes: int,
               store_dir: Path, prefix: str, workers: int = 1, desc: str = "design",
               progress: bool | None = None) -> dict[str, list[dict]]:
    """Each ``(point id, scenario)``'s rows (seed, index, reward), a store per point
    (``store_dir/<prefix>-<point id>.jsonl``).

    Points run in parallel, each one's episodes in order in one worker, so the rows
    do not depend on the worker count.
    """
    import sys

    from tqdm import tqdm
    store_dir.mkdir(parents=True, exist_ok=True)
    points = list(dict(points).items())  # a point listed twice runs once
    show = sys.stderr.isatty() if progress is None else progress
    stores = [store_dir / f"{prefix}-{pid}.jsonl" for pid, _ in points]
    jobs = (delayed(_point_rewards)(s, settings, episodes, store)
            for (_, s), store in zip(points, stores))
    outputs = Parallel(n_jobs=workers, return_as="generator")(jobs) if workers > 1 else \
        (_point_rewards(s, settings, episodes, store) for (_, s), store in zip(points, stores))
    out = {}
    with tqdm(total=len(points), desc=desc, unit="point", disable=not show) as bar:
        for (pid, _), rows in zip(points, outputs):
            out[pid] = rows
            bar.update(1)
    return out


# ---------------------------------------------------------------------------
# One factor at a time
# ---------------------------------------------------------------------------
def oat_points(scenario: Scenario, factors: Sequence[Factor]) -> list[dict]:
    """The baseline and every factor's levels: ``{"factor", "value", "u", "id", "scenario"}``."""
    points = [{"factor": "baseline", "value": float("nan"), "u": float("nan"),
               "id": "baseline", "scenario": scenario}]
    for f in factors:
        for k, value in enumerate(f.levels()):
            points.append({"factor": f.name, "value": value, "u": k / (LEVELS - 1),
                           "id": point_id({f.name: round(value, 9)}),
                           "scenario": f.apply(scenario, value)})
    return points


def _gain(rows_a: list[dict], rows_b: list[dict]) -> dict:
    """Mean and CI of reward(a) - reward(b), paired by episode."""
    return paired_diff(rows_a, rows_b)


def _half_gains(curve: list[list[dict]]) -> tuple[dict, dict, dict]:
    """(first-half gain, second-half gain, first minus second), paired by episode."""
    worst, mid, best = curve[0], curve[len(curve) // 2], curve[-1]
    first, second = _gain(mid, worst), _gain(best, mid)
    bend = mean_ci([2 * m["reward"] - w["reward"] - b["reward"]
                    for w, m, b in zip(worst, mid, best)])
    return first, second, bend


def _priority(f: Factor, scenario: Scenario, span: dict, curve: list[list[dict]],
              baseline: list[dict]) -> tuple[float, str]:
    """The ranking key, reward per 10% of the range, and what it is measured over.

    From the scenario's own setting to the level ahead of it (toward the best end)
    that buys the most per step, so a curve that peaks inside the range is judged by
    its peak; 0 at the best end already; over the whole range when the team's
    robots differ in this capability.
    """
    u0 = f.own_u(scenario)
    if u0 is None:
        return span["mean"] / 10.0, "whole range (the team's values differ)"
    ahead = [(k / (LEVELS - 1), rows) for k, rows in enumerate(curve)
             if k / (LEVELS - 1) > u0 + 1e-9]
    if not ahead:
        return 0.0, "at the best end already"
    rate, u = max((_gain(rows, baseline)["mean"] / (10.0 * (u - u0)), u) for u, rows in ahead)
    return rate, f"from the scenario's {f.value(u0):g} to {f.value(u):g}"


def rank_factors(factors: Sequence[Factor], rows: dict[str, list[dict]],
                 points: list[dict], scenario: Scenario) -> list[dict]:
    """One row per factor, best first: the reward one more 10% of its range buys."""
    baseline = rows["baseline"]
    out = []
    for f in factors:
        curve = [rows[p["id"]] for p in points if p["factor"] == f.name]
        span, to_best = _gain(curve[-1], curve[0]), _gain(curve[-1], baseline)
        first, second, bend = _half_gains(curve)
        key, basis = _priority(f, scenario, span, curve, baseline)
        out.append({"factor": f.name, "area": f.area, "worst": f.worst, "best": f.best,
                    "priority": key, "basis": basis, "gain": span,
                    "slope": span["mean"] / abs(f.best - f.worst) * f.per, "unit": f.unit,
                    "first_half": first, "second_half": second, "bend": bend,
                    "to_best": to_best})
    out.sort(key=lambda r: (-r["priority"], -r["gain"]["mean"]))
    for rank, r in enumerate(out, 1):
        r["rank"] = rank
    return out


RANK_HEADERS = ["rank", "factor", "area", "range (worst -> best)",
                "reward per 10% of the range", "measured", "scenario -> best",
                "whole range", "per native step", "first half", "second half"]


def ranking_table(ranking: list[dict], markdown: bool = False) -> str:
    body = [[r["rank"], r["factor"], r["area"], f"{r['worst']:g} -> {r['best']:g}",
             f"{r['priority']:.3f}", r["basis"], fmt_ci(r["to_best"]), fmt_ci(r["gain"]),
             f"{r['slope']:.3f} per {r['unit']}", fmt_ci(r["first_half"]),
             fmt_ci(r["second_half"])] for r in ranking]
    return format_table(RANK_HEADERS, body, markdown=markdown)


def write_ranking(ranking: list[dict], out: Path) -> None:
    (out / "ranking.md").write_text(ranking_table(ranking, markdown=True) + "\n")
    headers = ["rank", "factor", "area", "worst", "best", "reward_per_10pct_range",
               "measured", "scenario_to_best", "scenario_to_best_lo", "scenario_to_best_hi",
               "gain", "gain_lo", "gain_hi", "slope", "slope_unit", "first_half",
               "first_half_lo", "first_half_hi", "second_half", "second_half_lo",
               "second_half_hi"]
    body = [[r["rank"], r["factor"], r["area"], r["worst"], r["best"], r["priority"],
             r["basis"], *_ci3(r["to_best"]), *_ci3(r["gain"]), r["slope"], r["unit"],
             *_ci3(r["first_half"]), *_ci3(r["second_half"])] for r in ranking]
    write_csv(out / "ranking.csv", headers, body)


def _ci3(summary: dict) -> list[float]:
    return [summary["mean"], *summary["ci95"]]


def write_oat(points: list[dict], rows: dict[str, list[dict]], out: Path) -> None:
    headers = ["factor", "value", "u", "reward", "reward_lo", "reward_hi", "episodes"]
    body = [[p["factor"], p["value"], p["u"], *_ci3(mean_ci([r["reward"] for r in rows[p["id"]]])),
             len(rows[p["id"]])] for p in points]
    write_csv(out / "oat.csv", headers, body)


def paper_claims(ranking: list[dict]) -> list[dict]:
    """The paper's qualitative claims, each with the figure that decides it.

    Perception reliability and autonomy: the reward gain over the range is above 0
    (its 95% CI). Comms: diminishing returns, the first half of the range buys more
    than the second (the paired difference's CI above 0).
    """
    by_name = {r["factor"]: r for r in ranking}
    checks = [("reward rises with perception reliability (fewer failures)",
               "perception_failure_rate_per_h", "gain"),
              ("reward rises with autonomy", "autonomy.gap", "gain"),
              ("comms has diminishing returns (first half of the range buys more)",
               "comms.coverage" if "comms.coverage" in by_name else "comms.range_m", "bend")]
    claims = []
    for text, name, key in checks:
        if name not in by_name:
            claims.append({"claim": text, "shown": None, "figure": "factor left out"})
            continue
        stat = by_name[name][key]
        claims.append({"claim": text, "shown": bool(stat["ci95"][0] > 0),
                       "figure": f"{fmt_ci(stat)}"})
    return claims


def claims_table(claims: list[dict], markdown: bool = False) -> str:
    mark = {True: "yes", False: "no", None: "n/a"}
    return format_table(["paper's claim", "shown", "figure (95% CI)"],
                        [[c["claim"], mark[c["shown"]], c["figure"]] for c in claims],
                        markdown=markdown)


def plot_responses(factors: Sequence[Factor], points: list[dict], rows: dict[str, list[dict]],
                   path: Path, title: str) -> None:
    """One panel per factor: reward (mean, 95% CI) against its native value."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    base = mean_ci([r["reward"] for r in rows["baseline"]])
    cols = min(3, len(factors))
    nrows = -(-len(factors) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
    for ax, f in zip(axes.flat, factors):
        pts = [p for p in points if p["factor"] == f.name]
        stats = [mean_ci([r["reward"] for r in rows[p["id"]]]) for p in pts]
        xs = [p["value"] for p in pts]
        ax.plot(xs, [s["mean"] for s in stats], marker="o")
        ax.fill_between(xs, [s["ci95"][0] for s in stats], [s["ci95"][1] for s in stats],
                        alpha=0.2)
        ax.axhline(base["mean"], color="grey", ls="--", lw=1, label="scenario as given")
        ax.set_title(f"{f.area}: {f.name}", fontsize=9)
        ax.set_xlabel(f.label + "  (worst -> best)", fontsize=8)
        ax.set_ylabel("artifacts reported")
        if f.worst > f.best:
            ax.invert_xaxis()  # better to the right on every panel
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(factors):]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.005, "bands: 95% CI of each point; every point runs the same episode "
             "seeds, so differences are paired (ranking.md)", fontsize=7)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------
# Sobol' indices
# ---------------------------------------------------------------------------
def sobol_problem(factors: Sequence[Factor]) -> dict:
    """SALib's problem over the factors' normalised positions u in [0, 1]."""
    return {"num_vars": len(factors), "names": [f.name for f in factors],
            "bounds": [[0.0, 1.0]] * len(factors)}


def sobol_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(SOBOL_KEY,)))


def sobol_points(scenario: Scenario, factors: Sequence[Factor], samples: int,
                 seed: int) -> tuple[np.ndarray, list[tuple[str, Scenario]]]:
    """Saltelli's sample (``samples`` base points) and each row's scenario."""
    from SALib.sample import sobol as saltelli
    u = saltelli.sample(sobol_problem(factors), samples, calc_second_order=True,
                        seed=sobol_rng(seed))
    points = []
    for row in u:
        s, values = scenario, {}
        for f, x in zip(factors, row):
            values[f.name] = round(f.value(x), 9)
            s = f.apply(s, values[f.name])
        points.append((point_id(values), s))
    return u, points


def sobol_indices(factors: Sequence[Factor], rewards: np.ndarray, seed: int) -> dict:
    """First-order, total and second-order indices with their 95% CIs."""
    from SALib.analyze import sobol
    return sobol.analyze(sobol_problem(factors), rewards, calc_second_order=True,
                         conf_level=0.95, seed=sobol_rng(seed + 1))


def sobol_tables(factors: Sequence[Factor], si: dict, markdown: bool = False) -> tuple[str, str]:
    """The indices table and the pairs (second-order) table."""
    names = [f.name for f in factors]
    main = format_table(["factor", "S1 (alone)", "ST (with interactions)", "ST - S1"],
                        [[n, _pm(si["S1"][k], si["S1_conf"][k]), _pm(si["ST"][k],
                                                                    si["ST_conf"][k]),
                          f"{si['ST'][k] - si['S1'][k]:.3f}"] for k, n in enumerate(names)],
                        markdown=markdown)
    pairs = [[names[a], names[b], _pm(si["S2"][a, b], si["S2_conf"][a, b])]
             for a in range(len(names)) for b in range(a + 1, len(names))]
    return main, format_table(["factor", "with", "S2 (pair interaction)"], pairs,
                              markdown=markdown)


def _pm(value: float, conf: float) -> str:
    return f"{value:.3f} +- {conf:.3f}"


def write_sobol(factors: Sequence[Factor], si: dict, u: np.ndarray, rewards: np.ndarray,
                out: Path, title: str) -> None:
    names = [f.name for f in factors]
    write_csv(out / "sobol.csv", ["factor", "S1", "S1_conf", "ST", "ST_conf"],
              [[n, si["S1"][k], si["S1_conf"][k], si["ST"][k], si["ST_conf"][k]]
               for k, n in enumerate(names)])
    write_csv(out / "sobol_pairs.csv", ["factor", "with", "S2", "S2_conf"],
              [[names[a], names[b], si["S2"][a, b], si["S2_conf"][a, b]]
               for a in range(len(names)) for b in range(a + 1, len(names))])
    write_csv(out / "sobol_points.csv", [f"u_{n}" for n in names] + ["reward"],
              [list(row) + [y] for row, y in zip(u, rewards)])
    main, pairs = sobol_tables(factors, si, markdown=True)
    (out / "sobol.md").write_text(main + "\n\n" + pairs + "\n")
    plot_sobol(names, si, out / "sobol.png", title)


def plot_sobol(names: list[str], si: dict, path: Path, title: str) -> None:
    """First-order and total Sobol' indices with their 95% CIs, one pair of bars each."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 3.8))
    ax.bar(x - 0.2, si["S1"], 0.4, yerr=si["S1_conf"], label="S1 (alone)", capsize=3)
    ax.bar(x + 0.2, si["ST"], 0.4, yerr=si["ST_conf"], label="ST (with interactions)",
           capsize=3)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=15, fontsize=8)
    ax.set_ylabel("share of the reward's variance")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------
# The experiment
# ---------------------------------------------------------------------------
def plan_design(scenario: Scenario, settings: RunSettings,
                names: Sequence[str] | None = None) -> tuple[list[Factor], list[str]]:
    """The factors a run will vary (``names``: a subset) and the notes on the rest."""
    factors, notes = design_factors(scenario, load_model(settings.calibration, settings.prior))
    return select_factors(factors, names), notes


def run_design(scenario: Scenario, settings: RunSettings, out_dir: str | Path,
               workers: int = 1, sobol_samples: int = 64, sobol_episodes: int = 20,
               progress: bool | None = None, names: Sequence[str] | None = None) -> dict:
    """Run the OAT design and (``sobol_samples`` > 0) the Sobol' design; write every file.

    ``names``: only these factors (default: every factor the scenario supports).
    Returns ``{"factors", "notes", "ranking", "claims", "sobol"}`` (``sobol`` None when
    skipped).
    """
    out = Path(out_dir)
    factors, notes = plan_design(scenario, settings, names)
    points = oat_points(scenario, factors)
    rows = run_points([(p["id"], p["scenario"]) for p in points], settings, settings.episodes,
                      out / "points", "oat", workers, "one at a time", progress)
    ranking = rank_factors(factors, rows, points, scenario)
    claims = paper_claims(ranking)
    write_oat(points, rows, out)
    write_ranking(ranking, out)
    (out / "claims.md").write_text(claims_table(claims, markdown=True) + "\n")
    plot_responses(factors, points, rows, out / "response.png",
                   f"{scenario.name}: reward against each capability ({settings.policy}, "
                   f"{settings.episodes} episodes per point)")
    si = None
    if sobol_samples:
        u, spoints = sobol_points(scenario, factors, sobol_samples, settings.seed)
        srows = run_points(spoints, settings, sobol_episodes, out / "points", "sobol",
                           workers, "Sobol'", progress)
        rewards = np.array([np.mean([r["reward"] for r in srows[pid]]) for pid, _ in spoints])
        si = sobol_indices(factors, rewards, settings.seed)
        write_sobol(factors, si, u, rewards, out,
                    f"{scenario.name}: Sobol' indices ({settings.policy}, {sobol_samples} "
                    f"base samples, {len(spoints)} points x {sobol_episodes} episodes)")
    (out / "design.json").write_text(json.dumps({
        "scenario": scenario.name, "policy": settings.policy, "episodes": settings.episodes,
        "seed": settings.seed, "levels": LEVELS, "sobol_samples": sobol_samples,
        "sobol_episodes": sobol_episodes, "notes": notes,
        "factors": [{"name": f.name, "area": f.area, "worst": f.worst, "best": f.best}
                    for f in factors]}, indent=2) + "\n")
    return {"factors": factors, "notes": notes, "ranking": ranking, "claims": claims,
            "sobol": si}
