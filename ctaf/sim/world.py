"""The SimPy mission world: robots as processes, actions that take time, timed events.

``sim`` decides *when* things happen: travel and search durations, the queue for
the supervisor (a ``simpy.PriorityResource``), deployments, outages, collapses and
failures. Every *outcome* comes from :class:`ctaf.mission.rules.Rules`, the same
code the MDP model steps.

Decisions are joint. A robot that becomes free waits for the instant's decision
epoch, which runs after every other event of that instant: the policy is asked
once for all the robots free then. Guided robots queue for the supervisor by the
value the policy puts on their guidance, not by their place in the team list.
Ties between robots at one instant go by robot id (``Rules.canonical``), and
each robot draws its outcomes from its own stream keyed by its id, so a team
listed in another order runs the same episode.

When an event fires, the policy is notified and robots holding position (``stay``)
re-decide. A robot that loses its mobility stops at once and frees the
supervisor. The mission ends at the time limit, when the rules say it is over, or
when every active robot chose to stay with no event left that could change
anything (the team has nothing left it is willing to do).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import simpy

from ctaf.mission.actions import DROP, FRONTIER, GUIDED, SEARCH, STAY, Action
from ctaf.mission.model import MissionModel
from ctaf.mission.rules import (MOBILITY_FAILURE, PERCEPTION_FAILURE, collapse,
                                event_robot, event_time)
from ctaf.mission.state import FAILED, MOBILE, PERCEIVING, MissionState
from ctaf.planning.policy import Policy, guidance_keys
from ctaf.seeding import stream_rng

LATE = 2  # a SimPy priority that sorts after every normal event of the same instant
# Streams of an episode (ctaf.seeding.stream_rng keys).
POLICY_STREAM, EVENT_STREAM, ROBOT_STREAM, FAILURE_STREAM = 1, 2, 3, 4
_FAILURE_NAMES = {MOBILITY_FAILURE: "mobility", PERCEPTION_FAILURE: "perception"}


@dataclass
class EpisodeResult:
    """One episode's metrics (a result row)."""

    reward: int
    robot_failures: int
    mission_time_s: float
    explored_fraction: float
    found_unreported: int
    artifacts_total: int
    decisions: int
    supervised_actions: int
    events_fired: int = 0
    log: list[dict] = field(default_factory=list, repr=False)

    def row(self) -> dict:
        """The metrics as a dict (the log left out, not copied)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "log"}


class MissionWorld:
    """One episode of a mission in a SimPy environment.

    Args:
        model: the mission model (its rules decide every outcome).
        policy: the policy asked at each decision epoch.
        rng: the episode's generator: it draws the truth, and the streams of the
            policy, the events and each robot derive from its SeedSequence.
        record: keep an event log (time, robot, action, outcome).
    """

    def __init__(self, model: MissionModel, policy: Policy, rng: np.random.Generator,
                 record: bool = False):
        self.model = model
        self.rules = model.rules
        self.policy = policy
        self.record = record
        self.env = simpy.Environment()
        self.supervisor = simpy.PriorityResource(self.env, capacity=model.capacity)
        self.state: MissionState = model.initial_state(rng)
        ids = self.rules.robot_ids
        self.policy_rng = stream_rng(rng, POLICY_STREAM)
        self.event_rng = stream_rng(rng, EVENT_STREAM) if model.scenario.events else None
        self.robot_rng = [stream_rng(rng, ROBOT_STREAM, rid) for rid in ids]
        self.failure_rng = {(i, kind): stream_rng(rng, FAILURE_STREAM, ids[i], kind)
                            for i in self.rules.rate_robots for kind in _FAILURE_NAMES}
        self.artifacts_total = sum(self.state.remaining)
        self.committed: dict[int, Action] = {}
        self.waiting: dict[int, simpy.Event] = {}   # free robots awaiting the epoch
        self.queue_priority: dict[int, tuple] = {}
        self.staying: dict[int, simpy.Process] = {}
        self.processes: dict[int, simpy.Process] = {}
        self.epoch_scheduled = False
        self.pending_events = 0
        self.decisions = 0
        self.supervised = 0
        self.events_fired = 0
        self.log: list[dict] = []
        self.done = self.env.event()
        self.outage_token = 0

    # -- bookkeeping -----------------------------------------------------------
    def _sync(self) -> MissionState:
        if self.state.time_s != self.env.now:
            self.state = self.state._replace(time_s=self.env.now)
        return self.state

    def _note(self, robot: int, action: str, outcome: str, **extra) -> None:
        """Log one entry (time, robot id, action, outcome, and ``extra`` fields)."""
        if self.record:
            rid = self.rules.robot_ids[robot] if robot >= 0 else "-"
            entry = {"t": round(self.env.now, 3), "robot": rid, "action": action,
                     "outcome": outcome}
            entry.update(extra)
            self.log.append(entry)

    def _after_change(self) -> None:
        """Report over comms and check for the end of the mission."""
        self._sync()
        before = self.state
        self.state, gained = self.rules.report(self.state)
        if gained and self.record:
            ids = self.rules.robot_ids
            by = {ids[i]: r.unreported for i, r in enumerate(before.robots)
                  if r.unreported and not self.state.robots[i].unreported}
            self._note(-1, "report", f"+{gained}", by=by, total=self.state.reported)
        if not self.done.triggered and self.rules.is_terminal(self.state):
            self.done.succeed("rules")

    def _check_stalled(self) -> None:
        if self.done.triggered or self.pending_events or self.committed or self.waiting:
            return
        active = [i for i in range(self.model.n_robots)
                  if self.state.robots[i].status & MOBILE]
        if not active or not all(i in self.staying for i in active):
            return
        # the question is whether anyone would act if free: holding is not a task
        state = self._sync()
        free = tuple(None if t is not None and t.kind == STAY else t for t in state.tasks)
        if self.policy.finished(self.model.belief(state._replace(tasks=free))):
            self.done.succeed("nothing left to do")

    # -- decision epochs -------------------------------------------------------
    def _await_decision(self, i: int) -> simpy.Event:
        """Robot i is free: it waits for this instant's (joint) decision epoch."""
        self.waiting[i] = decided = self.env.event()
        if not self.epoch_scheduled:
            self.epoch_scheduled = True
            epoch = self.env.event()
            epoch._ok, epoch._value = True, None  # triggered; fires after this instant
            epoch.callbacks.append(self._decide)
            self.env.schedule(epoch, priority=LATE)
        return decided

    def _decide(self, _epoch) -> None:
        """Ask the policy once for every robot free at this instant."""
        self.epoch_scheduled = False
        if self.done.triggered or not self.waiting:
            return
        idle = [i for i in self.rules.canonical if i in self.waiting]
        belief = self.model.belief(self._sync())
        actions = self.policy.decide(belief, idle, dict(self.committed), self.policy_rng)
        self.decisions += len(idle)
        # guided robots ask for the supervisor in the order it serves them, the others after
        keys = guidance_keys(self.policy, belief, actions, idle)
        self.queue_priority.update(keys)
        queue = sorted(keys, key=keys.__getitem__)
        for i in queue + [i for i in idle if actions[i].kind != GUIDED]:
            self.waiting.pop(i).succeed(actions[i])

    # -- processes -------------------------------------------------------------
    def _robot(self, i: int):
        start = self.rules.start_time[i]
        if start > 0:
            try:
                yield self.env.timeout(start)
            except simpy.Interrupt:  # lost its mobility before its start
                pass
            self.pending_events -= 1
        if not self.state.robots[i].status & MOBILE:
            return  # never deploys
        self._note(i, "deploy", "ok")
        while not self.done.triggered and self.state.robots[i].status & MOBILE:
            try:
                action = yield self._await_decision(i)
                yield from self._execute(i, action)
            except simpy.Interrupt:  # lost mobility: stop where it is
                self._abandon(i)

    def _abandon(self, i: int) -> None:
        """Robot i stopped (lost its mobility): forget its plans and its task."""
        self.waiting.pop(i, None)
        self.committed.pop(i, None)
        self.staying.pop(i, None)
        if self.state.tasks[i] is not None:
            self.state = self.rules.finish(self._sync(), i, self.robot_rng[i])

    def _execute(self, i: int, action: Action):
        """Carry out one action: the rules start it, SimPy waits, the rules finish it."""
        if action.kind != GUIDED:
            yield from self._carry_out(i, action)
            return
        self.committed[i] = action
        with self.supervisor.request(priority=self.queue_priority.pop(i)) as request:
            if not request.triggered:
                self._note(i, "supervisor", "queued", waiting=len(self.supervisor.queue))
            yield request
            self._note(i, "supervisor", "guiding")
            self.supervised += 1
            task = yield from self._carry_out(i, action, stay=False)
        if task.kind == STAY:  # the passage was gone: the supervisor is free again
            self.committed.pop(i, None)
            yield from self._stay(i, "no target")

    def _carry_out(self, i: int, action: Action, stay: bool = True):
        """Begin ``action``, wait for its end, finish it; returns the task (``stay``:
        also hold when it turned out to be a stay)."""
        rng = self.robot_rng[i]
        self.state = self.rules.begin(self._sync(), i, action, rng)
        task = self.state.tasks[i]
        if self.record:
            sectors = self.model.scenario.sectors
            here = sectors[self.state.robots[i].location].id
            self._note(i, "begin", ("stay", "frontier", "guided", "search", "drop-relay")[
                (STAY, FRONTIER, GUIDED, SEARCH, DROP).index(task.kind)], at=here,
                to=sectors[task.target].id if task.target >= 0 else here,
                until=round(task.finish_s, 3))
        if task.kind == STAY:
            if stay:
                self.committed.pop(i, None)
                yield from self._stay(i, "hold" if action.kind == STAY else "no target")
            return task
        self.committed[i] = action
        yield self.env.timeout(task.finish_s - self.env.now)
        del self.committed[i]
        before, before_relays = self.state.robots[i], self.state.relays
        self.state = self.rules.finish(self._sync(), i, rng)
        after = self.state.robots[i]
        if task.kind == SEARCH:
            self._note(i, "search", f"found {after.unreported - before.unreported}")
        elif task.kind == DROP:
            self._note(i, "drop-relay", "placed" if self.state.relays != before_relays
                       else "not placed", at=self.model.scenario.sectors[after.location].id)
        else:
            target_id = self.model.scenario.sectors[task.target].id
            name = "guided" if task.kind == GUIDED else "frontier"
            self._note(i, f"{name}->{target_id}",
                       "failed" if after.status & FAILED else "arrived")
        self._after_change()
        return task

    def _stay(self, i: int, why: str):
        """Hold position for a stay (a task in the state); an event cuts it short."""
        self.staying[i] = self.env.active_process
        self._check_stalled()
        try:
            yield self.env.timeout(self.state.tasks[i].finish_s - self.env.now)
        except simpy.Interrupt:
            pass
        self.staying.pop(i, None)
        self.state = self.rules.finish(self._sync(), i, self.robot_rng[i])
        self._note(i, "stay", why)
        self._after_change()

    def _wake_staying(self) -> None:
        for proc in list(self.staying.values()):
            if proc.is_alive and proc is not self.env.active_process:
                proc.interrupt("event")
        self.staying.clear()

    def _stop_immobile(self) -> None:
        """Interrupt every robot that has just lost its mobility (frees the supervisor)."""
        for i in self.rules.canonical:
            proc = self.processes.get(i)
            if proc is not None and proc.is_alive and not self.state.robots[i].status & MOBILE \
                    and proc is not self.env.active_process and i not in self.staying:
                proc.interrupt("immobile")

    def _react(self, kind: str) -> None:
        """After an event: stop lost robots, tell the policy, wake the holding ones."""
        self._stop_immobile()
        self.policy.notify(kind, self.model.belief(self.state))
        self._wake_staying()
        self._after_change()

    def _event(self, event, time_s: float):
        yield self.env.timeout(time_s)
        self.pending_events -= 1
        self._sync()
        kind = event.kind
        rules = self.rules
        robot = -1
        if kind in ("perception_failure", "mobility_failure"):
            robot = event_robot(rules, self.state, event, self.event_rng)
            if robot is None:
                self._note(-1, f"event:{kind}", "no robot it names operates")
                return
            fail = rules.fail_perception if kind == "perception_failure" else rules.fail_mobility
            self.state = fail(self.state, robot)
        elif kind == "collapse":
            self.state = collapse(self.state, event.passage)
        elif kind == "comms_outage":
            condition = rules.comms.condition(event.range_factor, event.sectors)
            self.state = self.state._replace(comms=condition)
            self.outage_token += 1
            self.pending_events += 1
            self.env.process(self._outage_end(event.duration_s, self.outage_token))
        self.events_fired += 1
        sectors = self.model.scenario.sectors
        details = {}
        if kind == "comms_outage":
            details = {"range_factor": event.range_factor, "duration_s": event.duration_s,
                       "sectors": [sectors[k].id for k in event.sectors]}
        elif kind == "collapse":
            a, b = rules.passage_ends[event.passage]
            details = {"passage": [sectors[a].id, sectors[b].id]}
        self._note(robot, f"event:{kind}", rules.robot_ids[robot] if robot >= 0 else "-",
                   **details)
        self._react(kind)

    def _outage_end(self, duration: float, token: int):
        yield self.env.timeout(duration)
        self.pending_events -= 1
        if token == self.outage_token:
            self.state = self._sync()._replace(comms=0)
            self._note(-1, "event:comms_restored", "-")
            self._react("comms_restored")

    def _rate_failure(self, i: int, kind: int):
        """Robot i's failure of ``kind`` at its rate: a Poisson arrival (the first counts)."""
        rules = self.rules
        at = rules.start_time[i] + rules.failure_delay(i, kind, self.failure_rng[(i, kind)])
        if at >= rules.time_limit:
            return
        yield self.env.timeout(at)
        robot = self._sync().robots[i]
        if not robot.status & MOBILE or kind == PERCEPTION_FAILURE \
                and not robot.status & PERCEIVING:
            return
        if kind == MOBILITY_FAILURE:
            self.state = rules.fail_mobility(self.state, i)
        else:
            self.state = rules.fail_perception(self.state, i)
        name = f"{_FAILURE_NAMES[kind]}_failure"
        self.events_fired += 1
        self._note(i, f"rate:{name}", rules.robot_ids[i])
        self._react(name)

    def _battery(self, i: int, deadline: float):
        yield self.env.timeout(deadline)
        self.pending_events -= 1
        self.state = self.rules.apply_battery(self._sync())
        self._note(i, "event:battery", "docked" if not self.state.robots[i].status & FAILED
                   else "lost")
        self._stop_immobile()
        self._wake_staying()
        self._after_change()

    def _time_limit(self):
        yield self.env.timeout(self.rules.time_limit)
        if not self.done.triggered:
            self.done.succeed("time limit")

    # -- run -------------------------------------------------------------------
    def run(self) -> EpisodeResult:
        """Simulate the episode to its end and return its metrics."""
        rules = self.rules
        scenario = self.model.scenario
        self._note(-1, "episode", scenario.name, scenario=scenario.source, policy=self.policy.name,
                   robots={r.id: r.type for r in scenario.robots})
        self.policy.reset(self.model, self.policy_rng)
        for event in self.model.scenario.events:  # canonically sorted by the loader
            time_s = event_time(event, self.event_rng)
            if time_s < rules.time_limit:
                self.pending_events += 1
                self.env.process(self._event(event, time_s))
        for i in rules.canonical:
            if rules.start_time[i] > 0:
                self.pending_events += 1
            self.processes[i] = self.env.process(self._robot(i))
            deadline = rules.battery_deadline[i]
            if np.isfinite(deadline) and deadline < rules.time_limit:
                self.pending_events += 1
                self.env.process(self._battery(i, deadline))
        for i in rules.rate_robots:
            for kind in _FAILURE_NAMES:
                if rules.failure_rates[i][kind] > 0:
                    self.env.process(self._rate_failure(i, kind))
        self.env.process(self._time_limit())
        reason = self.env.run(until=self.done)
        self._sync()
        s = self.state
        self._note(-1, "end", str(reason), reward=s.reported, failures=s.failures)
        return EpisodeResult(reward=s.reported, robot_failures=s.failures,
                             mission_time_s=float(self.env.now),
                             explored_fraction=s.explored_fraction(),
                             found_unreported=s.lost + s.unreported,
                             artifacts_total=int(self.artifacts_total),
                             decisions=self.decisions, supervised_actions=self.supervised,
                             events_fired=self.events_fired, log=self.log)


def run_episode(model: MissionModel, policy: Policy, rng: np.random.Generator,
                record: bool = False) -> EpisodeResult:
    """Run one episode of ``model`` under ``policy``."""
    return MissionWorld(model, policy, rng, record).run()


def write_log(result: EpisodeResult, path: str | Path) -> None:
    """Write an episode's event log as JSONL (one event per line) for replay."""
    with open(path, "w") as fh:
        for entry in result.log:
            fh.write(json.dumps(entry) + "\n")
