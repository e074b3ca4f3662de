"""Episodes whose results and logs must not move when no robot carries relays.

``python tests/k0_baseline.py`` (run with a checkout of main without relays on
``PYTHONPATH``; recorded on 02eef02, after the SubT link model changed; last
re-recorded on 18 Dec with relays = 0 after legged x slope was calibrated: the
urban rows stayed identical, 4 of the 10 tunnel_qual_ign episodes moved) recorded
``tests/fixtures/relays_k0.json``; ``test_relays.py`` reruns the same
episodes with the current code and compares them field for field, the SHA-256 of
each episode's event log and the results store's run fingerprint included.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

FIXTURE = Path(__file__).parent / "fixtures" / "relays_k0.json"
POLICIES = ("naive", "supervision", "random", "mcts")
URBAN_EPISODES = 4
TUNNEL_EPISODES = {"naive": 3, "supervision": 3, "random": 3, "mcts": 1}


def tunnel_scenario(worlds: Path):
    """tunnel_qual_ign with the 7-robot team, imported afresh from the shared data."""
    from ctaf.world.scenario import parse_scenario
    from ctaf.world.subt import import_subt
    dot = worlds / "tunnel_qual_ign.dot"
    data, _ = import_subt(dot, team="legged:4,wheeled:2,flying:1")
    return parse_scenario(data, "tunnel_qual_ign")


def episode_record(scenario, policy: str, index: int) -> dict:
    """One episode's result row, its log's digest and the store's run fingerprint."""
    from ctaf.experiments.runner import _model_for, run_fingerprint
    from ctaf.planning.registry import make_policy
    from ctaf.seeding import episode_rng
    from ctaf.sim.world import run_episode
    model = _model_for(scenario, None, False, 0, None)
    result = run_episode(model, make_policy(policy), episode_rng(0, index), record=True)
    # the episode entry names the scenario's file, which depends on the checkout
    entries = [{k: v for k, v in e.items() if k != "scenario"} for e in result.log]
    log = "\n".join(json.dumps(entry) for entry in entries)
    return {"policy": policy, "index": index, **result.row(),
            "log_sha256": hashlib.sha256(log.encode()).hexdigest(),
            "run": run_fingerprint(scenario, policy, (), None, False)}


def records(worlds: Path) -> dict[str, list[dict]]:
    """Every baseline episode, by world."""
    from ctaf.world.scenario import load_scenario
    urban = load_scenario("urban")
    tunnel = tunnel_scenario(worlds)
    return {"urban": [episode_record(urban, p, k) for p in POLICIES
                      for k in range(URBAN_EPISODES)],
            "tunnel_qual_ign": [episode_record(tunnel, p, k) for p in POLICIES
                                for k in range(TUNNEL_EPISODES[p])]}


if __name__ == "__main__":
    from conftest import SUBT_DATA
    FIXTURE.write_text(json.dumps(records(SUBT_DATA / "worlds"), indent=1) + "\n")
    print(f"wrote {FIXTURE}")
