"""The SubT Final case study (the paper's Section V-C) on one imported world.

Every policy runs the same episodes ``0..N-1`` of one seed with an event log
(``logs/``), and the rows go to one resumable ``rows.jsonl``. What the paper reports
is then read off the episodes, each with a 95% interval over episodes:

* **explored and scored**: the episode rows' explored fraction, artifacts found
  (reported + found but never reported) and reported, out of the course's total;
* **terrain preference**: per robot type, the share of its sector arrivals by tile
  family (the sectors' ``terrain``: tunnel, urban, cave), beside each family's share
  of the course's sectors (the base left out of both);
* **deployment**: when each robot first leaves the staging area (the base sector),
  and how many robots are out of it at once (moving or standing elsewhere, not lost);
* **returns to radio range**: a robot is *out of range* in a sector from which its
  radio does not reach the base, as the rules decide it for a report (a direct link,
  or a chain of deployed, mobile robots; comms outages from the log included). Each
  stay out of range, from the arrival in the sector to the next arrival, is charged
  to that sector's difficulty for that robot: its risk is the highest unsupervised
  failure probability of a crossing out of it (:data:`DIFFICULTY` bins). A stay ends
  in a *return* when the next sector reaches the base. The rate per robot type and
  difficulty is returns per hour out of range (a hazard rate: stays pooled per
  episode, a ratio estimate with episodes as units), so long and short trips
  compare fairly.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from ctaf.capability.defaults import load_model
from ctaf.errors import InputError
from ctaf.experiments.metrics import fmt_ci, format_table, mean_ci, summarize, write_csv
from ctaf.experiments.runner import run_episodes, run_fingerprint
from ctaf.mission.model import MissionModel
from ctaf.world.comms import connected_sectors
from ctaf.world.scenario import Scenario

FAMILIES = ("tunnel", "urban", "cave")
# (class, highest sector risk in it): easy < 2%, moderate < 10%, hard otherwise
DIFFICULTY = (("easy", 0.02), ("moderate", 0.10), ("hard", math.inf))
# The paper's Section V-C: its simulation, and Team CoSTAR on day 2 of the Final.
PAPER = {"source": "paper, simulated (Sec. V-C)", "explored": 0.73, "found": 14, "total": 40}
HUMAN = {"source": "human team, SubT Final day 2", "explored": 0.60, "reported": 11,
         "total": 20}
HEADLINE = ("reward", "robot_failures", "explored_fraction")


@dataclass(frozen=True)
class Course:
    """What the case study reads off a scenario: families, radio range, difficulty."""

    base: str
    family: dict          # sector id -> tile family
    in_range: frozenset   # sector ids with a direct link to the base (V_o)
    difficulty: dict      # (robot id, sector id) -> DIFFICULTY class
    robot_type: dict      # robot id -> type
    families: tuple       # the families present, in FAMILIES order first
    comms: object         # the scenario's CommsModel (tables per comms condition)
    index: dict           # sector id -> index
    reachable: dict = field(default_factory=dict)  # type -> sector ids it can reach (p >= 1/2)

    def reaches(self, sector: str, relays, condition: int = 0) -> bool:
        """Whether a radio in ``sector`` reaches the base, relayed by robots standing
        in the sectors ``relays`` (``Rules.reach`` on the log's positions)."""
        link_masks, base_mask = self.comms.tables(condition)
        mask = 0
        for s in relays:
            mask |= 1 << self.index[s]
        return bool(connected_sectors(link_masks, base_mask, mask) >> self.index[sector] & 1)

    def outage(self, entry: dict) -> int:
        """The comms condition of a logged ``event:comms_outage``."""
        return self.comms.condition(entry["range_factor"],
                                    tuple(self.index[s] for s in entry["sectors"]))

    def course_share(self, sectors=None) -> dict:
        """Each family's share of the sectors other than the base (of ``sectors``, default
        all)."""
        counts = Counter(f for s, f in self.family.items() if s != self.base
                         and (sectors is None or s in sectors))
        total = sum(counts.values()) or 1
        return {f: counts[f] / total for f in self.families}


def difficulty_class(risk: float) -> str:
    return next(name for name, top in DIFFICULTY if risk < top)


def course_facts(scenario: Scenario, calibration: str | None = None,
                 prior: bool = False) -> Course:
    """The :class:`Course` of ``scenario`` under the capability source."""
    rules = MissionModel(scenario, load_model(calibration, prior)).rules
    sectors = scenario.sectors
    difficulty = {}
    for i, robot in enumerate(scenario.robots):
        for s in sectors:
            risk = max((1.0 - rules.p_cross[i][e][0] for _, e in rules.adjacency[s.index]),
                       default=0.0)
            difficulty[(robot.id, s.id)] = difficulty_class(risk)
    reachable: dict[str, set] = {}
    for i, robot in enumerate(scenario.robots):
        reachable.setdefault(robot.type, set()).update(_reachable(rules, i))
    present = {s.terrain for s in sectors}
    families = tuple(f for f in FAMILIES if f in present) + tuple(sorted(present - set(FAMILIES)))
    return Course(base=sectors[scenario.base_sector].id,
                  family={s.id: s.terrain for s in sectors},
                  in_range=frozenset(sectors[k].id for k in rules.comms.in_comms_sectors(0)),
                  difficulty=difficulty, robot_type={r.id: r.type for r in scenario.robots},
                  families=families, comms=rules.comms, index={s.id: s.index for s in sectors},
                  reachable={t: frozenset(sectors[k].id for k in ks)
                             for t, ks in reachable.items()})


def _reachable(rules, i: int) -> set[int]:
    """Sectors robot i reaches from the base over passages it crosses with probability
    at least 1/2 when supervised (its best chance)."""
    import networkx as nx
    graph = nx.Graph()
    graph.add_node(rules.base)
    graph.add_edges_from(rules.passage_ends[e] for e, (_, supervised)
                         in enumerate(rules.p_cross[i]) if supervised >= 0.5)
    return nx.node_connected_component(graph, rules.base)


# --- one episode's log ------------------------------------------------------------
def _stop(entry: dict) -> str | None:
    """``lost`` or ``stopped`` if this log entry ends its robot's activity, else None."""
    action, outcome = entry["action"], entry["outcome"]
    if "->" in action and outcome == "failed":
        return "lost"
    if action in ("rate:mobility_failure", "event:mobility_failure"):
        return "lost"
    if action == "event:battery":
        return "lost" if outcome == "lost" else "stopped"
    return None


def episode_facts(log: list[dict], course: Course) -> dict:
    """Visits, deployment, time out and excursions of one episode's event log.

    Returns ``{"visits": {robot: Counter(family)}, "first_leave": {robot: t},
    "out_changes": [(t, +1|-1)], "stays": [{robot, difficulty, hours, returned}] (stays
    out of radio range),
    "lost": {robot: t}, "end": t}``.
    """
    track = _Tracker(course)
    for entry in log:
        if entry["action"] == "end":
            track.facts["end"] = entry["t"]
            break
        track.read(entry)
    for robot in list(track.trip):
        track.close(robot, track.facts["end"], False)
    return track.facts


class _Tracker:
    """Where each robot is, and what that means for the case study, entry by entry."""

    def __init__(self, course: Course):
        robots = sorted(course.robot_type)
        self.course = course
        self.where = {r: course.base for r in robots}  # robots still operating
        self.deployed: set[str] = set()
        self.condition = 0
        self.out = dict.fromkeys(robots, False)
        self.trip: dict[str, dict] = {}
        self.facts = {"visits": {r: Counter() for r in robots}, "first_leave": {},
                      "out_changes": [], "stays": [], "lost": {}, "end": 0.0}

    def read(self, entry: dict) -> None:
        t, robot, action = entry["t"], entry["robot"], entry["action"]
        if action == "event:comms_outage":
            self.condition = self.course.outage(entry)
        elif action == "event:comms_restored":
            self.condition = 0
        if robot not in self.where:
            return
        base = self.course.base
        if action == "deploy":
            self.deployed.add(robot)
        elif action == "begin" and entry["outcome"] in ("frontier", "guided") \
                and entry["at"] == base and entry["to"] != base:
            self.facts["first_leave"].setdefault(robot, t)
            self.set_out(robot, True, t)
        elif "->" in action and entry["outcome"] == "arrived":
            self.arrive(robot, action.split("->", 1)[1], t)
            self.set_out(robot, self.where[robot] != base, t)
        stop = _stop(entry)
        if stop:
            if stop == "lost":
                self.facts["lost"][robot] = t
            self.close(robot, t, False)
            self.set_out(robot, False, t)
            del self.where[robot]

    def set_out(self, robot: str, value: bool, t: float) -> None:
        if self.out[robot] != value:
            self.out[robot] = value
            self.facts["out_changes"].append((t, 1 if value else -1))

    def close(self, robot: str, t: float, returned: bool) -> None:
        """End the robot's stay out of range (if any) at ``t``."""
        stay = self.trip.pop(robot, None)
        if stay is not None:
            self.facts["stays"].append({"robot": robot, "difficulty": stay["difficulty"],
                                        "hours": (t - stay["t"]) / 3600.0,
                                        "returned": returned})

    def arrive(self, robot: str, target: str, t: float) -> None:
        """Count the visit; end the stay out of range; begin one if ``target`` is out."""
        course = self.course
        self.where[robot] = target
        if target != course.base:
            self.facts["visits"][robot][course.family[target]] += 1
        relays = [self.where[r] for r in self.deployed if r in self.where]
        back = course.reaches(target, relays, self.condition)
        self.close(robot, t, back)
        if not back:
            self.trip[robot] = {"t": t, "difficulty": course.difficulty[(robot, target)]}


# --- summaries over episodes ---------------------------------------------------------
def ratio_ci(numerators, denominators, level: float = 0.95) -> dict:
    """Pooled ratio sum(num) / sum(den) over episodes with a delta-method t interval
    (episodes as units; those with a zero denominator add nothing to the ratio but
    count as units)."""
    num, den = np.asarray(numerators, float), np.asarray(denominators, float)
    n, total = len(num), float(den.sum())
    if n == 0 or total <= 0:
        return {"mean": math.nan, "ci95": [math.nan, math.nan]}
    ratio = float(num.sum()) / total
    if n < 2:
        return {"mean": ratio, "ci95": [ratio, ratio]}
    residual = num - ratio * den
    se = math.sqrt(float(np.sum(residual ** 2)) / (n * (n - 1))) / (total / n)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * se
    return {"mean": ratio, "ci95": [max(0.0, ratio - half), ratio + half]}


def clipped(summary: dict, lo: float = 0.0, hi: float = math.inf) -> dict:
    """``summary`` with its interval cut to the quantity's range (a share, a time)."""
    a, b = summary["ci95"]
    return {**summary, "ci95": [min(max(a, lo), hi), min(max(b, lo), hi)]}


def terrain_shares(facts: list[dict], course: Course) -> dict:
    """``{type: {"episodes", family: {"mean", "ci95"}}}``: per episode where the type
    made a visit, its share of visits by family; the means of a type sum to 1."""
    out = {}
    for rtype in sorted(set(course.robot_type.values())):
        per_episode = []
        for f in facts:
            counts = Counter()
            for robot, c in f["visits"].items():
                if course.robot_type[robot] == rtype:
                    counts.update(c)
            total = sum(counts.values())
            if total:
                per_episode.append([counts[fam] / total for fam in course.families])
        shares = np.asarray(per_episode).reshape(-1, len(course.families))
        out[rtype] = {"episodes": len(per_episode),
                      **{fam: clipped(mean_ci(shares[:, k]), 0.0, 1.0)
                         for k, fam in enumerate(course.families)}}
    return out


def deployment(facts: list[dict], course: Course, grid_s: float = 60.0) -> dict:
    """First departures per robot, robots out at once (peak per episode, and the mean
    count over time on a ``grid_s`` grid)."""
    robots = sorted(course.robot_type)
    first = {}
    for robot in robots:
        times = [f["first_leave"][robot] for f in facts if robot in f["first_leave"]]
        first[robot] = {"left": len(times) / len(facts), **clipped(mean_ci(times))}
    end = max(f["end"] for f in facts)
    grid = np.arange(0.0, end + grid_s, grid_s)
    curves = [out_curve(f["out_changes"], grid) for f in facts]
    peaks = [int(max(np.cumsum([d for _, d in f["out_changes"]]), default=0)) for f in facts]
    return {"first_leave": first, "peak_out": clipped(mean_ci(peaks), 0.0, len(robots)), "grid_s": grid,
            "mean_out": np.mean(curves, axis=0)}


def out_curve(changes: list[tuple], grid: np.ndarray) -> np.ndarray:
    """Robots out at each time of ``grid``, from ``(t, +1|-1)`` changes in time order."""
    if not changes:
        return np.zeros(len(grid))
    times = np.array([t for t, _ in changes], float)
    counts = np.cumsum([d for _, d in changes])
    at = np.searchsorted(times, grid, side="right") - 1
    return np.where(at >= 0, counts[np.maximum(at, 0)], 0)


def return_rates(facts: list[dict], course: Course) -> list[dict]:
    """Per robot type and sector difficulty: stays out of range, returns, hours and the
    returns per hour out of range (pooled per episode, 95% CI)."""
    rows = []
    for rtype in sorted(set(course.robot_type.values())):
        for level, _ in DIFFICULTY:
            nums, dens, count = [], [], 0
            for f in facts:
                mine = [e for e in f["stays"] if e["difficulty"] == level
                        and course.robot_type[e["robot"]] == rtype]
                count += len(mine)
                nums.append(sum(e["returned"] for e in mine))
                dens.append(sum(e["hours"] for e in mine))
            rows.append({"type": rtype, "difficulty": level, "stays": count,
                         "returns": int(sum(nums)), "hours": float(sum(dens)),
                         "rate": ratio_ci(nums, dens)})
    return rows


def headline(rows: list[dict]) -> dict:
    """Explored, found, reported and lost over episode rows, with 95% CIs."""
    total = rows[0]["artifacts_total"] if rows else 0
    out = summarize(rows, HEADLINE)
    out["found"] = mean_ci([r["reward"] + r["found_unreported"] for r in rows])
    for key, top in (("explored_fraction", 1.0), ("found", total), ("reward", total),
                     ("robot_failures", math.inf)):
        out[key] = clipped(out[key], 0.0, top)
    out["total"] = total
    return out


# --- the run ---------------------------------------------------------------------
def log_dir(out: Path, scenario: Scenario, policy: str, options: tuple,
            calibration: str | None, prior: bool) -> Path:
    """The folder of one run's event logs (keyed by its fingerprint, so a changed
    scenario, team or option never reads another run's logs)."""
    run = run_fingerprint(scenario, policy, options, calibration, prior)
    return out / "logs" / f"{policy}-{run}"


def read_log(path: Path) -> list[dict]:
    """One episode's event log (InputError when it is missing or unreadable)."""
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, ValueError):
        raise InputError(str(path), "file", "the event log of a stored episode is missing "
                         "or unreadable (delete rows.jsonl beside it to rerun)") from None


