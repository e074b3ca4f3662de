"""Episode specs in, result rows out: local parallel batches with resumable storage.

An episode is fully described by its :class:`EpisodeSpec` (scenario, policy and
its options, capability source, run seed, episode index). Episode ``k`` of a run
seeded ``s`` draws everything from ``SeedSequence(s, spawn_key=(k,))``, so a result
does not depend on the worker count or on scheduling order. Batches run through
joblib (loky); a Dask or Ray backend plugs in through ``joblib.parallel_backend``
without changing callers. With a results store, rows are appended as chunks finish
and a rerun only runs the missing episodes.

With ``epistemic = E`` the design is nested: episode ``k`` runs under posterior
draw ``k // E`` of the calibration (:mod:`ctaf.capability.epistemic`), whose
generator is ``SeedSequence(s, spawn_key=(DRAW_KEY, k // E))``; its row carries
``physics_draw``.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable

from joblib import Parallel, delayed, parallel_config

from ctaf.capability.calibration import CalibrationFallbackWarning
from ctaf.capability.defaults import load_model
from ctaf.errors import EpisodeErrors, InputError
from ctaf.mission.model import MissionModel
from ctaf.planning.registry import make_policy
from ctaf.seeding import episode_rng
from ctaf.validation import check_regular, fresh_stores
from ctaf.world.scenario import Scenario


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that determines one episode."""

    policy: str
    seed: int
    index: int
    policy_options: tuple[tuple[str, Any], ...] = ()
    calibration: str | None = None
    prior: bool = False
    epistemic: int | None = None  # episodes per posterior draw of the calibration

    @property
    def draw(self) -> int | None:
        """The posterior draw this episode runs under (None: the point calibration)."""
        return None if self.epistemic is None else self.index // self.epistemic


def _model_for(scenario: Scenario, calibration: str | None, prior: bool,
               seed: int = 0, draw: int | None = None) -> MissionModel:
    capability = load_model(calibration, prior)
    if draw is not None:
        from ctaf.capability.epistemic import draw_rng, posterior_model
        capability = posterior_model(capability, draw_rng(seed, draw))
    return MissionModel(scenario, capability)


def run_spec(scenario: Scenario, spec: EpisodeSpec, model: MissionModel | None = None,
             log_dir: str | None = None) -> dict:
    """Run one episode and return its result row."""
    from ctaf.sim.world import run_episode, write_log
    model = model or _model_for(scenario, spec.calibration, spec.prior, spec.seed, spec.draw)
    policy = make_policy(spec.policy, **dict(spec.policy_options))
    try:
        result = run_episode(model, policy, episode_rng(spec.seed, spec.index),
                             record=log_dir is not None)
    except Exception as exc:  # recorded, reported at the end of the run, retried on a rerun
        return {"policy": spec.policy, "seed": spec.seed, "index": spec.index,
                "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    if log_dir is not None:
        write_log(result, Path(log_dir) / f"{spec.policy}-{spec.seed}-{spec.index:06d}.jsonl")
    row = {"policy": spec.policy, "seed": spec.seed, "index": spec.index}
    if spec.draw is not None:
        row["physics_draw"] = spec.draw
    row.update(result.row())
    return row


def _run_chunk(scenario: Scenario, specs: list[EpisodeSpec], log_dir: str | None,
               quiet: bool = False) -> list[dict]:
    """Run ``specs`` in order (``quiet``: in a worker, whose parent has already given the
    calibration's fallback warnings once)."""
    models: dict[int | None, MissionModel] = {}  # by posterior draw; specs come in order,
    rows = []                                    # so only the current draw is kept
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore", CalibrationFallbackWarning)
        for s in specs:
            if s.draw not in models:
                models = {s.draw: _model_for(scenario, s.calibration, s.prior, s.seed, s.draw)}
            rows.append(run_spec(scenario, s, models[s.draw], log_dir))
    return rows


ROW_KEYS = {"policy": str, "seed": int, "index": int}
def is_row(value) -> bool:
    """Whether a parsed store line is a result row (keys, types and metrics)."""
    from ctaf.experiments.metrics import METRICS
    if not isinstance(value, dict):
        return False
    if any(not isinstance(value.get(k), t) or isinstance(value.get(k), bool)
           for k, t in ROW_KEYS.items()):
        return False
    if not isinstance(value.get("run", ""), str):
        return False
    if "error" in value:  # an episode that raised (retried by a rerun)
        return isinstance(value["error"], str) and isinstance(value.get("traceback", ""), str)
    return all(isinstance(value.get(m), (int, float)) and not isinstance(value.get(m), bool)
               for m in METRICS)


def scan_store(path: str | Path) -> tuple[dict[tuple, dict], list[bytes], int]:
    """(rows by key, the good lines, the count of foreign lines) of a JSONL store.

    A foreign line is one that is not UTF-8 JSON of a result row (:func:`is_row`);
    a line cut short by a kill is foreign too (its episode runs again).
    """
    rows: dict[tuple, dict] = {}
    good: list[bytes] = []
    foreign = 0
    with open(path, "rb") as fh:
        for raw in fh:
            if not raw.strip():
                continue
            try:
                row = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, ValueError, RecursionError):
                row = None
            if not is_row(row):
                foreign += 1
                continue
            good.append(raw if raw.endswith(b"\n") else raw + b"\n")
            rows[(row.get("run", ""), row["policy"], row["seed"], row["index"])] = row
    return rows, good, foreign


