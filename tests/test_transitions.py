"""Draw tries: a replayed transition is exactly the step the generator would have given."""

from __future__ import annotations

import numpy as np
import pytest

from ctaf.planning.baselines import BASELINES
from ctaf.planning.policy import joint_action
from ctaf.planning.transitions import Replay, insert, replay

from conftest import SUBT_DATA, require


def _pairs(model, n, seed):
    """(belief state, joint action) pairs met along random-policy episodes."""
    rng = np.random.default_rng(seed)
    pol = BASELINES["random"]()
    pol.reset(model, rng)
    out = []
    while len(out) < n:
        s = model.belief(model.initial_state(rng))
        while not model.is_terminal(s) and len(out) < n:
            joint = joint_action(pol, model, s, rng)
            out.append((s, joint))
            s, _, _ = model.step(s, joint, rng)
    return out


def _sample(model, trie, state, joint, rng):
    """One transition through the trie; returns (trie, outcome, stepped)."""
    found, drawn = replay(trie, rng)
    if found is not None:
        return trie, found, False
    (sp, r, _), trace = model.rules.recorded(model.step, state, joint,
                                             Replay(drawn, rng) if drawn else rng)
    return insert(trie, trace, [sp, r]), [sp, r], True


@pytest.fixture(scope="module")
def subt7(prior_model):
    """An imported SubT world (final_event_07) with a 7-robot team."""
    from ctaf.mission.model import MissionModel
    from ctaf.world.scenario import parse_scenario
    from ctaf.world.subt import import_subt

    dot = require(SUBT_DATA / "worlds/final_event/07/final_event_07.dot")
    data, _ = import_subt(dot, team="legged:4,wheeled:2,flying:1")
    return MissionModel(parse_scenario(data, str(dot)), prior_model)


@pytest.mark.parametrize("team", ["urban_model", "subt7"])
def test_replay_gives_the_plain_step_and_leaves_the_generator_alike(team, request):
    model = request.getfixturevalue(team)
    replayed = stepped = 0
    for state, joint in _pairs(model, 40, seed=3):
        trie = None
        for k in range(30):
            plain = np.random.default_rng(k)
            expected = model.step(state, joint, plain)[:2]
            through = np.random.default_rng(k)
            trie, outcome, did_step = _sample(model, trie, state, joint, through)
            assert outcome == list(expected)
            # the generator is left exactly where the plain step leaves it
            assert through.bit_generator.state == plain.bit_generator.state
            stepped += did_step
            replayed += not did_step
    assert replayed > stepped > 0


def test_a_draw_that_bypasses_the_rules_is_caught():
    from ctaf.mission.rules import BELOW, CHOICE

    trie = insert(None, [(BELOW, 0.5, 0.2)], "first")
    with pytest.raises(RuntimeError, match="out of step"):
        insert(trie, [(CHOICE, 3, 0.9)], "second")
    with pytest.raises(RuntimeError, match="drew nothing"):
        insert(trie, [], "third")
    assert replay(trie, np.random.default_rng(0))[0] in ("first", None)
