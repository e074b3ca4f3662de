"""The mission replay (ctaf.report.replay): log checks, the HTML page in headless
Chromium, the GIF, and a 7-robot SubT world."""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from pathlib import Path

import pytest

from ctaf.cli import main
from ctaf.experiments.formations import team_scenario
from ctaf.experiments.runner import EpisodeSpec, run_spec
from ctaf.report.replay import load_replay, position_at, write_replay
from ctaf.world.comms import CommsModel
from ctaf.world.scenario import load_scenario, with_events
from ctaf.world.subt import import_subt, write_scenario

from conftest import REPO, SUBT_DATA, require

TEAM = "legged:2,wheeled:1,flying:1"
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
EVENTS = '''
format = "ctaf-events/1"
[[events]]
time_s = 200
kind = "comms_outage"
duration_s = 300
range_factor = 0.4
[[events]]
time_s = {uniform = [100, 400]}
kind = "collapse"
passage = ["m1", "m2"]
[[events]]
time_s = 500
kind = "perception_failure"
robot = "any"
[[events]]
time_s = 400
kind = "mobility_failure"
robot = "any"
'''


def _episode(scenario, policy: str, folder: Path, seed: int = 0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    run_spec(scenario, EpisodeSpec(policy, seed, 0), log_dir=str(folder))
    return next(folder.glob("*.jsonl"))


@pytest.fixture(scope="module")
def urban_run(tmp_path_factory):
    """One urban episode under supervision, 4 robots, an outage, a collapse and failures.

    Seed 0 has it all: guided moves with a queue, reports, crossings lost on hazards and
    a mobility failure half-way along a passage (checked here, so a change shows).
    """
    root = tmp_path_factory.mktemp("urban")
    events = root / "events.toml"
    events.write_text(EVENTS)
    scenario = with_events(team_scenario(load_scenario("urban"), TEAM), events)
    log = _episode(scenario, "supervision", root / "log")
    entries = _entries(log)
    outcomes = [e["outcome"] for e in entries]
    assert entries[-1]["reward"] > 0 and "failed" in outcomes and "queued" in outcomes
    stop = next(e for e in entries if e["action"] == "event:mobility_failure")
    move = [e for e in entries if e["robot"] == stop["robot"] and e["action"] == "begin"][-1]
    assert move["outcome"] in ("frontier", "guided") and move["t"] < stop["t"] < move["until"]
    return log, events, scenario


@pytest.fixture(scope="module")
def subt_world(tmp_path_factory):
    """final_event_01 (206 sectors) with a 7-robot team, and one naive episode's log."""
    dot = require(SUBT_DATA / "worlds" / "final_event" / "01" / "final_event_01.dot")
    root = tmp_path_factory.mktemp("subt")
    data, _ = import_subt(dot, team="legged:4,wheeled:2,flying:1")
    path = root / "final_event_01.toml"
    write_scenario(data, path)
    return _episode(load_scenario(path), "naive", root / "log")


def _entries(log: Path) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines()]


def expected_position(entries: list[dict], scenario, robot: str, t: float):
    """Where the log puts ``robot`` at ``t``, worked out afresh from the raw entries."""
    pos = {s.id: s.position[:2] for s in scenario.sectors}
    here = pos[scenario.sectors[scenario.base_sector].id]
    mine = [e for e in entries if e["robot"] == robot]
    stops = [e["t"] for e in mine if e["action"] in
             ("event:mobility_failure", "rate:mobility_failure", "event:battery")]
    for k, e in enumerate(mine):
        if e["action"] != "begin" or e["t"] > t:
            continue
        a, b, t0, t1 = e["at"], e["to"], e["t"], e["until"]
        if e["outcome"] in ("stay", "search"):
            here = pos[a]
            continue
        done = next((f for f in mine[k + 1:] if f["action"].endswith("->" + b)
                     and abs(f["t"] - t1) < 1e-6), None)
        end = pos[b]
        if done is not None and done["outcome"] == "failed":
            end = ((pos[a][0] + pos[b][0]) / 2, (pos[a][1] + pos[b][1]) / 2)
        start = t0 + (min(scenario.supervisor_command_s, t1 - t0)
                      if e["outcome"] == "guided" else 0.0)
        stop = min([s for s in stops if t0 <= s < t1] + [t1])
        u = min(t, stop)
        f = 0.0 if u <= start else (u - start) / (t1 - start)
        here = (pos[a][0] + f * (end[0] - pos[a][0]), pos[a][1] + f * (end[1] - pos[a][1]))
    return here


