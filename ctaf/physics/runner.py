"""Calibration runs: plan entries, run trials on parallel workers, log, resume, verify.

Seeds: each entry (proxy, hazard, params, capability) gets a 32-bit seed from
``SeedSequence(root, spawn_key=(hash of the entry,))``; trial ``i`` of the entry
draws from ``SeedSequence(entry seed, spawn_key=(i,))``. So a trial's result
depends only on (root seed, entry, i), never on the worker count or order.

Trial log (JSONL, ``log_format`` 1): one line per finished trial, appended and
flushed by the parent process as results arrive. On start the log is read back;
trials already in it are skipped, a torn last line from a killed run is ignored,
and duplicates (same entry key, seed and trial) are counted once. Each record
carries the sha256 of its proxy's module source; records of other code are not
reused, so editing a proxy reruns its trials (other changes, e.g. to trial.py
or the terrain, need the log deleted by hand).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import functools
import hashlib
import json
import signal
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from ctaf.capability import calibration as cal
from ctaf.errors import TrialErrors
from ctaf.physics.registry import PROXIES, ProxyUnavailable, default_capability, proxy_class
from ctaf.terrain.levels import HAZARDS, LEVEL_SPECS, levels
from ctaf.validation import check_regular

LOG_FORMAT = 1
ERROR = "error"  # the outcome of a trial that raised or whose worker died


@dataclass(frozen=True)
class Entry:
    """One (proxy, hazard, level) cell of a calibration table."""

    proxy: str
    hazard: str
    params: dict[str, float]
    capability: dict[str, float]
    seed: int
    trials: int
    source: str = ""
    axis: str | None = None   # the robot parameter an axis entry varies
    robot: Any = None   # a RobotFile whose body the proxy type's controller drives

    @property
    def key(self) -> str:
        return entry_key(self.proxy, self.hazard, self.params, self.capability,
                         self.robot.name if self.robot else None)

    @property
    def done_key(self) -> str:
        """Log identity: the entry key plus the proxy's source hash."""
        return self.key + "#" + self.source


@functools.lru_cache(maxsize=None)
def proxy_source(name: str) -> str:
    """Short sha256 of the proxy's module source: log records of other code are not reused.

    Cached per process, so a worker reports the source it imported, not a later edit.
    """
    import inspect

    path = inspect.getsourcefile(proxy_class(name))
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16] if path else ""


def entry_key(proxy: str, hazard: str, params: dict, capability: dict,
              robot: str | None = None) -> str:
    """Canonical text identifying an entry (independent of dict order).

    A robot file's entries add the robot's name.
    """
    fields = [proxy, hazard, dict(sorted(params.items())), dict(sorted(capability.items()))]
    return json.dumps(fields + ([robot] if robot else []), sort_keys=True)


def robot_source(proxy: str, robot) -> str:
    """The log's code identity of a robot file's entries: controller and robot file + URDF."""
    return f"{proxy_source(proxy)}+{robot.sha256[:16]}"


def entry_source(entry: Entry) -> str:
    """The code identity a trial of ``entry`` runs with (see :func:`proxy_source`)."""
    if entry.robot is None:
        return proxy_source(entry.proxy)
    return robot_source(entry.proxy, entry.robot)


def entry_seed(root_seed: int, key: str) -> int:
    """The entry's 32-bit seed, derived from the root seed and the entry key."""
    h = int(hashlib.sha256(key.encode()).hexdigest()[:8], 16)
    return int(np.random.SeedSequence(int(root_seed), spawn_key=(h,)).generate_state(1)[0])


