"""Timed events: time forms, robot selectors, canonical order, events files, team changes."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

from ctaf.errors import InputError
from ctaf.experiments.formations import team_scenario
from ctaf.world.scenario import load_events, load_scenario, resolve, with_events

URBAN = resolve("urban").read_text()


def scenario_with(tmp_path, events: str, name: str = "u.toml", base: str = URBAN):
    path = tmp_path / name
    path.write_text(base + "\n" + events)
    return path


def event(kind: str, time: str = "300", **fields) -> str:
    body = "".join(f"{k} = {v}\n" for k, v in fields.items())
    return f'[[events]]\ntime_s = {time}\nkind = "{kind}"\n{body}'


@pytest.mark.parametrize("time,dist,time_s,params", [
    ("300", "fixed", 300.0, ()),
    ("12.5", "fixed", 12.5, ()),
    ("{uniform = [300, 900]}", "uniform", 300.0, (300.0, 900.0)),
    ("{uniform = [60.0, 60.0]}", "uniform", 60.0, (60.0, 60.0)),
    ("{exponential_mean = 1200}", "exponential", 0.0, (1200.0,)),
])
def test_time_forms_parse(tmp_path, time, dist, time_s, params):
    s = load_scenario(scenario_with(tmp_path, event("mobility_failure", time, robot='"legged1"')))
    (e,) = s.events
    assert (e.time_dist, e.time_s, e.time_params) == (dist, time_s, params)
    assert e.robot == 0 and e.label == "events[0]"


@pytest.mark.parametrize("time,reason", [
    ("-5", ">= 0"),
    ('"soon"', "must be"),
    ("{uniform = [900, 300]}", "hi must be >= lo"),
    ("{uniform = [-1, 5]}", "lo must be >= 0"),
    ("{uniform = [1, 2, 3]}", "two finite numbers"),
    ("{exponential_mean = 0}", "> 0"),
    ("{exponential_mean = -3}", "> 0"),
    ("{uniform = [1, 2], exponential_mean = 3}", "exactly one"),
    ("{uniform = [1, 2], lo = 3}", "unknown key 'lo'"),
    ("{normal = 3}", "unknown key 'normal'"),
])
def test_bad_time_forms_name_the_field(tmp_path, time, reason):
    path = scenario_with(tmp_path, event("comms_outage", "10", duration_s="5",
                                         range_factor="0.5") + "\n"
                         + event("mobility_failure", time, robot='"legged1"'))
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.source == str(path) and err.value.field == "events[1].time_s"
    assert reason in err.value.reason


def test_cli_bad_time_one_line_exit_2(tmp_path):
    path = scenario_with(tmp_path, event("collapse", "{uniform = [9, 1]}",
                                         passage='["m1", "m4"]'))
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "scenario", "check", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "events[0].time_s" in lines[0]


def test_robot_selectors(tmp_path):
    s = load_scenario(scenario_with(tmp_path, event("perception_failure", robot='"any"')
                                    + event("mobility_failure", "400", type='"wheeled"')
                                    + event("mobility_failure", "500", robot='"wheeled1"')))
    any_, typed, named = s.events
    assert any_.any_robot and any_.robot == -1 and not any_.robot_type
    assert typed.robot_type == "wheeled" and typed.robot == -1 and not typed.any_robot
    assert named.robot == 1 and not named.robot_type and not named.any_robot


@pytest.mark.parametrize("text,field,reason", [
    (event("mobility_failure", robot='"nobody"'), "events[0].robot", "unknown robot 'nobody'"),
    (event("mobility_failure", type='"flying"'), "events[0].type", "no flying robot"),
    (event("mobility_failure", type='"hover"'), "events[0].type", "must be one of"),
    (event("mobility_failure"), "events[0].robot", "exactly one"),
    (event("mobility_failure", robot='"legged1"', type='"legged"'), "events[0].robot",
     "exactly one"),
    (event("collapse", passage='["m0", "m6"]'), "events[0].passage", "no passage"),
    (event("collapse", passage='["m0", "m9"]'), "events[0].passage", "known sector"),
    (event("collapse", passage='["m0", "m1"]', robot='"legged1"'), "events[0].robot",
     "only for"),
    (event("comms_outage", duration_s="5", sectors='["m2", "zz"]'), "events[0].sectors",
     "unknown sector 'zz'"),
    (event("comms_outage", duration_s="5"), "events[0].range_factor", "needs"),
])
def test_bad_event_fields(tmp_path, text, field, reason):
    path = scenario_with(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.field == field and reason in err.value.reason
    assert err.value.source == str(path)


EVENTS = [
    event("mobility_failure", "300", robot='"legged1"'),
    event("perception_failure", "300", robot='"wheeled1"'),
    event("perception_failure", "300", type='"legged"'),
    event("perception_failure", "{uniform = [100, 200]}", robot='"any"'),
    event("collapse", "{exponential_mean = 900}", passage='["m1", "m4"]'),
    event("collapse", "300", passage='["m3", "m1"]'),
    event("comms_outage", "300", duration_s="60", sectors='["m3", "m2"]'),
    event("comms_outage", "300", duration_s="60", range_factor="0.5"),
]


def test_canonical_order_does_not_depend_on_file_order(tmp_path):
    forward = load_scenario(scenario_with(tmp_path, "".join(EVENTS), "a.toml"))
    shuffled = [EVENTS[i] for i in (5, 2, 7, 0, 3, 6, 1, 4)]
    shuffled[0] = shuffled[0].replace('["m3", "m1"]', '["m1", "m3"]')
    shuffled[5] = shuffled[5].replace('["m3", "m2"]', '["m2", "m3"]')
    backward = load_scenario(scenario_with(tmp_path, "".join(shuffled), "b.toml"))
    assert forward.events == backward.events and len(forward.events) == len(EVENTS)
    assert [e.time_dist for e in forward.events] == ["exponential"] + ["fixed"] * 6 + ["uniform"]
    # a robot event sorts by the robot's id, not its index: swap the two robots' order
    robots_swapped = URBAN.replace('id = "legged1"\ntype = "legged"', 'id = "TMP"')
    robots_swapped = robots_swapped.replace('id = "wheeled1"\ntype = "wheeled"',
                                            'id = "legged1"\ntype = "legged"')
    robots_swapped = robots_swapped.replace('id = "TMP"', 'id = "wheeled1"\ntype = "wheeled"')
    swapped = load_scenario(scenario_with(tmp_path, "".join(EVENTS), "c.toml", robots_swapped))
    named = [(e.kind, swapped.robots[e.robot].id) for e in swapped.events if e.robot >= 0]
    assert named == [(e.kind, forward.robots[e.robot].id)
                     for e in forward.events if e.robot >= 0]


def test_with_team_remaps_kept_events(tmp_path):
    s = load_scenario(scenario_with(tmp_path, "".join(EVENTS)))
    t = team_scenario(s, "wheeled:1,legged:1")  # same ids, other order
    before = {(e.kind, s.robots[e.robot].id) for e in s.events if e.robot >= 0}
    after = {(e.kind, t.robots[e.robot].id) for e in t.events if e.robot >= 0}
    assert before == after == {("mobility_failure", "legged1"), ("perception_failure", "wheeled1")}
    assert len(t.events) == len(s.events)
    assert [r.id for r in t.robots] == ["wheeled1", "legged1"]


def test_with_team_turns_a_missing_id_into_a_type_event(tmp_path):
    base = URBAN.replace('id = "legged1"', 'id = "spot"')
    s = load_scenario(scenario_with(tmp_path, event("mobility_failure", robot='"spot"')
                                    + event("perception_failure", robot='"any"'), base=base))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = team_scenario(s, "legged:2")
    assert len(caught) == 1 and "spot" in str(caught[0].message)
    mob = [e for e in t.events if e.kind == "mobility_failure"]
    assert len(mob) == 1 and mob[0].robot == -1 and mob[0].robot_type == "legged"
    assert any(e.any_robot for e in t.events)


def test_with_team_refuses_what_the_team_cannot_carry(tmp_path):
    s = load_scenario(scenario_with(tmp_path, event("mobility_failure", robot='"legged1"')))
    with pytest.raises(InputError) as err:
        team_scenario(s, "wheeled:2")
    assert err.value.source == s.source and err.value.field == "events[0].robot"
    typed = load_scenario(scenario_with(tmp_path, event("mobility_failure", type='"legged"'),
                                        "t.toml"))
    assert team_scenario(typed, "legged:3").events == typed.events
    with pytest.raises(InputError) as err:
        team_scenario(typed, "flying:1")
    assert err.value.field == "events[0].type"
    anyone = load_scenario(scenario_with(tmp_path, event("mobility_failure", robot='"any"'),
                                         "a.toml"))
    assert team_scenario(anyone, "flying:1").events == anyone.events


def test_events_file_adds_and_resorts(tmp_path, urban):
    path = tmp_path / "ev.toml"
    path.write_text('format = "ctaf-events/1"\n' + EVENTS[5] + EVENTS[3])
    assert len(load_events(path)) == 2
    s = with_events(urban, path)
    assert [e.kind for e in s.events] == ["collapse", "perception_failure"]
    assert s.events[0].label == "ev.toml:events[0]"
    other = tmp_path / "ev2.toml"
    other.write_text(EVENTS[3] + EVENTS[5])  # format is optional
    assert with_events(urban, other).events == s.events
    inline = load_scenario(scenario_with(tmp_path, EVENTS[3] + EVENTS[5]))
    assert inline.events == s.events


@pytest.mark.parametrize("text,field", [
    ('format = "ctaf-events/2"\n', "format"),
    ('colour = 1\n' + EVENTS[0], "colour"),
    ("events = [ 1 ", "toml"),
    ("events = [1]\n", "events[0]"),
    (EVENTS[0].replace("legged1", "nobody"), "events[0].robot"),
    (event("collapse", "{exponential_mean = 0}", passage='["m1", "m4"]'), "events[0].time_s"),
])
def test_bad_events_files(tmp_path, urban, text, field):
    path = tmp_path / "ev.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        with_events(urban, path)
    assert err.value.source == str(path) and err.value.field == field


def test_missing_events_file(tmp_path, urban):
    with pytest.raises(InputError) as err:
        with_events(urban, tmp_path / "none.toml")
    assert err.value.field == "file"


def test_events_file_checked_against_the_team_run(tmp_path, urban):
    path = tmp_path / "ev.toml"
    path.write_text(event("mobility_failure", type='"flying"'))
    with pytest.raises(InputError):
        with_events(urban, path)
    s = with_events(team_scenario(urban, "flying:1,legged:1"), path)
    assert s.events[0].robot_type == "flying"


@pytest.mark.parametrize("key,value,ok", [
    ("mobility_failure_rate_per_h", "0.0", True),
    ("perception_failure_rate_per_h", "0", True),
    ("mobility_failure_rate_per_h", "0.25", True),
    ("mobility_failure_rate_per_h", "-0.1", False),
    ("perception_failure_rate_per_h", "inf", False),
    ("speed_mps", "0.0", False),
    ("perception", "1.5", False),
])
def test_failure_rates_may_be_zero(tmp_path, key, value, ok):
    base = URBAN.replace('id = "wheeled1"\ntype = "wheeled"',
                         f'id = "wheeled1"\ntype = "wheeled"\n[robots.capability]\n{key} = {value}')
    path = scenario_with(tmp_path, "", base=base)
    if ok:
        s = load_scenario(path)
        assert s.robots[1].capability.param(key) == float(value)
    else:
        with pytest.raises(InputError) as err:
            load_scenario(path)
        assert err.value.field == f"robots[1].capability.{key}"


def test_any_is_not_a_robot_id(tmp_path):
    with pytest.raises(InputError) as err:
        load_scenario(scenario_with(tmp_path, "", base=URBAN.replace('"wheeled1"', '"any"')))
    assert err.value.field == "robots[1].id"


def test_scenario_check_lists_the_events_of_a_file(capsys):
    from pathlib import Path
    from ctaf.cli import main
    events = Path(__file__).resolve().parents[1] / "experiments" / "formations_under_events.toml"
    assert main(["scenario", "check", "urban", "--team", "wheeled:2", "--events",
                 str(events)]) == 0
    out = capsys.readouterr().out
    assert "events     4" in out and "collapse           uniform in [0, 1200] s: m1-m4" in out
    assert main(["scenario", "check", "urban", "--events", "no/such.toml"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
