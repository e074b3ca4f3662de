"""Radio links: range plus line of sight, relays through robots, derived V_o.

Two link models:

* ``geometric`` (hand-written scenarios): two radios link when they are within
  ``range_m`` and the straight segment between them stays inside the union of the
  sectors' free-space boxes (line of sight).
* ``subt`` (imported SubT worlds): the osrf/subt visibility model. The visibility
  cost is the sum of passage ``visibility_cost`` along the cheapest path; the
  path-loss exponent is ``1.5 + 0.2 * cost`` and the effective distance is
  ``scale * (distance + hop_bonus_m * hops)``. A link exists when the received
  power ``tx - (40 + 10 n log10 d')`` clears the noise floor, the cost is at most
  ``max_visibility_cost`` and the distance at most ``max_range_m``. We use the
  mean received power (no fading draw), so links are deterministic.

Radios sit at sector positions (robots at their sector, the base at its position).
A comms *condition* is the nominal network or an outage (range scaled by a factor,
and/or sectors whose radios are cut off); link tables are computed once per
condition and cached.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ctaf.world.scenario import Scenario

LOS_STEP_M = 0.25


class CommsModel:
    """Link tables for a scenario, per comms condition."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.n = len(scenario.sectors)
        self._positions = np.array([s.position for s in scenario.sectors], dtype=float)
        self._lo = np.array([s.extent[0] for s in scenario.sectors], dtype=float)
        self._hi = np.array([s.extent[1] for s in scenario.sectors], dtype=float)
        self.conditions: list[tuple[float, frozenset[int]]] = [(1.0, frozenset())]
        self._tables: dict[int, tuple[tuple[int, ...], int]] = {}
        if scenario.comms.model == "subt":
            self._vis_cost, self._hops = self._visibility_costs()

    # -- conditions -------------------------------------------------------
    def condition(self, range_factor: float = 1.0, cut: tuple[int, ...] = ()) -> int:
        """Index of the condition with this range factor and cut-off sectors."""
        key = (float(range_factor), frozenset(cut))
        if key not in self.conditions:
            self.conditions.append(key)
        return self.conditions.index(key)

    def tables(self, condition: int = 0) -> tuple[tuple[int, ...], int]:
        """Return ``(link_masks, base_mask)`` for a condition.

        ``link_masks[i]`` is the bitmask of sectors whose radios link with a radio
        in sector ``i``; ``base_mask`` the sectors linked directly to the base.
        """
        table = self._tables.get(condition)
        if table is None:
            table = self._tables[condition] = self._compute(condition)
        return table

    def in_comms_sectors(self, condition: int = 0) -> list[int]:
        """The paper's V_o: sectors with a direct link to the base station."""
        _, base_mask = self.tables(condition)
        return [i for i in range(self.n) if base_mask >> i & 1]

    # -- link tests ---------------------------------------------------------
    def _compute(self, condition: int) -> tuple[tuple[int, ...], int]:
        factor, cut = self.conditions[condition]
        masks = [0] * self.n
        for i in range(self.n):
            if i in cut:
                continue
            for j in range(i + 1, self.n):
                if j in cut:
                    continue
                if self._linked(i, self._positions[i], j, self._positions[j], factor):
                    masks[i] |= 1 << j
                    masks[j] |= 1 << i
            masks[i] |= 1 << i  # radios in the same sector always link
        base = self.scenario.base_sector
        base_pos = np.asarray(self.scenario.base_position, dtype=float)
        base_mask = 0
        for i in range(self.n):
            if i not in cut and self._linked(base, base_pos, i, self._positions[i], factor):
                base_mask |= 1 << i
        return tuple(masks), base_mask

    def _linked(self, i: int, pi: np.ndarray, j: int, pj: np.ndarray, factor: float) -> bool:
        spec = self.scenario.comms
        distance = float(np.linalg.norm(pi - pj))
        if spec.model == "geometric":
            if distance > spec.range_m * factor:
                return False
            return not spec.line_of_sight or self.line_of_sight(pi, pj)
        if i == j:
            return True
        cost = self._vis_cost[i][j]
        if cost > spec.max_visibility_cost or distance > spec.max_range_m * factor:
            return False
        return self.received_power_dbm(distance / factor, cost, self._hops[i][j]) \
            >= spec.noise_floor_dbm

    def received_power_dbm(self, distance_m: float, visibility_cost: float, hops: int) -> float:
        """Mean received power of the SubT model for one link."""
        spec = self.scenario.comms
        exponent = 1.5 + 0.2 * visibility_cost
        effective = max(1.0, spec.scale * (distance_m + spec.hop_bonus_m * hops))
        return spec.tx_power_dbm - (40.0 + 10.0 * exponent * math.log10(effective))

    def line_of_sight(self, p: np.ndarray, q: np.ndarray) -> bool:
        """Whether segment p-q stays within the union of sector free-space boxes."""
        length = float(np.linalg.norm(q - p))
        n = max(2, int(math.ceil(length / LOS_STEP_M)) + 1)
        points = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
        inside = np.all((points[:, None, :] >= self._lo[None] - 1e-9)
                        & (points[:, None, :] <= self._hi[None] + 1e-9), axis=2)
        return bool(np.all(inside.any(axis=1)))

    def _visibility_costs(self) -> tuple[list[list[float]], list[list[int]]]:
        adj: list[list[tuple[int, float]]] = [[] for _ in range(self.n)]
        for p in self.scenario.passages:
            adj[p.a].append((p.b, p.visibility_cost))
            adj[p.b].append((p.a, p.visibility_cost))
        limit = self.scenario.comms.max_visibility_cost
        costs, hops = [], []
        for src in range(self.n):
            dist = [math.inf] * self.n
            hop = [0] * self.n
            dist[src] = 0.0
            heap = [(0.0, 0, src)]
            while heap:
                d, h, u = heapq.heappop(heap)
                if d > dist[u] or d > limit:
                    continue
                for v, w in adj[u]:
                    nd = d + w
                    if nd < dist[v] or (nd == dist[v] and h + 1 < hop[v]):
                        dist[v], hop[v] = nd, h + 1
                        heapq.heappush(heap, (nd, h + 1, v))
            costs.append(dist)
            hops.append(hop)
        return costs, hops


def connected_sectors(link_masks: tuple[int, ...], base_mask: int, relay_sectors: int) -> int:
    """Sectors whose radios reach the base, relaying through robots.

    Args:
        link_masks: per-sector link bitmasks of the current condition.
        base_mask: sectors linked directly to the base.
        relay_sectors: bitmask of sectors holding an operational robot.

    Returns:
        Bitmask of sectors from which a radio reaches the base, directly or through
        a chain of operational robots.
    """
    reach = base_mask
    frontier = base_mask & relay_sectors
    expanded = 0
    while frontier:
        low = frontier & -frontier
        i = low.bit_length() - 1
        frontier &= frontier - 1
        expanded |= low
        new = link_masks[i] & ~reach
        reach |= link_masks[i]
        frontier |= new & relay_sectors & ~expanded
    return reach