def plan(proxies: Iterable[str], hazards: Iterable[str], k: int, trials: int,
         seed: int, axis_trials: int = 0) -> list[Entry]:
    """The entries of a calibration: every proxy x hazard x level, then the axes.

    With ``axis_trials`` > 0, each robot parameter of a proxy (``Proxy.parameters``)
    adds, for each of its hazards among ``hazards``, an entry of ``axis_trials``
    trials per (parameter level, hazard value of that axis); the other capability
    values stay the reference robot's.

    Raises:
        ProxyUnavailable: a proxy cannot be imported (e.g. legged not written yet).
        ValueError: unknown hazard.
    """
    out = []
    for proxy in proxies:
        source = proxy_source(proxy)
        capability = default_capability(proxy)
        skip = proxy_class(proxy).unsupported_hazards
        for hazard, params in _hazard_levels(hazards, k, skip):
            key = entry_key(proxy, hazard, params, capability)
            out.append(Entry(proxy, hazard, params, capability, entry_seed(seed, key),
                             trials, source))
        if axis_trials > 0:
            out += _axis_entries(proxy, list(hazards), axis_trials, seed, source)
    return out


def _hazard_levels(hazards: Iterable[str], k: int, skip) -> Iterator[tuple[str, dict]]:
    """(hazard, params) of each of ``k`` levels of each hazard not in ``skip``.

    Raises:
        ValueError: unknown hazard.
    """
    for hazard in hazards:
        if hazard not in LEVEL_SPECS:
            raise ValueError(f"unknown hazard {hazard!r}")
        if hazard not in skip:
            for params in levels(hazard, k):
                yield hazard, params


def _axis_entries(proxy: str, hazards: list[str], trials: int, seed: int,
                  source: str) -> list[Entry]:
    out = []
    for name, spec in sorted(proxy_class(proxy).parameters.items()):
        for hazard, values in sorted(spec.axes.items()):
            if hazard not in hazards:
                continue
            level = LEVEL_SPECS[hazard]
            for y in spec.levels:
                capability = {**default_capability(proxy), name: float(y)}
                for x in values:
                    params = {**level.fixed, level.parameter: float(x)}
                    key = entry_key(proxy, hazard, params, capability)
                    out.append(Entry(proxy, hazard, params, capability, entry_seed(seed, key),
                                     trials, source, name))
    return out


def plan_robot(robot, hazards: Iterable[str], k: int, trials: int, seed: int) -> list[Entry]:
    """The entries of a robot file's calibration: hazard x level, at its own capability."""
    source = robot_source(robot.type, robot)
    skip = proxy_class(robot.type).unsupported_hazards   # the controller's limits
    out = []
    for hazard, params in _hazard_levels(hazards, k, skip):
        key = entry_key(robot.type, hazard, params, robot.capability, robot.name)
        out.append(Entry(robot.type, hazard, params, dict(robot.capability),
                         entry_seed(seed, key), trials, source, robot=robot))
    return out


def _record(entry: Entry, trial: int, **result: Any) -> dict[str, Any]:
    return {"log_format": LOG_FORMAT, "key": entry.key, "proxy": entry.proxy,
            "hazard": entry.hazard, "params": entry.params, "capability": entry.capability,
            "seed": entry.seed, "trial": trial, "source": entry_source(entry), **result}


def _run_one(entry: Entry, trial: int) -> dict[str, Any]:
    """One trial's log record; a trial that raises gives an ``error`` record."""
    from ctaf.physics.trial import run_trial

    t0 = time.perf_counter()
    try:
        res = run_trial(entry.proxy, entry.hazard, entry.params, entry.seed, trial,
                        capability=entry.capability, robot_file=entry.robot)
    except Exception as exc:  # recorded with its seed; a rerun retries it
        import traceback
        return _record(entry, trial, outcome=ERROR, error=f"{type(exc).__name__}: {exc}",
                       traceback=traceback.format_exc())
    return _record(entry, trial, **res, wall_s=round(time.perf_counter() - t0, 4))


