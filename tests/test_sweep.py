"""Parameter sweeps: validation, grid expansion, resumable stores, a physical trend."""

from __future__ import annotations

import pytest

from ctaf.errors import InputError
from ctaf.experiments.sweep import apply_point, grid_points, load_sweep, run_sweep

SPEC = '''
format = "ctaf-sweep/1"
name = "t"
scenario = "urban"
policies = ["supervision"]
episodes = 400
seed = 4
[grid]
"comms.range_m" = [10.0, 40.0]
'''


def test_grid_points_cover_the_product():
    pts = grid_points({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(pts) == 6 and pts[0] == {"a": 1, "b": "x"} and pts[-1] == {"a": 2, "b": "z"}


def test_apply_point_changes_the_scenario(urban):
    s = apply_point(urban, {"comms.range_m": 5.0, "robots.perception": 0.4, "team": "legged:3"})
    assert s.comms.range_m == 5.0
    assert [r.type for r in s.robots] == ["legged"] * 3
    assert all(r.capability.perception == 0.4 for r in s.robots)


@pytest.mark.parametrize("old,new,field", [
    ('format = "ctaf-sweep/1"', 'format = "x"', "format"),
    ('policies = ["supervision"]', 'policies = ["greedy"]', "policies"),
    ('"comms.range_m"', '"comms.power"', "grid.comms.power"),
    ('episodes = 400', 'episodes = 0', "episodes"),
])
def test_bad_sweep_files(tmp_path, old, new, field):
    path = tmp_path / "s.toml"
    path.write_text(SPEC.replace(old, new))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == field


def test_shorter_radio_range_reports_less_and_resumes(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SPEC)
    spec = load_sweep(path)
    table, rows = run_sweep(spec, tmp_path / "out", progress=False)
    short, long_ = rows
    assert short["reward_hi"] < long_["reward_lo"]
    assert (tmp_path / "out" / "summary.png").exists()
    stores = sorted((tmp_path / "out" / "points").glob("*.jsonl"))
    sizes = [len(p.read_text().splitlines()) for p in stores]
    _, again = run_sweep(spec, tmp_path / "out", progress=False)
    assert again == rows
    assert [len(p.read_text().splitlines()) for p in stores] == sizes == [400, 400]


def test_dask_backend_gives_the_same_rows(urban):
    """A cluster backend (here an in-process Dask cluster) changes nothing in the results."""
    pytest.importorskip("distributed")
    from ctaf.experiments.runner import run_episodes, use_cluster
    local = run_episodes(urban, "naive", 40, seed=9, workers=1)
    client = use_cluster("dask")
    try:
        remote = run_episodes(urban, "naive", 40, seed=9, workers=2, backend="dask")
    finally:
        client.close()
    assert remote == local


def test_shipped_sweep_files_are_valid():
    from pathlib import Path
    folder = Path(__file__).resolve().parents[1] / "experiments"
    files = sorted(folder.glob("*.toml"))
    assert files
    from ctaf.world.scenario import EVENTS_FORMAT, load_scenario, with_events
    sweeps = 0
    for path in files:
        if f'format = "{EVENTS_FORMAT}"' in path.read_text():  # an events file
            assert with_events(load_scenario("urban"), path).events
            continue
        spec = load_sweep(path)
        assert grid_points(spec["grid"])
        sweeps += 1
    assert sweeps


@pytest.mark.parametrize("values,ok", [
    ("[0.0, 0.5]", True), ("[0]", True), ("[-0.1]", False), ("[inf]", False)])
def test_failure_rate_grid_values_may_be_zero(tmp_path, values, ok):
    path = tmp_path / "s.toml"
    path.write_text(SPEC + f'"robots.mobility_failure_rate_per_h" = {values}\n')
    if ok:
        spec = load_sweep(path)
        from ctaf.experiments.sweep import point_scenarios
        rates = {r.capability.param("mobility_failure_rate_per_h")
                 for _, s in point_scenarios(spec) for r in s.robots}
        assert rates == {float(v) for v in values.strip("[]").split(",")}
    else:
        with pytest.raises(InputError) as err:
            load_sweep(path)
        assert err.value.field == "grid.robots.mobility_failure_rate_per_h[0]"


def test_capability_grid_values_obey_the_scenario_rules(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SPEC + '"robots.perception" = [0.5, 1.5]\n')
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == "grid.robots.perception[1]" and "[0, 1]" in err.value.reason


EVENT = '[[events]]\ntime_s = 100\nkind = "mobility_failure"\nrobot = "legged1"\n'


def test_sweep_events_file_relative_to_the_sweep(tmp_path):
    from ctaf.experiments.sweep import point_scenarios
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "ev.toml").write_text(EVENT)
    path = tmp_path / "sub" / "s.toml"
    path.write_text(SPEC.replace('[grid]', 'events = "ev.toml"\n[grid]'))
    spec = load_sweep(path)
    scenarios = point_scenarios(spec)
    assert all(len(s.events) == 1 and s.robots[s.events[0].robot].id == "legged1"
               for _, s in scenarios)
    extra = tmp_path / "more.toml"
    extra.write_text(EVENT.replace("legged1", "wheeled1"))
    assert all(len(s.events) == 2 for _, s in point_scenarios(spec, [str(extra)]))


def test_sweep_team_point_refuses_an_event_it_cannot_carry(tmp_path):
    (tmp_path / "ev.toml").write_text(EVENT)
    path = tmp_path / "s.toml"
    path.write_text(SPEC.replace('[grid]', 'events = "ev.toml"\n[grid]')
                    + 'team = ["legged:1,wheeled:1", "wheeled:2"]\n')
    spec = load_sweep(path)
    with pytest.raises(InputError) as err:
        run_sweep(spec, tmp_path / "out", progress=False)
    assert err.value.field == "events[0].robot"
    assert not (tmp_path / "out").exists()  # refused before any episode


def test_apply_point_team_keeps_named_events(urban):
    from ctaf.world.scenario import Event
    from dataclasses import replace
    s = replace(urban, events=(Event(100.0, "mobility_failure", robot=0, label="events[0]"),))
    kept = apply_point(s, {"team": "wheeled:1,legged:2"})
    assert kept.robots[kept.events[0].robot].id == urban.robots[0].id
    with pytest.raises(InputError):
        apply_point(s, {"team": "wheeled:2"})


def test_sweep_file_keys_checked(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SPEC.replace('[grid]', 'events = 3\n[grid]'))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == "events"
    path.write_text(SPEC.replace('[grid]', 'workers = 0\n[grid]'))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == "workers"
