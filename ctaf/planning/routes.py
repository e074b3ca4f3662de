"""Best supervised routes over the map the team knows, for the planner.

One max-product Dijkstra serves both the goal options (which follow the route) and
the potential leaf value (which only needs its success probability). A second,
shortest-time Dijkstra gives the leaf the quickest guided way back into radio range.
"""

from __future__ import annotations

import heapq
import math

from ctaf.memo import MISSING
from ctaf.mission.state import MissionState


def routes(rules, i: int, start: int, visited: int, collapsed: int,
           min_success: float) -> dict[int, tuple[float, int, int, int]]:
    """Best supervised routes of robot ``i``: target -> (p, hops, first sector, passage).

    A max-product Dijkstra over known open passages whose supervised success is at
    least ``min_success``, expanding visited sectors only (as the rules do). Ties in
    probability go to fewer hops. Memoized in ``rules.memo`` (per map); callers must
    not modify the returned dict.
    """
    memo = rules.memo("routes")
    key = (i, start, visited, collapsed, min_success)
    hit = memo.table.get(key, MISSING)
    if hit is MISSING:
        first_of_class = crossing_class(rules, i)
        if first_of_class != i:  # the same crossing table: the same routes
            hit = routes(rules, first_of_class, start, visited, collapsed, min_success)
        else:
            hit = _routes(rules, i, start, visited, collapsed, min_success)
        memo.store(key, hit)
    return hit


def _routes(rules, i: int, start: int, visited: int, collapsed: int,
            min_success: float) -> dict[int, tuple[float, int, int, int]]:
    p_cross = rules.p_cross[i]
    best = {start: (1.0, 0, -1, -1)}
    heap = [(-1.0, 0, start)]
    done = set()
    while heap:
        neg, hops, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if not visited >> u & 1:
            continue
        pu = -neg
        first = best[u]
        for v, e in rules.adjacency[u]:
            if collapsed >> e & 1 or v in done:
                continue
            p = p_cross[e][1]
            if p < min_success:
                continue
            pv = pu * p
            old = best.get(v)
            if old is None or pv > old[0] or (pv == old[0] and hops + 1 < old[1]):
                hop = (v, e) if u == start else (first[2], first[3])
                best[v] = (pv, hops + 1, hop[0], hop[1])
                heapq.heappush(heap, (-pv, hops + 1, v))
    return best


def crossing_class(rules, i: int) -> int:
    """The first robot whose crossing probabilities are robot ``i``'s (``Rules.p_cross``).

    Robots of one class have the same routes: this module's memos compute each once per
    class and file it under every robot that asks, so a team of many robots of few
    types pays one route search per type. Memoized per map.
    """
    classes = rules.memo("crossing_class")
    hit = classes.table.get(i, MISSING)
    if hit is MISSING:  # key: the robot's index; all robots are filed at once
        first: dict[tuple, int] = {}
        for j, row in enumerate(rules.p_cross):
            classes.store(j, first.setdefault(tuple(row), j))
        hit = classes.table[i]
    return hit


def reach_probabilities(model, state: MissionState, i: int) -> dict[int, float]:
    """Best supervised success probability from robot ``i``'s sector to each known
    sector it can reach with a positive one (:func:`routes` without a threshold).

    Memoized in ``rules.memo`` (per map); callers must not modify the returned dict.
    """
    rules = model.rules
    key = (i, state.robots[i].location, state.visited, state.collapsed)
    memo = rules.memo("reach")
    hit = memo.table.get(key, MISSING)
    if hit is MISSING:  # robots of one crossing class share one table
        class_key = (crossing_class(rules, i),) + key[1:]
        hit = memo.store(key, memo.get(class_key, _reach, rules, class_key))
    return hit


def _reach(rules, key: tuple) -> dict[int, float]:
    return {k: v[0] for k, v in routes(rules, *key, 0.0).items() if v[0] > 0.0}


def guided_time_to(rules, i: int, start: int, visited: int, collapsed: int,
                   targets: int) -> float:
    """Seconds of robot ``i``'s quickest way from ``start`` into a sector of ``targets``
    (a bit mask) when every hop is guided (``Rules.move_time``: travel plus the
    supervisor's command time). Dijkstra over known open passages, expanding visited
    sectors only; ``inf`` when no target is reachable. Memoized in ``rules.memo`` (per
    map).
    """
    return rules.memo("guided_time").get((i, start, visited, collapsed, targets),
                                         _guided_time, rules, i, start, visited, collapsed,
                                         targets)


def _guided_time(rules, i: int, start: int, visited: int, collapsed: int,
                 targets: int) -> float:
    move_time = rules.move_time
    best = {start: 0.0}
    heap = [(0.0, start)]
    out = math.inf
    while heap:
        t, u = heapq.heappop(heap)
        if t > best[u]:
            continue
        if targets >> u & 1:
            out = t
            break
        if not visited >> u & 1:
            continue
        for v, e in rules.adjacency[u]:
            if collapsed >> e & 1:
                continue
            tv = t + move_time(i, e, True)
            if tv < best.get(v, math.inf):
                best[v] = tv
                heapq.heappush(heap, (tv, v))
    return out
