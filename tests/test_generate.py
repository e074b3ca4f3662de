"""Synthetic courses (``ctaf scenario generate``): valid, connected, seeded, checked input."""

from __future__ import annotations

import math

import networkx as nx
import pytest

from ctaf.cli import main
from ctaf.errors import InputError
from ctaf.world.generate import PARAMETER_RANGES, generate_scenario
from ctaf.world.scenario import load_scenario

SHARES = "stairs:0.1,rubble:0.1,shaft:0.05"


def _generate(tmp_path, name="course.toml", sectors=400, hazards=SHARES, artifacts=20, seed=1,
              extra=()):
    out = tmp_path / name
    argv = ["scenario", "generate", "--sectors", str(sectors), "--hazards", hazards,
            "--artifacts", str(artifacts), "--seed", str(seed), "-o", str(out), *extra]
    assert main(argv) == 0
    return out


@pytest.fixture(scope="module")
def course_400(tmp_path_factory):
    path = _generate(tmp_path_factory.mktemp("gen"))
    return path, load_scenario(path)


def test_summary_line_and_check(tmp_path, capsys):
    path = _generate(tmp_path, sectors=30, artifacts=4)
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f"wrote {path}: 30 sectors, ")
    assert "4 artifacts, hazards {stairs: " in out[0]
    assert main(["scenario", "check", str(path)]) == 0


def test_counts_ids_and_connected(course_400):
    path, s = course_400
    assert main(["scenario", "check", str(path)]) == 0
    assert len(s.sectors) == 400
    ids = [sec.id for sec in s.sectors]
    assert ids == sorted(ids) and ids[0] == "s000" and ids[-1] == "s399"
    assert s.sectors[s.base_sector].id == "s000"
    assert sum(sec.artifacts for sec in s.sectors) == 20
    assert s.sectors[s.base_sector].artifacts == 0
    assert all(sec.artifacts in (0, 1) for sec in s.sectors)
    g = nx.Graph((p.a, p.b) for p in s.passages)
    assert g.number_of_nodes() == 400 and nx.is_connected(g)
    assert len(s.passages) > 399  # a few loops on top of the spanning tree
    assert max(d for _, d in g.degree()) <= 4
    assert g.degree(s.base_sector) == 1
    assert all(8.0 <= p.length_m <= 40.0 for p in s.passages)
    assert {r.type for r in s.robots} == {"legged", "wheeled"}
    assert s.comms.model == "geometric" and not s.comms.line_of_sight
    mean_length = sum(p.length_m for p in s.passages) / len(s.passages)
    assert s.comms.range_m == pytest.approx(3 * mean_length, abs=0.1)
    assert s.time_limit_s == pytest.approx(3600 * 400 / 50)


def test_hazard_shares_and_ranges(course_400):
    _, s = course_400
    n = len(s.passages)
    for htype, share in (("stairs", 0.1), ("rubble", 0.1), ("shaft", 0.05)):
        k = sum(p.hazard.type == htype for p in s.passages)
        assert abs(k - share * n) <= 4 * math.sqrt(n * share * (1 - share)), htype
    assert not any(p.hazard.type in ("passage", "slope") for p in s.passages)
    for p in s.passages:
        if p.hazard.type == "none":
            continue
        for key, (lo, hi) in PARAMETER_RANGES[p.hazard.type].items():
            assert lo - 1e-9 <= p.hazard.param(key) <= hi + 1e-9, (p.hazard, key)
        dz = abs(s.sectors[p.a].position[2] - s.sectors[p.b].position[2])
        if p.hazard.type in ("stairs", "shaft"):
            assert dz > 0.5
        else:
            assert dz < 0.02


def test_slope_and_passage_hazards():
    data = generate_scenario(200, {"passage": 0.2, "slope": 0.2}, 5, 3)
    types = {p.get("hazard", {}).get("type", "none") for p in data["passages"]}
    assert types == {"none", "passage", "slope"}
    zs = {sec["position_m"][2] for sec in data["sectors"]}
    assert len(zs) > 1  # slopes change the height


def test_no_hazards():
    data = generate_scenario(20, {}, 0, 0)
    assert not any("hazard" in p for p in data["passages"])
    assert sum(sec["artifacts"] for sec in data["sectors"]) == 0


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    a = _generate(tmp_path, "a.toml", sectors=80, seed=7)
    b = _generate(tmp_path, "b.toml", sectors=80, seed=7)
    c = _generate(tmp_path, "c.toml", sectors=80, seed=8)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_team_and_name(tmp_path):
    path = _generate(tmp_path, sectors=10, artifacts=2,
                     extra=("--team", "flying:2,legged:1", "--name", "mine"))
    s = load_scenario(path)
    assert s.name == "mine"
    assert sorted(r.id for r in s.robots) == ["flying1", "flying2", "legged1"]


def test_large_course_ids_pad():
    data = generate_scenario(1500, {"stairs": 0.1}, 3, 0)
    ids = [sec["id"] for sec in data["sectors"]]
    assert ids[0] == "s0000" and ids[-1] == "s1499"


@pytest.mark.parametrize("change, flag", [
    (("--sectors", "1"), "--sectors"),
    (("--sectors", "5001"), "--sectors"),
    (("--artifacts", "10"), "--artifacts"),
    (("--artifacts", "-1"), "--artifacts"),
    (("--seed", "-1"), "--seed"),
    (("--hazards", "lava:0.1"), "--hazards"),
    (("--hazards", "stairs:1.5"), "--hazards"),
    (("--hazards", "stairs:-0.1"), "--hazards"),
    (("--hazards", "stairs:0.6,rubble:0.6"), "--hazards"),
    (("--hazards", "stairs"), "--hazards"),
    (("--hazards", "stairs:x"), "--hazards"),
    (("--hazards", "stairs:0.1,stairs:0.2"), "--hazards"),
    (("--hazards", ""), "--hazards"),
    (("--team", "robot:2"), "--team"),
    (("--name", " "), "--name"),
    (("-o", "{tmp}/missing/out.toml"), "-o"),
    (("-o", "{tmp}"), "-o"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, change, flag):
    args = {"--sectors": "10", "--hazards": SHARES, "--artifacts": "3", "--seed": "0",
            "-o": str(tmp_path / "out.toml")}
    args[change[0]] = change[1].format(tmp=tmp_path)
    argv = ["scenario", "generate"] + [x for kv in args.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and f"{flag}:" in err
    assert not (tmp_path / "out.toml").exists()


def test_bad_arguments_from_python():
    with pytest.raises(InputError, match="--hazards"):
        generate_scenario(10, {"stairs": "0.1"}, 1, 0)
    with pytest.raises(InputError, match="--sectors"):
        generate_scenario(True, {}, 1, 0)


def test_naive_episodes_run(tmp_path):
    from ctaf.experiments.runner import run_episodes
    path = _generate(tmp_path, sectors=60, artifacts=6, seed=2)
    rows = run_episodes(load_scenario(path), "naive", 3, 0, progress=False)
    assert len(rows) == 3
    assert all(r["artifacts_total"] == 6 and r["explored_fraction"] > 0 for r in rows)
