"""The experiment report (ctaf report), provenance.json, and the Parquet export
(ctaf results export), on small real runs of every experiment command."""

from __future__ import annotations

import base64
import csv
import html
import json
import os
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from conftest import SUBT_DATA, require
from ctaf.cli import main
from ctaf.report import experiment
from ctaf.report.experiment import read_rows

WORLDS = SUBT_DATA / "worlds"
EVENTS = Path(__file__).resolve().parents[1] / "experiments" / "formations_under_events.toml"
SWEEP = """format = "ctaf-sweep/1"
name = "tiny"
scenario = "urban"
policies = ["naive"]
episodes = 3
[grid]
"comms.range_m" = [20.0, 40.0]
team = ["legged:1", "legged:1,wheeled:1"]
"""
COMMANDS = {
    "table1": ["experiment", "table1", "--episodes", "2", "--iterations", "5", "--out", "table1"],
    "compare": ["compare", "urban", "--policies", "naive,supervision", "--episodes", "3",
                "--out", "compare"],
    "formations": ["experiment", "formations", "urban", "--policies", "naive", "--teams",
                   "duo=legged:1,wheeled:1,solo=legged:1", "--episodes", "3",
                   "--events", str(EVENTS), "--out", "formations"],
    "sweep": ["sweep", "tiny.toml", "--out", "sweep"],
    "subt": ["experiment", "subt", str(WORLDS), "--only", "urban_circuit_02", "--episodes",
             "2", "--policies", "naive,random", "--out", "subt"],
    "formation-search": ["experiment", "formation-search", "urban", "--types",
                         "legged,wheeled", "--max-robots", "2", "--cost", "legged=3,wheeled=1",
                         "--policy", "naive", "--min-episodes", "4", "--max-episodes", "8",
                         "--out", "search"],
    "case-study": ["experiment", "case-study", "urban", "--policies", "naive,supervision",
                   "--episodes", "3", "--out", "case_study"],
}
KINDS = list(COMMANDS)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One small run of each command, in its own folder under one root."""
    root = tmp_path_factory.mktemp("runs")
    (root / "tiny.toml").write_text(SWEEP)
    require(WORLDS)  # missing shared data fails, as elsewhere in the suite
    cwd = os.getcwd()
    os.chdir(root)
    try:
        for kind, argv in COMMANDS.items():
            assert main(argv) == 0, kind
    finally:
        os.chdir(cwd)
    return root


def folder(runs: Path, kind: str) -> Path:
    return runs / COMMANDS[kind][COMMANDS[kind].index("--out") + 1]


class _Checker(HTMLParser):
    """Tags open and close in order; records every src/href."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self):
        super().__init__()
        self.stack, self.refs, self.errors = [], [], []

    def handle_starttag(self, tag, attrs):
        self.refs += [v for k, v in attrs if k in ("src", "href")]
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack.pop() != tag:
            self.errors.append(tag)


def check_html(text: str) -> list[str]:
    assert text.startswith("<!DOCTYPE html>")
    checker = _Checker()
    checker.feed(text)
    checker.close()
    assert not checker.errors and not checker.stack
    return checker.refs


def md_cells(path: Path) -> list[str]:
    cells = []
    for line in path.read_text().splitlines():
        if line.startswith("|"):
            cells += [c.strip() for c in line.strip().strip("|").split("|")
                      if c.strip() and set(c.strip()) - set("-:")]
    return cells


@pytest.mark.parametrize("kind", KINDS)
def test_provenance_written(runs, kind):
    prov = json.loads((folder(runs, kind) / "provenance.json").read_text())
    assert prov["format"] == "ctaf-provenance/1"
    assert prov["command"] == "ctaf " + " ".join(COMMANDS[kind])
    assert prov["config"]["out"] == COMMANDS[kind][-1]
    assert prov["ctaf_version"] and prov["python"] and prov["numpy"] and prov["date"]
    assert prov["git"] is None or len(prov["git"]["revision"]) == 40
    assert prov["cwd"] == str(runs)


@pytest.mark.parametrize("kind", KINDS)
def test_report_renders(runs, kind, tmp_path, capsys):
    src = folder(runs, kind)
    out = tmp_path / "report.html"
    assert main(["report", str(src), "-o", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    page = out.read_text()
    refs = check_html(page)
    assert all(r.startswith("data:image/png;base64,") for r in refs)  # nothing to fetch
    pngs = sorted(src.rglob("*.png"))
    assert pngs and len(refs) == len(pngs)
    assert base64.b64decode(refs[0].split(",", 1)[1]) == pngs[0].read_bytes()
    mds, csvs = list(src.rglob("*.md")), list(src.rglob("*.csv"))
    assert mds and csvs
    for path in mds:
        for cell in md_cells(path):
            assert html.escape(cell, quote=False) in page, (path.name, cell)
    for path in csvs:
        with open(path, newline="") as fh:
            for row in csv.reader(fh):
                for cell in row:
                    assert html.escape(cell, quote=False) in page, (path.name, cell)
    assert html.escape(json.loads((src / "provenance.json").read_text())["command"]) in page


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "table1"])
def test_report_with_replays(runs, kind, tmp_path):
    """Each chosen episode is rebuilt from provenance.json (its fingerprint checked) and
    re-run with a log that ends as its stored row did."""
    src, out = folder(runs, kind), tmp_path / "rep.html"
    info = experiment.write_report(src, out, replays=True)
    assert [r.get("note") for r in info["replays"]] == [None] * 3
    page = out.read_text()
    links = [r for r in check_html(page) if not r.startswith("data:")]
    assert len(links) == 3 and all(r.startswith("rep_replays/") for r in links)
    stores = experiment.find_stores(src)
    rows = [r for s in stores for r in read_rows(s.path)]
    picks = experiment.choose_episodes(stores)
    assert [p[0] for p in picks] == ["best", "worst", "robot lost"]
    assert picks[0][2]["reward"] == max(r["reward"] for r in rows)
    assert picks[1][2]["reward"] == min(r["reward"] for r in rows)
    assert picks[2][2]["robot_failures"] > 0
    for link, (_, _, row) in zip(links, picks):
        assert (tmp_path / link).is_file()
        log = [json.loads(x) for x in (tmp_path / link).with_suffix(".jsonl").read_text()
               .splitlines()]
        assert log[0]["action"] == "episode" and log[-1]["action"] == "end"
        assert log[0]["policy"] == row["policy"]
        assert (log[-1]["reward"], log[-1]["failures"]) == (row["reward"],
                                                            row["robot_failures"])