def run_case_study(scenario: Scenario, policies: list[str], episodes: int, seed: int,
                   out_dir: str | Path, workers: int = 1,
                   policy_options: dict | None = None, calibration: str | None = None,
                   prior: bool = False, progress: bool | None = None) -> dict:
    """Run the case study; write its tables and figures to ``out_dir``; return the results.

    Returns ``{"course", "policies": {policy: {"rows", "facts", "headline", "terrain",
    "deployment", "returns", "logs"}}, "text"}``.
    """
    out = Path(out_dir)
    course = course_facts(scenario, calibration, prior)
    results = {}
    for policy in policies:
        options = tuple(sorted(((policy_options or {}).get(policy) or {}).items()))
        logs = log_dir(out, scenario, policy, options, calibration, prior)
        rows = run_episodes(scenario, policy, episodes, seed, workers, dict(options),
                            calibration, prior, store=out / "rows.jsonl", log_dir=str(logs),
                            progress=progress)
        paths = [logs / f"{policy}-{r['seed']}-{r['index']:06d}.jsonl" for r in rows]
        facts = [episode_facts(read_log(p), course) for p in paths]
        results[policy] = {"rows": rows, "facts": facts, "headline": headline(rows),
                           "terrain": terrain_shares(facts, course),
                           "deployment": deployment(facts, course),
                           "returns": return_rates(facts, course), "logs": paths}
    from ctaf.experiments.case_study_report import write_outputs
    text = write_outputs(out, scenario, course, results)
    return {"course": course, "policies": results, "text": text}


