"""Experiment commands: tables printed and written as CSV / Markdown / PNG."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from ctaf.experiments.formations import run_formations, team_scenario
from ctaf.experiments.metrics import mean_ci


def test_mean_ci_matches_t_interval():
    ci = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert ci["mean"] == 2.5
    # t(0.975, 3) = 3.182; sd = 1.291; half = 3.182 * 1.291 / 2 = 2.054
    assert abs(ci["ci95"][0] - (2.5 - 2.054)) < 1e-2


def test_team_scenario_replaces_team(urban):
    s = team_scenario(urban, "legged:2,flying:1")
    assert [r.type for r in s.robots] == ["legged", "legged", "flying"]


def test_formations_diversity_beats_wheeled_only(urban, tmp_path):
    """Wheeled-only teams cannot take the stairs: they score less than any team with legs."""
    table, summaries = run_formations(
        urban, {"wheeled": "wheeled:2", "hybrid": "wheeled:1,legged:1"}, "supervision",
        episodes=150, seed=3, out_dir=tmp_path, progress=False)
    by = {s["formation"]: s for s in summaries}
    assert by["hybrid"]["reward"]["ci95"][0] > by["wheeled"]["reward"]["ci95"][1]
    assert by["hybrid"]["best"] and not by["wheeled"]["best"]
    assert by["wheeled"]["paired_diff"]["ci95"][1] < 0
    assert (tmp_path / "formations.png").stat().st_size > 1000
    with open(tmp_path / "formations.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["formation"] for r in rows] == ["wheeled", "hybrid"]


def test_cli_compare_writes_tables(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "compare", "urban", "--episodes",
                           "40", "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "supervision" in proc.stdout and "random" in proc.stdout
    md = (tmp_path / "compare.md").read_text().splitlines()
    assert md[0].startswith("| policy") and md[4].startswith("| random") and md[5] == ""
    assert "paired by episode" in proc.stdout
    paired = list(csv.DictReader(open(tmp_path / "paired.csv")))
    assert [(r["policy"], r["against"], r["episodes"]) for r in paired] == [
        ("supervision", "naive", "40"), ("supervision", "random", "40")]
    assert (tmp_path / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paired_differences_pair_episodes_by_index():
    from ctaf.experiments.compare import paired_differences

    def rows(rewards):
        return [{"index": k, "reward": r, "robot_failures": 0, "mission_time_s": 10.0 * r}
                for k, r in enumerate(rewards)]

    same = paired_differences({"a": rows([1, 5, 2, 7]), "b": rows([1, 5, 2, 7])}, ["a", "b"])
    assert same[0]["reward"] == {"mean": 0.0, "ci95": [0.0, 0.0]}
    shifted = paired_differences({"a": rows([2, 6, 3, 8]), "b": rows([1, 5, 2, 7])}, ["a", "b"])
    assert shifted[0]["reward"]["ci95"] == [1.0, 1.0]
    assert shifted[0]["mission_time_s"]["mean"] == pytest.approx(10.0)
    with pytest.raises(ValueError, match="do not pair"):
        paired_differences({"a": rows([1, 2]), "b": rows([1, 2])[::-1]}, ["a", "b"])


def test_cli_compare_rejects_unknown_policy():
    proc = subprocess.run([sys.executable, "-m", "ctaf.cli", "compare", "urban", "--policies",
                           "naive,greedy"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--policies" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_paired_diff_pairs_by_seed_and_index():
    from ctaf.experiments.metrics import paired_diff
    a = [{"seed": 0, "index": k, "reward": r} for k, r in enumerate([3, 1, 4])]
    b = [{"seed": 0, "index": k, "reward": r} for k, r in enumerate([1, 1, 1])]
    assert paired_diff(a, b)["mean"] == pytest.approx(5 / 3)
    with pytest.raises(ValueError):
        paired_diff(a, b[::-1])
