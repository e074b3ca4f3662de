"""Parameter sweeps: a grid of scenario variants x policies, run as resumable batches.

A sweep file (TOML, ``ctaf-sweep/1``) names a scenario, the policies, the episode
count and seed, and a ``[grid]`` of parameters to vary::

    format = "ctaf-sweep/1"
    name = "comms_vs_autonomy"
    scenario = "urban"
    policies = ["supervision", "naive"]
    episodes = 200
    seed = 0
    [grid]
    team = ["legged:1,wheeled:1", "legged:2"]
    "comms.range_m" = [20.0, 40.0, 60.0]
    "robots.perception" = [0.6, 0.9]

Grid keys: ``team`` (a --team spec), ``comms.range_m`` (geometric comms only),
``comms.fading_exponent`` and ``comms.max_visibility_cost`` (SubT comms only),
``comms.coverage`` (a target share of sectors in radio range, in (0, 1], reached by
placing fixed relays: :mod:`ctaf.world.coverage`; the share reached is reported in
the ``comms_coverage`` column of every sweep), ``supervisor.capacity``,
``supervisor.command_time_s``,
``mission.time_limit_s``, ``detection.search_probability``,
``detection.pass_probability``, ``robots.<capability>`` (set on every robot;
values obey the scenario's rule for that capability, e.g. perception in [0, 1],
``robots.mobility_failure_rate_per_h`` >= 0, ``robots.relays`` a count) and
``robots.<type>.<capability>`` (set on the robots of that type only, e.g.
``robots.wheeled.relays``). A ``team`` value replaces the team
as ``--team`` does, so robot events are kept, turned into type events or refused
(:meth:`Scenario.with_team`).

Optional top-level keys: ``workers`` (default for ``--workers``) and ``events``, an
events file (``ctaf-events/1``, path relative to the sweep file) added to every
point's scenario after its team is set; ``ctaf sweep --events FILE`` adds another.
Every point's scenario is built and checked before any episode runs.

Every grid point runs the same episode seeds (common random numbers), so points
differ only by their parameters. Rows go to one append-only JSONL store per point
under the output folder; a rerun resumes.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import warnings
from dataclasses import replace
from pathlib import Path

from ctaf.capability.model import DEFAULT_CAPABILITIES, ROBOT_TYPES, capability_names
from ctaf.errors import InputError
from ctaf.experiments.metrics import fmt_ci, format_table, summarize, write_csv
from ctaf.experiments.runner import run_episodes
from ctaf.physics.parameters import override_problem
from ctaf.validation import check_limit, read_toml, safe_name
from ctaf.world.coverage import coverage_share, with_coverage
from ctaf.world.scenario import (
    FIELD_RULES,
    Scenario,
    check_field,
    comms_field_unused,
    load_scenario,
    with_events,
)

FORMAT = "ctaf-sweep/1"
POLICIES = ("naive", "supervision", "random", "mcts")
# the scenario's rules, plus the comms keys only a sweep sets (a coverage target in (0, 1])
GRID_RULES = {**FIELD_RULES,
              "comms.coverage": (float, {"positive": True, "unit_interval": True}),
              "comms.fading_exponent": (float, {"nonnegative": True}),
              "comms.max_visibility_cost": (float, {"nonnegative": True})}
SCALAR_KEYS = {key: kind for key, (kind, _) in GRID_RULES.items()}
CAPABILITY_KEYS = sorted({k for t in DEFAULT_CAPABILITIES for k in capability_names(t)})


def capability_key(key: str) -> tuple[str | None, str] | None:
    """``(robot type or None for every robot, capability)`` of a ``robots.`` grid key,
    or None when ``key`` names none."""
    parts = key.split(".")
    if parts[0] != "robots" or len(parts) not in (2, 3):
        return None
    if len(parts) == 2:
        return (None, parts[1]) if parts[1] in CAPABILITY_KEYS else None
    if parts[1] in ROBOT_TYPES and parts[2] in capability_names(parts[1]):
        return parts[1], parts[2]
    return None


def load_sweep(path: str | Path) -> dict:
    """Read and validate a sweep file; errors name the file and the field."""
    src = str(path)
    data = read_toml(path, "sweep file")
    if data.get("format") != FORMAT:
        raise InputError(src, "format", f"must be {FORMAT!r}, got {data.get('format')!r}")
    for key in data:
        if key not in ("format", "name", "scenario", "policies", "episodes", "seed", "grid",
                       "workers", "events"):
            raise InputError(src, key, "unknown key")
    if not isinstance(data.get("name"), str) or not data["name"]:
        raise InputError(src, "name", "is required (a string)")
    safe_name(data["name"], src, "name")  # it names the default output folder out/<name>
    if not isinstance(data.get("scenario"), str):
        raise InputError(src, "scenario", "is required (a built-in name or a path)")
    policies = data.get("policies", ["supervision"])
    if not isinstance(policies, list) or not policies or \
            any(not isinstance(p, str) or p not in POLICIES for p in policies):
        raise InputError(src, "policies", f"must be a list drawn from {', '.join(POLICIES)}")
    for key, least in (("episodes", 1), ("seed", 0), ("workers", 1)):
        if key in data and (not isinstance(data[key], int) or isinstance(data[key], bool)
                            or data[key] < least):
            raise InputError(src, key, f"must be an integer >= {least}")
    events = []
    if "events" in data:
        if not isinstance(data["events"], str) or not data["events"].strip():
            raise InputError(src, "events", "must be the path of an events file (a string)")
        events.append(str(Path(path).parent / data["events"]))
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        raise InputError(src, "grid", "must be a table of lists")
    for key, values in grid.items():
        field = f"grid.{key}"
        if not isinstance(values, list) or not values:
            raise InputError(src, field, "must be a non-empty list of values")
        if key == "team":
            if not all(isinstance(v, str) for v in values):
                raise InputError(src, field, "team values are --team specs (strings)")
        elif key in SCALAR_KEYS or capability_key(key):
            dotted = key if key in SCALAR_KEYS else f"robots.{capability_key(key)[1]}"
            for i, v in enumerate(values):  # the scenario's own rule for this field
                check_field(src, f"{field}[{i}]", dotted, v, GRID_RULES)
        else:
            raise InputError(src, field, "unknown grid parameter (known: team, "
                             + ", ".join(SCALAR_KEYS)
                             + ", robots.<capability>, robots.<type>.<capability>)")
    points = 1
    for values in grid.values():
        points *= len(values)
    check_limit("grid", points, src, "grid")
    for key in ("episodes", "workers"):
        if key in data:
            check_limit(key, data[key], src, key)
    return {"name": data["name"], "scenario": data["scenario"], "policies": policies,
            "episodes": int(data.get("episodes", 100)), "seed": int(data.get("seed", 0)),
            "grid": grid, "source": src, "workers": data.get("workers"), "events": events}


def grid_points(grid: dict) -> list[dict]:
    """Every combination of the grid's values, in file order."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def apply_point(scenario: Scenario, point: dict, source: str = "sweep") -> Scenario:
    """The scenario variant of one grid point."""
    from ctaf.experiments.formations import team_scenario
    if "team" in point:
        scenario = team_scenario(scenario, point["team"])
    for key, value in point.items():
        if key.startswith("comms."):
            unused = comms_field_unused(scenario.comms.model, key[6:])
            if unused:
                raise InputError(source, f"grid.{key}", unused)
        if key in ("comms.range_m", "comms.fading_exponent", "comms.max_visibility_cost"):
            scenario = replace(scenario, comms=replace(scenario.comms,
                                                       **{key[6:]: float(value)}))
        elif key == "supervisor.capacity":
            scenario = replace(scenario, supervisor_capacity=int(value))
        elif key == "supervisor.command_time_s":
            scenario = replace(scenario, supervisor_command_s=float(value))
        elif key == "mission.time_limit_s":
            scenario = replace(scenario, time_limit_s=float(value))
        elif key == "detection.search_probability":
            scenario = replace(scenario, search_detection=float(value))
        elif key == "detection.pass_probability":
            scenario = replace(scenario, pass_detection=float(value))
        elif capability_key(key):
            rtype, name = capability_key(key)
            for r in scenario.robots:  # a physical parameter: modelled and in range
                problem = override_problem(r.type, name, float(value)) \
                    if rtype in (None, r.type) else None
                if problem:
                    raise InputError(source, f"grid.{key}", f"robot {r.id}: {problem}")
            robots = tuple(replace(r, capability=r.capability.with_params(**{name: value}))
                           if rtype in (None, r.type) else r for r in scenario.robots)
            scenario = replace(scenario, robots=robots)
    if "comms.coverage" in point:  # after the other comms settings it builds on
        scenario = placed_for_coverage(scenario, float(point["comms.coverage"]))
    return scenario


