"""The formation search: enumeration, racing on common seeds, the front, the command."""

from __future__ import annotations

import pytest

from ctaf.cli import main
from ctaf.errors import InputError
from ctaf.experiments.search import (best_per_cost, candidates, pareto_front, parse_costs,
                                     run_search)

COSTS = {"legged": 3.0, "wheeled": 1.0}


def test_candidates_enumerate_every_composition_within_count_and_budget():
    teams = candidates(["legged", "wheeled"], 2, COSTS)
    assert sorted(t.spec for t in teams) == sorted(
        ["legged:1", "legged:2", "wheeled:1", "wheeled:2", "legged:1,wheeled:1"])
    assert [t.cost for t in teams] == sorted(t.cost for t in teams)
    cheap = candidates(["legged", "wheeled"], 3, COSTS, budget=4)
    assert {t.spec for t in cheap} == {"wheeled:1", "wheeled:2", "wheeled:3", "legged:1",
                                       "legged:1,wheeled:1"}
    assert len(candidates(["flying", "legged", "wheeled"], 3,
                          {"flying": 2, **COSTS})) == 19  # C(3+3, 3) - 1


@pytest.mark.parametrize("call, field", [
    (lambda: candidates(["legged"], 0, COSTS), "--max-robots"),
    (lambda: candidates(["legged"], 2, COSTS, budget=1.0), "--budget"),
    (lambda: parse_costs("legged=3,flying=2", ["legged"]), "--cost"),
    (lambda: parse_costs("legged=3", ["legged", "wheeled"]), "--cost"),
    (lambda: parse_costs("legged=-1", ["legged"]), "--cost"),
])
def test_bad_search_inputs_name_their_flag(call, field):
    with pytest.raises(InputError) as exc:
        call()
    assert exc.value.field == field


def test_front_and_best_per_budget():
    def s(team, cost, reward, failures):
        return {"team": team, "cost": cost, "reward": {"mean": reward},
                "robot_failures": {"mean": failures}}
    rows = [s("a", 1, 1.0, 0.2), s("b", 2, 0.9, 0.5), s("c", 3, 2.0, 0.9), s("d", 3, 1.5, 0.1)]
    assert pareto_front(rows) == {"a", "c", "d"}  # b costs more, earns less, loses more
    assert best_per_cost(rows) == {1: "a", 2: "a", 3: "c"}


def test_racing_keeps_the_best_team_and_gives_it_the_most_episodes(urban, tmp_path):
    # under naive autonomy two legged robots are clearly the best of these teams
    text, summaries, rounds = run_search(urban, ["legged", "wheeled"], 2, COSTS,
                                         policy="naive", max_episodes=160, out_dir=tmp_path,
                                         progress=False)
    by = {s["team"]: s for s in summaries}
    assert by["legged:2"]["dropped"] is None
    assert by["legged:2"]["episodes"] == max(s["episodes"] for s in summaries)
    assert by["wheeled:1"]["dropped"] is not None
    assert sum(s["episodes"] for s in summaries) < 160 * len(summaries)
    for name in ("search.csv", "search.md", "search.png"):
        assert (tmp_path / name).exists()
    # resume: the same answer from the stored rows, nothing appended
    sizes = {p: p.stat().st_size for p in (tmp_path / "rows").iterdir()}
    again, summaries2, _ = run_search(urban, ["legged", "wheeled"], 2, COSTS, policy="naive",
                                      max_episodes=160, out_dir=tmp_path, progress=False)
    assert again == text
    assert sizes == {p: p.stat().st_size for p in (tmp_path / "rows").iterdir()}


def test_episode_counts_do_not_depend_on_the_worker_count(urban):
    counts = []
    for workers in (1, 2):
        _, summaries, rounds = run_search(urban, ["legged", "wheeled"], 2, COSTS,
                                          policy="naive", max_episodes=80, workers=workers,
                                          progress=False)
        counts.append(([(s["team"], s["episodes"]) for s in summaries], rounds))
    assert counts[0] == counts[1]


@pytest.mark.parametrize("extra, field", [
    (["--max-robots", "0"], "--max-robots"),
    (["--cost", "legged=3,wheeled=1,flying=2"], "--cost"),
    (["--budget", "0.5"], "--budget"),
])
def test_cli_rejections_are_one_line(tmp_path, capsys, extra, field):
    argv = ["experiment", "formation-search", "urban", "--types", "legged,wheeled",
            "--max-robots", "2", "--cost", "legged=3,wheeled=1", "--policy", "naive",
            "--out", str(tmp_path)]
    for flag, value in zip(extra[::2], extra[1::2]):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err


def test_epistemic_search_says_how_often_each_pareto_team_stays_best(urban):
    _, summaries, _ = run_search(urban, ["legged", "wheeled"], 1, COSTS, policy="naive",
                                 min_episodes=20, max_episodes=40, epistemic=10,
                                 progress=False)
    by = {s["team"]: s for s in summaries}
    assert by["wheeled:1"]["stays_best"] == {"share": 1.0, "draws": by["wheeled:1"]["stays_best"]
                                             ["draws"], "rivals": 1}
    legged = by["legged:1"]["stays_best"]
    assert legged["rivals"] == 2 and legged["draws"] >= 2 and 0.0 <= legged["share"] <= 1.0


def test_cli_search_adds_the_events_once(tmp_path, monkeypatch):
    from pathlib import Path
    from ctaf.experiments import search
    events = Path(__file__).resolve().parents[1] / "experiments" / "formations_under_events.toml"
    seen = []
    real = search.run_episodes

    def spy(scenario, *args, **kwargs):
        seen.append(len(scenario.events))
        return real(scenario, *args, **kwargs)
    monkeypatch.setattr(search, "run_episodes", spy)
    assert main(["experiment", "formation-search", "urban", "--types", "legged",
                 "--max-robots", "1", "--cost", "legged=3", "--policy", "naive",
                 "--max-episodes", "20", "--events", str(events), "--out", str(tmp_path)]) == 0
    assert seen and set(seen) == {4}  # the file holds four events
