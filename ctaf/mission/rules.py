"""The one implementation of the mission rules.

Traversal, coverage, detection, reporting over comms, battery and termination
live here. The MDP's ``step`` (:mod:`ctaf.mission.model`) and the SimPy world
(:mod:`ctaf.sim.world`) both call these functions, so the planner plans in the
same world it is judged in. ``sim`` decides *when* a rule fires; the rule decides
*what* happens.

Rules in brief:

* **Traversal.** Crossing passage e succeeds with p(t | tau_e, xi, supervised) from
  the capability model (unsupervised under the scenario's ``[autonomy] gap``). A
  failure loses the robot for good (FAILED), with its unreported artifacts.
* **Coverage** Gamma: arriving with working perception lifts a sector to level 1
  (passed through); a local search lifts it to level 2 (searched). Levels never
  go down; a robot without perception adds nothing.
* **Detection.** When a robot raises a sector's coverage, each artifact still
  hidden there is found with probability ``pass_detection * perception`` (level 1)
  or ``search_detection * perception`` (level 2). Found artifacts are carried,
  unreported, by that robot.
* **Reporting.** After every action the radio network is recomputed: a robot whose
  sector reaches the base (directly or through operational robots) hands over its
  artifacts; each reported artifact earns +1.
* **Relays (breadcrumbs).** A robot whose capability ``relays`` is k > 0 starts
  with k radio relays. ``drop-relay`` (one stay's time) leaves one in its sector,
  unless the sector is the base's or already holds one; from then on the sector
  holds a radio that links like a standing robot, for good (``state.relays``, a
  bitmask of sector ids, is what the comms model reads). Routes "toward radio
  coverage" count the base's range extended through the dropped relays
  (:meth:`Rules.home_mask`). With k = 0 for every robot nothing changes.
* **Frontier-seeking.** The robot's own coverage policy: an unvisited neighbour at
  random; else the first step toward the nearest unvisited or unsearched known
  sector; else, if it carries unreported artifacts, toward radio coverage. It does
  not weigh hazards (it does not know its own limits).
* **Timing.** ``begin`` starts a robot's action (a frontier move draws its target
  then) and records its finish time; ``finish`` applies its outcome when it ends.
  The SimPy world waits in between; the MDP step runs to the next finish.
* **Battery.** A flyer past ``start_s + endurance_s`` lands: DOCKED at the base,
  FAILED anywhere else.
* **Failures at a rate.** A robot's ``mobility_failure_rate_per_h`` and
  ``perception_failure_rate_per_h`` are Poisson processes over its deployment: the
  MDP step draws them per interval (:meth:`Rules.random_failures`), the SimPy world
  draws the arrival time (:meth:`Rules.failure_delay`), with the same law.
* **Ties.** Robots that act at the same instant do so in robot-id order
  (``Rules.canonical``), never in the order the team was listed.
* **Termination.** Time limit; no robot left that is, or will be, mobile; or the
  map is explored (every known sector searched, no unvisited sector known) and no
  operational robot holds unreported artifacts.

Every random draw goes through three helpers (``_below``, ``_choice``,
``_binomial``), so a step is a deterministic function of its draws' discrete
results. Inside ``Rules.recorded`` each draw is recorded as (kind,
parameter, raw value); the planner replays steps from these records
(:mod:`ctaf.planning.transitions`).
"""

from __future__ import annotations

import math

import numpy as np

from ctaf.capability.model import FAILURE_RATES, CapabilityModel
from ctaf.memo import MISSING, Memo
from ctaf.mission.actions import (DROP, DROP_ACTION, FRONTIER, FRONTIER_ACTION, GUIDED,
                                  SEARCH, SEARCH_ACTION, STAY, STAY_ACTION, Action)
from ctaf.mission.state import (DOCKED, FAILED, MOBILE, PERCEIVING, UNKNOWN,
                                MissionState, RobotState, Task)
from ctaf.world.comms import CommsModel, connected_sectors
from ctaf.world.map import MissionMap
from ctaf.world.scenario import Scenario

_TERRAIN_RISK_ORDER = {"tunnel": 0, "urban": 1, "cave": 2}

MOBILITY_FAILURE, PERCEPTION_FAILURE = 0, 1  # indices into Rules.failure_rates[i]

# Kinds of random draw. BELOW: u = rng.random(), result u < p. CHOICE: u =
# rng.random(), result int(u * n). BINOMIAL: result rng.binomial(n, q).
BELOW, CHOICE, BINOMIAL = 0, 1, 2


