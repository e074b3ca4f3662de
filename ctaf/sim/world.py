"""The SimPy mission world: robots as processes, actions that take time, timed events.

``sim`` decides *when* things happen: travel and search durations, the queue for
the supervisor (a ``simpy.Resource``), deployments, outages and collapses. Every
*outcome* comes from :class:`ctaf.mission.rules.Rules`, the same code the MDP
model steps.

A policy is asked for an action whenever a robot becomes idle. When a timed event
fires, the policy is notified and robots holding position (``stay``) re-decide at
once. The mission ends at the time limit, when the rules say it is over, or when
every active robot chose to stay with no event left that could change anything
(the team has nothing left it is willing to do).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import simpy

from ctaf.mission.actions import GUIDED, SEARCH, STAY, Action
from ctaf.mission.model import MissionModel
from ctaf.mission.rules import collapse
from ctaf.mission.state import FAILED, MOBILE, MissionState
from ctaf.planning.policy import Policy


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
    log: list[dict] = field(default_factory=list, repr=False)

    def row(self) -> dict:
        d = asdict(self)
        d.pop("log")
        return d


class MissionWorld:
    """One episode of a mission in a SimPy environment.

    Args:
        model: the mission model (its rules decide every outcome).
        policy: the policy asked at each decision epoch.
        rng: the episode's generator (truth draw, outcomes, policy randomness).
        record: keep an event log (time, robot, action, outcome).
    """

    def __init__(self, model: MissionModel, policy: Policy, rng: np.random.Generator,
                 record: bool = False):
        self.model = model
        self.rules = model.rules
        self.policy = policy
        self.rng = rng
        self.record = record
        self.env = simpy.Environment()
        self.supervisor = simpy.Resource(self.env, capacity=model.capacity)
        self.state: MissionState = model.initial_state(rng)
        self.artifacts_total = sum(self.state.remaining)
        self.committed: dict[int, Action] = {}
        self.staying: dict[int, simpy.Process] = {}
        self.pending_events = 0
        self.decisions = 0
        self.supervised = 0
        self.log: list[dict] = []
        self.done = self.env.event()
        self.outage_token = 0

    # -- bookkeeping -----------------------------------------------------------
    def _sync(self) -> MissionState:
        if self.state.time_s != self.env.now:
            self.state = self.state._replace(time_s=self.env.now)
        return self.state

    def _note(self, robot: int, action: str, outcome: str) -> None:
        if self.record:
            rid = self.model.scenario.robots[robot].id if robot >= 0 else "-"
            self.log.append({"t": round(self.env.now, 3), "robot": rid, "action": action,
                             "outcome": outcome})

    def _after_change(self) -> None:
        """Report over comms and check for the end of the mission."""
        self._sync()
        self.state, gained = self.rules.report(self.state)
        if gained:
            self._note(-1, "report", f"+{gained}")
        if not self.done.triggered and self.rules.is_terminal(self.state):
            self.done.succeed("rules")

    def _check_stalled(self) -> None:
        if self.done.triggered or self.pending_events:
            return
        active = [i for i in range(self.model.n_robots)
                  if self.state.robots[i].status & MOBILE]
        if not active or not all(i in self.staying for i in active) or self.committed:
            return
        # the question is whether anyone would act if free: holding is not a task
        state = self._sync()
        free = tuple(None if t is not None and t.kind == STAY else t for t in state.tasks)
        if self.policy.finished(self.model.belief(state._replace(tasks=free))):
            self.done.succeed("nothing left to do")

    # -- processes -------------------------------------------------------------
    def _robot(self, i: int):
        start = self.rules.start_time[i]
        if start > 0:
            yield self.env.timeout(start)
        self.pending_events -= 1 if start > 0 else 0
        self._note(i, "deploy", "ok")
        while not self.done.triggered and self.state.robots[i].status & MOBILE:
            self._sync()
            belief = self.model.belief(self.state)
            action = self.policy.decide(belief, [i], dict(self.committed), self.rng)[i]
            self.decisions += 1
            yield from self._execute(i, action)

    def _execute(self, i: int, action: Action):
        """Carry out one action: the rules start it, SimPy waits, the rules finish it."""
        rules = self.rules
        request = None
        if action.kind == GUIDED:
            self.committed[i] = action
            request = self.supervisor.request()
            yield request
            self.supervised += 1
        self.state = rules.begin(self._sync(), i, action, self.rng)
        task = self.state.tasks[i]
        if task.kind == STAY:
            if request is not None:
                self.supervisor.release(request)
            self.committed.pop(i, None)
            yield from self._stay(i, "hold" if action.kind == STAY else "no target")
            return
        self.committed[i] = action
        yield self.env.timeout(task.finish_s - self.env.now)
        if request is not None:
            self.supervisor.release(request)
        del self.committed[i]
        before = self.state.robots[i]
        self.state = rules.finish(self._sync(), i, self.rng)
        if before.status & MOBILE:
            after = self.state.robots[i]
            if task.kind == SEARCH:
                self._note(i, "search", f"found {after.unreported - before.unreported}")
            else:
                target_id = self.model.scenario.sectors[task.target].id
                name = "guided" if task.kind == GUIDED else "frontier"
                self._note(i, f"{name}->{target_id}",
                           "failed" if after.status & FAILED else "arrived")
        self._after_change()

    def _stay(self, i: int, why: str):
        """Hold position for a stay (a task in the state); an event cuts it short."""
        self.staying[i] = self.env.active_process
        self._check_stalled()
        try:
            yield self.env.timeout(self.state.tasks[i].finish_s - self.env.now)
        except simpy.Interrupt:
            pass
        self.staying.pop(i, None)
        self.state = self.rules.finish(self._sync(), i, self.rng)
        self._note(i, "stay", why)
        self._after_change()

    def _wake_staying(self) -> None:
        for proc in list(self.staying.values()):
            if proc.is_alive and proc is not self.env.active_process:
                proc.interrupt("event")
        self.staying.clear()

    def _event(self, event):
        yield self.env.timeout(event.time_s)
        self.pending_events -= 1
        self._sync()
        kind = event.kind
        rules = self.rules
        if kind == "perception_failure":
            self.state = rules.fail_perception(self.state, event.robot)
        elif kind == "mobility_failure":
            self.state = rules.fail_mobility(self.state, event.robot)
        elif kind == "collapse":
            self.state = collapse(self.state, event.passage)
        elif kind == "comms_outage":
            condition = rules.comms.condition(event.range_factor, event.sectors)
            self.state = self.state._replace(comms=condition)
            self.outage_token += 1
            self.pending_events += 1
            self.env.process(self._outage_end(event.duration_s, self.outage_token))
        robot = self.model.scenario.robots[event.robot].id if event.robot >= 0 else "-"
        self._note(event.robot, f"event:{kind}", robot)
        self.policy.notify(kind, self.model.belief(self.state))
        self._wake_staying()
        self._after_change()

    def _outage_end(self, duration: float, token: int):
        yield self.env.timeout(duration)
        self.pending_events -= 1
        if token == self.outage_token:
            self.state = self._sync()._replace(comms=0)
            self._note(-1, "event:comms_restored", "-")
            self.policy.notify("comms_restored", self.model.belief(self.state))
            self._wake_staying()
            self._after_change()

    def _battery(self, i: int, deadline: float):
        yield self.env.timeout(deadline)
        self.pending_events -= 1
        self.state = self.rules.apply_battery(self._sync())
        self._note(i, "event:battery", "docked" if not self.state.robots[i].status & FAILED
                   else "lost")
        self._wake_staying()
        self._after_change()

    def _time_limit(self):
        yield self.env.timeout(self.rules.time_limit)
        if not self.done.triggered:
            self.done.succeed("time limit")

    # -- run -------------------------------------------------------------------
    def run(self) -> EpisodeResult:
        """Simulate the episode to its end and return its metrics."""
        self.policy.reset(self.model, self.rng)
        for i in range(self.model.n_robots):
            if self.rules.start_time[i] > 0:
                self.pending_events += 1
            self.env.process(self._robot(i))
            deadline = self.rules.battery_deadline[i]
            if np.isfinite(deadline) and deadline < self.rules.time_limit:
                self.pending_events += 1
                self.env.process(self._battery(i, deadline))
        for event in self.model.scenario.events:
            if event.time_s < self.rules.time_limit:
                self.pending_events += 1
                self.env.process(self._event(event))
        self.env.process(self._time_limit())
        reason = self.env.run(until=self.done)
        self._sync()
        self._note(-1, "end", str(reason))
        s = self.state
        return EpisodeResult(reward=s.reported, robot_failures=s.failures,
                             mission_time_s=float(self.env.now),
                             explored_fraction=s.explored_fraction(),
                             found_unreported=s.lost + s.unreported,
                             artifacts_total=int(self.artifacts_total),
                             decisions=self.decisions, supervised_actions=self.supervised,
                             log=self.log)


def run_episode(model: MissionModel, policy: Policy, rng: np.random.Generator,
                record: bool = False) -> EpisodeResult:
    """Run one episode of ``model`` under ``policy``."""
    return MissionWorld(model, policy, rng, record).run()


def write_log(result: EpisodeResult, path: str | Path) -> None:
    """Write an episode's event log as JSONL (one event per line) for replay."""
    with open(path, "w") as fh:
        for entry in result.log:
            fh.write(json.dumps(entry) + "\n")
