"""The experiment report (``ctaf report``) and the Parquet export of result stores
(``ctaf results export``).

An output folder of ``ctaf experiment table1``, ``compare --out``, ``experiment
formations``, ``sweep``, ``experiment subt``, ``experiment formation-search`` or
``experiment case-study`` is
known by the summary file it writes. The report is one self-contained HTML page
(figures inlined as base64): the command and configuration (``provenance.json``),
every table (.md rendered, .csv below it) and figure (.png), and with ``replays``
links to replays of the best and the worst episode and of one where a robot was
lost, re-run from their stored seeds with an event log. The JSONL stores stay the
source of truth; the Parquet file is a flat copy to filter in pandas.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ctaf.errors import InputError
from ctaf.experiments.provenance import read_provenance

# The file that marks each kind of output folder, and the command that writes it.
KINDS = {"table1.csv": "table1", "compare.csv": "compare", "formations.csv": "formations",
         "sweep.json": "sweep", "survey.csv": "subt", "search.csv": "formation-search",
         "case_study.csv": "case-study"}
COMMANDS = {"table1": "ctaf experiment table1", "compare": "ctaf compare --out",
            "formations": "ctaf experiment formations", "sweep": "ctaf sweep",
            "subt": "ctaf experiment subt",
            "formation-search": "ctaf experiment formation-search",
            "case-study": "ctaf experiment case-study"}
STORE_DIRS = ("rows", "points")  # DIR/rows.jsonl, DIR/rows/*.jsonl, DIR/points/*.jsonl


def detect(folder: str | Path) -> str:
    """The kind of output folder (a key of :data:`COMMANDS`), else InputError."""
    root = Path(folder)
    if not root.is_dir():
        raise InputError(str(folder), "folder", "no such folder")
    kind = _kind(root)
    if kind is None:
        raise InputError(str(folder), "folder", "not an output folder of "
                         + ", ".join(COMMANDS.values()) + " (it has none of "
                         + ", ".join(KINDS) + ")")
    return kind


def _kind(root: Path) -> str | None:
    return next((kind for marker, kind in KINDS.items() if (root / marker).is_file()), None)


# --- result stores -------------------------------------------------------------
@dataclass
class Store:
    """One JSONL result store: its path, its path relative to the folder, and the
    configuration of its rows that the folder tells (experiment, team, grid point...)."""

    path: Path
    rel: str
    meta: dict = field(default_factory=dict)

    @property
    def root(self) -> Path:
        """The output folder the store belongs to."""
        return self.path.parent if self.path.name == "rows.jsonl" else self.path.parent.parent


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a store as :class:`ctaf.experiments.runner.ResultsStore` sees them
    (:func:`ctaf.experiments.runner.read_store`), without touching the file."""
    from ctaf.experiments.runner import read_store
    return list(read_store(path).values())


def find_stores(folder: str | Path) -> list[Store]:
    """Every result store under ``folder``, with the configuration its folder tells."""
    root = Path(folder)
    paths = sorted(p for p in root.rglob("*.jsonl")
                   if p.name == "rows.jsonl" or p.parent.name in STORE_DIRS)
    stores = [Store(p, p.relative_to(root).as_posix()) for p in paths]
    cache: dict[Path, dict] = {}
    for s in stores:
        if s.root not in cache:
            cache[s.root] = _folder_meta(s.root)
        s.meta = dict(cache[s.root]["common"])
        s.meta.update(cache[s.root]["by_file"].get(s.path.name, {}))
    return stores


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text)


def _csv(path: Path) -> list[dict]:
    try:
        with open(path, newline="") as fh:
            return list(csv.DictReader(fh))
    except OSError:
        return []


