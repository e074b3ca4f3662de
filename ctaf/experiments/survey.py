"""A survey over SubT worlds: the same policy comparison on every world in a folder.

Each ``.dot`` under the folder is imported with its ``.sdf`` (``world.subt``) and the
same team, and the policies run the same paired episodes on it (episode ``k`` of every
policy shares a seed). One row per world holds each policy's mean reward and the
paired reward difference of the first policy to the second; worlds without tile poses
(the mesh-based ones) are imported with derived positions and say so in the
``poses`` column; a world with no artifacts to find, or one that does not import, is
listed as skipped with the reason.
Rows of every world go to one resumable ``rows.jsonl`` in the output folder.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from ctaf.errors import InputError
from ctaf.experiments.compare import paired_differences
from ctaf.experiments.metrics import format_table, mean_ci, summarize, write_csv
from ctaf.experiments.runner import run_episodes
from ctaf.world.scenario import Scenario, parse_scenario
from ctaf.world.subt import DEFAULT_TEAM, import_subt, position_source

HEADERS = ("world", "sectors", "artifacts", "poses", "episodes")


def find_worlds(root: str | Path, only: list[str] | None = None) -> list[Path]:
    """The ``.dot`` files under ``root`` (sorted), optionally only those named in ``only``.

    Raises:
        InputError: ``root`` is not a folder, holds no ``.dot`` file, or ``only``
            names a world it does not hold.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(str(root), "folder", "no such folder of SubT worlds")
    worlds = sorted(root.rglob("*.dot"))
    if not worlds:
        raise InputError(str(root), "folder", "holds no .dot world graph")
    if only:
        by_name = {w.stem: w for w in worlds}
        missing = [name for name in only if name not in by_name]
        if missing:
            raise InputError("argument", "--only", f"no world {missing[0]!r} under {root}")
        worlds = [by_name[name] for name in only]
    return worlds


def import_world(dot: Path, team: str) -> tuple[Scenario, str]:
    """The scenario of one world and where its sector positions came from.

    Returns:
        ``(scenario, poses)``, ``poses`` as :func:`ctaf.world.subt.position_source`.
    """
    data, warnings = import_subt(dot, team=team)
    return parse_scenario(data, str(dot)), position_source(warnings)


def run_survey(root: str | Path, policies: list[str], episodes: int, seed: int,
               workers: int = 1, team: str = DEFAULT_TEAM,
               out_dir: str | Path | None = None, policy_options: dict | None = None,
               only: list[str] | None = None, calibration: str | None = None,
               prior: bool = False) -> tuple[str, list[dict]]:
    """Compare ``policies`` on every world under ``root``; return the table and rows.

    A row that was run holds each policy's mean reward, failures and explored
    fraction, the paired reward difference of the first policy to the second
    (``difference``, ``ci95``) and its per-episode values (``paired``).

    ``calibration`` and ``prior`` choose the capability source, as for ``ctaf compare``.
    With ``out_dir``, writes ``survey.csv``, ``survey.md`` and ``survey.png`` (the paired
    difference per world with its 95% interval) there, and keeps the raw episode rows
    in ``rows.jsonl`` (a rerun resumes from it).
    """
    if len(policies) < 2:
        raise InputError("argument", "--policies", "a survey compares at least two policies")
    worlds = find_worlds(root, only)
    store = None
    if out_dir:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        store = Path(out_dir) / "rows.jsonl"
    first, second = policies[0], policies[1]
    rows = []
    for dot in worlds:
        try:
            scenario, poses = import_world(dot, team)
        except InputError as exc:  # one bad world does not stop a long survey
            rows.append({"world": dot.stem, "sectors": 0, "artifacts": 0, "poses": "-",
                         "episodes": 0, "skipped": f"import failed: {exc}"})
            continue
        row = {"world": dot.stem, "sectors": len(scenario.sectors),
               "artifacts": scenario.total_artifacts_expected, "poses": poses,
               "episodes": episodes}
        if not scenario.total_artifacts_expected:
            row["skipped"] = "no artifacts to find"
            rows.append(row)
            continue
        results = {name: run_episodes(scenario, name, episodes, seed, workers,
                                      policy_options=(policy_options or {}).get(name),
                                      calibration=calibration, prior=prior, store=store)
                   for name in policies}
        for name in policies:
            s = summarize(results[name], ("reward", "robot_failures", "explored_fraction"))
            row[f"{name}_reward"] = s["reward"]["mean"]
            row[f"{name}_failures"] = s["robot_failures"]["mean"]
            row[f"{name}_explored"] = s["explored_fraction"]["mean"]
        diff = paired_differences(results, [first, second])[0]["reward"]
        row["difference"] = diff["mean"]
        row["ci95"] = diff["ci95"]
        row["paired"] = [a["reward"] - b["reward"]
                         for a, b in zip(results[first], results[second])]
        rows.append(row)
    text = _table(rows, policies) + "\n" + _verdict(rows, first, second)
    if out_dir:
        _write(Path(out_dir), rows, policies, text)
    return text, rows


