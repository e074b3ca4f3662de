"""Table I and the deployment plan: outputs exist and hold what they claim."""

from __future__ import annotations

import csv
import warnings


warnings.filterwarnings("ignore", message=".*calibration.*")


def test_table1_writes_csv_md_png(tmp_path):
    from ctaf.experiments.table1 import POLICIES, format_rows, run_table1
    rows = run_table1(episodes=4, workers=1, seed=3, out_dir=tmp_path,
                      mcts_options={"iterations": 20}, progress=False)
    assert [r["policy"] for r in rows] == list(POLICIES)
    for name in ("table1.csv", "table1.md", "table1.png"):
        assert (tmp_path / name).stat().st_size > 0
    with open(tmp_path / "table1.csv") as fh:
        got = list(csv.DictReader(fh))
    assert [g["policy"] for g in got] == list(POLICIES)
    for r in rows:
        assert r["episodes"] == 4
        assert r["reward_lo"] <= r["reward_mean"] <= r["reward_hi"]
        assert 0 <= r["failures_mean"] <= 2
    text = format_rows(rows)
    assert "full supervision" in text and "3.58" in text


def test_plan_has_nominal_and_one_contingency_per_robot(tmp_path):
    from ctaf.experiments.plan import run_plan
    plan, text = run_plan("urban", seed=0, out=tmp_path / "plan.png",
                          policy_options={"iterations": 30})
    assert set(plan["contingencies"]) == {"legged1", "wheeled1"}
    assert (tmp_path / "plan.png").stat().st_size > 0
    assert "NOMINAL" in text and "CONTINGENCY" in text
    for rid, case in plan["contingencies"].items():
        lost = [s for s in case["steps"][rid] if s["action"].startswith("LOST")]
        assert lost, rid  # the forced failure shows in the failed robot's steps
        assert case["failures"] >= 1
    steps = plan["nominal"]["steps"]
    assert any(s["supervised"] for seq in steps.values() for s in seq)


def test_plan_is_the_same_for_any_worker_count(tmp_path):
    from ctaf.experiments.plan import deployment_plan
    one = deployment_plan("urban", seed=0, policy_options={"iterations": 30}, tries=4,
                          workers=1, progress=False)
    two = deployment_plan("urban", seed=0, policy_options={"iterations": 30}, tries=4,
                          workers=2, progress=False)
    assert one == two


def test_plan_says_when_no_episode_is_failure_free():
    import dataclasses

    from ctaf.experiments.plan import deployment_plan, format_plan
    from ctaf.world.scenario import Event, load_scenario
    sc = load_scenario("urban")
    doomed = dataclasses.replace(sc, events=(Event(time_s=1.0, kind="mobility_failure",
                                                   robot=1),))
    plan = deployment_plan(doomed, seed=0, policy_options={"iterations": 20}, tries=3,
                           progress=False)
    assert plan["failure_free"] is False and plan["tried"] == 3
    assert plan["nominal"]["failures"] >= 1
    assert "no episode without a robot lost in 3 seeds" in format_plan(plan)
    ok = deployment_plan("urban", seed=0, policy_options={"iterations": 20}, tries=3,
                         progress=False)
    assert "no episode without" not in format_plan(ok) or not ok["failure_free"]
