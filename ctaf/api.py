"""The Python API: scenarios, missions, comparisons and team formations as plain records.

A thin layer over the functions the CLI calls (``ctaf.world.scenario``,
``ctaf.experiments.runner``, ``compare``, ``formations``), so a notebook gets the same
episodes, seeds and result stores as ``ctaf simulate``/``compare``/``experiment
formations``. See docs/python-api.md. Heavy modules are imported inside the
functions, so ``import ctaf`` stays quick.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

SUMMARY_METRICS = ("reward", "robot_failures", "mission_time_s", "explored_fraction")
GROUP_KEYS = ("policy", "formation", "team")


@dataclass
class Results:
    """Episode rows (one dict per episode, as stored in the JSONL results stores).

    Attributes:
        records: the rows, with ``policy``, ``seed``, ``index``, ``run`` (the run
            fingerprint), the metrics, and ``formation``/``team`` for formations.
        text: the table the matching CLI command prints ("" for :func:`simulate`).
    """

    records: list[dict] = field(default_factory=list)
    text: str = ""

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[dict]:
        return iter(self.records)

    def to_pandas(self):
        """The rows as a :class:`pandas.DataFrame`, one row per episode."""
        import pandas as pd
        return pd.DataFrame.from_records(self.records)

    def summary(self, by: Sequence[str] | None = None,
                metrics: Sequence[str] = SUMMARY_METRICS):
        """Mean and 95% CI per group (default: by policy, formation and team, those present).

        Returns a DataFrame with the group columns, ``episodes`` and
        ``<metric>_mean/_lo/_hi`` (intervals as :func:`ctaf.experiments.metrics.summarize`:
        posterior draws as the units for ``epistemic`` rows).
        """
        import pandas as pd
        from ctaf.experiments.metrics import summarize
        keys = list(by) if by is not None else \
            [k for k in GROUP_KEYS if any(k in r for r in self.records)]
        groups: dict[tuple, list[dict]] = {}
        for r in self.records:
            groups.setdefault(tuple(r.get(k) for k in keys), []).append(r)
        out = []
        for key, rows in groups.items():
            stats = summarize(rows, metrics)
            out.append({**dict(zip(keys, key)), "episodes": len(rows),
                        **{f"{m}_{k}": v for m in metrics for k, v in
                           zip(("mean", "lo", "hi"), (stats[m]["mean"], *stats[m]["ci95"]))}})
        return pd.DataFrame(out)


def load_scenario(name_or_path, team: str | None = None, events: Iterable[str] = ()):
    """A validated scenario: a built-in name or a TOML path, its team replaced by
    ``team`` (e.g. ``"legged:1,wheeled:1"``), then the ``events`` files added (as the CLI's
    ``--team`` and ``--events``). Bad input raises :class:`ctaf.errors.InputError`."""
    from ctaf.experiments.formations import team_scenario
    from ctaf.world.scenario import load_scenario as load, with_events
    scenario = load(name_or_path)
    if team:
        scenario = team_scenario(scenario, team)
    for path in events:
        scenario = with_events(scenario, path)
    return scenario


def _scenario(scenario):
    from ctaf.world.scenario import Scenario
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def _policies(policies) -> list[str]:
    return [p.strip() for p in policies.split(",")] if isinstance(policies, str) \
        else list(policies)


def _provenance(out, call: str, config: dict) -> None:
    """provenance.json in ``out``, keyed as the CLI's, so ``ctaf report`` can read it."""
    from ctaf.experiments.provenance import write_provenance
    write_provenance(out, [sys.argv[0] if sys.argv else "python", f"# ctaf.api.{call}"],
                     config)


def simulate(scenario, policy: str = "mcts", episodes: int = 100, seed: int = 0,
             workers: int = 1, *, calibration: str | None = None, prior: bool = False,
             epistemic: int | None = None, store: str | Path | None = None,
             log_dir: str | Path | None = None, **options: Any) -> Results:
    """Run episodes ``0..episodes-1`` of ``policy`` (``ctaf simulate``).

    Args:
        scenario: a Scenario, or a built-in name / TOML path.
        policy: naive, supervision, random or mcts.
        calibration, prior, epistemic: the capability source and calibration
            uncertainty, as the CLI options of the same names.
        store: a JSONL results store to append to and resume from.
        log_dir: write each episode's event log there (for ``ctaf replay``).
        **options: policy options, e.g. ``iterations=50`` for mcts.
    """
    from ctaf.experiments.runner import run_episodes
    rows = run_episodes(_scenario(scenario), policy, episodes, seed, workers,
                        policy_options=options, calibration=calibration, prior=prior,
                        store=store, log_dir=None if log_dir is None else str(log_dir),
                        epistemic=epistemic)
    return Results(rows)


