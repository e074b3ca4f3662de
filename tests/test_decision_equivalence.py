"""The planner's decisions are unchanged by refactors: event-log digests of a few mcts
episodes against digests recorded at a revision before the refactor
(tests/data/decision_digests.json, written by benchmarks/decision_equivalence.py, which
compares 200 + 24 episodes). A change of the rules or of the calibration changes the
decisions legitimately: then record the digests again from that revision."""

from __future__ import annotations

import importlib.util
import json

import pytest
from conftest import REPO

from ctaf.world.scenario import load_scenario

DIGESTS = json.loads((REPO / "tests/data/decision_digests.json").read_text())


def _harness():
    spec = importlib.util.spec_from_file_location(
        "decision_equivalence", REPO / "benchmarks/decision_equivalence.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_urban_decisions_match_the_base_revision():
    got = _harness().episode_digests(load_scenario("urban"), len(DIGESTS["urban"]),
                                     DIGESTS["seed"])
    assert got == DIGESTS["urban"]


@pytest.mark.slow
def test_final_event_07_decisions_match_the_base_revision(subt_worlds):
    harness = _harness()
    scenario = harness.fe07_scenario(subt_worlds / "final_event/07/final_event_07.dot")
    got = harness.episode_digests(scenario, len(DIGESTS["final_event_07"]), DIGESTS["seed"])
    assert got == DIGESTS["final_event_07"]