def _run_isolated(entry: Entry, trial: int) -> dict[str, Any]:
    """Run one trial in a fresh process of its own; if that process dies, an error record."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        try:
            return pool.submit(_run_one, entry, trial).result()
        except BrokenProcessPool as exc:
            return _record(entry, trial, outcome=ERROR, error=f"worker died: {exc}")


def _parallel_records(todo: list[tuple[Entry, int]], workers: int) -> Iterator[dict[str, Any]]:
    """Records of ``todo`` from a loky pool, as they finish.

    When a worker dies (a crash inside pybullet, ``os.abort``), the pool stops: the
    trials that were in flight are among the first ``2 * workers`` unfinished ones
    (the pool dispatches in order, two per worker ahead). Those are rerun one by one
    in a process each, so the one that kills its process is recorded as an error,
    and the pool resumes with the rest.
    """
    from joblib import Parallel, delayed
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    remaining = list(todo)
    while remaining:
        finished: set[tuple[str, int]] = set()
        try:
            for rec in Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered",
                                batch_size=1, pre_dispatch="2*n_jobs")(
                    delayed(_run_one)(e, i) for e, i in remaining):
                finished.add((rec["key"], rec["trial"]))
                yield rec
            return
        except TerminatedWorkerError:
            remaining = [(e, i) for e, i in remaining if (e.key, i) not in finished]
            suspects, remaining = remaining[:2 * workers], remaining[2 * workers:]
            for e, i in suspects:
                yield _run_isolated(e, i)


def read_log(path: str | Path) -> dict[tuple[str, int, int], dict[str, Any]]:
    """Trials in a log, keyed by (entry key#proxy source, entry seed, trial).

    Torn or foreign lines (not UTF-8 JSON of a trial) are skipped with one warning
    that counts them; of duplicates the first counts.
    """
    done: dict[tuple[str, int, int], dict[str, Any]] = {}
    p = Path(path)
    if not p.exists():
        return done
    check_regular(p, "trial log")
    foreign = 0
    with p.open("rb") as fh:
        for raw in fh:
            if not raw.strip():
                continue
            try:
                rec = json.loads(raw.decode("utf-8"))
                k = (rec["key"] + "#" + rec.get("source", ""), int(rec["seed"]),
                     int(rec["trial"]))
                errored = rec["outcome"] == ERROR
            except (UnicodeDecodeError, KeyError, TypeError, ValueError, AttributeError,
                    RecursionError):
                foreign += 1  # torn or foreign line
                continue
            if errored:
                continue  # errored: retried by a rerun
            done.setdefault(k, rec)
    if foreign:
        warnings.warn(f"{p}: skipped {foreign} line{'s' * (foreign > 1)} that "
                      f"{'are' if foreign > 1 else 'is'} not trials", stacklevel=2)
    return done


@dataclass
class RunStats:
    """What one run did."""

    planned: int = 0
    skipped: int = 0
    ran: int = 0
    wall_s: float = 0.0
    trial_wall_s: list[float] = field(default_factory=list)
    errors: list[dict[str, Any]] = field(default_factory=list)  # errored trials' records

    def raise_errors(self, log_path: str | Path) -> None:
        """Raise :class:`TrialErrors` if any trial errored (after the others ran)."""
        if self.errors:
            raise TrialErrors(self.errors, str(log_path))


def run_entries(entries: list[Entry], log_path: str | Path, workers: int = 1,
                progress: bool | None = None,
                on_result: Callable[[dict], None] | None = None) -> RunStats:
    """Run every trial of ``entries`` not yet in the log, appending each to it.

    Args:
        entries: planned entries.
        log_path: the append-only JSONL trial log (created if missing).
        workers: parallel worker processes (joblib loky); 1 runs in-process.
        progress: show a tqdm bar (default: only when stderr is a TTY).
        on_result: called with each new log record (tests use it to kill a run).
    """
    from tqdm import tqdm

    log = Path(log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    done = read_log(log)
    todo = [(e, i) for e in entries for i in range(e.trials)
            if (e.done_key, e.seed, i) not in done]
    st = RunStats(planned=sum(e.trials for e in entries))
    st.skipped = st.planned - len(todo)
    if progress is None:
        progress = sys.stderr.isatty()
    t0 = time.perf_counter()
    # A killed writer may leave a torn last line: start on a fresh line.
    if log.exists() and log.stat().st_size:
        with log.open("rb") as fh:
            fh.seek(-1, 2)
            torn = fh.read(1) != b"\n"
    else:
        torn = False
    with log.open("a") as fh, tqdm(total=len(todo), disable=not progress, unit="trial",
                                   desc="calibrate", dynamic_ncols=True) as bar, \
            _term_as_interrupt():
        if torn:
            fh.write("\n")
        if workers <= 1 or len(todo) <= 1:
            results = (_run_one(e, i) for e, i in todo)
        else:
            results = _parallel_records(todo, workers)
        planned = {e.proxy: e.source for e in entries}
        for rec in results:
            fh.write(json.dumps(rec, sort_keys=True) + "\n")
            fh.flush()
            if rec["source"] != planned[rec["proxy"]]:
                raise RuntimeError(f"{rec['proxy']} proxy source changed during the run "
                                   f"({planned[rec['proxy']]} -> {rec['source']}); rerun")
            if rec["outcome"] == ERROR:
                st.errors.append(rec)
            else:
                st.ran += 1
                st.trial_wall_s.append(rec["wall_s"])
            bar.update(1)
            if on_result is not None:
                on_result(rec)
    st.wall_s = time.perf_counter() - t0
    return st


@contextlib.contextmanager
def _term_as_interrupt():
    """Turn SIGTERM into KeyboardInterrupt so joblib shuts its workers down."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def summarize(entries: list[Entry], log_path: str | Path) -> list[dict[str, Any]]:
    """Table entries from the log's trials 0..N-1 of each planned entry."""
    done = read_log(log_path)
    out = []
    for e in entries:
        outcomes = []
        for i in range(e.trials):
            rec = done.get((e.done_key, e.seed, i))
            if rec is None:
                raise RuntimeError(f"trial {i} of {e.proxy}/{e.hazard} {e.params} missing "
                                   f"from {log_path}")
            outcomes.append(rec["outcome"])
        row = cal.summarize_entry(e.proxy, e.hazard, e.params, e.capability, e.seed, outcomes,
                                  e.axis)
        if e.robot is not None:
            row["robot"] = e.robot.name
        out.append(row)
    return out


def provenance(seed: int, command: str | None = None, **extra: Any) -> dict[str, Any]:
    """pybullet version, seed, date, git commit (and anything extra)."""
    try:
        version = metadata.version("pybullet")
    except metadata.PackageNotFoundError:
        version = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parents[2],
                                timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"pybullet": version, "seed": int(seed),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "git_commit": commit, "command": command, "dt_s": 1.0 / 240.0, **extra}


