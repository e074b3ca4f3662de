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
from scipy.spatial import cKDTree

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
        self._box_index: tuple[cKDTree, float] | None = None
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
        masks = [1 << i for i in range(self.n)]  # radios in one sector always link
        for i, j in self._linked_pairs(factor):
            if i not in cut and j not in cut:
                masks[i] |= 1 << j
                masks[j] |= 1 << i
        for i in cut:
            masks[i] = 0
        base = self.scenario.base_sector
        base_pos = np.asarray(self.scenario.base_position, dtype=float)
        base_mask = 0
        for i in range(self.n):
            if i not in cut and self._linked(base, base_pos, i, self._positions[i], factor):
                base_mask |= 1 << i
        return tuple(masks), base_mask

    def _linked_pairs(self, factor: float) -> list[tuple[int, int]]:
        """Sector pairs ``i < j`` whose radios link, for a range factor."""
        spec = self.scenario.comms
        if spec.model != "geometric":
            return [(i, j) for i in range(self.n) for j in range(i + 1, self.n)
                    if self._linked(i, self._positions[i], j, self._positions[j], factor)]
        # Spatial index: only pairs within range are tested for line of sight.
        pairs = cKDTree(self._positions).query_pairs(spec.range_m * factor, output_type="ndarray")
        if spec.line_of_sight and len(pairs):
            visible = self.line_of_sight_many(self._positions[pairs[:, 0]],
                                              self._positions[pairs[:, 1]])
            pairs = pairs[visible]
        return sorted((int(i), int(j)) for i, j in pairs)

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
        return bool(self.line_of_sight_many(p[None], q[None])[0])

    def line_of_sight_many(self, p: np.ndarray, q: np.ndarray, chunk: int = 2048) -> np.ndarray:
        """Line of sight for segments ``p[k]``-``q[k]``, sampled every ``LOS_STEP_M``.

        A segment has line of sight when each of its sample points lies in some
        sector box (with a 1e-9 tolerance). Per (segment, box) the slab method
        gives the interval of the segment inside the box, turned into the range of
        sample indices it holds; the segment is visible when those ranges cover
        every sample. Only boxes meeting the segment's bounding box are tested.
        """
        visible = np.zeros(len(p), dtype=bool)
        for start in range(0, len(p), chunk):
            part = slice(start, start + chunk)
            visible[part] = self._covered(p[part], q[part])
        return visible

    def _boxes_near(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(segment, box) index pairs where the box meets the segment's bounding box."""
        if self._box_index is None:
            centres = (self._lo + self._hi) / 2.0
            self._box_index = (cKDTree(centres), float(np.linalg.norm(self._hi - self._lo, axis=1).max()) / 2)
        tree, reach = self._box_index
        middle = (p + q) / 2.0
        radius = np.linalg.norm(q - p, axis=1) / 2.0 + reach + 1e-6
        found = tree.query_ball_point(middle, radius)
        seg = np.repeat(np.arange(len(p)), [len(f) for f in found])
        box = np.fromiter((b for f in found for b in f), dtype=int, count=len(seg))
        low, high = np.minimum(p, q)[seg], np.maximum(p, q)[seg]
        meets = np.all((self._lo[box] - 1e-9 <= high) & (self._hi[box] + 1e-9 >= low), axis=1)
        return seg[meets], box[meets]

    def _covered(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        samples = np.maximum(2, np.ceil(np.linalg.norm(q - p, axis=1) / LOS_STEP_M).astype(int) + 1)
        seg, box = self._boxes_near(p, q)
        lo, hi = self._lo - 1e-9, self._hi + 1e-9
        start, delta = p[seg], q[seg] - p[seg]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_a, t_b = (lo[box] - start) / delta, (hi[box] - start) / delta
        flat = delta == 0.0
        inside_flat = (lo[box] <= start) & (start <= hi[box])
        t_a = np.where(flat, np.where(inside_flat, -np.inf, np.inf), t_a)
        t_b = np.where(flat, np.where(inside_flat, np.inf, -np.inf), t_b)
        t_in = np.minimum(t_a, t_b).max(axis=1)
        t_out = np.maximum(t_a, t_b).min(axis=1)
        last = samples[seg] - 1
        first_k = np.maximum(np.ceil(np.clip(t_in, 0.0, 1.0) * last - 1e-12), 0).astype(int)
        last_k = np.minimum(np.floor(np.clip(t_out, -1.0, 2.0) * last + 1e-12), last).astype(int)
        keep = (t_in <= t_out) & (first_k <= last_k) & (t_out >= 0.0) & (t_in <= 1.0)
        return _ranges_cover(seg[keep], first_k[keep], last_k[keep], samples - 1, len(p))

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


def _ranges_cover(group: np.ndarray, first: np.ndarray, last: np.ndarray,
                  end: np.ndarray, groups: int) -> np.ndarray:
    """Per group g, whether its integer ranges [first, last] cover 0..end[g]."""
    covered = np.zeros(groups, dtype=bool)
    if len(group) == 0:
        return covered
    order = np.lexsort((first, group))
    group, first, last = group[order], first[order], last[order]
    span = int(end.max()) + 2
    reach = np.maximum.accumulate(group * span + last + 1) - group * span  # running max per group
    before = np.concatenate(([-1], reach[:-1] - 1))
    head = np.concatenate(([True], group[1:] != group[:-1]))
    before[head] = -1
    gap = first > before + 1
    gapped = np.zeros(groups, dtype=bool)
    np.logical_or.at(gapped, group, gap)
    reached = np.full(groups, -1)
    np.maximum.at(reached, group, reach - 1)
    covered[:] = ~gapped & (reached >= end)
    return covered

