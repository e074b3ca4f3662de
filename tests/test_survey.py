"""Tests for the SubT survey (ctaf.experiments.survey, ``ctaf experiment subt``)."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from ctaf.cli import main
from ctaf.errors import InputError
from ctaf.experiments.runner import run_episodes
from ctaf.experiments.survey import find_worlds, import_world, pooled_difference, run_survey
from ctaf.world.subt import DEFAULT_TEAM

from conftest import SUBT_DATA as DATA
WORLDS = DATA / "worlds"
needs_data = pytest.mark.usefixtures("subt_worlds")  # fails, never skips, without the data

# a mesh-based world (derived poses), a tiled one, and one without artifacts
SMALL = ["final_event_06", "urban_circuit_02", "simple_tunnel_01"]


@needs_data
def test_survey_pairs_episodes_per_world_and_resumes(tmp_path):
    out = tmp_path / "survey"
    text, rows = run_survey(WORLDS, ["naive", "random"], 3, 5, out_dir=out, only=SMALL)
    by_world = {r["world"]: r for r in rows}
    assert [r["world"] for r in rows] == SMALL
    assert by_world["final_event_06"]["poses"] == "derived"
    assert by_world["urban_circuit_02"]["poses"] == "sdf"
    assert by_world["simple_tunnel_01"]["skipped"] == "no artifacts to find"
    stored = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    assert len(stored) == 2 * 2 * 3  # two worlds run, two policies, three episodes
    # the paired difference is the mean of per-episode differences on the same seeds
    for world in ("final_event_06", "urban_circuit_02"):
        scenario, _ = import_world(next(WORLDS.rglob(f"{world}.dot")), DEFAULT_TEAM)
        naive, rand = (run_episodes(scenario, p, 3, 5, store=out / "rows.jsonl")
                       for p in ("naive", "random"))
        diffs = [a["reward"] - b["reward"] for a, b in zip(naive, rand)]
        assert [a["index"] for a in naive] == [b["index"] for b in rand] == [0, 1, 2]
        assert by_world[world]["paired"] == diffs
        assert by_world[world]["difference"] == pytest.approx(sum(diffs) / 3)
        assert by_world[world]["naive_reward"] == pytest.approx(
            sum(a["reward"] for a in naive) / 3)
        lo, hi = by_world[world]["ci95"]
        assert lo <= by_world[world]["difference"] <= hi
    assert len((out / "rows.jsonl").read_text().splitlines()) == len(stored)  # all reused
    with open(out / "survey.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [r["world"] for r in table] == SMALL and table[2]["skipped"] == "no artifacts to find"
    assert (out / "survey.png").stat().st_size > 0 and "| world" in (out / "survey.md").read_text()
    assert "naive ahead of random on " in text and " of 2 worlds" in text
    # a rerun reads the stored rows: the same table, nothing appended
    again, _ = run_survey(WORLDS, ["naive", "random"], 3, 5, out_dir=out, only=SMALL)
    assert again == text
    assert len((out / "rows.jsonl").read_text().splitlines()) == len(stored)


@needs_data
def test_a_world_that_does_not_import_is_skipped_with_its_reason(tmp_path):
    shutil.copy(WORLDS / "urban_circuit" / "02" / "urban_circuit_02.dot", tmp_path)
    shutil.copy(WORLDS / "urban_circuit" / "02" / "urban_circuit_02.sdf", tmp_path)
    (tmp_path / "broken.dot").write_text("graph {\n  0 -- 1\n")
    _, rows = run_survey(tmp_path, ["naive", "random"], 2, 0)
    broken = next(r for r in rows if r["world"] == "broken")
    assert broken["skipped"].startswith("import failed: ")
    assert "broken.dot" in broken["skipped"]
    assert "difference" in next(r for r in rows if r["world"] == "urban_circuit_02")


def test_bad_survey_input_is_one_line_and_exit_code_2(tmp_path, capsys):
    with pytest.raises(InputError, match="no such folder"):
        find_worlds(tmp_path / "missing")
    with pytest.raises(InputError, match="no .dot"):
        find_worlds(tmp_path)
    for argv, field in ((["experiment", "subt", str(tmp_path / "missing")], "folder"),
                        (["experiment", "subt", str(tmp_path), "--policies", "naive,nope"],
                         "--policies"),
                        (["experiment", "subt", str(tmp_path), "--policies", "naive"],
                         "--policies"),
                        (["experiment", "subt", str(tmp_path), "--team", "tank:2"], "--team"),
                        (["experiment", "subt", str(tmp_path), "--calibration",
                          str(tmp_path / "none.json")], "none.json")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and field in err, err


@needs_data
def test_only_names_worlds_that_exist():
    with pytest.raises(InputError, match="no world 'atlantis'"):
        find_worlds(WORLDS, ["urban_qual", "atlantis"])
    assert [w.stem for w in find_worlds(WORLDS, ["urban_qual"])] == ["urban_qual"]


@needs_data
@pytest.mark.slow
def test_mcts_beats_naive_over_small_worlds_of_three_circuits(tmp_path):
    """An urban, a cave and a Finals world, 12 paired episodes each (the survey's count).

    With 6 episodes each this held until the joint-decision revision of 18 Dec and then
    missed narrowly (+2.17 [-0.02, 4.35]); the threshold is unchanged, the test has
    the survey's power now."""
    worlds = ["urban_circuit_02", "cave_circuit_05", "final_event_02"]
    text, rows = run_survey(WORLDS, ["mcts", "naive"], 12, 0, workers=2, only=worlds)
    assert all(len(r["paired"]) == 12 for r in rows)
    pooled = pooled_difference(rows)
    assert pooled["ci95"][0] > 0, (pooled, text)


@needs_data
def test_the_survey_command_prints_the_table_and_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["experiment", "subt", str(WORLDS), "--only", "urban_circuit_02,simple_tunnel_01",
            "--policies", "naive,random", "--episodes", "2", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "urban_circuit_02" in printed and "skipped: no artifacts to find" in printed
    assert f"wrote {out}/survey.csv, survey.md, survey.png" in printed
    before = (out / "survey.png").read_bytes()
    assert main(argv[:4] + ["simple_tunnel_01"] + argv[5:]) == 0  # nothing to run
    assert "no world was run" in capsys.readouterr().out
    assert (out / "survey.png").read_bytes() != before  # no stale figure left behind
