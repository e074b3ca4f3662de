"""Droppable radio relays (breadcrumbs): the capability, the rule, the policies, k = 0."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import test_replay
from conftest import SUBT_DATA, require, write_toml

from ctaf.capability.defaults import load_model
from ctaf.errors import InputError
from ctaf.mission.actions import DROP, DROP_ACTION, STAY_ACTION
from ctaf.mission.model import MissionModel
from ctaf.planning.registry import make_policy
from ctaf.planning.relays import wants_relay
from ctaf.seeding import episode_rng
from ctaf.sim.world import run_episode
from ctaf.world.scenario import load_scenario

browser = test_replay.browser  # the headless Chromium fixture of the replay tests

# A line a-b-c-d, 20 m apart, radio range 25 m: the base (a) reaches a and b only.
# The one artifact is in d. Two relays, dropped in b and c, bring d into range; the
# time limit (330 s) ends the mission before a robot without them gets back from d.
LINE = '''
format = "ctaf-scenario/1"
name = "relay_line"
[mission]
time_limit_s = 330.0
search_time_s = 60.0
stay_time_s = 5.0
[base]
sector = "a"
[comms]
range_m = 25.0
[detection]
search_probability = 1.0
pass_probability = 0.0
{sectors}
[[passages]]
between = ["a", "b"]
[[passages]]
between = ["b", "c"]
[[passages]]
between = ["c", "d"]
[[robots]]
id = "w1"
type = "wheeled"
[robots.capability]
perception = 1.0
relays = {relays}
'''
SECTOR = '''
[[sectors]]
id = "{id}"
position_m = [{x}, 0.0, 0.0]
terrain = "tunnel"
extent_m = [[-2.0, -2.0, -1.0], [62.0, 2.0, 3.0]]
artifacts = {artifacts}
'''


def line_scenario(tmp_path, relays: int):
    sectors = "".join(SECTOR.format(id=name, x=20.0 * k, artifacts=int(name == "d"))
                      for k, name in enumerate("abcd"))
    path = write_toml(tmp_path, LINE.format(sectors=sectors, relays=relays),
                      f"line{relays}.toml")
    return load_scenario(path)


def line_model(tmp_path, relays: int) -> MissionModel:
    return MissionModel(line_scenario(tmp_path, relays), load_model(prior=True))


def test_relays_are_a_capability_that_defaults_to_zero(tmp_path):
    none = line_scenario(tmp_path, 0)
    two = line_scenario(tmp_path, 2)
    assert none.robots[0].capability.param("relays") == 0.0
    assert "relays" not in none.robots[0].capability.as_dict()  # same value as before
    assert two.robots[0].capability.param("relays") == 2.0
    assert MissionModel(none, load_model(prior=True)).initial_state().relays_left == ()
    assert MissionModel(two, load_model(prior=True)).initial_state().relays_left == (2,)


@pytest.mark.parametrize("value, reason", [("-1", ">= 0"), ("1.5", "an integer"),
                                           ("true", "boolean")])
def test_a_bad_relay_count_is_refused_naming_the_field(tmp_path, value, reason):
    sectors = "".join(SECTOR.format(id=n, x=20.0 * k, artifacts=0)
                      for k, n in enumerate("abcd"))
    path = write_toml(tmp_path, LINE.format(sectors=sectors, relays=value))
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert "robots[0].capability.relays" in str(err.value) and reason in str(err.value)


def test_drop_relay_places_one_that_links_like_a_standing_robot(tmp_path):
    model = line_model(tmp_path, 2)
    rules = model.rules
    state = model.initial_state(np.random.default_rng(0))
    b, c = rules.scenario.sector_index("b"), rules.scenario.sector_index("c")
    assert DROP_ACTION not in rules.robot_actions(state, 0)  # not in the base's sector
    at_b = state._replace(robots=(state.robots[0]._replace(location=b),),
                          visited=state.visited | 1 << b)
    assert rules.robot_actions(at_b, 0)[-1] == DROP_ACTION
    assert not rules.home_mask(at_b) >> c & 1
    begun = rules.begin(at_b, 0, DROP_ACTION, np.random.default_rng(0))
    assert begun.tasks[0].kind == DROP and begun.tasks[0].finish_s == rules.stay_time
    dropped = rules.finish(begun, 0, np.random.default_rng(0))
    assert dropped.relays == 1 << b and dropped.relays_left == (1,)
    # the relay stays when the robot goes on: c is now in range without any robot
    gone = dropped._replace(robots=(dropped.robots[0]._replace(location=c),))
    assert rules.home_mask(gone) >> c & 1 and rules.in_comms(gone, c)
    assert DROP_ACTION in rules.robot_actions(gone, 0)
    assert DROP_ACTION not in rules.robot_actions(dropped, 0)  # one relay per sector


def test_the_breadcrumb_rule_drops_only_at_the_edge_of_range(tmp_path):
    model = line_model(tmp_path, 2)
    rules = model.rules
    state = model.initial_state(np.random.default_rng(0))
    index = rules.scenario.sector_index

    def at(name, **fields):
        return state._replace(robots=(state.robots[0]._replace(location=index(name)),),
                              visited=0b1111, **fields)
    assert wants_relay(rules, at("b"), 0)              # b in range, c not
    assert not wants_relay(rules, at("c"), 0)          # c itself is out of range
    assert wants_relay(rules, at("c", relays=1 << index("b")), 0)
    assert not wants_relay(rules, at("b", relays_left=(0,)), 0)


def episode_rewards(model, policy: str, episodes: int = 6):
    out = []
    for k in range(episodes):
        result = run_episode(model, make_policy(policy), episode_rng(0, k), record=True)
        drops = [e for e in result.log if e["action"] == "drop-relay"]
        out.append((result.reward, result.found_unreported, [e["at"] for e in drops]))
    return out


@pytest.mark.parametrize("policy", ["naive", "supervision", "mcts"])
def test_a_relay_is_the_only_way_a_far_report_reaches_the_base(tmp_path, policy):
    """Without relays the artifact found in d is never reported; with two it is."""
    without = episode_rewards(line_model(tmp_path, 0), policy)
    with_relays = episode_rewards(line_model(tmp_path, 2), policy)
    assert all(reward == 0 for reward, _, _ in without)
    assert sum(found for _, found, _ in without) >= 4  # found, then lost at the end
    assert sum(reward for reward, _, _ in with_relays) >= 4
    for reward, _, drops in with_relays:
        assert drops == ["b", "c"] or reward == 0  # laid along the way out of range


def test_the_mdp_step_and_the_world_share_the_drop(tmp_path):
    """The MDP's step places the relay exactly as the world does (one rule)."""
    model = line_model(tmp_path, 1)
    rules = model.rules
    state = model.initial_state(np.random.default_rng(0))
    b = rules.scenario.sector_index("b")
    at_b = state._replace(robots=(state.robots[0]._replace(location=b),),
                          visited=state.visited | 1 << b)
    after, _, info = model.step(at_b, (DROP_ACTION,), np.random.default_rng(0))
    assert after.relays == 1 << b and after.relays_left == (0,)
    assert info.duration_s == rules.stay_time
    assert rules.robot_actions(after, 0)[-1] != DROP_ACTION
    stay, _, _ = model.step(at_b, (STAY_ACTION,), np.random.default_rng(0))
    assert stay.relays == 0