def headline_table(scenario: Scenario, results: dict, markdown: bool = False) -> str:
    """Explored and scored per policy, beside the paper's and the human team's."""
    headers = ["source", "explored", "artifacts found", "artifacts reported", "of",
               "robots lost"]
    body = []
    for policy, res in results.items():
        h = res["headline"]
        e = h["explored_fraction"]
        body.append([f"{scenario.name} / {policy} ({len(res['rows'])} episodes)",
                     f"{e['mean']:.0%} [{e['ci95'][0]:.0%}, {e['ci95'][1]:.0%}]",
                     fmt_ci(h["found"], 1), fmt_ci(h["reward"], 1), f"{h['total']:g}",
                     fmt_ci(h["robot_failures"], 1)])
    for ref in (PAPER, HUMAN):
        body.append([ref["source"], f"{ref['explored']:.0%}", ref.get("found", "-"),
                     ref.get("reported", "-"), ref["total"], "-"])
    return format_table(headers, body, markdown=markdown)


def write_headline_csv(path: Path, scenario: Scenario, results: dict) -> None:
    headers = ["world", "policy", "episodes", "explored", "explored_lo", "explored_hi",
               "found", "found_lo", "found_hi", "reported", "reported_lo", "reported_hi",
               "artifacts_total", "robots_lost", "robots_lost_lo", "robots_lost_hi"]
    body = []
    for policy, res in results.items():
        h = res["headline"]
        cells = [scenario.name, policy, len(res["rows"])]
        for key in ("explored_fraction", "found", "reward"):
            cells += [f"{h[key]['mean']:.4f}", f"{h[key]['ci95'][0]:.4f}",
                      f"{h[key]['ci95'][1]:.4f}"]
        cells.append(h["total"])
        s = h["robot_failures"]
        cells += [f"{s['mean']:.4f}", f"{s['ci95'][0]:.4f}", f"{s['ci95'][1]:.4f}"]
        body.append(cells)
    for ref in (PAPER, HUMAN):
        body.append([ref["source"], "", "", ref["explored"], "", "", ref.get("found", ""), "",
                     "", ref.get("reported", ""), "", "", ref["total"], "", "", ""])
    write_csv(path, headers, body)
