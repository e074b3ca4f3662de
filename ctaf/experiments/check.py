"""Episode invariants and determinism on a scenario, in the spirit of Gymnasium's env checker.

Every episode must satisfy, from its row and its event log:

* reported <= found <= total artifacts;
* failures <= robots;
* mission time <= the time limit;
* the supervisor guides at most ``capacity`` robots at any time;
* no robot acts (deploys, asks for the supervisor, begins a move or a search, drops
  a relay) after it has lost its mobility.

The determinism check runs episodes twice from the same seed and compares the logs.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field

from ctaf.experiments.runner import _model_for
from ctaf.planning.registry import make_policy
from ctaf.seeding import episode_rng
from ctaf.sim.world import run_episode
from ctaf.world.scenario import Scenario

# log actions after which a robot can no longer move
_STOPPING = ("event:mobility_failure", "rate:mobility_failure", "event:battery")
_ACTING = ("deploy", "supervisor", "begin", "search", "drop-relay")


def _stops(entry: dict) -> bool:
    action = entry["action"]
    if action in _STOPPING:
        return True
    return action.split("->")[0] in ("frontier", "guided") and entry["outcome"] == "failed"


def _acts(entry: dict) -> bool:
    action = entry["action"]
    return action in _ACTING or action.split("->")[0] in ("frontier", "guided")


def supervisor_intervals(log: list[dict]) -> list[tuple[float, float, str]]:
    """(start, end, robot) of each guided move: from its begin to its arrival, its
    failure, or the robot's loss of mobility (which frees the supervisor)."""
    open_at: dict[str, float] = {}
    intervals = []
    for entry in log:
        robot = entry["robot"]
        if robot in open_at and (entry["action"].startswith("guided->") or _stops(entry)):
            intervals.append((open_at.pop(robot), entry["t"], robot))
        if entry["action"] == "begin" and entry["outcome"] == "guided":
            open_at[robot] = entry["t"]
    end = log[-1]["t"] if log else 0.0
    intervals += [(start, end, robot) for robot, start in open_at.items()]
    return intervals


def most_guided_at_once(log: list[dict]) -> int:
    """The largest number of guided moves under way at one time (half-open intervals)."""
    edges = []
    for start, end, _ in supervisor_intervals(log):
        if end > start:
            edges += [(start, 1), (end, -1)]
    busy = peak = 0
    for _, step in sorted(edges):  # at one instant, ends (-1) sort before starts
        busy += step
        peak = max(peak, busy)
    return peak


def episode_violations(row: dict, log: list[dict], scenario: Scenario) -> list[str]:
    """The invariants an episode breaks (empty when it keeps them all)."""
    found = row["reward"] + row["found_unreported"]
    broken = []
    if not row["reward"] <= found <= row["artifacts_total"]:
        broken.append(f"reported {row['reward']} <= found {found} <= total "
                      f"{row['artifacts_total']} fails")
    if row["robot_failures"] > len(scenario.robots):
        broken.append(f"failures {row['robot_failures']} > robots {len(scenario.robots)}")
    if row["mission_time_s"] > scenario.time_limit_s + 1e-9:
        broken.append(f"time {row['mission_time_s']} > limit {scenario.time_limit_s}")
    peak = most_guided_at_once(log)
    if peak > scenario.supervisor_capacity:
        broken.append(f"supervisor guided {peak} at once (capacity {scenario.supervisor_capacity})")
    stopped: set[str] = set()
    for entry in log:
        if entry["robot"] in stopped and _acts(entry):
            broken.append(f"{entry['robot']} acts after losing mobility: "
                          f"{entry['action']} at t={entry['t']}")
            break
        if _stops(entry):
            stopped.add(entry["robot"])
    return broken


@dataclass
class CheckReport:
    """What a check found, per policy."""

    episodes: Counter = field(default_factory=Counter)
    violations: dict[str, list[tuple[int, str]]] = field(default_factory=dict)
    nondeterministic: dict[str, list[int]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not any(self.violations.values()) and not any(self.nondeterministic.values())


def _episode(model, policy: str, options: dict, seed: int, index: int):
    result = run_episode(model, make_policy(policy, **options), episode_rng(seed, index),
                         record=True)
    return result.row(), result.log


def check_scenario(scenario: Scenario, policies: list[str], episodes: int, seed: int = 0,
                   repeats: int = 2, calibration: str | None = None, prior: bool = False,
                   options: dict | None = None, progress=None) -> CheckReport:
    """Run ``episodes`` per policy, check every invariant, and rerun the first
    ``repeats`` episodes from their seeds to check they give the same log."""
    model = _model_for(scenario, calibration, prior)
    report = CheckReport()
    for policy in policies:
        opts = (options or {}) if policy == "mcts" else {}
        report.violations[policy] = []
        report.nondeterministic[policy] = []
        for index in range(episodes):
            row, log = _episode(model, policy, opts, seed, index)
            report.episodes[policy] += 1
            report.violations[policy] += [(index, v) for v in episode_violations(row, log, scenario)]
            if index < repeats:
                again = _episode(_model_for(scenario, calibration, prior), policy, opts, seed, index)
                if json.dumps([row, log], sort_keys=True) != json.dumps(list(again), sort_keys=True):
                    report.nondeterministic[policy].append(index)
            if progress is not None:
                progress.update(1)
    return report


def random_scenario(rng, source: str = "random") -> Scenario:
    """A generated course with a random team, supervisor capacity, staggered starts,
    batteries, failure rates and timed events: the ground for the invariant checks."""
    from ctaf.world.generate import generate_scenario
    from ctaf.world.scenario import parse_scenario
    sectors = int(rng.integers(3, 40))
    kinds = ("stairs", "rubble", "shaft")
    hazards = {k: float(rng.uniform(0.0, 0.25)) for k in kinds}
    team = ",".join(f"{t}:{int(rng.integers(1, 3))}" for t in ("legged", "wheeled", "flying")
                    if rng.random() < 0.7) or "wheeled:1"
    data = generate_scenario(sectors, hazards, int(rng.integers(0, sectors)),
                             seed=int(rng.integers(2**31)), team=team)
    limit = data["mission"]["time_limit_s"]
    data["supervisor"]["capacity"] = int(rng.integers(1, 3))
    for robot in data["robots"]:
        robot["start_s"] = float(rng.choice([0.0, rng.uniform(0, limit / 3)]))
        capability = robot.setdefault("capability", {})
        if rng.random() < 0.3:
            capability["endurance_s"] = float(rng.uniform(60, limit))
        if rng.random() < 0.3:
            capability["mobility_failure_rate_per_h"] = float(rng.uniform(0, 2))
            capability["perception_failure_rate_per_h"] = float(rng.uniform(0, 2))
    events = []
    for _ in range(int(rng.integers(0, 4))):
        kind = rng.choice(["mobility_failure", "perception_failure", "comms_outage", "collapse"])
        event = {"kind": str(kind), "time_s": float(rng.uniform(0, limit))}
        if kind.endswith("failure"):
            event["robot"] = str(rng.choice([r["id"] for r in data["robots"]] + ["any"]))
        elif kind == "comms_outage":
            event.update(duration_s=float(rng.uniform(10, limit / 4)),
                         range_factor=float(rng.uniform(0, 1)))
        else:
            event["passage"] = list(data["passages"][int(rng.integers(len(data["passages"])))]["between"])
        events.append(event)
    data["events"] = events
    return parse_scenario(data, source)