def draw_result(kind: int, parameter, value):
    """The discrete result of a draw of ``kind`` whose raw value is ``value``."""
    if kind == BELOW:
        return value < parameter
    if kind == CHOICE:
        return int(value * parameter)
    return value


class Rules:
    """Precomputed tables of a scenario and the rule functions over them."""

    def __init__(self, scenario: Scenario, capability: CapabilityModel):
        self.scenario = scenario
        self.capability = capability
        # None, or a list that records every draw as (kind, parameter, raw value).
        self.trace: list[tuple] | None = None
        self.fresh_memos()
        self.map = MissionMap(scenario)
        self.comms = CommsModel(scenario)
        # the comms condition registered for (condition, relays): never forgotten, as
        # forgetting one would register it again
        self._relay_conditions = Memo(limit=None)
        self.n_sectors = len(scenario.sectors)
        self.n_robots = len(scenario.robots)
        self.adjacency = self.map.adjacency
        self.base = scenario.base_sector
        self.capacity = scenario.supervisor_capacity
        self.time_limit = scenario.time_limit_s
        self.stay_time = scenario.stay_time_s
        self.homing_margin = scenario.homing_margin
        self.command_time = scenario.supervisor_command_s
        self.passage_ends = tuple((p.a, p.b) for p in scenario.passages)
        self.passage_between = {}
        for p in scenario.passages:
            self.passage_between[(p.a, p.b)] = p.index
            self.passage_between[(p.b, p.a)] = p.index
        # p_cross[r][e] = (unsupervised, supervised)
        self.p_cross: list[list[tuple[float, float]]] = []
        self.travel_time: list[list[float]] = []
        self.search_time: list[list[float]] = []
        for robot in scenario.robots:
            cap = robot.capability
            row, times = [], []
            for p in scenario.passages:
                ta, tb = (scenario.sectors[p.a].terrain, scenario.sectors[p.b].terrain)
                terrain = max(ta, tb, key=_TERRAIN_RISK_ORDER.__getitem__)
                row.append((capability.success_probability(cap, p.hazard, False, terrain,
                                                           scenario.autonomy_gap),
                            capability.success_probability(cap, p.hazard, True, terrain)))
                times.append(p.length_m / cap.speed_mps)
            self.p_cross.append(row)
            self.travel_time.append(times)
            rate = cap.param("search_rate")
            self.search_time.append([s.search_time_s / rate for s in scenario.sectors])
        # Ties between robots (the same instant, the same claim) go by robot id, never
        # by position in the team list: ``canonical`` lists the robots in id order.
        self.robot_ids = tuple(r.id for r in scenario.robots)
        self.canonical = tuple(sorted(range(self.n_robots), key=self.robot_ids.__getitem__))
        self.rank = tuple(self.canonical.index(i) for i in range(self.n_robots))
        # (mobility, perception) failures per second of deployment (Poisson rates)
        self.failure_rates = tuple(
            tuple(r.capability.param(name) / 3600.0 for name in FAILURE_RATES)
            for r in scenario.robots)
        self.rate_robots = tuple(i for i in self.canonical if any(self.failure_rates[i]))
        self.perception = tuple(r.capability.perception for r in scenario.robots)
        self.start_time = tuple(r.start_s for r in scenario.robots)
        self.last_start = max(self.start_time, default=0.0)  # every robot deployed from then
        self.battery_deadline = tuple(
            r.start_s + r.capability.param("endurance_s") for r in scenario.robots)
        self.first_deadline = min(self.battery_deadline, default=math.inf)
        self.pass_detection = scenario.pass_detection
        self.search_detection = scenario.search_detection
        self.artifact_prior = tuple(
            (float(s.artifacts), True) if s.artifacts is not None
            else (float(s.artifact_probability), False) for s in scenario.sectors)
        self.hidden_counts = tuple(not is_count for _, is_count in self.artifact_prior)
        # detection[i] = (per artifact when passing through, when searching)
        self.detection = tuple((self.pass_detection * q, self.search_detection * q)
                               for q in self.perception)
        # P(artifact) of a probabilistic sector before and after a pass (Bayes)
        mean_pass = self.pass_detection * (sum(self.perception) / len(self.perception))
        self._prior_table = tuple(
            (p, p * (1 - mean_pass) / (1 - p * mean_pass) if p * mean_pass < 1 else 0.0)
            for p, _ in self.artifact_prior)

    def fresh_memos(self) -> None:
        """Empty every memo of results that depend on the map.

        A view of these rules over another map (``planning.belief``) calls this so
        that it never sees the truth's answers. ``memos`` holds such memos for other
        modules by name (:meth:`memo`: the planner's routes and leaf terms).
        """
        self._frontier_routes = Memo(200_000)  # frontier_moves' route step (key there)
        self._ways_home = Memo(200_000)  # way_home (key there)
        self._actions = Memo(100_000)  # robot_actions of an idle robot (key there)
        self.memos: dict[str, Memo] = {}

    def memo(self, name: str, limit: int = 100_000) -> Memo:
        """Another module's per-map memo ``name`` (in ``memos``; its users state its key)."""
        memo = self.memos.get(name)
        if memo is None:
            memo = self.memos[name] = Memo(limit)
        return memo

    # -- random draws (the only places the rules touch a generator) ------------
    def recorded(self, fn, *args):
        """``fn(*args)`` and the draws it made through the helpers: (result, record)."""
        trace = self.trace = []
        try:
            return fn(*args), trace
        finally:
            self.trace = None

    def _below(self, rng, p: float) -> bool:
        """A Bernoulli(p) draw: ``rng.random() < p``."""
        u = rng.random()
        if self.trace is not None:
            self.trace.append((BELOW, p, u))
        return draw_result(BELOW, p, u)

    def _choice(self, rng, n: int) -> int:
        """A uniform index in range(n): ``int(rng.random() * n)``."""
        u = rng.random()
        if self.trace is not None:
            self.trace.append((CHOICE, n, u))
        return draw_result(CHOICE, n, u)

    def _binomial(self, rng, n: int, q: float) -> int:
        """A Binomial(n, q) draw."""
        k = int(rng.binomial(n, q))
        if self.trace is not None:
            self.trace.append((BINOMIAL, (n, q), k))
        return k

    # -- robot predicates ----------------------------------------------------
    def is_active(self, state: MissionState, i: int) -> bool:
        """Robot i is deployed and can move."""
        return bool(state.robots[i].status & MOBILE) and state.time_s >= self.start_time[i]

    # -- movement ----------------------------------------------------------
    def frontier_target(self, state: MissionState, i: int,
                        rng: np.random.Generator) -> tuple[int, int] | None:
        """The robot's autonomous coverage policy: the next (sector, passage), or None.

        One of :meth:`frontier_moves`, drawn uniformly when there are several.
        """
        moves = self.frontier_moves(state, i)
        if len(moves) > 1:
            return moves[self._choice(rng, len(moves))]
        return moves[0] if moves else None

    def frontier_moves(self, state: MissionState, i: int) -> list[tuple[int, int]]:
        """The (sector, passage) moves the coverage policy may make now, without drawing.

        Every open passage to an unvisited neighbour (the policy picks one at random);
        if there is none, the first step of the shortest known route to a sector
        still to cover (or, carrying artifacts, to radio contact); else nothing.
        Homing comes first: a robot carrying artifacts heads for radio contact once
        the time left is at most ``homing_margin`` times its travel time there
        (:meth:`way_home`; a scenario's ``mission.homing_margin``, 0 = never).
        The list may be memoized: do not modify it.
        """
        robot = state.robots[i]
        loc = robot.location
        collapsed = state.collapsed
        if robot.unreported and self.homing_margin:
            home = self.way_home(state, i)
            if home is not None \
                    and self.time_limit - state.time_s <= self.homing_margin * home[1]:
                return home[0]
        fresh = [(j, e) for j, e in self.adjacency[loc]
                 if not collapsed >> e & 1 and not state.visited >> j & 1]
        if fresh:
            return fresh
        # The route depends on these fields only (memoized; a view with another map
        # must start with an empty memo, see planning.belief).
        perceiving = robot.status & PERCEIVING
        carrying = robot.unreported > 0
        key = (loc, state.visited, collapsed, state.coverage if perceiving else None,
               (state.comms, state.relays) if carrying else -1)
        routes = self._frontier_routes
        moves = routes.table.get(key)  # Memo.get spelled out: the step's hot path
        if moves is None:
            step = self._known_route(state, loc, perceiving, carrying)
            moves = routes.store(key, [] if step is None else [step])
        return moves

    def _known_route(self, state: MissionState, loc: int, perceiving: int,
                     carrying: bool) -> tuple[int, int] | None:
        """First step to the nearest known sector to cover, else (carrying) to comms."""
        collapsed = state.collapsed
        known = self.map.known_mask(state.visited)
        goal = known & ~state.visited
        if perceiving:  # a blind robot only scouts new ground
            coverage = state.coverage
            for s in range(self.n_sectors):
                if known >> s & 1 and coverage[s] < 2:
                    goal |= 1 << s
        goal &= ~(1 << loc)
        step = self.map.first_step_toward(loc, goal, state.visited, collapsed) if goal else None
        if step is None and carrying:
            step = self.map.first_step_toward(loc, self.home_mask(state), state.visited,
                                              collapsed)
        return step

    def way_home(self, state: MissionState, i: int) -> tuple[list, float] | None:
        """``([first (sector, passage)], seconds)`` of robot i's shortest known route into
        the base's radio range, dropped relays included (autonomous travel time), or
        None (in range, or no route). Memoized; do not modify the list."""
        loc = state.robots[i].location
        key = (i, loc, state.visited, state.collapsed, state.comms, state.relays)
        home = self._ways_home.table.get(key, MISSING)
        if home is MISSING:
            home = self._ways_home.store(key, self._way_home(state, i, loc))
        return home

    def _way_home(self, state: MissionState, i: int, loc: int) -> tuple[list, float] | None:
        route = self.map.route_toward(loc, self.home_mask(state), state.visited,
                                      state.collapsed)
        if not route:
            return None
        times = self.travel_time[i]
        return [route[0]], sum(times[e] for _, e in route)

    def has_frontier_target(self, state: MissionState, i: int) -> bool:
        """Whether frontier-seeking would move robot i (no randomness involved)."""
        return bool(self.frontier_moves(state, i))

    def move_time(self, i: int, passage: int, guided: bool) -> float:
        """Seconds robot i needs for a move over ``passage``.

        A guided move first waits for the supervisor's command (``command_time_s``:
        reviewing the robot's map and sending waypoints); the supervisor stays busy
        for the whole move.
        """
        travel = self.travel_time[i][passage]
        return travel + self.command_time if guided else travel

    def guidance_gain(self, state: MissionState, i: int, target: int) -> float:
        """What guidance adds to robot i's chance of crossing to ``target`` (0 if not adjacent)."""
        passage = self.passage_between.get((state.robots[i].location, target))
        if passage is None:
            return 0.0
        unsupervised, supervised = self.p_cross[i][passage]
        return supervised - unsupervised

    def cross(self, state: MissionState, i: int, target: int, passage: int, supervised: bool,
              rng: np.random.Generator) -> MissionState:
        """Robot i crosses ``passage`` to ``target``: success or loss, then arrival."""
        robots = state.robots
        robot = robots[i]
        p = self.p_cross[i][passage][1 if supervised else 0]
        if state.collapsed >> passage & 1 or not self._below(rng, p):
            robots = robots[:i] + (RobotState(
                robot.location, (robot.status & ~MOBILE) | FAILED, 0),) + robots[i + 1:]
            return MissionState(state.time_s, robots, state.visited, state.coverage,
                                state.remaining, state.reported,
                                state.lost + robot.unreported, state.collapsed, state.comms,
                                state.tasks, state.relays, state.relays_left)
        robots = robots[:i] + (RobotState(target, robot.status, robot.unreported),) \
            + robots[i + 1:]
        state = MissionState(state.time_s, robots, state.visited | (1 << target),
                             state.coverage, state.remaining, state.reported, state.lost,
                             state.collapsed, state.comms, state.tasks, state.relays,
                             state.relays_left)
        return self.raise_coverage(state, i, target, 1, rng)

    def search(self, state: MissionState, i: int, rng: np.random.Generator) -> MissionState:
        """Robot i searches its sector intensively (coverage level 2)."""
        return self.raise_coverage(state, i, state.robots[i].location, 2, rng)

    def raise_coverage(self, state: MissionState, i: int, sector: int, level: int,
                       rng: np.random.Generator) -> MissionState:
        """Coverage update Gamma and artifact detection for robot i in ``sector``."""
        robot = state.robots[i]
        if not robot.status & PERCEIVING or state.coverage[sector] >= level:
            return state
        coverage = state.coverage[:sector] + (level,) + state.coverage[sector + 1:]
        remaining = state.remaining[sector]
        if remaining == UNKNOWN:
            remaining = self.draw_prior_artifacts(state.coverage[sector], sector, rng)
        found = 0
        if remaining > 0:
            q = self.detection[i][level == 2]
            found = self._binomial(rng, remaining, q) if remaining > 1 \
                else int(self._below(rng, q))
        robots = state.robots
        if found:
            robots = robots[:i] + (RobotState(
                robot.location, robot.status, robot.unreported + found),) + robots[i + 1:]
        remaining_all = state.remaining[:sector] + (remaining - found,) + \
            state.remaining[sector + 1:]
        return MissionState(state.time_s, robots, state.visited, coverage, remaining_all,
                            state.reported, state.lost, state.collapsed, state.comms,
                            state.tasks, state.relays, state.relays_left)

    def draw_prior_artifacts(self, coverage: int, sector: int,
                             rng: np.random.Generator) -> int:
        """Draw a sector's hidden artifact count from its prior (planner beliefs).

        A sector already passed through without a find has its Bernoulli prior
        updated by Bayes with the mean pass detection of the team.
        """
        value, is_count = self.artifact_prior[sector]
        if is_count:
            return int(value)
        return int(self._below(rng, self.prior_probability(coverage, sector)))

    def prior_probability(self, coverage: int, sector: int) -> float:
        """P(artifact) of a probabilistic sector at ``coverage`` (the prior's Bayes update)."""
        return self._prior_table[sector][coverage >= 1]

    def expected_hidden(self, state: MissionState, sector: int) -> float:
        """Expected artifacts still hidden in ``sector`` (UNKNOWN counts from the prior)."""
        remaining = state.remaining[sector]
        if remaining != UNKNOWN:
            return float(remaining)
        return self.prior_probability(state.coverage[sector], sector)

    # -- tasks: an action from its start to its outcome ---------------------
    def begin(self, state: MissionState, i: int, action: Action,
              rng: np.random.Generator) -> MissionState:
        """Robot i starts ``action`` now (its :meth:`task`)."""
        tasks = state.tasks
        return MissionState(state.time_s, state.robots, state.visited, state.coverage,
                            state.remaining, state.reported, state.lost, state.collapsed,
                            state.comms, tasks[:i] + (self.task(state, i, action, rng),)
                            + tasks[i + 1:], state.relays, state.relays_left)

    def task(self, state: MissionState, i: int, action: Action,
             rng: np.random.Generator) -> Task:
        """The task robot i starts with ``action`` now: a move fixes its target, every
        task its finish. It reads no robot's task, so robots starting at one instant
        may take theirs from one state (the MDP's step does).

        Frontier-seeking draws its target from the coverage policy; a guided move
        whose passage is gone, or a frontier move with nowhere to go, becomes a stay.
        """
        robot = state.robots[i]
        now = state.time_s
        kind = action.kind
        if kind == FRONTIER or kind == GUIDED:
            if kind == FRONTIER:
                move = self.frontier_target(state, i, rng)
            else:
                passage = self.passage_between.get((robot.location, action.target))
                move = None if passage is None or state.collapsed >> passage & 1 \
                    else (action.target, passage)
            if move is None:
                task = Task(STAY, -1, -1, now + self.stay_time)
            else:
                task = Task(kind, move[0], move[1],
                            now + self.move_time(i, move[1], kind == GUIDED))
        elif kind == SEARCH:
            task = Task(SEARCH, -1, -1, now + self.search_time[i][robot.location])
        elif kind == DROP and self.can_drop(state, i):
            task = Task(DROP, -1, -1, now + self.stay_time)
        else:
            task = Task(STAY, -1, -1, now + self.stay_time)
        return task

    def finish(self, state: MissionState, i: int, rng: np.random.Generator) -> MissionState:
        """Robot i's task ends: the crossing or the search takes effect (if it still can)."""
        tasks = state.tasks
        task = tasks[i]
        state = MissionState(state.time_s, state.robots, state.visited, state.coverage,
                             state.remaining, state.reported, state.lost, state.collapsed,
                             state.comms, tasks[:i] + (None,) + tasks[i + 1:],
                             state.relays, state.relays_left)
        return self.outcome(state, i, task, rng)

    def outcome(self, state: MissionState, i: int, task: Task | None,
                rng: np.random.Generator) -> MissionState:
        """What robot i's ended ``task`` does (if it still can). It reads no robot's
        task, so tasks ending at one instant may all be cleared first (the MDP's step
        does), their outcomes then applied in robot-id order."""
        if task is None or not state.robots[i].status & MOBILE:
            return state
        if task.kind == FRONTIER or task.kind == GUIDED:
            return self.cross(state, i, task.target, task.passage, task.kind == GUIDED, rng)
        if task.kind == SEARCH:
            return self.search(state, i, rng)
        if task.kind == DROP:
            return self.drop_relay(state, i)
        return state

    def next_epoch(self, state: MissionState) -> float:
        """When the next robot becomes free: a task ends or a robot deploys.

        Capped at the time limit; with nothing pending it is one stay from now.
        """
        now = state.time_s
        t = math.inf
        for task in state.tasks:
            if task is not None and task.finish_s < t:
                t = task.finish_s
        if now < self.last_start:  # a robot still to deploy
            for i, r in enumerate(state.robots):
                start = self.start_time[i]
                if now < start < t and r.status & MOBILE:
                    t = start
        if t == math.inf:
            t = now + self.stay_time
        return min(t, self.time_limit)

    def busy_actions(self, state: MissionState) -> dict[int, Action]:
        """The action each robot with a task in progress is carrying out."""
        out = {}
        for i, task in enumerate(state.tasks):
            if task is not None:
                out[i] = task_action(task)
        return out

    # -- reporting, battery, termination -----------------------------------
    def report(self, state: MissionState) -> tuple[MissionState, int]:
        """Hand over artifacts of every robot in radio contact with the base."""
        for r in state.robots:
            if r.unreported:
                break
        else:
            return state, 0
        reach = self.reach(state)
        gained = 0
        robots = list(state.robots)
        for i, r in enumerate(robots):
            if r.unreported and not r.status & FAILED and reach >> r.location & 1:
                gained += r.unreported
                robots[i] = RobotState(r.location, r.status, 0)
        if not gained:
            return state, 0
        return MissionState(state.time_s, tuple(robots), state.visited, state.coverage,
                            state.remaining, state.reported + gained, state.lost,
                            state.collapsed, state.comms, state.tasks, state.relays,
                            state.relays_left), gained

    def apply_battery(self, state: MissionState) -> MissionState:
        """Land every flyer whose flight endurance has run out."""
        if state.time_s < self.first_deadline:
            return state
        robots = None
        for i, deadline in enumerate(self.battery_deadline):
            r = state.robots[i]
            if r.status & MOBILE and state.time_s >= deadline:
                robots = robots or list(state.robots)
                flag = DOCKED if r.location == self.base else FAILED
                lost = 0 if flag == DOCKED else r.unreported
                robots[i] = RobotState(r.location, (r.status & ~MOBILE) | flag,
                                       r.unreported - lost)
                tasks = state.tasks[:i] + (None,) + state.tasks[i + 1:]
                state = state._replace(lost=state.lost + lost, tasks=tasks)
        return state if robots is None else state._replace(robots=tuple(robots))

    # -- failures at a rate (Poisson processes, per second of deployment) ------
    def failure_probability(self, i: int, kind: int, seconds: float) -> float:
        """P(robot i's failure of ``kind`` (MOBILITY_FAILURE / PERCEPTION_FAILURE)
        arrives within ``seconds`` of deployment time): 1 - exp(-rate * seconds)."""
        rate = self.failure_rates[i][kind]
        return -math.expm1(-rate * seconds) if rate > 0 and seconds > 0 else 0.0

    def failure_delay(self, i: int, kind: int, rng: np.random.Generator) -> float:
        """Seconds of deployment until robot i's failure of ``kind`` (inf at rate 0).

        The same law as :meth:`failure_probability`: P(delay <= t) equals it.
        """
        rate = self.failure_rates[i][kind]
        return float(rng.exponential(1.0 / rate)) if rate > 0 else math.inf

    def random_failures(self, state: MissionState, start_s: float, end_s: float,
                        rng: np.random.Generator) -> MissionState:
        """The rate failures arriving between ``start_s`` and ``end_s`` (the MDP's step).

        Each deployed, mobile robot with a rate fails with :meth:`failure_probability`
        over its deployed part of the interval (memoryless, so one draw per interval).
        """
        for i in self.rate_robots:
            r = state.robots[i]
            if not r.status & MOBILE:
                continue
            seconds = end_s - max(start_s, self.start_time[i])
            if seconds <= 0:
                continue
            p = self.failure_probability(i, MOBILITY_FAILURE, seconds)
            if p > 0 and self._below(rng, p):
                state = self.fail_mobility(state, i)
                continue
            p = self.failure_probability(i, PERCEPTION_FAILURE, seconds)
            if p > 0 and r.status & PERCEIVING and self._below(rng, p):
                state = self.fail_perception(state, i)
        return state

    def fail_mobility(self, state: MissionState, i: int) -> MissionState:
        """A mobility failure: robot i is lost with its unreported artifacts."""
        r = state.robots[i]
        if r.status & FAILED:
            return state
        robots = _replace_robot(state.robots, i, RobotState(
            r.location, (r.status & ~MOBILE) | FAILED, 0))
        tasks = state.tasks[:i] + (None,) + state.tasks[i + 1:]  # it stops where it is
        return state._replace(robots=robots, lost=state.lost + r.unreported, tasks=tasks)

    def fail_perception(self, state: MissionState, i: int) -> MissionState:
        """A perception failure: robot i can no longer raise coverage."""
        r = state.robots[i]
        robots = _replace_robot(state.robots, i, RobotState(
            r.location, r.status & ~PERCEIVING, r.unreported))
        return state._replace(robots=robots)

    def explored(self, state: MissionState) -> bool:
        """Every known sector visited and searched."""
        known = self.map.known_mask(state.visited)
        if known & ~state.visited:
            return False
        coverage = state.coverage
        while known:
            low = known & -known
            if coverage[low.bit_length() - 1] < 2:
                return False
            known ^= low
        return True

    def is_terminal(self, state: MissionState) -> bool:
        """Time limit, no mobile robot left, or map explored with nothing to report."""
        if state.time_s >= self.time_limit:
            return True
        for r in state.robots:
            if r.status & MOBILE:
                break
        else:
            return True  # no robot can move again
        if self.explored(state):
            return not any(r.unreported and r.status & MOBILE for r in state.robots)
        return False

    def link_tables(self, state: MissionState) -> tuple[tuple[int, ...], int]:
        """The link tables of the state's comms condition with its dropped relays as
        breadcrumbs: the comms model's own rule for them (on imported worlds the
        testbed's, 2 m per breadcrumb crossed; geometric ones chain them like robots)."""
        if not state.relays:
            return self.comms.tables(state.comms)
        condition = self._relay_conditions.get((state.comms, state.relays),
                                               self._relay_condition, state)
        return self.comms.tables(condition)

    def _relay_condition(self, state: MissionState) -> int:
        """The comms condition of ``state.comms`` with its dropped relays (registered)."""
        factor, cut, _ = self.comms.conditions[state.comms]
        dropped = tuple(k for k in range(self.n_sectors) if state.relays >> k & 1)
        return self.comms.condition(factor, tuple(cut), dropped)

    def reach(self, state: MissionState) -> int:
        """Bitmask of sectors whose radios reach the base, relaying through deployed,
        mobile robots (and the dropped relays, through :meth:`link_tables`)."""
        link_masks, base_mask = self.link_tables(state)
        relays = 0
        now = state.time_s
        start = self.start_time
        for i, r in enumerate(state.robots):
            if r.status & MOBILE and now >= start[i]:
                relays |= 1 << r.location
        return connected_sectors(link_masks, base_mask, relays)

    def home_mask(self, state: MissionState) -> int:
        """Sectors in radio contact with the base whatever the robots do: linked to it
        directly or through dropped relays (the base's range when none is dropped)."""
        return self.link_tables(state)[1]

    # -- relays (breadcrumbs) --------------------------------------------------
    def can_drop(self, state: MissionState, i: int) -> bool:
        """Robot i carries a relay and stands where none is: not the base's sector (the
        base is a radio already) nor one holding a relay."""
        left = state.relays_left
        if not left or not left[i]:
            return False
        loc = state.robots[i].location
        return loc != self.base and not state.relays >> loc & 1

    def drop_relay(self, state: MissionState, i: int) -> MissionState:
        """Robot i leaves a relay in its sector (if it still can): from now on the
        sector holds a radio that links like a standing robot."""
        if not self.can_drop(state, i):
            return state
        left = state.relays_left
        return state._replace(relays=state.relays | 1 << state.robots[i].location,
                              relays_left=left[:i] + (left[i] - 1,) + left[i + 1:])

    def in_comms(self, state: MissionState, sector: int) -> bool:
        """Whether a radio in ``sector`` reaches the base (relays included)."""
        return bool(self.reach(state) >> sector & 1)

    # -- actions -------------------------------------------------------------
    def guided_targets(self, state: MissionState, i: int) -> list[int]:
        """Sectors the supervisor can send robot i to (open neighbours)."""
        loc = state.robots[i].location
        return [j for j, e in self.adjacency[loc] if not state.collapsed >> e & 1]

    def robot_actions(self, state: MissionState, i: int) -> list[Action]:
        """All actions of robot i in ``state``.

        A robot with a task in progress has just that one (it carries on); a robot
        that cannot act has a single stay. Drop-relay comes last, and only where
        :meth:`can_drop` allows it.
        """
        task = state.tasks[i]
        if task is not None:
            return [task_action(task)]
        if not self.is_active(state, i):
            return [STAY_ACTION]
        # An idle robot's actions depend on its sector and the collapsed passages only
        # (memoized; a view with another map must start with an empty memo, see
        # planning.belief). The list may be shared: do not modify it.
        droppable = self.can_drop(state, i)
        key = (i, state.robots[i].location, state.collapsed, droppable)
        actions = self._actions.table.get(key)  # Memo.get spelled out: hot
        if actions is None:
            actions = [FRONTIER_ACTION]
            actions += [Action(GUIDED, j) for j in self.guided_targets(state, i)]
            actions += [SEARCH_ACTION, STAY_ACTION]
            if droppable:
                actions.append(DROP_ACTION)
            self._actions.store(key, actions)
        return actions