def placed_for_coverage(scenario: Scenario, target: float) -> Scenario:
    """The scenario with relays placed for a coverage target; one line if it is missed."""
    key = (scenario.comms, scenario.sectors, scenario.passages, scenario.base_sector,
           scenario.base_position, target)  # all the placement depends on
    if key not in _PLACEMENTS:
        placed, reached = with_coverage(scenario, target)
        _PLACEMENTS[key] = (placed.comms, reached)
    comms, reached = _PLACEMENTS[key]
    if abs(reached - target) > 1.0 / len(scenario.sectors) + 1e-9:
        warnings.warn(f"comms.coverage = {target:g}: reached {reached:.3f} "
                      f"({len(comms.relays)} relays)")
    return replace(scenario, comms=comms)


_PLACEMENTS: dict[tuple, tuple] = {}  # relay placements already made in this process


def point_id(point: dict) -> str:
    """A short stable id of a grid point (names its store file)."""
    return hashlib.sha1(json.dumps(point, sort_keys=True).encode()).hexdigest()[:10]


def point_scenarios(spec: dict, events: list[str] | tuple[str, ...] = ()) -> list[tuple]:
    """``(point, scenario)`` for every grid point, teams set and events added.

    Everything is checked here, so a bad team or events file stops the sweep before
    any episode runs. ``events`` are more events files, after the sweep file's own.
    """
    base = load_scenario(spec["scenario"])
    files = list(spec.get("events") or []) + list(events)
    out = []
    for point in grid_points(spec["grid"]) or [{}]:
        scenario = apply_point(base, point, spec["source"])
        for path in files:
            scenario = with_events(scenario, path)
        out.append((point, scenario))
    return out