def read_store(path: str | Path) -> dict[tuple, dict]:
    """The rows of a JSONL store by (run, policy, seed, index), the last one written
    winning; foreign lines (:func:`scan_store`) are skipped."""
    return scan_store(path)[0]


class ResultsStore:
    """Append-only JSONL of result rows, keyed by (policy, seed, index)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def load(self, run: str | None = None, policy: str | None = None,
             scenario: str | None = None) -> dict[tuple, dict]:
        """The stored rows, foreign lines dropped from the file with a warning.

        With ``run``, ``policy`` and ``scenario`` (its name): rows of that policy and
        scenario under another fingerprint mean the store is from another configuration
        (team, parameters, options, calibration); it is refused (InputError) unless
        ``ctaf --fresh`` (:func:`ctaf.validation.start_fresh`) moves it aside to ``*.old``.
        A store may hold several scenarios (the SubT survey keeps every world in one).
        """
        if not self.path.exists():
            return {}
        check_regular(self.path, "result store")
        rows, good, foreign = scan_store(self.path)
        if foreign:
            self._rewrite(good)
            warnings.warn(f"{self.path}: dropped {foreign} line{'s' * (foreign > 1)} that "
                          f"{'are' if foreign > 1 else 'is'} not result rows "
                          f"({len(good)} kept)", stacklevel=2)
        if run is not None and any(row["policy"] == policy and row.get("scenario") == scenario
                                   and row.get("run") != run for row in rows.values()):
            if not fresh_stores():
                raise InputError(str(self.path), "run", f"holds {policy} rows of another "
                                 "configuration (scenario, team, options or calibration); "
                                 "rerun with ctaf --fresh to start over, or use another "
                                 "output folder")
            aside = self.path.with_name(self.path.name + ".old")
            os.replace(self.path, aside)
            warnings.warn(f"{self.path}: rows of another configuration moved to {aside} "
                          "(--fresh)", stacklevel=2)
            return {}
        return rows

    def _rewrite(self, lines: list[bytes]) -> None:
        """Replace the file with ``lines`` atomically."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as fh:
            fh.writelines(lines)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def append(self, rows: Iterable[dict]) -> None:
        with open(self.path, "a") as fh:
            for row in rows:
                fh.write(json.dumps(row) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


def run_episodes(scenario: Scenario, policy: str, episodes: int, seed: int, workers: int = 1,
                 policy_options: dict | None = None, calibration: str | None = None,
                 prior: bool = False, store: str | Path | None = None,
                 log_dir: str | None = None, progress: bool | None = None,
                 chunk_size: int | None = None, backend: str = "loky",
                 epistemic: int | None = None) -> list[dict]:
    """Run episodes ``0..episodes-1`` of ``policy`` and return their rows in order.

    Args:
        scenario: the validated scenario.
        policy: policy name (naive, supervision, random, mcts).
        episodes: number of episodes.
        seed: the run's root seed.
        workers: parallel worker processes (1 runs in this process).
        policy_options: keyword options for the policy (e.g. iterations).
        calibration: capability calibration file (default table when None).
        prior: use the labelled prior table instead of calibration.
        store: JSONL results file to append to and resume from.
        log_dir: write each episode's event log there as JSONL.
        progress: show a progress bar (default: when stderr is a terminal).
        chunk_size: episodes per task (default: a few tasks per worker).
        backend: joblib backend: "loky" (local processes) or a cluster backend
            registered with :func:`use_cluster` ("dask", "ray").
        epistemic: E episodes per posterior draw of the calibration (nested design,
            module doc); None uses the calibration's point estimate.
    """
    if epistemic is not None:
        if int(epistemic) < 1:
            raise ValueError(f"epistemic must be >= 1 episodes per draw, got {epistemic}")
        from ctaf.capability.epistemic import check
        check(load_model(calibration, prior))  # the prior, or a fit without counts
    options = tuple(sorted((policy_options or {}).items()))
    specs = [EpisodeSpec(policy, seed, k, options, calibration, prior, epistemic)
             for k in range(episodes)]
    results_store = ResultsStore(store) if store else None
    run = run_fingerprint(scenario, policy, options, calibration, prior, epistemic)
    done = results_store.load(run, policy, scenario.name) if results_store else {}
    todo = [s for s in specs if "error" in done.get((run, s.policy, s.seed, s.index), {"error": 1})]
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
    if todo:
        size = chunk_size or max(1, min(200, len(todo) // (4 * max(1, workers)) or 1))
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        show = sys.stderr.isatty() if progress is None else progress
        bar = None
        if show:
            from tqdm import tqdm
            bar = tqdm(total=len(todo), desc=f"{scenario.name}/{policy}", unit="ep",
                       disable=not show)
        with parallel_config(backend=backend, n_jobs=workers):
            if workers <= 1 and backend == "loky":
                outputs = (_run_chunk(scenario, c, log_dir) for c in chunks)
            else:
                _model_for(scenario, calibration, prior)  # its warnings, once, from here
                outputs = Parallel(return_as="generator")(
                    delayed(_run_chunk)(scenario, c, log_dir, quiet=True) for c in chunks)
            for rows in outputs:
                for row in rows:
                    row["run"] = run
                    row["scenario"] = scenario.name
                if results_store:
                    results_store.append(rows)
                for row in rows:
                    done[(run, row["policy"], row["seed"], row["index"])] = row
                if bar is not None:
                    bar.update(len(rows))
        if bar is not None:
            bar.close()
    rows = [done[(run, s.policy, s.seed, s.index)] for s in specs]
    errors = [row for row in rows if "error" in row]
    if errors:
        raise EpisodeErrors(errors, str(store) if store else None)
    return rows


def run_fingerprint(scenario: Scenario, policy: str, options: tuple, calibration: str | None,
                    prior: bool, epistemic: int | None = None) -> str:
    """What a stored row depends on besides its seed: scenario, policy, capability source.

    Rows of a results store are reused only under the same fingerprint, so changing
    the scenario, the team, the options or the calibration table reruns episodes
    instead of silently mixing in stale ones. The episodes per posterior draw
    (``epistemic``) enter only when set, so point-calibration fingerprints are as before.
    """
    import hashlib
    from ctaf.capability.defaults import load_model
    digest = hashlib.sha256()
    digest.update(repr(replace(scenario, source="")).encode())
    digest.update(repr((policy, options, bool(prior))).encode())
    if epistemic is not None:
        digest.update(repr(("epistemic", int(epistemic))).encode())
    capability = load_model(calibration, prior)
    source = getattr(capability.source, "path", None)
    if source is not None and Path(source).exists():
        digest.update(Path(source).read_bytes())
    else:
        digest.update(capability.label.encode())
    return digest.hexdigest()[:16]


def use_cluster(backend: str, address: str | None = None):
    """Connect a cluster backend for joblib and return a handle to keep alive.

    Args:
        backend: "dask" (needs ``dask[distributed]``; ``address`` of a scheduler, or
            a local cluster when None) or "ray" (needs ``ray``; ``address`` of a Ray
            head, or a local Ray when None).
    """
    if backend == "dask":
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("argument", "--backend", "dask needs: pip install "
                             "'dask[distributed]' (or pip install -e .[cluster])") from None
        return Client(address) if address else Client(processes=False)
    if backend == "ray":
        try:
            import ray
            from ray.util.joblib import register_ray
        except ImportError:
            raise InputError("argument", "--backend", "ray needs: pip install ray") from None
        register_ray()
        ray.init(address=address, ignore_reinit_error=True)
        return ray
    raise InputError("argument", "--backend", f"unknown backend {backend!r} "
                     "(loky, dask, ray)")