def _folder_meta(root: Path) -> dict:
    """``{"common": {...}, "by_file": {store file name: {...}}}`` of one output folder."""
    kind = _kind(root)
    nominal = root.name == "nominal" and _kind(root.parent) == "formations"
    prov = read_provenance(root.parent if nominal else root)
    config = (prov or {}).get("config", {})
    common: dict = {"experiment": kind}
    by_file: dict[str, dict] = {}
    if kind in ("compare", "formations", "formation-search") and config.get("scenario"):
        common["scenario"] = config["scenario"]
    if kind == "case-study" and config.get("world"):
        common["scenario"] = config["world"]
    if kind == "formations":
        from ctaf.experiments.formations import store_path
        common["nominal"] = nominal
        for r in _csv(root / "formations.csv"):
            by_file[store_path(root, r["policy"], r["formation"]).name] = {
                "formation": r["formation"], "team": r["team"]}
    elif kind == "formation-search":
        teams = {_slug(r["team"]): r["team"] for r in _csv(root / "search.csv")}
        for p in (root / "rows").glob("*.jsonl"):
            team = teams.get(p.stem.partition("-")[2])
            if team:
                by_file[p.name] = {"team": team}
    elif kind == "sweep":
        from ctaf.experiments.sweep import grid_points, point_id
        try:
            spec = json.loads((root / "sweep.json").read_text())
            common["scenario"] = spec["scenario"]
            for point in grid_points(spec.get("grid") or {}) or [{}]:
                by_file[f"{point_id(point)}.jsonl"] = {"point": point_id(point), **point}
        except (OSError, ValueError, KeyError, TypeError):
            pass
    elif kind == "subt" and prov is not None:
        common["_worlds"] = True  # resolved lazily by row fingerprint (see _subt_worlds)
    return {"common": common, "by_file": by_file}


def _resolve(path: str | None, cwd: str | None) -> str | None:
    """A path from provenance.json: relative to the folder the command ran in, if it is there."""
    if path is None or cwd is None or Path(path).is_absolute():
        return path
    there = Path(cwd) / path
    return str(there) if there.exists() else path


def _subt_worlds(root: Path, prov: dict) -> dict[str, tuple]:
    """``{run fingerprint: (world name, scenario, .dot path)}`` of a SubT survey, from its
    provenance."""
    from ctaf.experiments.runner import run_fingerprint
    from ctaf.experiments.survey import find_worlds, import_world
    config, cwd = prov.get("config", {}), prov.get("cwd")
    policies = [p.strip() for p in str(config.get("policies", "")).split(",") if p.strip()]
    options = config.get("policy_options") or {}
    calibration = _resolve(config.get("calibration"), cwd)
    out: dict[str, tuple] = {}
    try:
        worlds = find_worlds(_resolve(config.get("worlds"), cwd), config.get("only"))
    except (InputError, TypeError):
        return out
    for dot in worlds:
        try:
            scenario, _ = import_world(dot, config.get("team"))
        except InputError:
            continue
        for policy in policies:
            run = run_fingerprint(scenario, policy, tuple(sorted((options.get(policy) or {})
                                                                 .items())),
                                  calibration, bool(config.get("prior")))
            out[run] = (dot.stem, scenario, dot)
    return out


def _records(stores: list[Store]) -> list[tuple[dict, dict]]:
    """``(configuration columns, stored row)`` of every row of ``stores``."""
    records = []
    worlds: dict[Path, dict] = {}
    for s in stores:
        meta = {k: v for k, v in s.meta.items() if not k.startswith("_")}
        rows = read_rows(s.path)
        if s.meta.get("_worlds"):
            if s.root not in worlds:
                worlds[s.root] = _subt_worlds(s.root, read_provenance(s.root) or {})
        for row in rows:
            extra = {}
            if s.root in worlds and row.get("run") in worlds[s.root]:
                extra["world"] = worlds[s.root][row["run"]][0]
            records.append(({"store": s.rel, **meta, **extra}, row))
    return records