def calibrate(proxies: list[str], hazards: list[str], k: int, trials: int, seed: int,
              out: str | Path, log_path: str | Path, workers: int = 1,
              progress: bool | None = None, record_dir: str | Path | None = None,
              command: str | None = None, axis_trials: int = 0,
              reuse: Iterable[dict[str, Any]] = ()) -> tuple[dict[str, Any], RunStats]:
    """Run (or resume) a calibration and write the table to ``out``.

    ``reuse``: validated calibration documents; planned entries they hold (same
    key, seed and trial count) are copied instead of run, and the table notes how
    many each held and its commit (``calibration verify`` reruns them). Two
    documents holding one entry must agree on it (:class:`ReuseConflict` otherwise).
    """
    entries = plan(proxies, hazards, k, trials, seed, axis_trials)
    reuse = list(reuse)
    kept = _reusable(entries, reuse)
    todo = [e for e in entries if (e.key, e.seed, e.trials) not in kept]
    st = run_entries(todo, log_path, workers, progress)
    st.raise_errors(log_path)
    summary = summarize(todo, log_path) + [
        {**kept[(e.key, e.seed, e.trials)]} for e in entries if (e.key, e.seed, e.trials) in kept]
    missing = [p for p in PROXIES if p not in proxies]
    notes = [f"proxy {p} not calibrated in this file" for p in missing]
    notes += [f"{p} x {h} not calibrated: {why}" for p in proxies
              for h, why in sorted(proxy_class(p).unsupported_hazards.items()) if h in hazards]
    notes += sorted(f"{n} entries copied from a table of commit "
                    f"{doc['provenance'].get('git_commit')} (its proxy sources "
                    f"{doc['provenance'].get('proxy_sources')}), not rerun"
                    for doc in reuse if (n := len(_reusable(entries, [doc]))))
    sources = {p: proxy_source(p) for p in proxies}
    doc = cal.make_table(summary, provenance(seed, command, levels=k, trials_per_entry=trials,
                                             axis_trials_per_entry=axis_trials,
                                             trial_log=str(log_path), workers=workers,
                                             proxy_sources=sources), notes)
    cal.save(doc, out)
    if record_dir is not None:
        record(entries, record_dir)
    return doc, st


