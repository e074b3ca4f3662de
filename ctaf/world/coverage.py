"""Comms coverage as a parameter: fixed relays (breadcrumbs) placed to reach a target.

A target below what the base covers without new relays is reached on a SubT world by
raising the path-loss exponent (``comms.fading_exponent``) instead: a lossier radio,
which shortens the robots' links too.

Coverage is the share of sectors with a link to the base (the paper's V_o over all
sectors), under the scenario's own comms model. A target is reached by adding fixed
relays one at a time (``comms.relays``), on top of any the scenario already has:
each step adds the relay that brings the number of covered sectors closest to
``target * sectors`` (ties go to the lowest sector id), and placement stops when no
relay brings it closer. A relay only helps where its own radio reaches the base, so
the candidates are the covered sectors. The coverage reached is then measured on the
link tables the mission uses, and returned.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ctaf.world.comms import CommsModel
from ctaf.world.scenario import Scenario

MAX_EXPONENT = 64.0  # path-loss exponent cap when shrinking coverage


def coverage_share(scenario: Scenario) -> float:
    """Share of the sectors in radio range of the base (nominal network)."""
    return len(CommsModel(scenario).in_comms_sectors()) / len(scenario.sectors)


def with_coverage(scenario: Scenario, target: float) -> tuple[Scenario, float]:
    """The scenario with relays added to reach ``target`` coverage, and the share reached."""
    comms = CommsModel(scenario)
    goal = target * comms.n
    relays = set(scenario.comms.relays)
    count = comms.coverage(relays)
    if count - goal > 0.5 and scenario.comms.model == "subt":
        lossier = _lossier_for(scenario, goal, count)
        return lossier, coverage_share(lossier)
    while abs(count - goal) > 0.5:
        step = _closest_step(comms, relays, goal, count)
        if step is None:
            break
        relay, count = step
        relays.add(relay)
    placed = replace(scenario, comms=replace(scenario.comms, relays=tuple(sorted(relays))))
    return placed, coverage_share(placed)


def _lossier_for(scenario: Scenario, goal: float, count: int) -> Scenario:
    """The scenario with the path-loss exponent raised until coverage is closest to ``goal``.

    Coverage falls as the exponent rises; bisection finds the smallest exponent at
    which it is at most ``goal`` rounded, and the closer of that and the one just
    below it is kept.
    """
    def variant(exponent: float) -> Scenario:
        return replace(scenario, comms=replace(scenario.comms, fading_exponent=exponent))

    def covered(exponent: float) -> int:
        return CommsModel(variant(exponent)).coverage(set(scenario.comms.relays))

    want = math.floor(goal + 0.5)
    lo, hi = scenario.comms.fading_exponent, scenario.comms.fading_exponent + 1.0
    while covered(hi) > want and hi < MAX_EXPONENT:
        lo, hi = hi, min(MAX_EXPONENT, 2.0 * hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if covered(mid) > want else (lo, mid)
    best = min((hi, lo), key=lambda e: (abs(covered(e) - goal), e))
    return variant(best)


def _closest_step(comms: CommsModel, relays: set[int], goal: float,
                  count: int) -> tuple[int, int] | None:
    """The relay whose addition brings the covered count closest to ``goal``, if any does."""
    covered = comms.in_comms_sectors(comms.condition(relays=tuple(relays)))
    best: tuple[float, int, int] | None = None
    for sector in covered:  # ascending index = ascending sector id
        if sector in relays:
            continue
        new = comms.coverage(relays | {sector})
        gap = abs(new - goal)
        if gap < abs(count - goal) and (best is None or gap < best[0]):
            best = (gap, sector, new)
    return None if best is None else (best[1], best[2])
