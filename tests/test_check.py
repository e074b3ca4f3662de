"""Episode invariants and determinism (`ctaf check`, ctaf/experiments/check.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from joblib import Parallel, delayed

from ctaf.cli import main
from ctaf.experiments.check import (check_scenario, episode_violations, most_guided_at_once,
                                    random_scenario)
from ctaf.planning.registry import make_policy
from ctaf.seeding import episode_rng
from ctaf.sim.world import run_episode
from ctaf.capability.defaults import load_model
from ctaf.mission.model import MissionModel
from ctaf.world.scenario import load_scenario

ROW = {"reward": 1, "found_unreported": 1, "artifacts_total": 3, "robot_failures": 0,
       "mission_time_s": 100.0}


def _entry(t, robot, action, outcome="ok", **extra):
    return {"t": t, "robot": robot, "action": action, "outcome": outcome, **extra}


def _guided(t, robot, until):
    return [_entry(t, robot, "supervisor", "guiding"),
            _entry(t, robot, "begin", "guided", until=until),
            _entry(until, robot, "guided->m2", "arrived")]


def test_overlapping_guided_moves_break_capacity_one():
    urban = load_scenario("urban")
    log = _guided(0.0, "a", 50.0) + _guided(50.0, "b", 80.0)
    assert most_guided_at_once(log) == 1
    assert episode_violations(ROW, log, urban) == []
    overlapping = sorted(_guided(0.0, "a", 50.0) + _guided(20.0, "b", 80.0), key=lambda e: e["t"])
    assert most_guided_at_once(overlapping) == 2
    assert "supervisor guided 2 at once" in episode_violations(ROW, overlapping, urban)[0]


def test_a_mobility_loss_ends_the_guidance_and_any_later_act_is_flagged():
    urban = load_scenario("urban")
    log = [*_guided(0.0, "a", 50.0)[:2], _entry(10.0, "a", "rate:mobility_failure", "a"),
           *_guided(10.0, "b", 30.0)]
    assert most_guided_at_once(log) == 1
    assert episode_violations(ROW, log, urban) == []
    log.append(_entry(40.0, "a", "begin", "frontier"))
    assert "a acts after losing mobility" in episode_violations(ROW, log, urban)[0]


@pytest.mark.parametrize("change, message", [
    ({"found_unreported": 5}, "<= total"), ({"robot_failures": 9}, "failures 9"),
    ({"mission_time_s": 1e9}, "> limit")])
def test_row_invariants(change, message):
    assert message in episode_violations({**ROW, **change}, [], load_scenario("urban"))[0]


def test_a_world_guiding_two_at_once_is_caught_against_capacity_one():
    two = dataclasses.replace(load_scenario("urban"), supervisor_capacity=2)
    one = dataclasses.replace(two, supervisor_capacity=1)
    model = MissionModel(two, load_model())
    flagged = 0
    for k in range(30):
        result = run_episode(model, make_policy("supervision"), episode_rng(0, k), record=True)
        assert not episode_violations(result.row(), result.log, two)
        if most_guided_at_once(result.log) == 2:
            flagged += 1
            assert "supervisor guided 2" in episode_violations(result.row(), result.log, one)[0]
    assert flagged > 0  # the world did guide two at once, and the check saw it


def test_check_passes_on_urban_for_every_policy():
    report = check_scenario(load_scenario("urban"), ["naive", "random", "supervision", "mcts"],
                            8, seed=3, repeats=2, options={"iterations": 20})
    assert report.ok and sum(report.episodes.values()) == 32


def test_cli_check(capsys):
    assert main(["check", "urban", "--episodes", "4", "--policies", "naive,random"]) == 0
    assert capsys.readouterr().out.strip().endswith("ok")
    assert main(["check", "urban", "--episodes", "0"]) == 2  # argparse's refusal, one line
    assert main(["check", "urban", "--policies", "nope"]) == 2


def _check_random(seed: int, policies: list[str], episodes: int, options: dict) -> tuple[int, list]:
    scenario = random_scenario(np.random.default_rng(seed), f"random-{seed}")
    report = check_scenario(scenario, policies, episodes, seed=seed, repeats=1, options=options)
    broken = [(seed, p, v) for p, vs in report.violations.items() for v in vs]
    broken += [(seed, p, "nondeterministic") for p, vs in report.nondeterministic.items() if vs]
    return sum(report.episodes.values()), broken


@pytest.mark.slow
@pytest.mark.parametrize("policies, scenarios, episodes, options", [
    (["naive", "random"], 200, 250, {}),            # 10^5 episodes
    (["mcts"], 50, 20, {"iterations": 20}),         # 10^3 episodes
])
def test_invariants_hold_over_random_generated_scenarios(policies, scenarios, episodes, options):
    results = Parallel(n_jobs=2)(delayed(_check_random)(seed, policies, episodes, options)
                                 for seed in range(scenarios))
    assert sum(n for n, _ in results) == scenarios * episodes * len(policies)
    broken = [b for _, bs in results for b in bs]
    assert broken == [], broken[:5]


def test_an_episode_that_raises_is_stored_reported_and_retried(tmp_path, monkeypatch, capsys):
    from ctaf.errors import EpisodeErrors
    from ctaf.experiments.runner import read_store, run_episodes
    from ctaf.planning import baselines
    urban = load_scenario("urban")
    store = tmp_path / "rows.jsonl"
    reset = baselines.NaiveAutonomy.reset

    def faulty(self, model, rng):
        if faulty.calls == 3:
            faulty.calls += 1
            raise RuntimeError("injected fault")
        faulty.calls += 1
        return reset(self, model, rng)
    faulty.calls = 0
    monkeypatch.setattr(baselines.NaiveAutonomy, "reset", faulty)
    with pytest.raises(EpisodeErrors) as caught:
        run_episodes(urban, "naive", 8, seed=5, store=store, chunk_size=2)
    assert [(r["seed"], r["index"]) for r in caught.value.rows] == [(5, 3)]
    assert "injected fault" in caught.value.rows[0]["traceback"]
    stored = read_store(store)
    assert len(stored) == 8 and sum("error" in r for r in stored.values()) == 1
    rows = run_episodes(urban, "naive", 8, seed=5, store=store)  # retries episode 3 only
    assert faulty.calls == 9 and all("error" not in r for r in rows)
    assert rows == run_episodes(urban, "naive", 8, seed=5)