class ReuseConflict(ValueError):
    """Two ``--reuse`` tables hold different results for the same entry."""


def _reusable(entries: list[Entry], docs: list[dict[str, Any]]
              ) -> dict[tuple[str, int, int], dict[str, Any]]:
    """Entries of ``docs`` matching a planned entry, by (key, seed, trials).

    Raises:
        ReuseConflict: two documents hold different results for one entry.
    """
    have: dict[tuple[str, int, int], dict[str, Any]] = {}
    for doc in docs:
        for e in doc["entries"]:
            key = (entry_key(e["proxy"], e["hazard"], e["params"], e["capability"]),
                   e["seed"], e["trials"])
            if have.setdefault(key, e) != e:
                raise ReuseConflict(f"the tables disagree on {e['proxy']} x {e['hazard']} "
                                    f"{e['params']} (seed {e['seed']})")
    return {(e.key, e.seed, e.trials): have[(e.key, e.seed, e.trials)] for e in entries
            if (e.key, e.seed, e.trials) in have}


def calibrate_robot(robot, hazards: list[str], k: int, trials: int, seed: int,
                    out: str | Path, log_path: str | Path, base: dict[str, Any] | None,
                    base_path: str | None = None, workers: int = 1,
                    progress: bool | None = None, record_dir: str | Path | None = None,
                    command: str | None = None) -> tuple[dict[str, Any], RunStats]:
    """Calibrate a robot file's robot and write a table with it as its type.

    The other robot types' entries are copied from ``base`` (a calibration
    document), so a scenario run with this table uses the robot for every robot of
    its type and the base table's proxies for the rest.
    """
    entries = plan_robot(robot, hazards, k, trials, seed)
    st = run_entries(entries, log_path, workers, progress)
    st.raise_errors(log_path)
    rows = summarize(entries, log_path)
    notes = [f"{robot.type}: robot file {robot.path} ({robot.name})"]
    notes += [f"{robot.name} x {h} not calibrated: {why}" for h, why in
              sorted(proxy_class(robot.type).unsupported_hazards.items()) if h in hazards]
    sources = {robot.type: robot_source(robot.type, robot)}
    if base is not None:
        kept = [e for e in base["entries"] if e["proxy"] != robot.type]
        rows += kept
        copied = sorted({e["proxy"] for e in kept})
        base_sources = base["provenance"].get("proxy_sources", {})
        sources.update({p: base_sources[p] for p in copied if p in base_sources})
        if copied:
            notes.append(f"{', '.join(copied)} entries copied from {base_path}")
    doc = cal.make_table(rows, provenance(seed, command, levels=k, trials_per_entry=trials,
                                          trial_log=str(log_path), workers=workers,
                                          proxy_sources=sources, robot=robot.describe(),
                                          base_calibration=base_path), notes)
    cal.save(doc, out)
    if record_dir is not None:
        record(entries, record_dir)
    return doc, st