def test_choose_episodes(tmp_path):
    store = tmp_path / "rows.jsonl"
    rows = [{"policy": "naive", "seed": 0, "index": k, "reward": r, "robot_failures": f,
             "mission_time_s": 100.0, "explored_fraction": 0.5, "found_unreported": 0}
            for k, (r, f) in enumerate([(2, 0), (5, 1), (0, 0), (3, 2), (1, 1)])]
    store.write_text("".join(json.dumps(r) + "\n" for r in rows))
    picks = experiment.choose_episodes([experiment.Store(store, "rows.jsonl")])
    assert [(label, r["index"]) for label, _, r in picks] == [
        ("best", 1), ("worst", 2), ("robot lost", 3)]
    store.write_text("".join(json.dumps(r) + "\n" for r in rows[:3]))
    picks = experiment.choose_episodes([experiment.Store(store, "rows.jsonl")])
    assert [(label, r["index"]) for label, _, r in picks] == [
        ("best, robot lost", 1), ("worst", 2)]


def test_replays_refused_when_the_run_changed(runs, tmp_path, monkeypatch):
    src = tmp_path / "cmp"
    src.mkdir()
    for path in folder(runs, "compare").iterdir():
        (src / path.name).write_bytes(path.read_bytes())
    prov = json.loads((src / "provenance.json").read_text())
    prov["config"]["team"] = "legged:2"  # not the team the rows ran with
    (src / "provenance.json").write_text(json.dumps(prov))
    info = experiment.write_report(src, tmp_path / "r.html", replays=True)
    assert info["replays"] and all("fingerprint" in r["note"] for r in info["replays"])
    monkeypatch.setattr(experiment, "replay_writer", lambda: None)
    info = experiment.write_report(src, tmp_path / "r.html", replays=True)
    assert "not available" in (tmp_path / "r.html").read_text()


def test_foreign_folder_exits_2(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["report", str(tmp_path), "-o", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path) in err and "folder" in err
    assert not (tmp_path / "r.html").exists()
    assert main(["report", str(tmp_path / "none")]) == 2
    assert main(["results", "export", str(tmp_path), "-o", str(tmp_path / "x.parquet")]) == 2
    assert capsys.readouterr().err.count("\n") == 2


def test_report_output_checked_first(runs, tmp_path, capsys):
    assert main(["report", str(folder(runs, "compare")), "-o",
                 str(tmp_path / "no" / "r.html")]) == 2
    assert "-o" in capsys.readouterr().err


def test_parquet_round_trip(runs, tmp_path, capsys):
    out = tmp_path / "rows.parquet"
    assert main(["results", "export", str(runs), "-o", str(out)]) == 0
    frame = pd.read_parquet(out)
    stores = sorted(s.path for s in experiment.find_stores(runs))  # not the event logs
    assert stores and not any("logs" in p.parts for p in stores)
    assert len(frame) == sum(len(p.read_text().splitlines()) for p in stores)
    for path in stores:
        stored = [json.loads(line) for line in path.read_text().splitlines()]
        mine = frame[frame["store"] == path.relative_to(runs).as_posix()]
        assert len(mine) == len(stored)
        for row, rec in zip(stored, mine.to_dict("records")):
            assert {k: rec[k] for k in row} == row
            for k, v in rec.items():
                assert k in row or k in ("store", "experiment", "scenario", "formation",
                                         "team", "nominal", "point", "world",
                                         "comms.range_m")
    by = frame.groupby("experiment").size().to_dict()
    assert set(by) == {"compare", "formations", "sweep", "formation-search", "subt",
                       "case-study"}
    forms = frame[frame["experiment"] == "formations"]
    assert set(zip(forms["formation"], forms["team"])) == {("duo", "legged:1,wheeled:1"),
                                                          ("solo", "legged:1")}
    assert forms["nominal"].sum() == len(forms) / 2  # the nominal/ rows, without events
    sweep = frame[frame["experiment"] == "sweep"]
    assert sorted(set(zip(sweep["comms.range_m"], sweep["team"]))) == [
        (20.0, "legged:1"), (20.0, "legged:1,wheeled:1"), (40.0, "legged:1"),
        (40.0, "legged:1,wheeled:1")]
    search = frame[frame["experiment"] == "formation-search"]
    assert search["team"].notna().all() and search["team"].nunique() == 5
    assert set(frame[frame["experiment"] == "subt"]["world"]) == {"urban_circuit_02"}
