"""The SubT Final case study (ctaf experiment case-study): what is read off the event
logs, on a hand-written log and on small imported worlds; resume; bad input."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from conftest import SUBT_DATA, require
from ctaf.cli import main
from ctaf.experiments import case_study as cs
from ctaf.experiments.metrics import METRICS
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import parse_scenario
from ctaf.world.subt import import_subt

FINALS = SUBT_DATA / "worlds" / "final_event"


def imported(number: str):
    dot = require(FINALS / number / f"final_event_{number}.dot")
    data, _ = import_subt(dot)
    return parse_scenario(data, str(dot))


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """final_event_04 (19 sectors), naive and supervision, 4 episodes each."""
    out = tmp_path_factory.mktemp("fe04")
    return cs.run_case_study(imported("04"), ["naive", "supervision"], 4, 3, out), out


class _Comms:
    """Sectors base, a, b, c: base and a link to the base station; with ``a_to_b`` a
    radio in a also links with one in b (a robot standing in a relays b)."""

    def __init__(self, a_to_b: bool = False):
        self.links = (0b0011, 0b0111 if a_to_b else 0b0011, 0b0110 if a_to_b else 0b0100,
                      0b1000)

    def tables(self, condition: int = 0):
        return self.links, 0b0011

    def condition(self, range_factor, cut):
        raise AssertionError("no outage in this log")


def _course(a_to_b: bool = False) -> cs.Course:
    family = {"base": "tunnel", "a": "tunnel", "b": "cave", "c": "cave"}
    difficulty = {("w1", "a"): "easy", ("w1", "b"): "easy", ("w1", "c"): "hard",
                  ("l1", "a"): "easy", ("l1", "b"): "easy", ("l1", "c"): "moderate"}
    for robot in ("w1", "l1"):
        difficulty[(robot, "base")] = "easy"
    return cs.Course(base="base", family=family, in_range=frozenset({"base", "a"}),
                     difficulty=difficulty, robot_type={"w1": "wheeled", "l1": "legged"},
                     families=("tunnel", "cave"), comms=_Comms(a_to_b),
                     index={"base": 0, "a": 1, "b": 2, "c": 3})


def _log() -> list[dict]:
    def begin(t, robot, kind, at, to):
        return {"t": t, "robot": robot, "action": "begin", "outcome": kind, "at": at,
                "to": to, "until": t + 5}

    def move(t, robot, to, outcome="arrived"):
        return {"t": t, "robot": robot, "action": f"frontier->{to}", "outcome": outcome}

    return [{"t": 0, "robot": "-", "action": "episode", "outcome": "x"},
            {"t": 0, "robot": "l1", "action": "deploy", "outcome": "ok"},
            {"t": 0, "robot": "w1", "action": "deploy", "outcome": "ok"},
            begin(0, "l1", "search", "base", "base"),
            begin(10, "w1", "frontier", "base", "a"), begin(15, "l1", "guided", "base", "a"),
            move(20, "w1", "a"), begin(20, "w1", "frontier", "a", "b"),
            move(25, "l1", "a"), begin(25, "l1", "frontier", "a", "b"),
            move(30, "w1", "b"), begin(30, "w1", "frontier", "b", "c"),
            move(35, "l1", "b"), move(40, "w1", "c"), begin(40, "w1", "frontier", "c", "b"),
            begin(45, "l1", "frontier", "b", "c"), move(50, "l1", "c", "failed"),
            move(50, "w1", "b"), begin(50, "w1", "frontier", "b", "a"),
            move(66, "w1", "a"), begin(66, "w1", "frontier", "a", "base"),
            move(70, "w1", "base"),
            {"t": 900, "robot": "l1", "action": "event:battery", "outcome": "lost"},
            {"t": 1000, "robot": "-", "action": "end", "outcome": "time limit"}]


def test_episode_facts_of_a_hand_written_log():
    course = _course()
    facts = cs.episode_facts(_log(), course)
    assert facts["visits"]["w1"] == {"tunnel": 2, "cave": 3}  # a twice; b, c, b
    assert facts["visits"]["l1"] == {"tunnel": 1, "cave": 1}  # the failed crossing: none
    assert facts["first_leave"] == {"w1": 10, "l1": 15}
    assert facts["out_changes"] == [(10, 1), (15, 1), (50, -1), (70, -1)]
    assert facts["lost"] == {"l1": 50}  # the later battery entry changes nothing
    assert facts["stays"] == [  # out of range, as they end: w1 in b, l1 in b, w1 in c, b
        {"robot": "w1", "difficulty": "easy", "hours": 10 / 3600, "returned": False},
        {"robot": "l1", "difficulty": "easy", "hours": 15 / 3600, "returned": False},
        {"robot": "w1", "difficulty": "hard", "hours": 10 / 3600, "returned": False},
        {"robot": "w1", "difficulty": "easy", "hours": 16 / 3600, "returned": True}]
    rates = {(r["type"], r["difficulty"]): r for r in cs.return_rates([facts], course)}
    assert rates[("wheeled", "easy")]["rate"]["mean"] == pytest.approx(3600 / 26)
    assert rates[("wheeled", "hard")]["rate"]["mean"] == 0.0
    assert rates[("legged", "easy")]["rate"]["mean"] == 0.0
    assert math.isnan(rates[("legged", "hard")]["rate"]["mean"])
    shares = cs.terrain_shares([facts], course)
    assert shares["wheeled"]["tunnel"]["mean"] == pytest.approx(0.4)
    assert shares["wheeled"]["cave"]["mean"] == pytest.approx(0.6)
    dep = cs.deployment([facts], course, grid_s=10.0)
    assert dep["peak_out"]["mean"] == 2
    assert list(dep["mean_out"][:9]) == [0, 1, 2, 2, 2, 1, 1, 0, 0]  # t = 0, 10, ..., 80


def test_a_relay_keeps_a_robot_in_radio_range():
    """With a link a-b, l1 standing in a (t 25-35) relays w1's arrival in b at 30: w1
    is first out of range in c (t 40); l1 in b is relayed by nobody (w1 is in b too)."""
    facts = cs.episode_facts(_log(), _course(a_to_b=True))
    assert [(e["robot"], e["hours"], e["returned"]) for e in facts["stays"]] == [
        ("l1", 15 / 3600, False), ("w1", 10 / 3600, False), ("w1", 16 / 3600, True)]


def test_ratio_ci_is_the_pooled_ratio():
    out = cs.ratio_ci([2, 0, 4], [1.0, 1.0, 2.0])
    assert out["mean"] == pytest.approx(1.5)
    lo, hi = out["ci95"]
    assert 0.0 <= lo < 1.5 < hi


def test_small_world_shares_sum_to_one_and_explored_is_the_rows_mean(small):
    result, out = small
    course = result["course"]
    assert course.families == ("tunnel",)
    for policy, res in result["policies"].items():
        rows = res["rows"]
        assert [r["index"] for r in rows] == [0, 1, 2, 3]
        explored = res["headline"]["explored_fraction"]["mean"]
        assert explored == pytest.approx(np.mean([r["explored_fraction"] for r in rows]))
        assert res["headline"]["found"]["mean"] == pytest.approx(
            np.mean([r["reward"] + r["found_unreported"] for r in rows]))
        for rtype, shares in res["terrain"].items():
            if shares["episodes"]:
                assert sum(shares[f]["mean"] for f in course.families) == pytest.approx(1.0)
        dep = res["deployment"]
        assert 0 <= dep["peak_out"]["mean"] <= 7
        assert all(0.0 <= d["left"] <= 1.0 for d in dep["first_leave"].values())
        # every robot visit in the logs is one arrival at a sector other than the base
        arrivals = sum(1 for p in res["logs"] for line in p.read_text().splitlines()
                       if "->" in (e := json.loads(line))["action"] and e["outcome"] == "arrived"
                       and e["action"].split("->")[1] != course.base)
        assert arrivals == sum(sum(c.values()) for f in res["facts"]
                               for c in f["visits"].values())
    # recording the logs changes nothing: the same rows as a run without them
    plain = run_episodes(imported("04"), "naive", 4, 3)
    assert [{k: r[k] for k in METRICS} for r in plain] == \
        [{k: r[k] for k in METRICS} for r in result["policies"]["naive"]["rows"]]
    with open(out / "case_study.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [r["policy"] for r in table[:2]] == ["naive", "supervision"]
    assert float(table[0]["explored"]) == pytest.approx(
        result["policies"]["naive"]["headline"]["explored_fraction"]["mean"], abs=1e-4)
    assert table[-1]["world"].startswith("human team") and table[-1]["reported"] == "11"
    md = (out / "case_study.md").read_text()
    assert "| paper, simulated (Sec. V-C)" in md and "73%" in md
    for name in ("explored", "terrain", "timeline", "returns"):
        assert (out / f"{name}.png").stat().st_size > 10_000


@pytest.mark.slow
def test_three_families_on_final_event_07(tmp_path):
    result = cs.run_case_study(imported("07"), ["naive"], 3, 0, tmp_path)
    course, res = result["course"], result["policies"]["naive"]
    assert course.families == ("tunnel", "urban", "cave")
    share = course.course_share()
    assert sum(share.values()) == pytest.approx(1.0)
    assert share == pytest.approx({"tunnel": 44 / 105, "urban": 38 / 105, "cave": 23 / 105},
                                  abs=0.02)
    for shares in res["terrain"].values():
        if shares["episodes"]:
            assert sum(shares[f]["mean"] for f in course.families) == pytest.approx(1.0)
    # a stairwell next to the staging area bounds the wheeled robots to the urban part
    assert course.reachable["flying"] == set(course.family)
    assert {course.family[s] for s in course.reachable["wheeled"]} == {"urban"}
    assert res["terrain"]["wheeled"]["urban"]["mean"] == 1.0


def test_resume_after_a_kill_loses_and_duplicates_nothing(tmp_path):
    world = tmp_path / "fe06.toml"
    from ctaf.world.subt import write_scenario
    data, _ = import_subt(require(FINALS / "06" / "final_event_06.dot"))
    write_scenario(data, world)
    argv = ["experiment", "case-study", str(world), "--policies", "naive,supervision",
            "--episodes", "3", "--out", str(tmp_path / "out")]
    assert main(argv) == 0
    store = tmp_path / "out" / "rows.jsonl"
    assert not (tmp_path / "out" / "rows").exists()  # one store, no empty folder beside it
    first = (tmp_path / "out" / "case_study.csv").read_text()
    lines = store.read_text().splitlines()
    assert len(lines) == 6
    store.write_text("\n".join(lines[:4]) + "\n" + lines[4][:25])  # killed mid-row
    assert main(argv) == 0
    again = store.read_text().splitlines()
    keys = [(r["policy"], r["index"]) for r in map(json.loads, again)]
    assert len(keys) == len(set(keys)) == 6
    assert (tmp_path / "out" / "case_study.csv").read_text() == first
    assert main(argv) == 0  # everything stored: nothing appended
    assert store.read_text().splitlines() == again


def test_team_order_and_workers_do_not_change_the_results(tmp_path):
    world = tmp_path / "fe06.toml"
    from ctaf.world.subt import write_scenario
    data, _ = import_subt(require(FINALS / "06" / "final_event_06.dot"))
    write_scenario(data, world)
    tables = []
    for k, (team, workers) in enumerate((("legged:2,wheeled:1,flying:1", "1"),
                                         ("flying:1,wheeled:1,legged:2", "1"),
                                         ("legged:2,wheeled:1,flying:1", "2"))):
        out = tmp_path / f"o{k}"
        assert main(["experiment", "case-study", str(world), "--team", team, "--policies",
                     "naive", "--episodes", "3", "--workers", workers, "--out", str(out)]) == 0
        tables.append([(out / f).read_text() for f in ("case_study.csv", "terrain.csv",
                                                       "deployment.csv", "returns.csv")])
    assert tables[0] == tables[1] == tables[2]


def exit_code(argv: list[str]) -> int:
    """``main(argv)``'s code, also when argparse exits (SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize("args, flag", [
    (["--policies", "naive,nope"], "--policies"),
    (["--policies", ","], "--policies"),
    (["--team", "legged:x"], "--team"),
    (["--mcts", "iterations=5", "--policies", "naive"], "--mcts"),
    (["--episodes", "0"], "--episodes"),
    (["--calibration", "/no/such.json"], "/no/such.json"),
])
def test_bad_input_is_one_line_and_exit_code_2(args, flag, tmp_path, capsys):
    out = tmp_path / "out"
    assert exit_code(["experiment", "case-study", "urban", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and flag in err
    assert not (out / "rows.jsonl").exists()


def test_missing_world_and_unwritable_out_exit_2_before_any_work(tmp_path, capsys):
    assert main(["experiment", "case-study", str(tmp_path / "none.toml"), "--out",
                 str(tmp_path / "o")]) == 2
    assert "none.toml" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["experiment", "case-study", "urban", "--policies", "naive", "--out",
                 str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--out" in err
