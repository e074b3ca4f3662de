"""The map G = (V_m, V_tau, E): ground truth on networkx, and belief queries.

The truth graph has one node per sector and one edge per passage (the edge
carries its hazard). The belief is what the team knows: a sector is *known*
once it is visited or adjacent to a visited sector, and a passage is known once
either end is visited (visiting reveals the passages out of a sector and their
hazards). Belief queries work on bitmasks so the mission rules stay fast.
"""

from __future__ import annotations

import copy

from collections import deque

import networkx as nx

from ctaf.memo import Memo
from ctaf.world.scenario import Scenario


class MissionMap:
    """Adjacency of a scenario plus belief queries over visited-sector bitmasks."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.n = len(scenario.sectors)
        adjacency: list[list[tuple[int, int]]] = [[] for _ in range(self.n)]
        for p in scenario.passages:
            adjacency[p.a].append((p.b, p.index))
            adjacency[p.b].append((p.a, p.index))
        self.adjacency: tuple[tuple[tuple[int, int], ...], ...] = tuple(
            tuple(sorted(a)) for a in adjacency)
        self.neighbor_mask = tuple(sum(1 << j for j, _ in a) for a in self.adjacency)
        # known_mask memo; a copy with other adjacency must get a fresh dict
        self._known = Memo(100_000)  # known_mask, keyed by the visited mask

    def with_adjacency(self, adjacency) -> "MissionMap":
        """A copy of this map with other ``adjacency`` (and memos of its own)."""
        view = copy.copy(self)
        view.adjacency = adjacency
        view.neighbor_mask = tuple(sum(1 << j for j, _ in a) for a in adjacency)
        view._known = Memo(100_000)
        return view

    def truth_graph(self) -> nx.Graph:
        """The ground-truth map as a networkx graph (for analysis and drawing)."""
        g = nx.Graph(name=self.scenario.name)
        for s in self.scenario.sectors:
            g.add_node(s.index, id=s.id, terrain=s.terrain, position=s.position)
        for p in self.scenario.passages:
            g.add_edge(p.a, p.b, passage=p.index, length_m=p.length_m,
                       hazard=p.hazard.type, hazard_params=p.hazard.as_dict())
        return g

    def known_mask(self, visited: int) -> int:
        """Bitmask of known sectors: visited ones and their neighbours (memoized)."""
        known = self._known.table.get(visited)  # Memo.get spelled out: hot
        if known is None:
            known = self._known.store(visited, self._known_mask(visited))
        return known

    def _known_mask(self, visited: int) -> int:
        known = visited
        v = visited
        while v:
            low = v & -v
            known |= self.neighbor_mask[low.bit_length() - 1]
            v ^= low
        return known

    def belief_graph(self, visited: int, collapsed: int = 0) -> nx.Graph:
        """The map belief: known sectors and the open passages out of visited ones."""
        g = nx.Graph()
        known = self.known_mask(visited)
        for s in self.scenario.sectors:
            if known >> s.index & 1:
                g.add_node(s.index, id=s.id, visited=bool(visited >> s.index & 1))
        for p in self.scenario.passages:
            if (visited >> p.a & 1 or visited >> p.b & 1) and not collapsed >> p.index & 1:
                g.add_edge(p.a, p.b, passage=p.index, hazard=p.hazard.type)
        return g

    def first_step_toward(self, start: int, goal_mask: int, visited: int,
                          collapsed: int) -> tuple[int, int] | None:
        """First (sector, passage) on a shortest known route from ``start`` to a goal.

        Routes use known open passages only (both ends known, at least one
        visited); only visited sectors are expanded. Returns None if no goal is
        reachable or ``start`` is itself a goal.
        """
        route = self.route_toward(start, goal_mask, visited, collapsed)
        return route[0] if route else None

    def route_toward(self, start: int, goal_mask: int, visited: int,
                     collapsed: int) -> list[tuple[int, int]] | None:
        """The (sector, passage) hops of :meth:`first_step_toward`'s whole route."""
        if goal_mask >> start & 1:
            return None
        parent: dict[int, tuple[int, int]] = {}
        seen = 1 << start
        queue = deque([start])
        while queue:
            u = queue.popleft()
            if not visited >> u & 1:
                continue
            for v, e in self.adjacency[u]:
                if seen >> v & 1 or collapsed >> e & 1:
                    continue
                seen |= 1 << v
                parent[v] = (u, e)
                if goal_mask >> v & 1:
                    route = []
                    node = v
                    while node != start:
                        route.append((node, parent[node][1]))
                        node = parent[node][0]
                    route.reverse()
                    return route
                queue.append(v)
        return None