def record(entries: list[Entry], out_dir: str | Path) -> list[Path]:
    """Render trial 0 of one level per (proxy, hazard) to ``out_dir/<proxy>_<hazard>.gif``.

    A robot file's entries are named after the robot instead of the proxy.

    The level is the reference staircase for stairs and the middle level otherwise.
    """
    from ctaf.physics.trial import run_trial

    groups: dict[tuple[str, str], list[Entry]] = {}
    for e in entries:
        if e.axis:
            continue
        groups.setdefault((e.proxy, e.hazard), []).append(e)
    paths = []
    for (proxy, hazard), group in groups.items():
        x = LEVEL_SPECS[hazard].parameter
        group.sort(key=lambda e: e.params[x])
        pick = group[len(group) // 2]
        if hazard == "stairs":
            pick = min(group, key=lambda e: abs(e.params["rise_m"] - 0.15))
        name = pick.robot.name if pick.robot is not None else proxy
        path = Path(out_dir) / f"{name}_{hazard}.gif"
        res = run_trial(pick.proxy, pick.hazard, pick.params, pick.seed, 0,
                        capability=pick.capability, record=path, robot_file=pick.robot)
        meta = {"proxy": proxy, "hazard": hazard, "params": pick.params, "seed": pick.seed,
                "trial": 0, "outcome": res["outcome"], "sim_time_s": res["sim_time_s"],
                **({"robot": name} if pick.robot is not None else {})}
        path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
        paths.append(path)
    return paths


def table_robot(doc: dict[str, Any]):
    """The robot file a table's robot entries were calibrated from (None if it has none)."""
    spec = doc.get("provenance", {}).get("robot")
    if not spec:
        return None
    from ctaf.physics.robot_file import load_robot

    return load_robot(spec["file"])


def source_changes(doc: dict[str, Any]) -> list[str]:
    """Proxies whose module source (or robot file) differs from the table's."""
    recorded = doc.get("provenance", {}).get("proxy_sources") or {}
    robot = table_robot(doc)
    out = []
    for name, digest in sorted(recorded.items()):
        try:
            now = (robot_source(name, robot) if robot is not None and robot.type == name
                   else proxy_source(name))
        except ProxyUnavailable:
            now = "missing"
        if now != digest:
            out.append(f"{name} proxy source changed since calibration ({digest} -> {now}); "
                       f"counts may differ")
    return out


def verify(doc: dict[str, Any], sample: int | None = None, workers: int = 1,
           rng: np.random.Generator | None = None,
           progress: bool | None = None) -> list[dict[str, Any]]:
    """Rerun entries from their recorded seeds and compare counts.

    Args:
        doc: a validated calibration document.
        sample: how many entries to rerun (all when None), chosen with ``rng``.
        workers: parallel workers.
        rng: chooses the sample (default: ``default_rng(0)``).
        progress: show a progress bar.

    Returns:
        One row per rerun entry: ``{proxy, hazard, params, expected, got, match}``
        (``expected``/``got`` are ``{outcome: count}``).
    """
    import tempfile

    items = list(range(len(doc["entries"])))
    if sample is not None and sample < len(items):
        rng = rng if rng is not None else np.random.default_rng(0)
        items = sorted(rng.choice(len(items), size=sample, replace=False).tolist())
    robot = table_robot(doc) if any("robot" in doc["entries"][i] for i in items) else None
    chosen = []
    for i in items:
        e = doc["entries"][i]
        own = robot if "robot" in e else None
        source = proxy_source(e["proxy"]) if own is None else robot_source(e["proxy"], own)
        chosen.append(Entry(e["proxy"], e["hazard"], dict(e["params"]), dict(e["capability"]),
                            int(e["seed"]), int(e["trials"]), source, e.get("axis"), own))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "verify.jsonl"
        run_entries(chosen, log, workers, progress).raise_errors(log)
        got = summarize(chosen, log)
    rows = []
    for i, g in zip(items, got):
        e = doc["entries"][i]
        exp = {"success": e["successes"], **e["failures"]}
        obs = {"success": g["successes"], **g["failures"]}
        exp = {k: v for k, v in exp.items() if v}
        obs = {k: v for k, v in obs.items() if v}
        rows.append({"proxy": e["proxy"], "hazard": e["hazard"], "params": e["params"],
                     "axis": {e["axis"]: e["capability"][e["axis"]]} if e.get("axis") else {},
                     "expected": exp, "got": obs, "match": exp == obs})
    return rows


__all__ = ["Entry", "TrialErrors", "plan", "plan_robot", "calibrate_robot", "run_entries",
           "summarize", "calibrate", "verify", "record",
           "read_log", "entry_key", "entry_seed", "provenance", "ProxyUnavailable", "HAZARDS"]
