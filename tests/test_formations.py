"""Team formations (Table II): --teams parsing, default teams, paired differences, resume, CLI."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import pytest

from ctaf.cli import main
from ctaf.errors import InputError
from ctaf.experiments.formations import (PAPER_FORMATIONS, SCENARIO_SPEC, SCENARIO_TEAM,
                                         default_formations, parse_teams, run_formations,
                                         store_path, team_scenario)
from ctaf.world.scenario import resolve

URBAN = resolve("urban").read_text()
LEGGED_EVENT = '\n[[events]]\ntime_s = 600\nkind = "mobility_failure"\nrobot = "legged1"\n'
TEAMS = {"hybrid": "wheeled:1,legged:1", "wheeled": "wheeled:2"}


def read_rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.mark.parametrize("text,expected", [
    ("hybrid=wheeled:1,legged:1,legged=legged:2",
     {"hybrid": "wheeled:1,legged:1", "legged": "legged:2"}),
    ("a=legged:1;b=wheeled:1,flying:1", {"a": "legged:1", "b": "wheeled:1,flying:1"}),
    (" solo = legged ", {"solo": "legged"}),
    ("mine=scenario,w=wheeled:2", {"mine": SCENARIO_SPEC, "w": "wheeled:2"}),
])
def test_parse_teams(text, expected):
    assert parse_teams(text) == expected


@pytest.mark.parametrize("text,reason", [
    ("legged:2", "no NAME="),
    ("=legged:2", "empty team name"),
    ("a=", "empty team spec"),
    ("a=legged:1,,b=wheeled:1", "empty item"),
    ("a=legged:1,a=wheeled:1", "named twice"),
    ("a=legged:1,hover:2", "unknown robot type"),
    ("a=legged:0", "positive integer"),
])
def test_parse_teams_rejects(text, reason):
    with pytest.raises(InputError) as err:
        parse_teams(text)
    assert err.value.source == "--teams" and reason in err.value.reason


def test_default_formations_add_the_scenario_team_once(urban):
    assert default_formations(urban) == PAPER_FORMATIONS  # legged1 + wheeled1 is "multi hybrid"
    swapped = replace(urban, robots=urban.robots[::-1])
    assert default_formations(swapped) == PAPER_FORMATIONS  # order does not matter
    three = team_scenario(urban, "legged:2,flying:1")
    teams = default_formations(three)
    assert list(teams)[:5] == list(PAPER_FORMATIONS) and teams[SCENARIO_TEAM] == SCENARIO_SPEC
    faster = replace(urban, robots=(replace(urban.robots[0], capability=urban.robots[0]
                                            .capability.with_params(speed_mps=2.0)),
                                    urban.robots[1]))
    assert SCENARIO_TEAM in default_formations(faster)  # overrides make it another team


def test_paired_difference_and_resume(urban, tmp_path):
    teams = {**TEAMS, "mine": SCENARIO_SPEC}
    _, summaries = run_formations(urban, teams, ["naive", "supervision"], episodes=6, seed=2,
                                  out_dir=tmp_path, progress=False)
    assert [(s["policy"], s["formation"]) for s in summaries] == [
        (p, n) for p in ("naive", "supervision") for n in teams]
    for policy in ("naive", "supervision"):
        mine = [s for s in summaries if s["policy"] == policy]
        best = [s for s in mine if s["best"]]
        assert len(best) == 1
        assert best[0]["reward"]["mean"] == max(s["reward"]["mean"] for s in mine)
        best_rows = read_rows(store_path(tmp_path, policy, best[0]["formation"]))
        for s in mine:
            rows = read_rows(store_path(tmp_path, policy, s["formation"]))
            assert [r["index"] for r in rows] == list(range(6))
            diffs = [a["reward"] - b["reward"] for a, b in zip(rows, best_rows)]
            assert s["paired_diff"]["mean"] == pytest.approx(sum(diffs) / 6)
            lo, hi = s["paired_diff"]["ci95"]
            assert lo <= s["paired_diff"]["mean"] <= hi
    assert next(s for s in summaries if s["formation"] == "mine")["team"] == "legged:1,wheeled:1"
    csv_rows = list(csv.DictReader((tmp_path / "formations.csv").read_text().splitlines()))
    assert len(csv_rows) == 6 and {"explored_fraction_lo", "paired_diff_hi"} <= set(csv_rows[0])
    md = (tmp_path / "formations.md").read_text()
    assert "| naive" in md and "best" in md
    assert (tmp_path / "formations.png").read_bytes()[:4] == b"\x89PNG"
    stores = sorted((tmp_path / "rows").glob("*.jsonl"))
    sizes = [len(p.read_text().splitlines()) for p in stores]
    assert len(stores) == 6 and sizes == [6] * 6
    _, again = run_formations(urban, teams, ["naive", "supervision"], episodes=6, seed=2,
                              out_dir=tmp_path, progress=False)
    assert again == summaries
    assert [len(p.read_text().splitlines()) for p in stores] == sizes


def test_dask_backend_gives_the_same_rows(urban, tmp_path):
    pytest.importorskip("distributed")
    from ctaf.experiments.runner import use_cluster
    _, local = run_formations(urban, TEAMS, "naive", episodes=4, seed=5,
                              out_dir=tmp_path / "loky", progress=False)
    client = use_cluster("dask", None)
    try:
        _, remote = run_formations(urban, TEAMS, "naive", episodes=4, seed=5, workers=2,
                                   out_dir=tmp_path / "dask", backend="dask", progress=False)
    finally:
        client.close()
    assert remote == local
    for name in TEAMS:
        strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa
        assert strip(read_rows(store_path(tmp_path / "dask", "naive", name))) == \
            strip(read_rows(store_path(tmp_path / "loky", "naive", name)))


def one_line_exit_2(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0]


def test_cli_rejections(tmp_path, capsys):
    base = ["experiment", "formations", "urban", "--episodes", "1", "--out", str(tmp_path / "o")]
    one_line_exit_2(capsys, base + ["--teams", "a=legged:1,hover"], "--teams", "unknown robot")
    one_line_exit_2(capsys, base + ["--events", str(tmp_path / "none.toml")], "none.toml")
    bad = tmp_path / "ev.toml"
    bad.write_text('[[events]]\ntime_s = 1\nkind = "mobility_failure"\nrobot = "nobody"\n')
    one_line_exit_2(capsys, base + ["--events", str(bad)], "events[0].robot", str(bad))
    one_line_exit_2(capsys, base + ["--policy", "naive", "--policies", "naive"], "--policy")
    one_line_exit_2(capsys, base + ["--scheduler", "tcp://x:1"], "--scheduler")
    blocker = tmp_path / "file"
    blocker.write_text("")
    one_line_exit_2(capsys, ["experiment", "formations", "urban", "--policies", "naive",
                             "--teams", "a=legged:1", "--out", str(blocker / "out")], "--out")
    one_line_exit_2(capsys, ["simulate", "urban", "--episodes", "1", "--events", str(bad)],
                    "events[0].robot")
    assert not (tmp_path / "o").exists()  # nothing ran


def test_cli_team_keeps_or_refuses_a_named_robot_event(tmp_path, capsys):
    from ctaf.cli import _load
    path = tmp_path / "u.toml"
    path.write_text(URBAN + LEGGED_EVENT)
    kept = _load(str(path), "legged:1,wheeled:1")
    (e,) = kept.events
    assert kept.robots[e.robot].id == "legged1" and e.kind == "mobility_failure"
    one_line_exit_2(capsys, ["simulate", str(path), "--episodes", "1", "--team", "wheeled:2"],
                    "events[0].robot", str(path))
    # the default formations include single wheeled: refused before any episode
    one_line_exit_2(capsys, ["experiment", "formations", str(path), "--policies", "naive",
                             "--episodes", "1", "--out", str(tmp_path / "o")], "events[0].robot")
    assert not (tmp_path / "o").exists()


def test_cli_formations_runs_with_events(tmp_path, capsys):
    ev = tmp_path / "ev.toml"
    ev.write_text('[[events]]\ntime_s = {uniform = [100, 200]}\nkind = "perception_failure"\n'
                  'robot = "any"\n')
    out = tmp_path / "o"
    assert main(["experiment", "formations", "urban", "--policies", "naive", "--teams",
                 "h=wheeled:1,legged:1,w=wheeled:2", "--episodes", "3", "--events", str(ev),
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "best" in text and "h " in text
    assert len(list(csv.DictReader((out / "formations.csv").read_text().splitlines()))) == 2
    # with events, the same teams also run without them, and the ranking is compared
    assert (out / "ranking.png").exists() and (out / "nominal" / "formations.csv").exists()
    ranking = (out / "ranking.md").read_text()
    assert ranking.count("| naive") == 2


def test_ranking_shift_ranks_each_policy_by_reward():
    from ctaf.experiments.formations import ranking_shift

    def summary(policy, name, reward):
        return {"policy": policy, "formation": name, "team": name,
                "reward": {"mean": reward, "ci95": [reward, reward]}}
    nominal = [summary("p", "a", 3.0), summary("p", "b", 2.0), summary("q", "a", 1.0)]
    events = [summary("p", "a", 1.0), summary("p", "b", 1.5), summary("q", "a", 0.5)]
    shift = {(r["policy"], r["formation"]): r for r in ranking_shift(nominal, events)}
    assert (shift["p", "a"]["nominal_rank"], shift["p", "a"]["events_rank"]) == (1, 2)
    assert (shift["p", "b"]["nominal_rank"], shift["p", "b"]["events_rank"]) == (2, 1)
    assert shift["q", "a"]["events_rank"] == 1