_KIND_ACTIONS = (FRONTIER_ACTION, None, SEARCH_ACTION, STAY_ACTION,  # by kind, but guided
                 DROP_ACTION)
_GUIDED_ACTIONS: dict[int, Action] = {}  # target -> Action(GUIDED, target), made once


def task_action(task: Task) -> Action:
    """The action a task carries out (a guided move keeps its target)."""
    if task.kind == GUIDED:
        action = _GUIDED_ACTIONS.get(task.target)
        if action is None:
            action = _GUIDED_ACTIONS[task.target] = Action(GUIDED, task.target)
        return action
    return _KIND_ACTIONS[task.kind]


def _replace_robot(robots: tuple[RobotState, ...], i: int, new: RobotState):
    return robots[:i] + (new,) + robots[i + 1:]


def initial_state(rules: Rules, rng: np.random.Generator | None = None) -> MissionState:
    """The start of a mission: every robot at the base, truth drawn with ``rng``.

    With ``rng`` None, sectors specified by probability start UNKNOWN (a belief).
    """
    scenario = rules.scenario
    remaining = []
    for s in scenario.sectors:
        if s.artifacts is not None:
            remaining.append(s.artifacts)
        elif rng is None:
            remaining.append(UNKNOWN)
        else:
            remaining.append(int(rng.random() < s.artifact_probability))
    robots = tuple(RobotState(rules.base, MOBILE | PERCEIVING, 0) for _ in scenario.robots)
    coverage = [0] * rules.n_sectors
    coverage[rules.base] = 1
    relays = tuple(int(r.capability.param("relays")) for r in scenario.robots)
    return MissionState(time_s=0.0, robots=robots, visited=1 << rules.base,
                        coverage=tuple(coverage), remaining=tuple(remaining), reported=0,
                        lost=0, collapsed=0, comms=0, tasks=(None,) * rules.n_robots,
                        relays_left=relays if any(relays) else ())