def _table(rows: list[dict], policies: list[str], markdown: bool = False) -> str:
    first, second = policies[0], policies[1]
    headers = list(HEADERS) + [f"{p} reward" for p in policies] + [
        f"{first} explored", f"{second} explored", f"{first} - {second} (95% CI)"]
    body = []
    for r in rows:
        cells = [r["world"], r["sectors"], f"{r['artifacts']:g}", r["poses"], r["episodes"]]
        if "skipped" in r:
            body.append(cells + ["-"] * (len(policies) + 2) + [f"skipped: {r['skipped']}"])
            continue
        cells += [f"{r[f'{p}_reward']:.2f}" for p in policies]
        cells += [f"{r[f'{first}_explored']:.0%}", f"{r[f'{second}_explored']:.0%}"]
        cells.append(f"{r['difference']:+.2f} [{r['ci95'][0]:+.2f}, {r['ci95'][1]:+.2f}]")
        body.append(cells)
    return format_table(headers, body, markdown=markdown)


def pooled_difference(rows: list[dict]) -> dict:
    """Mean and 95% interval of the paired reward differences of every world run."""
    return mean_ci([d for r in rows if "skipped" not in r for d in r["paired"]])


def _verdict(rows: list[dict], first: str, second: str) -> str:
    done = [r for r in rows if "skipped" not in r]
    if not done:
        return "no world was run (each row says why it was skipped)"
    ahead = sum(r["difference"] > 0 for r in done)
    above = sum(r["ci95"][0] > 0 for r in done)
    below = sum(r["ci95"][1] < 0 for r in done)
    pooled = pooled_difference(done)
    pairs = sum(len(r["paired"]) for r in done)
    return (f"{first} ahead of {second} on {ahead} of {len(done)} worlds (interval above 0 "
            f"on {above}, below 0 on {below}); over all {pairs} paired episodes "
            f"{pooled['mean']:+.2f} [{pooled['ci95'][0]:+.2f}, {pooled['ci95'][1]:+.2f}]")


def _write(out: Path, rows: list[dict], policies: list[str], text: str) -> None:
    first, second = policies[0], policies[1]
    headers = list(HEADERS) + [f"{p}_{m}" for p in policies
                               for m in ("reward", "failures", "explored")] + [
        "difference", "ci95_lo", "ci95_hi", "skipped"]
    body = []
    for r in rows:
        cells = [r["world"], r["sectors"], r["artifacts"], r["poses"], r["episodes"]]
        if "skipped" in r:
            body.append(cells + [""] * (3 * len(policies) + 3) + [r["skipped"]])
            continue
        cells += [f"{r[f'{p}_{m}']:.4f}" for p in policies for m in ("reward", "failures",
                                                                    "explored")]
        cells += [f"{r['difference']:.4f}", f"{r['ci95'][0]:.4f}", f"{r['ci95'][1]:.4f}", ""]
        body.append(cells)
    write_csv(out / "survey.csv", headers, body)
    verdict = text.splitlines()[-1]
    (out / "survey.md").write_text(_table(rows, policies, markdown=True) + f"\n\n{verdict}\n")
    _plot([r for r in rows if "skipped" not in r], first, second, verdict, out / "survey.png")


def _plot(rows: list[dict], first: str, second: str, verdict: str, path: Path) -> None:
    """The paired reward difference per world, with its 95% interval."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(rows) + 1.6))
    ys = list(range(len(rows)))[::-1]
    for y, r in zip(ys, rows):
        lo, hi = r["ci95"]
        color = "#1b9e77" if lo > 0 else "#d95f02" if hi < 0 else "#777777"
        ax.errorbar(r["difference"], y, xerr=[[r["difference"] - lo], [hi - r["difference"]]],
                    fmt="o", color=color, capsize=3)
    if not rows:  # the figure still replaces any earlier run's
        ax.text(0.5, 0.5, verdict, ha="center", va="center", transform=ax.transAxes)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_yticks(ys)
    ax.set_yticklabels([f"{r['world']} ({r['sectors']})" for r in rows], fontsize=8)
    ax.set_xlabel(f"reward, {first} − {second} (paired episodes, 95% CI)")
    ax.set_title(textwrap.fill(verdict, 95), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
