"""The Python API (ctaf.api): the examples of docs/python-api.md run, and the records
are the rows the runners and the result stores hold."""

from __future__ import annotations

import doctest
import json
import re
from pathlib import Path

import pytest

import ctaf
from ctaf.errors import InputError
from ctaf.experiments.metrics import summarize
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import load_scenario

DOC = Path(__file__).resolve().parents[1] / "docs" / "python-api.md"


def python_blocks(text: str) -> list[tuple[int, str]]:
    """The ```python blocks of a Markdown text, with the line each starts on."""
    return [(text[:m.start()].count("\n") + 2, m.group(1))
            for m in re.finditer(r"^```python\n(.*?)^```", text, re.S | re.M)]


def test_doc_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks(DOC.read_text())
    assert len(blocks) >= 5
    parser, globs = doctest.DocTestParser(), {}
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for line, block in blocks:  # one namespace: the examples build on each other
        test = parser.get_doctest(block, globs, f"python-api.md:{line}", str(DOC), line)
        assert test.examples, f"block at line {line} has no >>> example"
        runner.run(test, clear_globs=False)
        globs = test.globs  # DocTest copies the namespace it is given
    assert runner.summarize(verbose=False).failed == 0


def test_exports():
    for name in ("Results", "simulate", "compare", "formations", "load_scenario",
                 "load_calibration", "replay"):
        assert callable(getattr(ctaf, name))
    assert ctaf.__version__


def test_simulate_is_run_episodes():
    scenario = load_scenario("urban")
    results = ctaf.simulate("urban", policy="naive", episodes=5, seed=3)
    assert results.records == run_episodes(scenario, "naive", 5, 3)
    summary = results.summary()
    expected = summarize(results.records)
    assert summary.loc[0, "episodes"] == 5
    assert summary.loc[0, "reward_mean"] == pytest.approx(expected["reward"]["mean"])
    assert [summary.loc[0, "reward_lo"], summary.loc[0, "reward_hi"]] == \
        pytest.approx(expected["reward"]["ci95"])


def test_load_scenario_team_and_events(tmp_path):
    events = tmp_path / "ev.toml"
    events.write_text('format = "ctaf-events/1"\n[[events]]\ntime_s = 60\n'
                      'kind = "mobility_failure"\nrobot = "legged1"\n')
    s = ctaf.load_scenario("urban", team="legged:2", events=[events])
    assert [r.type for r in s.robots] == ["legged", "legged"]
    assert len(s.events) == len(load_scenario("urban").events) + 1
    with pytest.raises(InputError):
        ctaf.load_scenario("urban", team="legged:x")


def test_compare_writes_the_cli_folder(tmp_path):
    out = tmp_path / "cmp"
    res = ctaf.compare("urban", "naive,random", episodes=3, seed=1, out=out)
    stored = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    assert res.records == stored
    assert [r["index"] for r in res if r["policy"] == "random"] == [0, 1, 2]
    assert "paired by episode" in res.text
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["config"]["policies"] == "naive,random" and prov["config"]["episodes"] == 3
    again = ctaf.compare("urban", "naive,random", episodes=3, seed=1, out=out)
    assert again.records == res.records  # resumed: no row appended
    assert len((out / "rows.jsonl").read_text().splitlines()) == 6


def test_formations_records_carry_the_team():
    res = ctaf.formations("urban", ["legged:1", "wheeled:1"], policies="naive", episodes=3)
    frame = res.to_pandas()
    assert frame.groupby("team").size().to_dict() == {"legged:1": 3, "wheeled:1": 3}
    solo = ctaf.simulate(ctaf.load_scenario("urban", team="wheeled:1"), "naive", episodes=3)
    mine = [{k: v for k, v in r.items() if k not in ("formation", "team")}
            for r in res if r["team"] == "wheeled:1"]
    assert mine == solo.records
    assert list(res.summary()["formation"]) == ["legged:1", "wheeled:1"]


def test_load_calibration_bad_file(tmp_path):
    bad = tmp_path / "cal.json"
    bad.write_text("{}")
    with pytest.raises(InputError):
        ctaf.load_calibration(bad)
    assert "prior" in ctaf.load_calibration(prior=True).label.lower()