def _one_error_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


# --- the log and the timeline ------------------------------------------------
def test_timeline_follows_the_log(urban_run):
    log, events, scenario = urban_run
    replay = load_replay(log, events=[str(events)])
    tl, entries = replay.timeline, _entries(log)
    end = entries[-1]
    assert tl["duration"] == end["t"] and tl["end"]["reward"] == end["reward"]
    assert [r["id"] for r in tl["robots"]] == list(entries[0]["robots"])
    for r in tl["robots"]:
        segs = r["segs"]
        assert all(s[0] <= s[1] for s in segs)
        assert all(a[1] <= b[0] + 1e-9 for a, b in zip(segs, segs[1:])), "segments overlap"
        for t in [0.0] + [s[0] + (s[1] - s[0]) * f for s in segs for f in (0.3, 0.7)]:
            got = position_at(tl, r["id"], t)
            want = expected_position(entries, scenario, r["id"], t)
            assert got == pytest.approx(want, abs=1e-2), (r["id"], t)
    # the outage is drawn with its own coverage: fewer sectors in range than nominal
    comms = CommsModel(scenario)
    nominal = comms.in_comms_sectors()
    outage = comms.in_comms_sectors(comms.condition(0.4))
    assert tl["radio"]["sets"] == [nominal, outage] and len(outage) < len(nominal)
    assert [c[0] for c in tl["radio"]["changes"][1:]] == [200.0, 500.0]
    assert len(tl["collapses"]) == 1 and 100 <= tl["collapses"][0][0] <= 400


def test_the_log_alone_gives_the_outage_and_the_collapse(urban_run):
    """The log records an outage's range and cut sectors and the collapsed passage,
    so the page needs no events file to draw them."""
    log, events, _ = urban_run
    alone = load_replay(log).timeline
    with_file = load_replay(log, events=[str(events)]).timeline
    assert alone["radio"] == with_file["radio"] and len(alone["radio"]["sets"]) == 2
    assert alone["collapses"] == with_file["collapses"] and len(alone["collapses"]) == 1
    assert "--events" not in alone["radio"]["outages"][0][2]


def test_an_old_log_without_outage_details_keeps_nominal_coverage(urban_run, tmp_path):
    log, _, _ = urban_run
    old = tmp_path / "old.jsonl"
    lines = []
    for line in log.read_text().splitlines():
        entry = json.loads(line)
        for key in ("range_factor", "duration_s", "sectors", "passage"):
            entry.pop(key, None)
        lines.append(json.dumps(entry))
    old.write_text("\n".join(lines) + "\n")
    tl = load_replay(old).timeline
    assert len(tl["radio"]["sets"]) == 1
    assert tl["radio"]["outages"][0][:2] == [200.0, 500.0]
    assert "--events" in tl["radio"]["outages"][0][2]