def test_relay_count_in_the_sweep_grid_is_set_per_robot_type(tmp_path):
    from ctaf.experiments.sweep import apply_point, load_sweep
    sweep = tmp_path / "s.toml"
    sweep.write_text('format = "ctaf-sweep/1"\nname = "r"\nscenario = "urban"\n'
                     '[grid]\n"robots.wheeled.relays" = [0, 3]\n')
    spec = load_sweep(sweep)
    urban = load_scenario("urban")
    three = apply_point(urban, {"robots.wheeled.relays": 3})
    assert [r.capability.param("relays") for r in three.robots] == [
        3.0 if r.type == "wheeled" else 0.0 for r in urban.robots]
    assert apply_point(urban, {"robots.wheeled.relays": 0}) == urban
    assert spec["grid"] == {"robots.wheeled.relays": [0, 3]}
    sweep.write_text('format = "ctaf-sweep/1"\nname = "r"\nscenario = "urban"\n'
                     '[grid]\n"robots.wheeled.relays" = [1.5]\n')
    with pytest.raises(InputError, match="grid.robots.wheeled.relays"):
        load_sweep(sweep)
    sweep.write_text('format = "ctaf-sweep/1"\nname = "r"\nscenario = "urban"\n'
                     '[grid]\n"robots.rover.relays" = [1]\n')
    with pytest.raises(InputError, match="grid.robots.rover.relays"):
        load_sweep(sweep)


def _k0_records():
    from k0_baseline import FIXTURE, records
    return json.loads(FIXTURE.read_text()), records(require(SUBT_DATA / "worlds"))


@pytest.mark.slow
# every hazard of an imported world is calibrated for every robot type
@pytest.mark.filterwarnings("error::ctaf.capability.calibration.CalibrationFallbackWarning")
def test_without_relays_every_episode_is_as_before_the_relays():
    """Results and event logs of urban and tunnel_qual_ign episodes under every policy
    equal those recorded on the commit before relays existed. (The store fingerprints
    in the fixture are not compared: later fields of the scenario, such as the
    ``[autonomy]`` gap, change every fingerprint; relays = 0 keeping it is tested below.)"""
    before, now = _k0_records()
    assert before.keys() == now.keys()
    strip = lambda rows: [{k: v for k, v in r.items() if k != "run"} for r in rows]  # noqa: E731
    for world in before:
        assert strip(now[world]) == strip(before[world]), world


def test_relays_zero_is_the_same_scenario_and_fingerprint(tmp_path):
    import dataclasses

    from ctaf.experiments.runner import run_fingerprint
    zero = line_scenario(tmp_path, 0)  # writes relays = 0
    text = Path(zero.source).read_text()
    assert "relays = 0" in text
    plain = load_scenario(write_toml(tmp_path, text.replace("relays = 0", ""), "plain.toml"))
    assert dataclasses.replace(zero, source="") == dataclasses.replace(plain, source="")
    assert run_fingerprint(zero, "naive", (), None, False) \
        == run_fingerprint(plain, "naive", (), None, False)
