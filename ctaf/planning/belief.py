"""The planner's world: the mission model restricted to the map known at the root.

The mission rules (:class:`ctaf.mission.rules.Rules`) hold the *true* adjacency.
A planner that simulated a robot entering a frontier sector with those rules would
see the true passages beyond it, knowledge the team does not have: a leak.

Our stated choice (docs/planner.md): the planner samples the *same* rules, on a
shallow copy whose adjacency keeps only the passages known at the root, i.e. the
passages incident to a visited sector. Frontier sectors (known, unvisited) are
reachable and hold artifacts drawn lazily from their prior, but reveal nothing
beyond them in simulation (pessimistic about unexplored structure). The receding
horizon re-plans as soon as real exploration reveals more. No rule is rewritten:
only the map tables the rules read are narrowed.

What lies past the frontier is valued, not simulated: :class:`FrontierPrior` gives the
planner a reward for reaching an unexplored sector (``DPWConfig.frontier_value``, or
for large teams :func:`frontier_value_from_count`). For large teams the announced
count can also price a robot (:func:`future_per_robot`).
"""

from __future__ import annotations

import copy

from ctaf.memo import Memo
from ctaf.mission.model import MissionModel
from ctaf.mission.state import MOBILE, MissionState
from ctaf.planning.protocols import ModelWrapper


def known_adjacency(model: MissionModel, visited: int):
    """Adjacency tuples keeping only passages with at least one visited end."""
    adjacency = model.rules.adjacency
    return tuple(
        tuple((j, e) for j, e in adjacency[u] if visited >> u & 1 or visited >> j & 1)
        for u in range(len(adjacency)))


def restricted_model(model: MissionModel, visited: int) -> MissionModel:
    """A view of ``model`` whose rules only know passages incident to ``visited``.

    Args:
        model: the full mission model (truth adjacency).
        visited: bitmask of sectors visited at the planning root.

    Returns:
        A shallow copy sharing every table with ``model`` except the adjacency.
    """
    adjacency = known_adjacency(model, visited)
    rules = copy.copy(model.rules)
    rules.map = model.rules.map.with_adjacency(adjacency)  # with memos of its own
    rules.fresh_memos()
    rules.adjacency = adjacency
    view = copy.copy(model)
    view.rules = rules
    return view


class BeliefModels:
    """Cache of restricted models, one per visited mask, for one base model."""

    def __init__(self, model: MissionModel, restrict: bool = True):
        self.model = model
        self.restrict = restrict
        self._views = Memo()  # keyed by the visited mask

    def __call__(self, visited: int) -> MissionModel:
        if not self.restrict:
            return self.model
        return self._views.get(visited, restricted_model, self.model, visited)


class FrontierPrior(ModelWrapper):
    """A generative model that also pays ``value`` per robot reaching a new sector.

    Reaching a frontier sector reveals its passages, and what lies past them is
    unknown to the belief; the prior values that at ``value`` per robot arriving in a
    sector no robot had visited, paid in the step of the arrival: each robot there
    can push on past it (two arriving together are paid twice; counting sectors
    instead measured worse, docs/planner-history.md). With ``safe_entry`` it pays only a
    robot that could have entered the sector on its own with at least that success
    (:meth:`safe_for`), so the prior never pays a robot to gamble on a risky
    crossing. The bonus depends on the step's outcome only, so draw-trie replay stays
    exact. Everything else is the wrapped model's; the mission's own reward is
    unchanged outside the planner.
    """

    def __init__(self, model, value: float, safe_entry: float = 0.0):
        super().__init__(model)
        self.value = value
        self.safe_entry = safe_entry
        self._safe = Memo()  # keyed (robot, sector): the map is the wrapped model's

    def __getattr__(self, name):
        if name == "unwrapped":  # not set yet (a copy being built)
            raise AttributeError(name)
        return getattr(self.unwrapped, name)

    def step(self, state, action, rng):
        sp, r, info = self.unwrapped.step(state, action, rng)
        new = sp.visited & ~state.visited
        if new:  # per robot arriving where no robot had been (and entering it safely)
            safe = self.safe_for if self.safe_entry else None
            r += self.value * sum(1 for i, rb in enumerate(sp.robots)
                                  if new >> rb.location & 1
                                  and (safe is None or safe(i, rb.location)))
        return sp, r, info

    def safe_for(self, i: int, k: int) -> bool:
        """Whether robot ``i`` has a passage into sector ``k``, among those the wrapped
        model knows, at least ``safe_entry`` safe on its own."""
        return self._safe.get((i, k), self._safe_entry, i, k)

    def _safe_entry(self, i: int, k: int) -> bool:
        p = self.rules.p_cross[i]
        return any(p[e][0] >= self.safe_entry for _, e in self.rules.adjacency[k])


def unlocated_per_frontier(model: MissionModel, state: MissionState) -> float:
    """The artifacts the scenario announces but the team has not located, per frontier
    sector: (announced - reported - carried - expected in known sectors) / #frontiers.

    The announced count is the scenario's total (SubT announced each course's count).
    0 when there is no frontier or nothing is left unlocated.
    """
    rules = model.rules
    known = rules.map.known_mask(state.visited)
    frontier = bin(known & ~state.visited).count("1")
    if not frontier:
        return 0.0
    located = state.reported + sum(r.unreported for r in state.robots)
    for k in range(rules.n_sectors):
        if known >> k & 1:
            located += rules.expected_hidden(state, k)
    return max(0.0, announced_artifacts(model) - located) / frontier


def frontier_value_from_count(model: MissionModel, state: MissionState) -> float:
    """The frontier prior from the announced count: :func:`unlocated_per_frontier`,
    faded linearly by the fraction of mission time left (as :func:`future_per_robot`).

    Late in a mission a sector first reached leads to little that can still be found
    and brought home; unfaded, the prior drew carriers out to the frontier instead
    (final_event_07, docs/planner-history.md).
    """
    limit = model.rules.time_limit
    left = max(0.0, limit - state.time_s)
    return unlocated_per_frontier(model, state) * (left / limit)


def announced_artifacts(model: MissionModel) -> float:
    """The artifacts the scenario announces (SubT announced each course's count)."""
    return sum(value for value, _ in model.rules.artifact_prior)


def future_per_robot(model: MissionModel, state: MissionState) -> float:
    """What one operational robot is still worth to the team, from the announced count.

    The announced artifacts neither reported nor carried, shared among the robots
    that can still move, faded linearly by the fraction of mission time left: early
    on a lost robot forfeits its share of the course, near the end almost nothing.
    0 when no robot can move or no time is left.
    """
    mobile = sum(1 for r in state.robots if r.status & MOBILE)
    limit = model.rules.time_limit
    if not mobile or state.time_s >= limit:
        return 0.0
    carried = sum(r.unreported for r in state.robots)
    left = max(0.0, announced_artifacts(model) - state.reported - carried)
    return left / mobile * (limit - state.time_s) / limit