def export_parquet(folder: str | Path, out: str | Path) -> int:
    """Write every result store under ``folder`` into one Parquet file; return the rows.

    One row per episode: ``store`` (the store's path relative to ``folder``), the
    configuration the folder tells (``experiment``, ``scenario``, ``formation``,
    ``team``, ``nominal``, ``point`` and its grid parameters, ``world``) and the
    stored row itself (``policy``, ``seed``, ``index``, ``run`` = the run
    fingerprint, the metrics). A field absent from a row is null.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    root = Path(folder)
    if not root.is_dir():
        raise InputError(str(folder), "folder", "no such folder")
    stores = find_stores(root)
    if not stores:
        raise InputError(str(folder), "folder", "holds no result store (rows.jsonl, "
                         "rows/*.jsonl, points/*.jsonl)")
    pairs = _records(stores)
    fields = list(dict.fromkeys(k for _, row in pairs for k in row))
    config = [k for k in dict.fromkeys(k for meta, _ in pairs for k in meta) if k not in fields]
    records = [{**meta, **row} for meta, row in pairs]  # a stored field wins over the folder's
    columns = config + fields
    arrays = {}
    for name in columns:
        values = [r.get(name) for r in records]
        try:
            arrays[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):  # mixed kinds: as text
            arrays[name] = pa.array([None if v is None else str(v) for v in values])
    pq.write_table(pa.table(arrays), out)
    return len(records)


# --- the HTML page ---------------------------------------------------------------
STYLE = """body{font-family:sans-serif;margin:2em;max-width:1300px;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:left}th{background:#f0f0f0}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto}img{max-width:100%;border:1px solid #eee}
.note{color:#666;font-style:italic}details{margin:.3em 0 1em}"""


def _table_html(header: list[str], body: list[list[str]], escape: bool = True) -> str:
    """An HTML table (``escape=False``: the cells are HTML already)."""
    import pandas as pd
    width = len(header)
    body = [(row + [""] * width)[:width] for row in body]
    return pd.DataFrame(body, columns=header).to_html(index=False, border=0, escape=escape)


def markdown_html(text: str) -> str:
    """The Markdown the experiments write (headings, pipe tables, lists, text) as HTML."""
    out, para, items, table = [], [], [], []

    def flush() -> None:
        if para:
            out.append(f"<p>{html.escape(' '.join(para))}</p>")
            para.clear()
        if items:
            out.append("<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>")
            items.clear()
        if table:
            cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in table]
            rows = [r for r in cells if not all(set(c) <= set("-: ") and c for c in r)]
            out.append(_table_html(rows[0], rows[1:]))
            table.clear()

    for line in text.splitlines():
        s = line.strip()
        kind = "table" if s.startswith("|") else "item" if s.startswith("- ") else \
            "head" if s.startswith("#") else "blank" if not s else "text"
        if (kind != "table" and table) or (kind != "item" and items) or \
                (kind != "text" and para):
            flush()
        if kind == "table":
            table.append(s)
        elif kind == "item":
            items.append(s[2:])
        elif kind == "head":
            level = min(6, len(s) - len(s.lstrip("#")) + 2)
            out.append(f"<h{level}>{html.escape(s.lstrip('#').strip())}</h{level}>")
        elif kind == "text":
            para.append(s)
    flush()
    return "\n".join(out)


def csv_html(path: Path) -> str:
    """A CSV file as an HTML table, every cell as written."""
    import pandas as pd
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        return f'<p class="note">{html.escape(path.name)}: not read ({html.escape(str(exc))})</p>'
    return frame.to_html(index=False, border=0, escape=True)


def _image(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{data}">'


def _provenance_html(prov: dict | None) -> str:
    if prov is None:
        return ('<p class="note">No provenance.json: this folder was written before ctaf '
                'recorded the command and configuration.</p>')
    git = prov.get("git")
    revision = "not a git checkout" if not git else \
        git["revision"] + (" (uncommitted changes)" if git.get("dirty") else "")
    facts = [["ctaf", prov.get("ctaf_version")], ["git revision", revision],
             ["python", prov.get("python")], ["numpy", prov.get("numpy")],
             ["date", prov.get("date")], ["ran in", prov.get("cwd", "")]]
    config = [[k, v if isinstance(v, str) else json.dumps(v)]
              for k, v in prov.get("config", {}).items()]
    return (f"<pre>{html.escape(prov.get('command', ''))}</pre>"
            + _table_html(["", "value"], [[str(a), str(b)] for a, b in facts])
            + "<h3>Configuration</h3>" + _table_html(["option", "value"], config))


def _folder_html(root: Path, folder: Path) -> str:
    parts = []
    for md in sorted(folder.glob("*.md")):
        parts.append(f"<h3>{html.escape(md.relative_to(root).as_posix())}</h3>")
        parts.append(markdown_html(md.read_text()))
    for png in sorted(folder.glob("*.png")):
        parts.append(f"<h3>{html.escape(png.relative_to(root).as_posix())}</h3>" + _image(png))
    for path in sorted(folder.glob("*.csv")):
        parts.append(f"<details><summary>data: {html.escape(path.relative_to(root).as_posix())}"
                     f"</summary>{csv_html(path)}</details>")
    return "\n".join(parts)


def write_report(folder: str | Path, out: str | Path, replays: bool = False) -> dict:
    """Write the HTML report of an output folder; return what it holds.

    Args:
        folder: an output folder (see :func:`detect`).
        out: the HTML file to write.
        replays: re-run the best, the worst and one lost-robot episode with an event
            log, and link their replay pages (in ``<out stem>_replays/`` beside ``out``).

    Returns:
        ``{"kind", "tables", "figures", "replays": [{"label", "href" or "note"}],
        "notes"}``.
    """
    root = Path(folder)
    kind = detect(root)
    out = Path(out)
    prov = read_provenance(root)
    folders = [root] + sorted({p.parent for p in root.rglob("*")
                               if p.suffix in (".md", ".png", ".csv") and p.parent != root
                               and p.parent.name not in STORE_DIRS})
    stores = find_stores(root)
    picks = choose_episodes(stores) if stores else []
    notes: list[str] = []
    links: list[dict] = []
    if not stores:
        notes.append("This folder keeps no episode rows (table1 writes summaries only), so "
                     "there are no episodes to replay.")
    elif not replays:
        notes.append("Replays: run ctaf report with --replays to re-run the episodes "
                     "below with an event log and link their replays.")
    else:
        links = _replays(prov, picks, out)
    if stores and not any(r["robot_failures"] for _, _, r in picks):
        notes.append("No stored episode lost a robot.")
    body = [f"<h1>{html.escape(COMMANDS[kind])}: {html.escape(root.name)}</h1>",
            f"<p>Output folder <code>{html.escape(str(root))}</code>.</p>",
            "<h2>Command and configuration</h2>", _provenance_html(prov)]
    tables = figures = 0
    for f in folders:
        tables += len(list(f.glob("*.md"))) + len(list(f.glob("*.csv")))
        figures += len(list(f.glob("*.png")))
        title = "Results" if f == root else f"Results: {f.relative_to(root).as_posix()}/"
        body += [f"<h2>{html.escape(title)}</h2>", _folder_html(root, f)]
    if stores:
        body.append("<h2>Result stores</h2>")
        body.append(_table_html(["store", "episodes"],
                                [[s.rel, str(len(read_rows(s.path)))] for s in stores]))
    body.append("<h2>Chosen episodes</h2>")
    if picks:
        by_label = {link["label"]: link for link in links}
        rows = []
        for label, store, row in picks:
            link = by_label.get(label, {})
            replay = (f'<a href="{html.escape(link["href"])}">replay</a>' if "href" in link
                      else "") + html.escape(" " + link["note"] if "note" in link else "")
            setting = ", ".join(f"{k}={v}" for k, v in store.meta.items()
                                if k not in ("experiment", "scenario") and k[0] != "_")
            rows.append([html.escape(str(v)) for v in (
                label, store.rel, setting, row.get("policy"), row.get("seed"),
                row.get("index"), row.get("reward"), row.get("robot_failures"))] + [replay])
        body.append(_table_html(["episode", "store", "setting", "policy", "seed", "index",
                                 "reward", "robots lost", "replay"], rows, escape=False))
    notes += [link["note"] for link in links if "note" in link and "href" not in link
              and link.get("label") == "all"]
    body += [f'<p class="note">{html.escape(n)}</p>' for n in notes]
    page = ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
            f"<title>ctaf report: {html.escape(root.name)}</title><style>{STYLE}</style>"
            "</head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    out.write_text(page)
    return {"kind": kind, "tables": tables, "figures": figures, "replays": links,
            "notes": notes}


# --- replays of chosen episodes -------------------------------------------------
def choose_episodes(stores: list[Store]) -> list[tuple[str, Store, dict]]:
    """The best and the worst episode (by reward) and one other where a robot was lost
    (the best such)."""
    entries = [(s, r) for s in stores for r in read_rows(s.path)]
    if not entries:
        return []
    best = max(entries, key=lambda e: (e[1]["reward"], -e[1]["robot_failures"]))
    worst = min(entries, key=lambda e: (e[1]["reward"], -e[1]["robot_failures"]))
    picks = [("best", *best)]
    if worst is not best:
        picks.append(("worst", *worst))
    lost = [e for e in entries if e[1]["robot_failures"] > 0 and e is not best
            and e is not worst]
    if lost:
        picks.append(("robot lost", *max(lost, key=lambda e: e[1]["reward"])))
    else:  # only the best or the worst lost one, if any did
        picks = [(f"{label}, robot lost" if r["robot_failures"] else label, s, r)
                 for label, s, r in picks]
    return picks


def _scenario(spec: str, team: str | None = None, events=(), cwd: str | None = None):
    """A scenario as the CLI loads it: the team replaced, then the events files added."""
    from ctaf.experiments.formations import team_scenario
    from ctaf.world.scenario import load_scenario, with_events
    scenario = load_scenario(_resolve(spec, cwd))
    if team:
        scenario = team_scenario(scenario, team)
    for path in events or ():
        scenario = with_events(scenario, _resolve(path, cwd))
    return scenario


class _CannotRebuild(Exception):
    pass


def rebuild(store: Store, row: dict, prov: dict | None) -> tuple:
    """``(scenario, EpisodeSpec, events files)`` of a stored row, checked by its fingerprint.

    Raises _CannotRebuild (or InputError) when the folder does not tell enough.
    """
    from ctaf.experiments.formations import formation_scenarios
    from ctaf.experiments.runner import EpisodeSpec, run_fingerprint
    kind = store.meta.get("experiment")
    config, cwd = (prov or {}).get("config", {}), (prov or {}).get("cwd")
    policy = row["policy"]
    if kind == "sweep":
        from ctaf.experiments.sweep import apply_point
        spec = json.loads((store.root / "sweep.json").read_text())
        point = {k: v for k, v in store.meta.items() if k in (spec.get("grid") or {})}
        scenario = _scenario(spec["scenario"], cwd=cwd)
        scenario = apply_point(scenario, point)
        events = [_resolve(e, cwd) for e in spec.get("events") or []]
        scenario = _scenario_events(scenario, events, cwd)
        config = {}
    elif prov is None:
        raise _CannotRebuild("the folder has no provenance.json")
    elif kind == "compare":
        events = [_resolve(e, cwd) for e in config.get("events") or []]
        scenario = _scenario(config["scenario"], config.get("team"), events, cwd)
    elif kind == "formations":
        name = store.meta.get("formation")
        if name not in (config.get("formations") or {}):
            raise _CannotRebuild(f"team of {store.rel} not in provenance.json")
        base = _scenario(config["scenario"], cwd=cwd)
        events = [] if store.meta.get("nominal") else \
            [_resolve(e, cwd) for e in config.get("events") or []]
        scenario = formation_scenarios(base, {name: config["formations"][name]}, events)[name]
    elif kind == "formation-search":
        team = store.meta.get("team")
        if not team:
            raise _CannotRebuild(f"team of {store.rel} not in search.csv")
        events = [_resolve(e, cwd) for e in config.get("events") or []]
        base = _scenario(config["scenario"], cwd=cwd)
        scenario = formation_scenarios(base, {team: team}, events)[team]
    elif kind == "case-study":
        scenario, events = _scenario(config["world"], config.get("team"), cwd=cwd), []
    elif kind == "subt":
        world = _subt_worlds(store.root, prov).get(row.get("run"))
        if world is None:
            raise _CannotRebuild("no world under the survey's folder has this run's "
                                 "fingerprint")
        scenario, events = world[1], []
    else:
        raise _CannotRebuild(f"no episodes to rebuild in a {kind} folder")
    options = ((config.get("policy_options") or {}).get(policy)) or {}
    calibration = _resolve(config.get("calibration"), cwd)
    prior, epistemic = bool(config.get("prior")), config.get("epistemic")
    spec = EpisodeSpec(policy, row["seed"], row["index"], tuple(sorted(options.items())),
                       calibration, prior, epistemic)
    if run_fingerprint(scenario, policy, spec.policy_options, calibration, prior,
                       epistemic) != row.get("run"):
        raise _CannotRebuild("the rebuilt scenario, options or calibration differ from "
                             "the stored run (fingerprint mismatch)")
    return scenario, spec, events


def _map_file(scenario, folder: Path, slug: str) -> str | None:
    """The scenario file a replay reads its map from; an imported SubT world is written
    as TOML beside the replay (None: the log header's own file)."""
    if Path(scenario.source).suffix != ".dot":
        return None
    from ctaf.world.subt import import_subt, write_scenario
    data, _ = import_subt(scenario.source, team=None)
    path = folder / f"{slug}-{Path(scenario.source).stem}.toml"
    write_scenario(data, path)
    return str(path)


def _scenario_events(scenario, events, cwd):
    from ctaf.world.scenario import with_events
    for path in events:
        scenario = with_events(scenario, _resolve(path, cwd))
    return scenario


def replay_writer():
    """``ctaf.report.replay.write_replay(log, out, scenario=None, events=None)``, or None."""
    try:
        from ctaf.report import replay
    except ImportError:
        return None
    return getattr(replay, "write_replay", None)


def _replays(prov: dict | None, picks, out: Path) -> list[dict]:
    """Re-run each chosen episode with a log; write its replay page beside ``out``."""
    from ctaf.experiments.runner import run_spec
    writer = replay_writer()
    if writer is None:
        return [{"label": "all", "note": "Replay links left out: ctaf.report.replay (the "
                 "replay page writer) is not available in this installation."}]
    folder = out.parent / f"{out.stem}_replays"
    folder.mkdir(parents=True, exist_ok=True)
    links = []
    for label, store, row in picks:
        slug = _slug(label)
        page = folder / f"{slug}.html"
        try:
            scenario, spec, events = rebuild(store, row, prov)
            with tempfile.TemporaryDirectory() as tmp:
                again = run_spec(scenario, spec, log_dir=tmp)
                log = folder / f"{slug}.jsonl"
                shutil.move(str(next(Path(tmp).glob("*.jsonl"))), log)
            writer(log, page, scenario=_map_file(scenario, folder, slug), events=events)
        except (_CannotRebuild, InputError, OSError, KeyError, ValueError) as exc:
            links.append({"label": label, "note": f"not replayed: {exc}"})
            continue
        link = {"label": label, "href": f"{folder.name}/{page.name}", "log": str(log)}
        if any(again[m] != row[m] for m in ("reward", "robot_failures")):
            link["note"] = "the re-run differs from the stored row"
        links.append(link)
    return links