def run_sweep(spec: dict, out_dir: str | Path, workers: int = 1,
              progress: bool | None = None, backend: str = "loky",
              events: list[str] | tuple[str, ...] = ()) -> tuple[str, list[dict]]:
    """Run every (grid point, policy); write summary.csv / summary.md; return the table.

    ``events``: events files added to every point (after the sweep file's ``events``).
    """
    scenarios = point_scenarios(spec, events)
    out = Path(out_dir)
    (out / "points").mkdir(parents=True, exist_ok=True)
    summary_rows = []
    for point, scenario in scenarios:
        pid = point_id(point)
        for policy in spec["policies"]:
            rows = run_episodes(scenario, policy, spec["episodes"], spec["seed"], workers,
                                store=out / "points" / f"{pid}.jsonl", progress=progress,
                                backend=backend)
            stats = summarize(rows)
            summary_rows.append({"point": pid, **point, "policy": policy,
                                 "comms_coverage": round(coverage_share(scenario), 4), **{
                f"{m}_{k}": (v["mean"] if k == "mean" else v["ci95"][0 if k == "lo" else 1])
                for m, v in stats.items() for k in ("mean", "lo", "hi")}, "_stats": stats})
    keys = list(spec["grid"])
    metrics = ["reward", "robot_failures", "mission_time_s", "explored_fraction"]
    headers = keys + ["policy", "comms_coverage"] + metrics
    body = [[r.get(k, "") for k in keys] + [r["policy"], f"{r['comms_coverage']:.3f}"] +
            [fmt_ci(r["_stats"][m]) for m in metrics] for r in summary_rows]
    table = format_table(headers, body)
    (out / "summary.md").write_text(format_table(headers, body, markdown=True) + "\n")
    flat_keys = [k for k in summary_rows[0] if k != "_stats"]
    write_csv(out / "summary.csv", flat_keys, [[r[k] for k in flat_keys] for r in summary_rows])
    (out / "sweep.json").write_text(json.dumps(
        {**spec, "events": list(spec.get("events") or []) + list(events)}, indent=2))
    if keys:
        plot_sweep(summary_rows, keys, out / "summary.png", spec["name"])
    if "comms.coverage" in keys:
        from ctaf.experiments.coverage_figure import write_coverage_outputs
        table += "\n\n" + write_coverage_outputs(summary_rows, keys, out, spec["name"],
                                                 scenarios[0][1].total_artifacts_expected)
    for r in summary_rows:
        r.pop("_stats")
    return table, summary_rows


def plot_sweep(rows: list[dict], keys: list[str], path: Path, title: str) -> None:
    """Reward against the first grid parameter, one line per other setting and policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x_key, others = keys[0], keys[1:]
    lines: dict[tuple, list[dict]] = {}
    for r in rows:
        lines.setdefault(tuple(r[k] for k in others) + (r["policy"],), []).append(r)
    fig, ax = plt.subplots(figsize=(8, 5))
    numeric = all(isinstance(r[x_key], (int, float)) for r in rows)
    for label, pts in lines.items():
        xs = [p[x_key] for p in pts] if numeric else list(range(len(pts)))
        mean = [p["_stats"]["reward"]["mean"] for p in pts]
        lo = [p["_stats"]["reward"]["ci95"][0] for p in pts]
        hi = [p["_stats"]["reward"]["ci95"][1] for p in pts]
        name = ", ".join(f"{k}={v}" for k, v in zip(others, label[:-1])) + f" [{label[-1]}]"
        ax.plot(xs, mean, marker="o", label=name.lstrip(", "))
        ax.fill_between(xs, lo, hi, alpha=0.15)
    if not numeric:
        ax.set_xticks(range(len(next(iter(lines.values())))))
        ax.set_xticklabels([p[x_key] for p in next(iter(lines.values()))], rotation=20)
    ax.set_xlabel(x_key)
    ax.set_ylabel("artifacts reported (mean, 95% CI)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