def _bad_log(tmp_path, text: str, name: str = "bad.jsonl") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_truncated_log_is_one_line_exit_2(urban_run, tmp_path, capsys):
    log = urban_run[0]
    text = log.read_text()
    cut = _bad_log(tmp_path, text[: len(text) - 25])  # the last line cut short
    n = text.count("\n")
    assert main(["replay", str(cut), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, str(cut), f"line {n}", "truncated")
    head = _bad_log(tmp_path, "".join(text.splitlines(True)[:-1]), "noend.jsonl")
    assert main(["replay", str(head), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, "noend.jsonl", f"line {n}", "no `end` entry")
    assert not (tmp_path / "r.html").exists()


def test_foreign_and_broken_logs_are_one_line_exit_2(urban_run, tmp_path, capsys):
    lines = urban_run[0].read_text().splitlines(True)
    csv = _bad_log(tmp_path, "policy,seed,reward\nmcts,0,3\n", "rows.csv")
    assert main(["replay", str(csv), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, "rows.csv", "line 1", "not JSON")
    headless = _bad_log(tmp_path, "".join(lines[1:]), "headless.jsonl")
    assert main(["replay", str(headless)]) == 2
    _one_error_line(capsys, "headless.jsonl", "line 1", "episode header")
    k = next(i for i, line in enumerate(lines) if '"begin"' in line)
    entry = json.loads(lines[k])
    entry["robot"] = "ghost7"
    ghost = _bad_log(tmp_path, "".join(lines[:k] + [json.dumps(entry) + "\n"] + lines[k + 1:]),
                     "ghost.jsonl")
    assert main(["replay", str(ghost), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, "ghost.jsonl", f"line {k + 1}.robot", "ghost7")
    entry = json.loads(lines[k])
    entry["to"] = "m99"
    nowhere = _bad_log(tmp_path, "".join(lines[:k] + [json.dumps(entry) + "\n"] + lines[k + 1:]),
                       "nowhere.jsonl")
    assert main(["replay", str(nowhere), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, "nowhere.jsonl", f"line {k + 1}.to", "m99")
    binary = tmp_path / "blob.jsonl"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    assert main(["replay", str(binary), "-o", str(tmp_path / "r.html")]) == 2
    _one_error_line(capsys, "blob.jsonl", "file")


def test_output_is_checked_before_the_log(tmp_path, capsys):
    missing = tmp_path / "missing.jsonl"
    assert main(["replay", str(missing), "-o", str(tmp_path / "nope" / "r.html")]) == 2
    _one_error_line(capsys, "-o", "does not exist")
    assert main(["replay", str(missing), "-o", str(tmp_path / "r.png")]) == 2
    _one_error_line(capsys, "-o", ".html, .gif or .mp4")


def test_mp4_without_any_ffmpeg_is_refused(tmp_path, capsys, monkeypatch):
    import ctaf.report.replay as replay
    monkeypatch.setattr(replay, "ffmpeg_path", lambda: None)
    assert main(["replay", str(tmp_path / "missing.jsonl"), "-o", str(tmp_path / "r.mp4")]) == 2
    _one_error_line(capsys, "-o", "ffmpeg")


def test_mp4_has_frames(urban_run, tmp_path, capsys):
    import imageio_ffmpeg
    log, events, _ = urban_run
    out = tmp_path / "replay.mp4"
    assert main(["replay", str(log), "--events", str(events), "-o", str(out)]) == 0
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames > 1 and seconds > 0


def test_gif_has_frames(urban_run, tmp_path, capsys):
    from PIL import Image
    log, events, _ = urban_run
    out = tmp_path / "replay.gif"
    assert main(["replay", str(log), "--events", str(events), "-o", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out} (4 robots, 7 sectors,")
    with Image.open(out) as im:
        assert im.n_frames > 1
        first = im.convert("RGB").tobytes()
        im.seek(im.n_frames - 1)
        assert im.convert("RGB").tobytes() != first, "the animation does not move"


def test_subt_seven_robot_replay_builds(tmp_path, capsys):
    dot = require(SUBT_DATA / "worlds" / "final_event" / "07" / "final_event_07.dot")
    data, _ = import_subt(dot, team="legged:4,wheeled:2,flying:1")
    world = tmp_path / "final_event_07.toml"
    write_scenario(data, world)
    log = _episode(load_scenario(world), "naive", tmp_path / "log")
    out = tmp_path / "replay.html"
    assert main(["replay", str(log), "-o", str(out)]) == 0
    assert "(7 robots, 106 sectors," in capsys.readouterr().out
    html = out.read_text()
    assert html.count('data-robot="') == 7
    assert out.stat().st_size < 3_000_000
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "")
    assert "https://" not in html


# --- the page in headless Chromium --------------------------------------------
@pytest.fixture(scope="module")
def browser():
    """Headless Chromium with the network blocked; skips only without Chromium."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if missing:
        pytest.skip(f"chromium not installed: {', '.join(missing)} missing "
                    "(apt-get install chromium chromium-driver)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium not installed: pip install -e '.[test]'")
    profile = tempfile.mkdtemp(prefix="ctaf-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                f"--user-data-dir={profile}", "--proxy-server=127.0.0.1:9",
                "--host-resolver-rules=MAP * ~NOTFOUND", "--window-size=1400,900"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _open(driver, page: Path) -> float:
    """Load ``page``; seconds until ``window.ctafReplay`` is ready."""
    start = time.perf_counter()
    driver.get(page.resolve().as_uri())
    while not driver.execute_script("return !!(window.ctafReplay && window.ctafReplay.ready)"):
        assert time.perf_counter() - start < 30, "the replay never got ready"
        time.sleep(0.005)
    return time.perf_counter() - start


MARKERS = """return Array.from(document.querySelectorAll('[data-robot]')).map(
  e => [e.getAttribute('data-robot'), +e.getAttribute('data-x'), +e.getAttribute('data-y')]);"""


def _severe(driver) -> list:
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def test_page_in_chromium(browser, urban_run, tmp_path):
    log, events, scenario = urban_run
    page = tmp_path / "replay.html"
    replay = write_replay(log, page, events=[str(events)])
    entries, tl = _entries(log), replay.timeline
    load_s = _open(browser, page)
    print(f"\nurban replay ({page.stat().st_size / 1e3:.0f} kB) ready in {load_s:.3f} s")
    duration = browser.execute_script("return window.ctafReplay.duration")
    assert duration == pytest.approx(entries[-1]["t"])
    ids = list(entries[0]["robots"])
    times = [0.0, 1.0, duration / 3, duration / 2, duration]
    for e in entries:  # the middle of every move, and just inside its ends
        if e["action"] == "begin" and e["outcome"] in ("frontier", "guided"):
            times += [e["t"] + 0.3 * (e["until"] - e["t"]), (e["t"] + e["until"]) / 2,
                      e["until"] - 0.5]
    for t in sorted(times):
        browser.execute_script("window.ctafReplay.setTime(arguments[0])", t)
        got = {rid: (x, y) for rid, x, y in browser.execute_script(MARKERS)}
        assert sorted(got) == sorted(ids)
        for rid in ids:
            want = expected_position(entries, scenario, rid, t)
            assert got[rid] == pytest.approx(want, abs=0.5), (rid, t)
        reported = max([e["total"] for e in entries if e["action"] == "report" and e["t"] <= t],
                       default=0)
        assert browser.find_element("id", "reward").text == str(reported)
    # a slider move drives the same update
    t = duration * 0.6
    browser.execute_script("const s = document.getElementById('time'); s.value = arguments[0];"
                           "s.dispatchEvent(new Event('input'));", t)
    assert browser.execute_script("return window.ctafReplay.time()") == pytest.approx(t, abs=0.1)
    got = {rid: (x, y) for rid, x, y in browser.execute_script(MARKERS)}
    for rid in ids:
        assert got[rid] == pytest.approx(expected_position(entries, scenario, rid, t), abs=0.5)
    # radio coverage shrinks during the outage (200..500 s), and is nominal after it
    comms = CommsModel(scenario)
    halos = "return document.querySelectorAll('#halos .halo.on').length"
    for t, sectors in ((100.0, comms.in_comms_sectors()),
                       (300.0, comms.in_comms_sectors(comms.condition(0.4))),
                       (600.0, comms.in_comms_sectors())):
        browser.execute_script("window.ctafReplay.setTime(arguments[0])", t)
        assert browser.execute_script(halos) == len(sectors), t
    assert browser.find_element("id", "outage").is_displayed() is False
    browser.execute_script("window.ctafReplay.setTime(300)")
    assert "comms outage" in browser.find_element("id", "outage").text
    # the end shows the final reward and every event that fired
    browser.execute_script("window.ctafReplay.setTime(window.ctafReplay.duration)")
    assert browser.find_element("id", "reward").text == str(entries[-1]["reward"])
    fired = [e for e in entries if e["action"].startswith(("event:", "rate:"))]
    shown = browser.find_elements("css selector", "#events li")
    assert len(shown) >= len(fired) and len(shown) == len(tl["events"])
    # clicking a robot lists its log entries (and the reports it made)
    rid = ids[0]
    marker = browser.find_element("css selector", f'[data-robot="{rid}"]')
    browser.execute_script("arguments[0].dispatchEvent(new MouseEvent('click', {bubbles: true}))",
                           marker)
    own = [e for e in entries if e["robot"] == rid]
    made = [e for e in entries if e["action"] == "report" and rid in e["by"]]
    assert len(browser.find_elements("css selector", "#history li")) == len(own) + len(made)
    assert rid in browser.find_element("id", "hist-title").text
    # playing moves time forward with requestAnimationFrame
    browser.execute_script("window.ctafReplay.setTime(0); window.ctafReplay.play()")
    time.sleep(0.5)
    browser.execute_script("window.ctafReplay.pause()")
    assert browser.execute_script("return window.ctafReplay.time()") > 0
    first_report = next((e["t"] for e in entries if e["action"] == "report"), 300.0)
    browser.execute_script("window.ctafReplay.setTime(arguments[0])", first_report + 1.0)
    assert browser.execute_script("return document.querySelectorAll('.link.on').length") >= 1
    shot = REPO / "out" / "replay_screenshot.png"
    shot.parent.mkdir(exist_ok=True)
    assert browser.save_screenshot(str(shot))
    print(f"screenshot: {shot}")
    assert _severe(browser) == []


def test_subt_page_loads_fast_in_chromium(browser, subt_world, tmp_path):
    log = subt_world
    page = tmp_path / "subt.html"
    replay = write_replay(log, page)
    tl = replay.timeline
    assert len(tl["map"]["sectors"]) >= 200 and len(tl["robots"]) == 7
    load_s = _open(browser, page)
    # one frame's work: 600 updates spread over the mission, forward then backward
    per_update_ms = browser.execute_script("""
        const r = window.ctafReplay, n = 300, t0 = performance.now();
        for (let i = 0; i <= n; i++) r.setTime(r.duration * i / n);
        for (let i = n; i >= 0; i--) r.setTime(r.duration * i / n);
        return (performance.now() - t0) / (2 * n + 2);""")
    size_kb = page.stat().st_size / 1e3
    print(f"\n{tl['scenario']}: {len(tl['map']['sectors'])} sectors, 7 robots, "
          f"{tl['duration']:g} s mission, {size_kb:.0f} kB page: ready in {load_s:.3f} s, "
          f"{per_update_ms:.2f} ms per time update")
    entries = _entries(log)
    scenario = replay.scenario
    for t in (0.0, 900.0, 1800.0, tl["duration"]):
        browser.execute_script("window.ctafReplay.setTime(arguments[0])", t)
        for rid, x, y in browser.execute_script(MARKERS):
            assert (x, y) == pytest.approx(expected_position(entries, scenario, rid, t), abs=0.5)
    assert browser.find_element("id", "reward").text == str(entries[-1]["reward"])
    assert load_s < 10 and per_update_ms < 16  # well inside one 60 Hz frame
    assert _severe(browser) == []


def test_replay_never_loads_pybullet(urban_run, tmp_path):
    """Writing a replay page never imports pybullet."""
    import subprocess
    import sys
    log, events, _ = urban_run
    code = ("import sys; from ctaf.report.replay import write_replay; "
            f"write_replay({str(log)!r}, {str(tmp_path / 'r.html')!r}); "
            "print('pybullet' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