def belief_view(rules: Rules, state: MissionState) -> MissionState:
    """What the team knows: hidden artifact counts of probabilistic sectors unknown."""
    remaining = tuple(UNKNOWN if hidden and c < 2 else r for hidden, c, r in
                      zip(rules.hidden_counts, state.coverage, state.remaining))
    return state._replace(remaining=remaining)


def event_time(event, rng: np.random.Generator) -> float:
    """When a scripted event fires: its fixed time, or one drawn from its law."""
    if event.time_dist == "uniform":
        lo, hi = event.time_params
        return float(rng.uniform(lo, hi))
    if event.time_dist == "exponential":
        return float(rng.exponential(event.time_params[0]))
    return float(event.time_s)


def event_robot(rules: Rules, state: MissionState, event,
                rng: np.random.Generator) -> int | None:
    """The robot a robot event strikes, or None when no robot it may name operates.

    A named robot is struck if it is still mobile; ``type`` and ``any`` events pick
    uniformly among the deployed, mobile robots of that type (or of the team), taken
    in id order so that the pick does not depend on the team's listing order.
    """
    if event.robot >= 0:
        return event.robot if state.robots[event.robot].status & MOBILE else None
    robots = rules.scenario.robots
    candidates = [i for i in rules.canonical if rules.is_active(state, i)
                  and (event.any_robot or robots[i].type == event.robot_type)]
    if not candidates:
        return None
    return candidates[int(rng.random() * len(candidates))] if len(candidates) > 1 \
        else candidates[0]


def collapse(state: MissionState, passage: int) -> MissionState:
    """A passage collapses: the edge is removed for good."""
    return state._replace(collapsed=state.collapsed | (1 << passage))

