"""DPWConfig: team-size overrides resolved once (for_team), field groups, typed parsing."""

from __future__ import annotations

from dataclasses import fields

import pytest

from ctaf.planning.config import FIELD_GROUPS, TEAM_OVERRIDES, DPWConfig, parse_field
from ctaf.planning.registry import DEFAULT_MCTS, parse_mcts_option


def test_for_team_moves_a_large_teams_overrides_into_the_plain_fields():
    large = DEFAULT_MCTS.for_team(7, 1)
    assert large.frontier_value == 0.0 and large.frontier_from_count
    assert large.frontier_safe_entry == 0.9 and large.min_autonomous_success == 0.5
    assert large.goal_options == "off"
    small = DEFAULT_MCTS.for_team(2, 1)
    assert small.frontier_value == 1.0 and not small.frontier_from_count
    assert small.frontier_safe_entry == 0.0 and small.min_autonomous_success == 0.9
    assert small.goal_options == "on"
    for resolved in (large, small):
        assert all(getattr(resolved, name) is None for name in TEAM_OVERRIDES)
        assert resolved.for_team(7, 1) == resolved  # resolving twice changes nothing


def test_an_override_left_unset_makes_no_difference_for_a_large_team():
    config = DPWConfig(no_idle_success=0.8, frontier_safe_entry=0.7)
    assert config.for_team(9, 1) == config.for_team(2, 1)
    assert config.for_team(9, 1).no_idle_success == 0.8


def test_every_field_is_in_exactly_one_group():
    grouped = [name for group in FIELD_GROUPS.values() for name in group]
    assert sorted(grouped) == sorted(f.name for f in fields(DPWConfig))
    assert set(TEAM_OVERRIDES) < set(FIELD_GROUPS["large_team"])
    assert set(TEAM_OVERRIDES.values()) <= set(FIELD_GROUPS["priors"])


@pytest.mark.parametrize("name, text, value", [
    ("depth", "3", 3), ("depth", "none", None), ("min_success", "0.5", 0.5),
    ("min_success", "1", 1), ("keep_tree", "True", True), ("rollout", "hybrid", "hybrid"),
    ("large_team_frontier_from_count", "false", False), ("max_time", "None", None)])
def test_values_parse_by_the_fields_declared_type(name, text, value):
    got = parse_field(name, text)
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize("name, text, message", [
    ("depth", "2.5", "must be an integer"), ("min_success", "true", "must be a number"),
    ("keep_tree", "1", "true or false"), ("rollout", "none", None),
    ("bogus", "1", "unknown mcts option")])
def test_bad_values_name_the_field(name, text, message):
    if message is None:  # "none" is a value only of optional fields
        assert parse_field(name, text) == "none"
        return
    with pytest.raises(ValueError, match=message):
        parse_field(name, text)


def test_policy_flags_and_aliases_parse_too():
    assert parse_mcts_option("search_first", "false") is False
    assert parse_mcts_option("iterations", "50") == 50
