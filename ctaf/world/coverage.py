"""Comms coverage as a parameter: fixed relays (breadcrumbs) placed to reach a target.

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

from dataclasses import replace

from ctaf.world.comms import CommsModel
from ctaf.world.scenario import Scenario


def coverage_share(scenario: Scenario) -> float:
    """Share of the sectors in radio range of the base (nominal network)."""
    return len(CommsModel(scenario).in_comms_sectors()) / len(scenario.sectors)


def with_coverage(scenario: Scenario, target: float) -> tuple[Scenario, float]:
    """The scenario with relays added to reach ``target`` coverage, and the share reached."""
    comms = CommsModel(scenario)
    goal = target * comms.n
    relays = set(scenario.comms.relays)
    count = comms.coverage(relays)
    while abs(count - goal) > 0.5:
        step = _closest_step(comms, relays, goal, count)
        if step is None:
            break
        relay, count = step
        relays.add(relay)
    placed = replace(scenario, comms=replace(scenario.comms, relays=tuple(sorted(relays))))
    return placed, coverage_share(placed)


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
