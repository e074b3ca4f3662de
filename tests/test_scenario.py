"""Scenario loading and validation: one clear line per error, exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ctaf.errors import InputError
from ctaf.world.scenario import builtin_names, load_scenario

from conftest import MINIMAL, write_toml


def test_urban_is_the_papers_case(urban):
    assert len(urban.sectors) == 7
    assert {r.type for r in urban.robots} == {"legged", "wheeled"}
    assert urban.planning_horizon == 5
    assert urban.total_artifacts_expected == pytest.approx(4.0)
    floors = {s.position[2] for s in urban.sectors}
    assert len(floors) == 2
    stairs = [p for p in urban.passages if p.hazard.type == "stairs"]
    assert len(stairs) == 1
    a, b = stairs[0].a, stairs[0].b
    assert urban.sectors[a].position[2] != urban.sectors[b].position[2]
    upper = {s.index for s in urban.sectors if s.position[2] == urban.sectors[urban.base_sector].position[2]}
    assert any(p.hazard.type != "none" and p.a in upper and p.b in upper for p in urban.passages)


def test_builtins_listed():
    assert "urban" in builtin_names()


def test_minimal_loads(tmp_path):
    s = load_scenario(write_toml(tmp_path, MINIMAL))
    assert [x.id for x in s.sectors] == ["a", "b", "c"]
    assert s.passages[0].length_m == pytest.approx(15.0)


@pytest.mark.parametrize("old,new,field", [
    ('format = "ctaf-scenario/1"', 'format = "ctaf-scenario/9"', "format"),
    ('between = ["b", "c"]', 'between = ["b", "zz"]', "passages[1].between"),
    ('time_limit_s = 2000.0', 'time_limit_s = -5.0', "mission.time_limit_s"),
    ('type = "wheeled"', 'type = "hover"', "robots[0].type"),
    ('terrain = "tunnel"\nextent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]\nartifacts = 1',
     'terrain = "tunnel"\nextent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]\nartifacts = 1\ncolour = 3',
     "sectors[1].colour"),
    ('range_m = 25.0', 'range_m = "far"', "comms.range_m"),
    ('[comms]', '[supervisor]\ncommand_time_s = -1.0\n\n[comms]', "supervisor.command_time_s"),
    ('time_limit_s = 2000.0', 'time_limit_s = 2000.0\nhoming_margin = -1.0',
     "mission.homing_margin"),
])
def test_bad_fields_name_file_and_field(tmp_path, old, new, field):
    assert old in MINIMAL
    path = write_toml(tmp_path, MINIMAL.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.field == field
    assert str(path) in str(err.value)


def test_cli_bad_scenario_one_line_exit_2(tmp_path):
    path = write_toml(tmp_path, MINIMAL.replace('artifacts = 2', 'artifacts = 2.5'))
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "scenario", "check", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "sectors[2].artifacts" in lines[0] and str(path) in lines[0]
    assert "Traceback" not in proc.stderr


def test_cli_broken_toml(tmp_path):
    path = write_toml(tmp_path, "format = [")
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "scenario", "check", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_cli_check_shows_homing(tmp_path):
    for text, shown in ((MINIMAL, "homing off"),
                        (MINIMAL.replace("time_limit_s = 2000.0",
                                         "time_limit_s = 2000.0\nhoming_margin = 1.5"),
                         "homing 1.5 x the way home")):
        path = write_toml(tmp_path, text)
        proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "scenario", "check", str(path)],
                              capture_output=True, text=True)
        assert proc.returncode == 0 and shown in proc.stdout
