"""The bad-input corpus of issue 26: each case ends in exit 2 with one line, fast.

Every example the issue lists (tracebacks, exit 0 on bad input, blow-ups, the FIFO
hang, writes outside the output folder) is a case here; tests/test_fuzz_cli.py
generates thousands more of each kind.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from cli_harness import assert_clean_refusal, run_cli
from conftest import MINIMAL, REPO

CALIBRATION = REPO / "calibration" / "default.json"


def scenario_file(tmp_path: Path, text: str = MINIMAL, name: str = "s.toml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def calibration_file(tmp_path: Path, edit) -> str:
    doc = json.loads(CALIBRATION.read_text())
    edit(doc)
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(doc))
    return str(path)


def sweep_file(tmp_path: Path, grid: str = "", head: str = "", name: str = "t") -> str:
    scen = scenario_file(tmp_path)
    path = tmp_path / "sweep.toml"
    path.write_text(f'format = "ctaf-sweep/1"\nname = "{name}"\nscenario = "{scen}"\n'
                    f'policies = ["naive"]\nepisodes = 2\n{head}\n[grid]\n{grid}\n')
    return str(path)


OUTAGE = '''
[[events]]
time_s = 10.0
kind = "comms_outage"
duration_s = 5.0
sectors = [["b"]]
'''


# --- tracebacks the issue found ---------------------------------------------------
def test_outage_sectors_nested_list_in_scenario(tmp_path):
    out = run_cli(["scenario", "check", scenario_file(tmp_path, MINIMAL + OUTAGE)])
    assert_clean_refusal(out, "events[0].sectors")


def test_outage_sectors_nested_list_in_events_file(tmp_path):
    events = tmp_path / "e.toml"
    events.write_text(OUTAGE)
    out = run_cli(["scenario", "check", scenario_file(tmp_path), "--events", str(events)])
    assert_clean_refusal(out, "e.toml", "sectors")


@pytest.mark.parametrize("nested", ["[" * 5000 + "]" * 5000, "{a=" * 3000 + "1" + "}" * 3000])
def test_deeply_nested_value(tmp_path, nested):
    out = run_cli(["scenario", "check", scenario_file(tmp_path, MINIMAL + f"\nx = {nested}\n")])
    assert_clean_refusal(out, "s.toml")


def test_deeply_nested_calibration(tmp_path):
    path = tmp_path / "cal.json"
    path.write_text("[" * 100000 + "]" * 100000)
    assert_clean_refusal(run_cli(["calibration", "show", str(path)]), "cal.json")


def test_calibration_fit_with_unknown_parameter(tmp_path):
    def edit(doc):
        doc["fits"][0]["parameter"] = "colour"
    out = run_cli(["calibration", "show", calibration_file(tmp_path, edit)])
    assert_clean_refusal(out, "fits[0].parameter")


def test_binary_calibration_file(tmp_path):
    path = tmp_path / "cal.json"
    path.write_bytes(bytes(range(256)) * 4)
    assert_clean_refusal(run_cli(["calibration", "show", str(path)]), "cal.json", "UTF-8")


@pytest.mark.parametrize("key,value", [("successes", 2.0), ("p", "0.05"), ("trials", 40.5)])
def test_calibration_show_with_wrong_types(tmp_path, key, value):
    def edit(doc):
        doc["entries"][0][key] = value
    out = run_cli(["calibration", "show", calibration_file(tmp_path, edit)])
    assert_clean_refusal(out, f"entries[0].{key}")


def test_json_onto_a_folder_is_refused_before_any_episode(tmp_path):
    start = time.perf_counter()
    out = run_cli(["simulate", "urban", "--episodes", "100000", "--json", str(tmp_path)])
    assert_clean_refusal(out, "--json")
    assert time.perf_counter() - start < 5


def test_json_into_a_missing_folder_is_refused_before_any_episode(tmp_path):
    target = tmp_path / "new" / "deeper" / "s.json"
    out = run_cli(["simulate", "urban", "--episodes", "100000", "--json", str(target)])
    assert_clean_refusal(out, "--json", "does not exist")


def test_output_folders_are_checked_not_created_on_bad_input(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    out = run_cli(["compare", "urban", "--out", str(blocker / "sub")])
    assert_clean_refusal(out, "--out", "not a folder")
    out = run_cli(["compare", "nope.toml", "--out", str(tmp_path / "o")])
    assert_clean_refusal(out, "nope.toml")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [["calibration", "show", str(CALIBRATION), "-o"],
                                  ["scenario", "show", "urban", "-o"], ["plan", "-o"]])
@pytest.mark.parametrize("name", ["x.json", "x"])
def test_figures_need_an_image_suffix(tmp_path, argv, name):
    """Found by the fuzzer: matplotlib raised on .json and silently added .png to 'x'."""
    out = run_cli([*argv, str(tmp_path / name)])
    assert_clean_refusal(out, "-o", "a figure must end in one of .png")
    assert not list(tmp_path.iterdir())


def test_output_onto_a_folder(tmp_path):
    folder = tmp_path / "dir"
    folder.mkdir()
    out = run_cli(["scenario", "show", "urban", "-o", str(folder)])
    assert_clean_refusal(out, "-o", "folder")
    assert not (tmp_path / "dir.png").exists()


@pytest.mark.parametrize("grid", ['"supervisor.capacity" = [1, 0]',
                                  '"robots.speed_mps" = [1.0, -0.5]',
                                  '"mission.time_limit_s" = [-100.0]',
                                  '"comms.range_m" = [-10.0]',
                                  '"robots.perception" = [5.0]',
                                  '"mission.time_limit_s" = [nan]',
                                  '"supervisor.capacity" = [1.5]',
                                  '"detection.pass_probability" = [inf]'])
def test_sweep_grid_values_obey_the_scenario_rules(tmp_path, grid):
    out = run_cli(["sweep", sweep_file(tmp_path, grid), "--out", str(tmp_path / "o")])
    assert_clean_refusal(out, "sweep.toml", f"grid.{grid.split('=')[0].strip(chr(34) + ' ')}")
    assert not (tmp_path / "o" / "points").exists()


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "urban", "--seed", "-1"], "--seed"),
    (["simulate", "urban", "--team", "legged:²"], "--team"),
    (["simulate", "urban", "--team", ""], "--team"),
    (["simulate", "urban", "--policy", "mcts", "--mcts", "exploration_constant=nan"], "--mcts"),
    (["simulate", "urban", "--policy", "mcts", "--max-time", "inf"], "--max-time"),
    (["simulate", "urban", "--episodes", "٣"], "--episodes"),
    (["compare", "urban", "--policies", ","], "--policies"),
    (["check", "urban", "--seed", "-1"], "--seed"),
    (["experiment", "case-study", "urban", "--seed", "-1"], "--seed"),
    (["experiment", "case-study", "urban", "--out", "/dev/null/x"], "--out"),
    (["check", "urban", "--repeats", "²"], "--repeats"),
    (["check", "urban", "--episodes", "10000000"], "--limit episodes="),
    (["compare", "urban", "--policies", " , ,"], "--policies"),
    (["--limit", "episodes=0", "scenario", "list"], "--limit"),
    (["--limit", "colour=3", "scenario", "list"], "--limit"),
])
def test_bad_arguments(argv, needle):
    assert_clean_refusal(run_cli(argv), needle)


# --- exit 0 on bad input ----------------------------------------------------------
@pytest.mark.parametrize("old,new,field", [
    ("extent_m = [[-2.0, -2.0, -1.0], [32.0, 2.0, 3.0]]\nartifacts = 1",
     "extent_m = [[-2.0, nan, -1.0], [32.0, 2.0, 3.0]]\nartifacts = 1", "sectors[1].extent_m"),
    ('position_m = [15.0, 0.0, 0.0]', 'position_m = [15.0, inf, 0.0]', "sectors[1].position_m"),
    ('name = "line"', 'name = ""', "name"),
    ('name = "line"', 'name = "   "', "name"),
    ("[comms]\nrange_m = 25.0", "[comms]\nrange_m = nan", "comms.range_m"),
    ("[base]", "[supervisor]\ncapacity = 1.5\n[base]", "supervisor.capacity"),
])
def test_bad_scenario_values(tmp_path, old, new, field):
    assert old in MINIMAL
    out = run_cli(["scenario", "check", scenario_file(tmp_path, MINIMAL.replace(old, new, 1))])
    assert_clean_refusal(out, "s.toml", field)


@pytest.mark.parametrize("where,key,value,field", [
    ("entries", "p", 1.5, "entries[0].p"),
    ("entries", "ci95", [0.9, 5.0], "entries[0].ci95"),
    ("entries", "ci95", [0.5, 0.1], "entries[0].ci95"),
    ("fits", "x_min", 99.0, "fits[0].x_min"),
    ("fits", "slope", float("nan"), "NaN"),
])
def test_bad_calibration_values(tmp_path, where, key, value, field):
    def edit(doc):
        doc[where][0][key] = value
    out = run_cli(["calibration", "show", calibration_file(tmp_path, edit)])
    assert_clean_refusal(out, field)


def test_sweep_negative_workers(tmp_path):
    out = run_cli(["sweep", sweep_file(tmp_path, head="workers = -5"), "--out",
                   str(tmp_path / "o")])
    assert_clean_refusal(out, "workers")


# --- blow-ups and the hang ----------------------------------------------------------
@pytest.mark.parametrize("argv,needle", [
    (["simulate", "urban", "--episodes", "1000000000000"], "--limit episodes="),
    (["simulate", "urban", "--team", "legged:100000"], "--limit robots="),
    (["simulate", "urban", "--team", "legged:" + "9" * 5000], "--team"),
    (["simulate", "urban", "--workers", "100000"], "--limit workers="),
    (["experiment", "formation-search", "urban", "--types", "legged,wheeled",
      "--max-robots", "100000", "--cost", "legged=1,wheeled=1"], "--limit robots="),
])
def test_limits_are_refused_up_front_naming_the_flag(argv, needle):
    start = time.perf_counter()
    assert_clean_refusal(run_cli(argv), needle)
    assert time.perf_counter() - start < 5


def test_a_limit_can_be_raised():
    out = run_cli(["--limit", "robots=100", "scenario", "check", "urban", "--team", "legged:70"])
    assert out.code == 0, out.err
    assert "robots     70" in out.out


def test_sweep_grid_of_60_to_the_7(tmp_path):
    grid = "\n".join(f'"robots.{k}" = [{", ".join(str(0.01 * (i + 1)) for i in range(60))}]'
                     for k in ("speed_mps", "perception", "search_rate", "width_m", "height_m",
                               "perception_failure_rate_per_h", "mobility_failure_rate_per_h"))
    out = run_cli(["sweep", sweep_file(tmp_path, grid), "--out", str(tmp_path / "o")])
    assert_clean_refusal(out, "grid", "--limit grid=")


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "/dev/urandom"])
def test_device_files_are_refused(special):
    if not os.path.exists(special):
        pytest.fail(f"{special} missing")
    for argv in (["scenario", "check", special], ["calibration", "show", special],
                 ["scenario", "import-subt", special, "-o", "/tmp/never.toml"]):
        assert_clean_refusal(run_cli(argv, timeout_s=5, hang_s=10), special, "regular file")


def test_fifo_is_refused_not_hung(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    out = run_cli(["scenario", "check", str(fifo)], timeout_s=5, hang_s=10)
    assert_clean_refusal(out, "pipe.toml", "regular file")


def test_a_file_over_the_size_limit(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text(MINIMAL + "#" * (2 * 1024 * 1024))
    out = run_cli(["--limit", "file_mb=1", "scenario", "check", str(big)])
    assert_clean_refusal(out, "big.toml", "--limit file_mb=")
    assert run_cli(["scenario", "check", str(big)]).code == 0


def test_a_folder_as_input(tmp_path):
    assert_clean_refusal(run_cli(["scenario", "check", str(tmp_path)]), "folder")


# --- writes outside the output folder ------------------------------------------------
def test_sweep_name_cannot_leave_the_output_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = sweep_file(tmp_path, '"comms.range_m" = [20.0]', name="../../x")
    assert_clean_refusal(run_cli(["sweep", spec]), "sweep.toml", "name")
    assert not (tmp_path.parent / "x").exists()


def test_formation_team_names_cannot_leave_the_output_folder(tmp_path):
    out = run_cli(["experiment", "formations", "urban", "--policy", "naive", "--episodes", "2",
                   "--teams", "../../evil=legged:1", "--out", str(tmp_path / "o")])
    assert_clean_refusal(out, "--teams")
    assert not any(tmp_path.parent.glob("evil*"))


# --- result stores (issue 26 part 4) --------------------------------------------------
def _compare(out: Path, *extra: str) -> list[str]:
    return ["compare", "urban", "--policies", "naive", "--episodes", "4", "--out", str(out),
            *extra]


def test_foreign_store_lines_are_dropped_with_a_count(tmp_path):
    out = tmp_path / "o"
    first = run_cli(_compare(out))
    assert first.code == 0, first.err
    store = out / "rows.jsonl"
    rows = store.read_bytes()
    with open(store, "ab") as fh:
        fh.write(b'{}\nnull\n7\n\xff\xfe not utf-8\n{"policy": "naive", "seed": 0}\n[1, 2]\n')
    again = run_cli(_compare(out))
    assert again.code == 0, again.err
    assert "dropped 6 lines that are not result rows (4 kept)" in again.err
    assert store.read_bytes() == rows  # repaired, and nothing ran again
    assert again.out == first.out


def test_a_store_of_another_configuration_needs_fresh(tmp_path):
    out = tmp_path / "o"
    assert run_cli(_compare(out)).code == 0
    before = (out / "rows.jsonl").read_bytes()
    refused = run_cli(_compare(out, "--team", "legged:2"))
    assert_clean_refusal(refused, "rows.jsonl", "another configuration", "--fresh")
    assert (out / "rows.jsonl").read_bytes() == before
    fresh = run_cli(["--fresh", *_compare(out, "--team", "legged:2")])
    assert fresh.code == 0, fresh.err
    assert (out / "rows.jsonl.old").read_bytes() == before
    assert len((out / "rows.jsonl").read_text().splitlines()) == 4


def test_check_lists_fixed_and_drawn_event_times_together(tmp_path):
    """Found by the fuzzer: a fixed-time event beside a uniform one broke the summary."""
    text = MINIMAL + OUTAGE.replace('[["b"]]', '["b"]') + '''
[[events]]
kind = "mobility_failure"
robot = "w1"
time_s = {uniform = [10.0, 20.0]}
'''
    out = run_cli(["scenario", "check", scenario_file(tmp_path, text)])
    assert out.code == 0, out.crash or out.err
    assert "at 10 s" in out.out and "uniform in [10, 20] s" in out.out


@pytest.mark.parametrize("limit,argv,needle", [
    ("sectors=2", ["scenario", "check", None], "sectors"),
    ("robots=1", ["scenario", "check", None, "--team", "wheeled:2"], "--team"),
    ("events=1", ["scenario", "check", None, "--events", "E"], "events"),
    ("teams=2", ["experiment", "formation-search", "urban", "--types", "legged,wheeled",
                 "--max-robots", "2", "--cost", "legged=1,wheeled=1"], "--max-robots"),
    ("grid=1", ["sweep", "SWEEP"], "grid"),
])
def test_each_limit_names_its_flag(tmp_path, limit, argv, needle):
    scen = scenario_file(tmp_path)
    events = tmp_path / "e.toml"
    events.write_text(OUTAGE.replace('[["b"]]', '["b"]') * 2)
    sweep = sweep_file(tmp_path, '"comms.range_m" = [10.0, 20.0]')
    argv = [{None: scen, "E": str(events), "SWEEP": sweep}.get(a, a) for a in argv]
    out = run_cli(["--limit", limit, *argv, *(["--out", str(tmp_path / "o")]
                                               if argv[0] in ("sweep", "experiment") else [])])
    assert_clean_refusal(out, needle, f"--limit {limit.split('=')[0]}=N")


def test_trial_log_with_foreign_lines(tmp_path):
    from ctaf.physics.runner import read_log
    log = tmp_path / "t.trials.jsonl"
    good = {"key": "legged/stairs/0", "source": "abc", "seed": 5, "trial": 0,
            "outcome": "success"}
    log.write_bytes(json.dumps(good).encode() + b'\n{}\nnull\n[1]\n\xff\xfe\n{"key": 3}\n')
    with pytest.warns(UserWarning, match="skipped 5 lines that are not trials"):
        done = read_log(log)
    assert list(done) == [("legged/stairs/0#abc", 5, 0)]


def test_replay_of_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "log.jsonl"
    os.mkfifo(fifo)
    out = run_cli(["replay", str(fifo), "-o", str(tmp_path / "r.html")], timeout_s=5, hang_s=10)
    assert_clean_refusal(out, "log.jsonl", "regular file")
