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
    for path in files:
        spec = load_sweep(path)
        assert grid_points(spec["grid"])