def compare(scenario, policies: str | Sequence[str], episodes: int = 100, seed: int = 0,
            workers: int = 1, *, policy_options: dict[str, dict] | None = None,
            calibration: str | None = None, prior: bool = False,
            epistemic: int | None = None, out: str | Path | None = None) -> Results:
    """Compare policies on paired episodes (``ctaf compare``).

    With ``out``, writes compare.csv/.md, paired.csv, compare.png, rows.jsonl and
    provenance.json there (a rerun resumes). ``policy_options``: ``{policy: options}``.
    """
    from ctaf.experiments.compare import compare_policies
    from ctaf.experiments.runner import run_episodes
    sc, names = _scenario(scenario), _policies(policies)
    options = policy_options or {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        if out is not None:
            _provenance(out, "compare", {
                "scenario": scenario if isinstance(scenario, (str, Path)) else sc.source,
                "policies": ",".join(names), "episodes": episodes, "seed": seed,
                "workers": workers, "calibration": calibration, "prior": prior,
                "epistemic": epistemic, "policy_options": options, "out": str(out)})
        text, _ = compare_policies(sc, names, episodes, seed, workers, folder, calibration,
                                   prior, policy_options=options, epistemic=epistemic)
        rows = [r for name in names  # the rows just stored (no episode runs twice)
                for r in run_episodes(sc, name, episodes, seed, workers,
                                      policy_options=options.get(name),
                                      calibration=calibration, prior=prior,
                                      store=folder / "rows.jsonl", epistemic=epistemic)]
    return Results(rows, text)


def formations(scenario, teams: dict[str, str] | str | Sequence[str] | None = None,
               policies: str | Sequence[str] = ("mcts",), episodes: int = 100,
               seed: int = 0, workers: int = 1, *, events: Iterable[str] = (),
               policy_options: dict[str, dict] | None = None,
               calibration: str | None = None, prior: bool = False,
               epistemic: int | None = None, backend: str = "loky",
               out: str | Path | None = None) -> Results:
    """Team formation analysis (``ctaf experiment formations``): every (policy, team).

    Args:
        teams: ``{name: spec}``, a ``"NAME=SPEC,NAME=SPEC"`` text, or a list of
            specs (each its own name); default: the paper's five and the scenario's.
        events: events files added to every team's scenario.
        out: write formations.csv/.md/.png, rows/ and provenance.json there.

    Each record carries ``formation`` (the team's name) and ``team`` (its spec).
    """
    from ctaf.experiments.formations import (default_formations, formation_scenarios,
                                             parse_teams, run_formations, store_path)
    from ctaf.experiments.runner import run_episodes
    from ctaf.world.team import team_spec
    sc, names = _scenario(scenario), _policies(policies)
    if teams is None:
        teams = default_formations(sc)
    elif isinstance(teams, str):
        teams = parse_teams(teams)
    elif not isinstance(teams, dict):
        teams = {spec: spec for spec in teams}
    events, options = list(events), policy_options or {}
    scenarios = formation_scenarios(sc, teams, events)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        if out is not None:
            _provenance(out, "formations", {
                "scenario": scenario if isinstance(scenario, (str, Path)) else sc.source,
                "formations": teams, "policies": ",".join(names), "episodes": episodes,
                "seed": seed, "workers": workers, "events": events,
                "calibration": calibration, "prior": prior, "epistemic": epistemic,
                "policy_options": options, "out": str(out)})
        text, _ = run_formations(sc, teams, names, episodes, seed, workers, folder,
                                 policy_options=options, events=events, backend=backend,
                                 calibration=calibration, prior=prior, epistemic=epistemic)
        rows = []
        for policy in names:
            for name, team_sc in scenarios.items():
                for r in run_episodes(team_sc, policy, episodes, seed, workers,
                                      policy_options=options.get(policy),
                                      calibration=calibration, prior=prior,
                                      store=store_path(folder, policy, name), backend=backend,
                                      epistemic=epistemic):
                    rows.append({**r, "formation": name, "team": team_spec(team_sc.robots)})
    return Results(rows, text)


def load_calibration(path: str | Path | None = None, prior: bool = False):
    """The capability model of a calibration JSON (default: the shipped one; ``prior``:
    the labelled prior table). Bad files raise :class:`ctaf.errors.InputError`."""
    from ctaf.capability.defaults import load_model
    return load_model(None if path is None else str(path), prior)


def replay(log_path: str | Path, out: str | Path, scenario: str | None = None,
           events: Sequence[str] | None = None):
    """Write the replay of an episode log (``simulate(..., log_dir=...)``) to ``out``
    (.html, .gif or .mp4), as ``ctaf replay``; ``scenario``/``events`` as its options.

    Delegates to :mod:`ctaf.report.replay`; raises RuntimeError when it is not installed.
    """
    from ctaf.report.experiment import replay_writer
    writer = replay_writer()
    if writer is None:
        raise RuntimeError("ctaf.report.replay (the replay page writer) is not available")
    return writer(log_path, out, scenario=scenario,
                  events=None if events is None else [str(e) for e in events])
