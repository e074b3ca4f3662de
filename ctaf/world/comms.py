"""Radio links: range plus line of sight, relays through robots, derived V_o.

Two link models:

* ``geometric`` (hand-written scenarios): two radios link when they are within
  ``range_m`` and the straight segment between them stays inside the union of the
  sectors' free-space boxes (line of sight).
* ``subt`` (imported SubT worlds): the osrf/subt visibility model, and its link
  rule (docs/comms.md). The visibility cost of a hop is the sum of passage
  ``visibility_cost`` along the cheapest path. A route is direct, or crosses fixed
  relays (breadcrumbs, ``comms.relays``); as in the testbed, the route with the
  lowest cost is taken (its cost is that of its costliest hop; ties go to fewer
  breadcrumbs, and the direct route wins a tie). With ``k`` breadcrumbs crossed and
  ``r`` the longest hop, the path-loss exponent is ``fading_exponent + 0.2 * cost``,
  the effective distance ``scale * (r + hop_bonus_m * k)`` and the mean received
  power ``tx - (40 + 10 n log10 d')``. The link exists when the cost is at most
  ``max_visibility_cost``, ``r`` at most ``max_range_m``, and the mean power reaches
  the 50% delivery point of one packet under the testbed's fading
  (:func:`ctaf.world.link.delivery_threshold_dbm`).

Radios sit at sector positions (robots and breadcrumbs at their sector, the base at
its position). A comms *condition* is the nominal network or an outage (range scaled
by a factor, and/or sectors whose radios are cut off), with its set of breadcrumb
sectors; link tables are computed once per condition and cached.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from scipy.spatial import cKDTree

from ctaf.memo import Memo
from ctaf.world.link import delivery_threshold_dbm
from ctaf.world.scenario import Scenario

LOS_STEP_M = 0.25
VISIBILITY_COST_TO_EXPONENT = 0.2  # the testbed's visibility_cost_to_fading_exponent
L0_DB = 40.0  # the testbed's path loss at 1 m


class CommsModel:
    """Link tables for a scenario, per comms condition."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.n = len(scenario.sectors)
        self._positions = np.array([s.position for s in scenario.sectors], dtype=float)
        self._lo = np.array([s.extent[0] for s in scenario.sectors], dtype=float)
        self._hi = np.array([s.extent[1] for s in scenario.sectors], dtype=float)
        fixed = frozenset(scenario.comms.relays)
        self.conditions: list[tuple[float, frozenset[int], frozenset[int]]] = [
            (1.0, frozenset(), fixed)]
        self._tables = Memo(limit=None)  # link tables, keyed by the condition's index
        self._box_index: tuple[cKDTree, float] | None = None
        self._direct = Memo(limit=None)  # geometric direct links, keyed by range factor
        if scenario.comms.model == "subt":
            self._vis_cost = self._visibility_costs()
            self._threshold = delivery_threshold_dbm(
                scenario.comms.noise_floor_dbm, scenario.comms.packet_bytes,
                scenario.comms.fading_variance_db2)

    # -- conditions -------------------------------------------------------
    def condition(self, range_factor: float = 1.0, cut: tuple[int, ...] = (),
                  relays: tuple[int, ...] = ()) -> int:
        """Index of the condition with this range factor, cut-off sectors and relays.

        ``relays`` are breadcrumb sectors besides the scenario's fixed ones.
        """
        key = (float(range_factor), frozenset(cut),
               frozenset(self.scenario.comms.relays) | frozenset(relays))
        if key not in self.conditions:
            self.conditions.append(key)
        return self.conditions.index(key)

    def tables(self, condition: int = 0) -> tuple[tuple[int, ...], int]:
        """Return ``(link_masks, base_mask)`` for a condition.

        ``link_masks[i]`` is the bitmask of sectors whose radios link with a radio
        in sector ``i``; ``base_mask`` the sectors linked directly to the base.
        """
        table = self._tables.table.get(condition)  # Memo.get spelled out: the step's hot path
        if table is None:
            table = self._tables.store(condition, self._compute(condition))
        return table

    def in_comms_sectors(self, condition: int = 0) -> list[int]:
        """The paper's V_o: sectors with a direct link to the base station."""
        _, base_mask = self.tables(condition)
        return [i for i in range(self.n) if base_mask >> i & 1]

    def coverage(self, relays: frozenset[int] | set[int]) -> int:
        """How many sectors link to the base when breadcrumbs stand on ``relays``."""
        return int(self._links_from([self.n], sorted(relays), 1.0)[0, :self.n].sum())

    # -- link tables --------------------------------------------------------
    def _compute(self, condition: int) -> tuple[tuple[int, ...], int]:
        factor, cut, relays = self.conditions[condition]
        linked = self._links_from(list(range(self.n + 1)),
                                  sorted(r for r in relays if r not in cut), factor)
        linked |= linked.T  # ties between breadcrumb routes may break either way
        for i in cut:
            linked[i, :] = linked[:, i] = False
        masks = tuple(_bitmask(linked[i, :self.n]) for i in range(self.n))
        return masks, _bitmask(linked[self.n, :self.n])

    def _radio_positions(self) -> np.ndarray:
        return np.vstack([self._positions, np.asarray(self.scenario.base_position, dtype=float)])

    def _links_from(self, sources: list[int], relays: list[int], factor: float) -> np.ndarray:
        """Bool matrix: radio ``sources[k]`` links with radio ``j`` (the base is radio n)."""
        if self.scenario.comms.model == "geometric":
            return self._geometric_links(sources, relays, factor)
        return self._subt_links(sources, relays, factor)

    # -- geometric model ------------------------------------------------------
    def _geometric_links(self, sources: list[int], relays: list[int], factor: float) -> np.ndarray:
        near = self._geometric_direct(factor)
        out = near[sources]
        if relays:  # breadcrumbs chain like standing robots: hops between relays
            hop = near[np.ix_(relays, relays)]
            closure = hop.copy()
            for k in range(len(relays)):
                closure |= closure[:, [k]] & closure[[k], :]
            reach_relay = (near[np.ix_(sources, relays)].astype(int) @ closure.astype(int)) > 0
            out = out | ((reach_relay.astype(int) @ near[relays].astype(int)) > 0)
        return out

    def _geometric_direct(self, factor: float) -> np.ndarray:
        """Bool matrix of direct links between radios (the base is radio n), per factor.

        A spatial index finds the pairs within range; only those are tested for line
        of sight, all at once.
        """
        return self._direct.get(factor, self._direct_links, factor)

    def _direct_links(self, factor: float) -> np.ndarray:
        spec = self.scenario.comms
        radios = self._radio_positions()
        pairs = cKDTree(radios).query_pairs(spec.range_m * factor, output_type="ndarray")
        if spec.line_of_sight and len(pairs):
            pairs = pairs[self.line_of_sight_many(radios[pairs[:, 0]], radios[pairs[:, 1]])]
        near = np.eye(self.n + 1, dtype=bool)
        near[pairs[:, 0], pairs[:, 1]] = near[pairs[:, 1], pairs[:, 0]] = True
        return near

    # -- SubT model -----------------------------------------------------------
    def _subt_links(self, sources: list[int], relays: list[int], factor: float) -> np.ndarray:
        spec = self.scenario.comms
        cost = self._vis_cost
        pos = self._radio_positions()
        dist = np.linalg.norm(pos[sources][:, None, :] - pos[None, :, :], axis=2)
        best_cost = cost[sources].copy()
        best_hops = np.zeros_like(best_cost)
        best_range = dist.copy()
        if relays:
            self._relay_routes(sources, relays, pos, best_cost, best_hops, best_range)
        power = self.received_power_dbm(best_range / factor, best_cost, best_hops)
        linked = (best_cost <= spec.max_visibility_cost) \
            & (best_range <= spec.max_range_m * factor) & (power >= self._threshold)
        for k, s in enumerate(sources):
            linked[k, s] = True
            if s == self.n:
                linked[k, self.scenario.base_sector] = True  # the base's own tile
            if s == self.scenario.base_sector:
                linked[k, self.n] = True
        return linked

    def _relay_routes(self, sources: list[int], relays: list[int], pos: np.ndarray,
                      best_cost: np.ndarray, best_hops: np.ndarray,
                      best_range: np.ndarray) -> None:
        """Replace direct routes by cheaper routes over breadcrumbs, in place.

        As the testbed's visibility table: a route's cost is its costliest hop,
        ties go to fewer breadcrumbs and the direct route wins a tie.
        """
        cost = self._vis_cost
        r = np.array(relays)
        rel_cost = cost[np.ix_(r, r)].copy()
        rel_range = np.linalg.norm(pos[r][:, None, :] - pos[r][None, :, :], axis=2)
        rel_hops = np.where(np.eye(len(r), dtype=bool), 1.0, 2.0)
        for k in range(len(r)):  # bottleneck closure among breadcrumbs
            c = np.maximum(rel_cost[:, [k]], rel_cost[[k], :])
            h = rel_hops[:, [k]] + rel_hops[[k], :] - 1.0
            d = np.maximum(rel_range[:, [k]], rel_range[[k], :])
            better = (c < rel_cost) | ((c == rel_cost) & (h < rel_hops))
            rel_cost, rel_hops, rel_range = (np.where(better, c, rel_cost),
                                             np.where(better, h, rel_hops),
                                             np.where(better, d, rel_range))
        src_cost = cost[np.ix_(sources, r)]
        src_range = np.linalg.norm(pos[sources][:, None, :] - pos[r][None, :, :], axis=2)
        to_cost = np.full((len(sources), len(r)), math.inf)
        to_hops = np.zeros_like(to_cost)
        to_range = np.zeros_like(to_cost)
        for a in range(len(r)):  # source -> first breadcrumb a -> ... -> breadcrumb b
            c = np.maximum(src_cost[:, [a]], rel_cost[[a], :])
            h = np.broadcast_to(rel_hops[[a], :], c.shape)
            d = np.maximum(src_range[:, [a]], rel_range[[a], :])
            better = (c < to_cost) | ((c == to_cost) & (h < to_hops))
            to_cost, to_hops, to_range = (np.where(better, c, to_cost),
                                          np.where(better, h, to_hops),
                                          np.where(better, d, to_range))
        via_cost = np.full_like(best_cost, math.inf)
        via_hops = np.zeros_like(best_cost)
        via_range = np.zeros_like(best_cost)
        radio_range = np.linalg.norm(pos[r][:, None, :] - pos[None, :, :], axis=2)
        for b in range(len(r)):  # ... -> last breadcrumb b -> destination
            c = np.maximum(to_cost[:, [b]], cost[[r[b]], :])
            h = np.broadcast_to(to_hops[:, [b]], c.shape)
            d = np.maximum(to_range[:, [b]], radio_range[[b], :])
            better = (c < via_cost) | ((c == via_cost) & (h < via_hops))
            via_cost, via_hops, via_range = (np.where(better, c, via_cost),
                                             np.where(better, h, via_hops),
                                             np.where(better, d, via_range))
        use = via_cost < best_cost
        best_cost[use], best_hops[use], best_range[use] = via_cost[use], via_hops[use], \
            via_range[use]

    def received_power_dbm(self, distance_m, visibility_cost, hops):
        """Mean received power of the SubT model (scalars or arrays).

        ``hops`` is the number of breadcrumbs the route crosses.
        """
        spec = self.scenario.comms
        exponent = spec.fading_exponent + VISIBILITY_COST_TO_EXPONENT * np.asarray(visibility_cost)
        effective = np.maximum(1.0, spec.scale * (np.asarray(distance_m)
                                                  + spec.hop_bonus_m * np.asarray(hops)))
        with np.errstate(invalid="ignore"):  # inf cost: no link anyway
            return spec.tx_power_dbm - (L0_DB + 10.0 * exponent * np.log10(effective))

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

    def _visibility_costs(self) -> np.ndarray:
        """Cheapest visibility cost between radios (the base is radio n); inf past the cut-off."""
        adj: list[list[tuple[int, float]]] = [[] for _ in range(self.n)]
        for p in self.scenario.passages:
            adj[p.a].append((p.b, p.visibility_cost))
            adj[p.b].append((p.a, p.visibility_cost))
        limit = self.scenario.comms.max_visibility_cost
        costs = np.full((self.n + 1, self.n + 1), math.inf)
        for src in range(self.n):
            dist = costs[src]
            dist[src] = 0.0
            heap = [(0.0, src)]
            while heap:
                d, u = heapq.heappop(heap)
                if d > dist[u]:
                    continue
                for v, w in adj[u]:
                    nd = d + w
                    if nd <= limit and nd < dist[v]:
                        dist[v] = nd
                        heapq.heappush(heap, (nd, v))
        base = self.scenario.base_sector
        costs[self.n, :] = costs[base, :]
        costs[:, self.n] = costs[:, base]
        costs[self.n, self.n] = 0.0
        return costs


def _bitmask(row: np.ndarray) -> int:
    return int.from_bytes(np.packbits(row, bitorder="little").tobytes(), "little")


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

