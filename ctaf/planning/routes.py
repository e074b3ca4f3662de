"""Best supervised routes over the map the team knows, for the planner.

One max-product Dijkstra serves both the goal options (which follow the route) and
the potential leaf value (which only needs its success probability). A second,
shortest-time Dijkstra gives the leaf the quickest guided way back into radio range.
"""

from __future__ import annotations

import heapq
import math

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
    hit = memo.get(key)
    if hit is not None:
        return hit
    first_of_class = crossing_class(rules, i)
    if first_of_class != i:  # the same crossing table: the same routes
        hit = memo[key] = routes(rules, first_of_class, start, visited, collapsed, min_success)
        return hit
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
    memo[key] = best
    return best


def crossing_class(rules, i: int) -> int:
    """The first robot whose crossing probabilities are robot ``i``'s (``Rules.p_cross``).

    Robots of one class have the same routes: this module's memos compute each once per
    class and file it under every robot that asks, so a team of many robots of few
    types pays one route search per type. Memoized per map.
    """
    classes = rules.memo("crossing_class")
    hit = classes.get(i)
    if hit is None:
        first: dict[tuple, int] = {}
        for j, row in enumerate(rules.p_cross):
            classes[j] = first.setdefault(tuple(row), j)
        hit = classes[i]
    return hit


def reach_probabilities(model, state: MissionState, i: int) -> dict[int, float]:
    """Best supervised success probability from robot ``i``'s sector to each known
    sector it can reach with a positive one (:func:`routes` without a threshold).

    Memoized in ``rules.memo`` (per map); callers must not modify the returned dict.
    """
    rules = model.rules
    memo = rules.memo("reach")
    key = (i, state.robots[i].location, state.visited, state.collapsed)
    hit = memo.get(key)
    if hit is None:
        first_of_class = crossing_class(rules, i)
        class_key = (first_of_class,) + key[1:]
        hit = memo.get(class_key)
        if hit is None:
            table = routes(rules, *class_key, 0.0)
            hit = memo[class_key] = {k: v[0] for k, v in table.items() if v[0] > 0.0}
        memo[key] = hit
    return hit


def guided_time_to(rules, i: int, start: int, visited: int, collapsed: int,
                   targets: int) -> float:
    """Seconds of robot ``i``'s quickest way from ``start`` into a sector of ``targets``
    (a bit mask) when every hop is guided (``Rules.move_time``: travel plus the
    supervisor's command time). Dijkstra over known open passages, expanding visited
    sectors only; ``inf`` when no target is reachable. Memoized in ``rules.memo`` (per
    map).
    """
    memo = rules.memo("guided_time")
    key = (i, start, visited, collapsed, targets)
    hit = memo.get(key)
    if hit is not None:
        return hit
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
    memo[key] = out
    return out
