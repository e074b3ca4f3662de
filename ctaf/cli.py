"""The ``ctaf`` command line: argument parsing and printing only.

Every command is a thin call into the package rooms. Bad input (a scenario, a
calibration file, an argument) prints one line and exits with code 2.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys

from ctaf.errors import EpisodeErrors, InputError, TrialErrors

# ctaf.planning.registry.POLICY_NAMES, written out: importing the registry here would
# cost every command ~0.5 s at start-up (tests/test_sim.py checks the two agree).
POLICY_NAMES = ("naive", "supervision", "random", "mcts")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"argument: {message}\n")
        raise SystemExit(2)


# --- physics commands (terrain, calibrate, calibration) -------------------------
def _register_physics(sub: argparse._SubParsersAction) -> None:
    """Register ``terrain``, ``calibrate`` and ``calibration`` (issue 4)."""
    terr = sub.add_parser("terrain", help="hazard meshes")
    tsub = terr.add_subparsers(dest="terrain_command", required=True, parser_class=_Parser)
    p = tsub.add_parser("build", help="write hazard OBJ meshes and a manifest")
    p.add_argument("--out", default="terrain_assets", help="output directory")
    p.add_argument("--levels", type=_phys_int(1), default=5, help="levels per hazard")
    p.add_argument("--seed", type=_seed, default=0, help="terrain seed")
    p.set_defaults(func=_terrain_build)

    p = sub.add_parser("calibrate", help="run physics trials and write a calibration table")
    p.add_argument("--proxies", help="built-in proxies (default wheeled,legged,flying)")
    p.add_argument("--robot", metavar="FILE", help="calibrate the robot of a robot file "
                   "(docs/calibration.md) instead of the built-in proxies")
    p.add_argument("--base", metavar="PATH", help="with --robot: the table whose other robot "
                   "types are copied (default: the shipped calibration)")
    p.add_argument("--hazards", default="stairs,rubble,shaft,passage,slope")
    p.add_argument("--levels", type=_phys_int(2), default=5, help="levels per hazard")
    p.add_argument("--trials", type=_phys_int(1), default=40, help="trials per entry")
    p.add_argument("--axis-trials", type=_phys_int(0),
                   help="trials per robot-parameter axis cell (default 20; 0: reference "
                        "robots only)")
    p.add_argument("--workers", type=_phys_int(1), default=2)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--out", help="table to write (default calibration/default.json, "
                   "with --robot calibration/NAME.json)")
    p.add_argument("--log", help="trial log JSONL (default: OUT with .trials.jsonl)")
    p.add_argument("--record", metavar="DIR", help="save a GIF of one trial per proxy x hazard")
    p.add_argument("--reuse", metavar="FILE", action="append", default=[],
                   help="copy entries FILE already holds (same key, seed, trials) instead of "
                        "running them; the table notes it (check with calibration verify); "
                        "repeatable (the tables must agree where they overlap)")
    p.set_defaults(func=_calibrate)

    calp = sub.add_parser("calibration", help="inspect and verify calibration tables")
    csub = calp.add_subparsers(dest="calibration_command", required=True, parser_class=_Parser)
    p = csub.add_parser("show", help="print the table; plot success curves")
    p.add_argument("file")
    p.add_argument("-o", "--out", help="PNG of success curves with 95%% bands")
    p.set_defaults(func=_calibration_show)
    p = csub.add_parser("verify", help="rerun entries from their seeds; exit 1 on mismatch")
    p.add_argument("file")
    p.add_argument("--sample", type=_phys_int(1), help="rerun K random entries (default all)")
    p.add_argument("--workers", type=_phys_int(1), default=2)
    p.add_argument("--seed", type=_seed, default=0, help="seed choosing the sample")
    p.set_defaults(func=_calibration_verify)


def _phys_int(lo: int):
    def parse(text: str) -> int:
        from ctaf.validation import _integer
        value = _integer(text)
        if value is None:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {value}")
        return value
    return parse


def _phys_list(text: str, allowed: tuple[str, ...], flag: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise InputError("argument", flag, "empty list")
    for item in items:
        if item not in allowed:
            raise InputError("argument", flag, f"unknown {item!r} (choose from {','.join(allowed)})")
    return list(dict.fromkeys(items))


def _terrain_build(args) -> int:
    from ctaf.terrain.build import build_assets
    manifest = build_assets(args.out, args.levels, args.seed)
    print(f"wrote {len(manifest['meshes'])} meshes and manifest.json to {args.out}")
    return 0


def _calibrate(args) -> int:
    from pathlib import Path
    from ctaf.capability.calibration import load
    from ctaf.physics.registry import PROXIES, ProxyUnavailable
    from ctaf.physics.runner import ReuseConflict, calibrate
    from ctaf.terrain.levels import HAZARDS
    if args.robot:
        from ctaf.robot_command import calibrate_robot_command
        return calibrate_robot_command(args, _phys_list(args.hazards, HAZARDS, "--hazards"))
    if args.base:
        raise InputError("argument", "--base", "only with --robot")
    args.out = args.out or "calibration/default.json"
    args.axis_trials = 20 if args.axis_trials is None else args.axis_trials
    proxies = _phys_list(args.proxies or ",".join(PROXIES), PROXIES, "--proxies")
    hazards = _phys_list(args.hazards, HAZARDS, "--hazards")
    log = args.log or str(Path(args.out).with_suffix(".trials.jsonl"))
    reuse = [load(path) for path in args.reuse]
    command = (f"ctaf calibrate --proxies {','.join(proxies)} --hazards {','.join(hazards)} "
               f"--levels {args.levels} --trials {args.trials} --axis-trials {args.axis_trials} "
               f"--workers {args.workers} " + "".join(f"--reuse {p} " for p in args.reuse) +
               f"--seed {args.seed} --out {args.out}")
    try:
        doc, st = calibrate(proxies, hazards, args.levels, args.trials, args.seed, args.out,
                            log, args.workers, record_dir=args.record, command=command,
                            axis_trials=args.axis_trials, reuse=reuse)
    except ProxyUnavailable as exc:
        raise InputError("argument", "--proxies", str(exc)) from None
    except ReuseConflict as exc:
        raise InputError("argument", "--reuse", str(exc)) from None
    from ctaf.robot_command import report_run
    return report_run(st, log, f"{len(doc['entries'])} entries", args.out, doc, args.record)


def _calibration_show(args) -> int:
    from ctaf.capability.calibration import format_table, load, plot_curves
    doc = load(args.file)
    print(format_table(doc))
    if args.out:
        plot_curves(doc, args.out)
        print(f"curves written to {args.out}")
        if doc.get("axis_fits"):
            from pathlib import Path
            from ctaf.capability.axes import plot_axes
            out = Path(args.out)
            axes_png = str(out.with_name(out.stem + "_axes" + out.suffix))
            plot_axes(doc, axes_png)
            print(f"robot-parameter axes written to {axes_png}")
    return 0


def _calibration_verify(args) -> int:
    import numpy as np
    from ctaf.capability.calibration import load
    from ctaf.physics.registry import ProxyUnavailable
    from ctaf.physics.runner import source_changes, verify
    doc = load(args.file)
    for change in source_changes(doc):
        print(f"note: {change}")
    try:
        rows = verify(doc, args.sample, args.workers, np.random.default_rng(args.seed))
    except ProxyUnavailable as exc:
        raise InputError(args.file, "entries.proxy", str(exc)) from None
    bad = 0
    for r in rows:
        params = ",".join(f"{k}={v:g}" for k, v in sorted(r["params"].items()))
        status = "ok" if r["match"] else "MISMATCH"
        bad += not r["match"]
        print(f"{status:8s} {r['proxy']:8s} {r['hazard']:8s} {params}  expected {r['expected']}"
              f"  got {r['got']}")
    print(f"{len(rows) - bad}/{len(rows)} entries reproduced exactly")
    return 1 if bad else 0


# --- end physics commands --------------------------------------------------------

# --- mission commands (scenario, simulate) ------------------------------------
def _register_mission(sub: argparse._SubParsersAction) -> None:
    """Register ``scenario`` and ``simulate``."""
    scen = sub.add_parser("scenario", help="list, check, draw and import scenarios")
    ssub = scen.add_subparsers(dest="scenario_command", required=True, parser_class=_Parser)
    p = ssub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=_scenario_list)
    p = ssub.add_parser("check", help="validate a scenario and print a summary")
    p.add_argument("scenario", help="built-in name or TOML path")
    p.add_argument("--team", help="check it with this team, e.g. legged:1,wheeled:1")
    p.add_argument("--events", action="append", metavar="FILE",
                   help="check these events files against the scenario (repeatable)")
    p.set_defaults(func=_scenario_check)
    p = ssub.add_parser("show", help="draw the map to a PNG")
    p.add_argument("scenario")
    p.add_argument("-o", "--out", default="map.png")
    p.set_defaults(func=_scenario_show)
    p = ssub.add_parser("import-subt", help="import a SubT Virtual Testbed world")
    p.add_argument("dot", help="the world's tile graph (.dot)")
    p.add_argument("--sdf", help="the world's .sdf (default: next to the .dot)")
    p.add_argument("--tile-types", help="tile_types.csv (default: searched upward from the .dot)")
    p.add_argument("-o", "--out", required=True, help="scenario TOML to write")
    p.add_argument("--team", help="e.g. legged:4,wheeled:2,flying:1")
    p.set_defaults(func=_scenario_import)
    p = ssub.add_parser("generate", help="write a synthetic SubT-like course")
    p.add_argument("--sectors", type=_int, required=True, help="number of sectors (2..5000)")
    p.add_argument("--hazards", required=True,
                   help="passage hazard shares, e.g. stairs:0.1,rubble:0.1,shaft:0.05 (or none)")
    p.add_argument("--artifacts", type=_int, required=True,
                   help="artifacts, one each in distinct non-base sectors (<= sectors-1)")
    p.add_argument("--seed", type=_seed, default=0, help="course seed (default 0)")
    p.add_argument("--team", help="e.g. legged:1,wheeled:1 (the default)")
    p.add_argument("--name", help="scenario name (default generated-N-sSEED)")
    p.add_argument("-o", "--out", required=True, help="scenario TOML to write")
    p.set_defaults(func=_scenario_generate)

    sim = sub.add_parser("simulate", help="run episodes of a scenario under a policy")
    sim.add_argument("scenario")
    sim.add_argument("--policy", default="naive",
                     choices=POLICY_NAMES)
    sim.add_argument("--episodes", type=_positive_int, default=100)
    sim.add_argument("--seed", type=_seed, default=0)
    sim.add_argument("--workers", type=_positive_int, default=1)
    sim.add_argument("--team", help="replace the team, e.g. legged:1,wheeled:1")
    _add_events_option(sim)
    sim.add_argument("--calibration", help="capability calibration JSON (default: shipped)")
    sim.add_argument("--prior", action="store_true",
                     help="use the labelled PRIOR capability table instead of calibration")
    _add_epistemic_option(sim)
    sim.add_argument("--iterations", type=_positive_int, help="mcts: iterations per decision")
    sim.add_argument("--depth", type=_positive_int, help="mcts: tree depth (default: horizon)")
    sim.add_argument("--max-time", type=_positive_float, help="mcts: seconds per decision")
    sim.add_argument("--mcts", action="append", metavar="KEY=VALUE",
                     help="mcts: any DPWConfig field, e.g. min_autonomous_success=0.5 "
                          "(repeatable; see docs/planner.md)")
    sim.add_argument("--json", help="write the summary as JSON here")
    sim.add_argument("--log", help="write each episode's event log (JSONL) into this folder")
    sim.set_defaults(func=_simulate)

    cmp_ = sub.add_parser("compare", help="compare policies on a scenario (table + CSV/MD)")
    cmp_.add_argument("scenario")
    cmp_.add_argument("--policies", default="supervision,naive,random")
    cmp_.add_argument("--episodes", type=_positive_int, default=1000)
    cmp_.add_argument("--seed", type=_seed, default=0)
    cmp_.add_argument("--workers", type=_positive_int, default=1)
    cmp_.add_argument("--team")
    _add_events_option(cmp_)
    cmp_.add_argument("--calibration")
    cmp_.add_argument("--prior", action="store_true")
    _add_epistemic_option(cmp_)
    cmp_.add_argument("--out", help="folder for compare.csv, compare.md, paired.csv, "
                                     "compare.png and rows.jsonl")
    _add_mcts_option(cmp_)
    cmp_.set_defaults(func=_compare)

    sw = sub.add_parser("sweep", help="run a parameter sweep file (ctaf-sweep/1)")
    sw.add_argument("spec", help="sweep TOML (see ctaf/experiments/sweep.py)")
    sw.add_argument("--out", help="output folder (default out/<name>)")
    sw.add_argument("--workers", type=_positive_int,
                    help="parallel workers (with a cluster backend: jobs in flight; "
                         "default: the sweep file's workers, else 1)")
    _add_backend_options(sw)
    _add_events_option(sw, "added to every grid point after the sweep file's own events")
    sw.set_defaults(func=_sweep)

    pl = sub.add_parser("plan", help="nominal deployment plan and contingencies")
    pl.add_argument("scenario", nargs="?", default="urban")
    pl.add_argument("--seed", type=_seed, default=0)
    pl.add_argument("-o", "--out", default="plan.png")
    pl.add_argument("--tries", type=_positive_int, default=50,
                    help="seeds tried for a nominal episode without a robot lost")
    pl.add_argument("--workers", type=_positive_int, default=1, help="parallel episodes")
    pl.set_defaults(func=_plan)

    exp = sub.add_parser("experiment",
                         help="the paper's experiments (table1, formations, the case study) "
                              "and a SubT survey")
    esub = exp.add_subparsers(dest="experiment", required=True, parser_class=_Parser)
    p = esub.add_parser("table1", help="the paper's Table I on urban (4 policies)")
    p.add_argument("--episodes", type=_positive_int, default=1000)
    p.add_argument("--workers", type=_positive_int, default=1)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--out", default="out/table1")
    p.add_argument("--iterations", type=_positive_int, help="mcts iterations per decision")
    _add_mcts_option(p)
    p.set_defaults(func=_table1)
    p = esub.add_parser("formations", help="team formation analysis (paper Table II)")
    p.add_argument("scenario", nargs="?", default="urban")
    p.add_argument("--policies", help="comma-separated policies (default: mcts)")
    p.add_argument("--policy", choices=POLICY_NAMES,
                   help="a single policy (the same as --policies P)")
    p.add_argument("--teams", help="NAME=SPEC,NAME=SPEC, e.g. hybrid=wheeled:1,legged:1,"
                                   "legged=legged:2 (';' also separates teams; SPEC "
                                   "'scenario' = the scenario's own robots). Default: the "
                                   "paper's five and the scenario's team")
    p.add_argument("--episodes", type=_positive_int, default=1000)
    _add_team_run_options(p, "out/formations")
    p.set_defaults(func=_formations)
    p = esub.add_parser("formation-search",
                        help="which team to build: every composition within a budget, raced")
    p.add_argument("scenario")
    p.add_argument("--types", required=True, help="robot types to combine, e.g. legged,wheeled")
    p.add_argument("--max-robots", type=_positive_int, required=True, help="largest team (>= 1)")
    p.add_argument("--cost", required=True, help="cost per robot, e.g. legged=3,wheeled=1")
    p.add_argument("--budget", type=_nonnegative_float, help="largest team cost (default: no limit)")
    p.add_argument("--policy", default="mcts", choices=POLICY_NAMES)
    p.add_argument("--min-episodes", type=_positive_int, default=20,
                   help="episodes per team in the first round (doubled each round)")
    p.add_argument("--max-episodes", type=_positive_int, default=320,
                   help="episodes per team at most")
    _add_team_run_options(p, "out/formation_search")
    p.set_defaults(func=_formation_search)
    p = esub.add_parser("subt", help="compare policies on every SubT world in a folder")
    p.add_argument("worlds", help="folder of SubT worlds (.dot with .sdf), searched recursively")
    p.add_argument("--policies", default="mcts,naive",
                   help="the first is compared with the second, paired by episode")
    p.add_argument("--episodes", type=_positive_int, default=12)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--workers", type=_positive_int, default=1)
    p.add_argument("--team", help="the team on every world (default: the importer's, "
                                  "legged:4,wheeled:2,flying:1)")
    p.add_argument("--only", help="comma-separated world names (file stems) to run")
    p.add_argument("--calibration")
    p.add_argument("--prior", action="store_true")
    p.add_argument("--out", default="out/subt")
    _add_mcts_option(p)
    p.set_defaults(func=_subt_survey)
    p = esub.add_parser("case-study", help="the paper's SubT Final case study on one world")
    p.add_argument("world", help="scenario (an imported SubT world's TOML, or a built-in name)")
    p.add_argument("--team", help="replace the team (default: the scenario's own)")
    p.add_argument("--policies", default="mcts,naive,supervision")
    p.add_argument("--episodes", type=_positive_int, default=20)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--workers", type=_positive_int, default=1)
    p.add_argument("--calibration")
    p.add_argument("--prior", action="store_true")
    p.add_argument("--out", default="out/case_study")
    _add_mcts_option(p)
    p.set_defaults(func=_case_study)
    _register_design(esub)


def _register_design(esub) -> None:
    """``experiment design``: which capability to improve first (docs/design.md)."""
    p = esub.add_parser("design", help="which capability to improve first: the reward's "
                                       "response to mobility, perception, comms, autonomy")
    p.add_argument("scenario")
    p.add_argument("--policy", default="mcts", choices=POLICY_NAMES)
    p.add_argument("--episodes", type=_positive_int, default=200,
                   help="episodes per point of the one-at-a-time curves")
    p.add_argument("--sobol", type=int, default=64, metavar="N",
                   help="Sobol' base samples, a power of 2 (0: no Sobol' design)")
    p.add_argument("--sobol-episodes", type=_positive_int, default=20,
                   help="episodes per point of the Sobol' design")
    p.add_argument("--factors", help="comma-separated factors to vary (default: all the "
                                     "scenario supports; docs/design.md)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive_int, default=1)
    p.add_argument("--team", help="the team to design (a --team spec; default: the scenario's)")
    _add_events_option(p)
    p.add_argument("--calibration")
    p.add_argument("--prior", action="store_true")
    p.add_argument("--out", default="out/design")
    _add_mcts_option(p)
    p.set_defaults(func=_design)


def _add_events_option(parser: argparse.ArgumentParser, what: str = "") -> None:
    parser.add_argument("--events", action="append", metavar="FILE",
                        help="events file (ctaf-events/1), added after the team is set"
                             + (f"; {what}" if what else "") + " (repeatable)")


def _add_epistemic_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--epistemic", nargs="?", const=10, type=_positive_int, metavar="E",
                        help="calibration uncertainty: E episodes (default 10) per posterior "
                             "draw of the calibration (docs/calibration.md)")


def _check_epistemic(args, capability, counts: dict[str, int] | None = None) -> None:
    """``--epistemic E``: E divides each episode count (default ``--episodes``) into
    >= 2 draws; the calibration has counts."""
    if args.epistemic is None:
        return
    e = args.epistemic
    for flag, n in (counts or {"--episodes": args.episodes}).items():
        if n % e or n // e < 2:
            raise InputError("argument", "--epistemic", f"{e} episodes per posterior draw "
                             f"must divide {flag} ({n}) into at least 2 draws")
    from ctaf.capability.epistemic import check
    check(capability)


def _add_backend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", default="loky", choices=["loky", "dask", "ray"],
                        help="joblib backend: local processes, or a Dask / Ray cluster")
    parser.add_argument("--scheduler", help="cluster address (dask scheduler or ray head; "
                                            "default: a local cluster)")


def _check_backend(args) -> None:
    if args.backend == "loky" and args.scheduler:
        raise InputError("argument", "--scheduler", "only with --backend dask or ray")


def _connect(args):
    """The cluster handle for ``--backend``/``--scheduler`` (None for loky)."""
    _check_backend(args)
    if args.backend == "loky":
        return None
    from ctaf.experiments.runner import use_cluster
    return use_cluster(args.backend, args.scheduler)


def _add_team_run_options(p: argparse.ArgumentParser, out: str) -> None:
    """The options shared by the commands that run many teams (formations, the search)."""
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--workers", type=_positive_int, default=1)
    _add_events_option(p, "added to every team's scenario")
    p.add_argument("--calibration")
    p.add_argument("--prior", action="store_true")
    _add_epistemic_option(p)
    _add_backend_options(p)
    p.add_argument("--out", default=out)
    _add_mcts_option(p)


def _add_mcts_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mcts", action="append", metavar="KEY=VALUE",
                        help="options of the mcts policy (repeatable), as for simulate")


def _mcts_options(args) -> dict:
    """``--iterations``/``--depth``/``--max-time`` plus repeated ``--mcts KEY=VALUE``.

    Every key is a :class:`ctaf.planning.config.DPWConfig` field; it is checked by
    building the policy once, so a bad key or value is one line and exit code 2.
    """
    from ctaf.planning.registry import make_policy, parse_mcts_option
    options = {}
    for key in ("iterations", "depth", "max_time"):
        if getattr(args, key, None) is not None:
            options[key] = getattr(args, key)
    for item in getattr(args, "mcts", None) or []:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise InputError("argument", "--mcts", f"expected KEY=VALUE, got {item!r}")
        key = key.strip().replace("-", "_")
        try:
            value = parse_mcts_option(key, text)
        except ValueError as exc:
            raise InputError("argument", "--mcts", str(exc)) from None
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError("argument", "--mcts", f"{key} must be finite, got {text!r}")
        options[key] = value
    try:
        make_policy("mcts", **options)
    except (ValueError, TypeError) as exc:
        raise InputError("argument", "--mcts", str(exc)) from None
    return options


def _argument_type(parse, name: str):
    """An argparse type from a :mod:`ctaf.validation` parser (its message on error)."""
    def convert(text: str):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    convert.__name__ = name
    return convert


def _parse_float(lo: float, strict: bool):
    def parse(text: str) -> float:
        from ctaf.validation import finite_float
        return finite_float(text, lo, strict)
    return parse


def _parse_int(text: str) -> int:
    from ctaf.validation import _integer
    value = _integer(text)
    if value is None:
        raise ValueError(f"expected an integer, got {text!r}")
    return value


def _lazy(name: str):
    def parse(text: str):
        import ctaf.validation as v
        return getattr(v, name)(text)
    return parse


_positive_int = _argument_type(_lazy("positive_int"), "positive integer")
_seed = _argument_type(_lazy("seed_value"), "seed")
_int = _argument_type(_parse_int, "integer")
_positive_float = _argument_type(_parse_float(0.0, True), "positive number")
_nonnegative_float = _argument_type(_parse_float(0.0, False), "number >= 0")


def _load(spec: str, team: str | None = None, events: list[str] | None = None):
    """Load a scenario, replace its team, then add events files (checked against that team)."""
    from ctaf.world.scenario import load_scenario, with_events
    scenario = load_scenario(spec)
    if team is not None:
        from ctaf.experiments.formations import team_scenario
        scenario = team_scenario(scenario, team)
    for path in events or []:
        scenario = with_events(scenario, path)
    return scenario


def _scenario_list(args) -> int:
    from ctaf.world.scenario import builtin_names, load_scenario
    for name in builtin_names():
        s = load_scenario(name)
        print(f"{name:12s} {len(s.sectors):4d} sectors  {len(s.robots)} robots  {s.description}")
    return 0


def _scenario_check(args) -> int:
    from collections import Counter
    from ctaf.world.comms import CommsModel
    s = _load(args.scenario, args.team, args.events)
    comms = CommsModel(s)
    hazards = Counter(p.hazard.type for p in s.passages if p.hazard.type != "none")
    team = Counter(r.type for r in s.robots)
    vo = [s.sectors[i].id for i in comms.in_comms_sectors()]
    print(f"scenario   {s.name} ({s.source})")
    print(f"sectors    {len(s.sectors)}  ({dict(Counter(x.terrain for x in s.sectors))})")
    import networkx as nx
    from ctaf.world.map import MissionMap
    parts = nx.number_connected_components(MissionMap(s).truth_graph())
    print(f"passages   {len(s.passages)}  hazards: {dict(hazards) or 'none'}; "
          f"{parts} connected component{'s' if parts > 1 else ''}")
    print(f"robots     {len(s.robots)}  ({dict(team)})")
    print(f"artifacts  {s.total_artifacts_expected:g} expected")
    print(f"base       {s.sectors[s.base_sector].id}; comms model {s.comms.model}")
    shown = ", ".join(vo) if len(vo) <= 30 else ", ".join(vo[:30]) + ", ..."
    print(f"in comms   {len(vo)}/{len(s.sectors)} sectors (V_o): {shown}")
    if s.comms.relays:
        print(f"relays     {len(s.comms.relays)} fixed: "
              + ", ".join(s.sectors[i].id for i in s.comms.relays))
    homing = f"{s.homing_margin:g} x the way home" if s.homing_margin else "off"
    print(f"events     {len(s.events)}; time limit {s.time_limit_s:g} s; "
          f"supervisor capacity {s.supervisor_capacity}; homing {homing}"
          + (f"; autonomy gap {s.autonomy_gap:g}" if s.autonomy_gap != 1.0 else ""))
    for e in s.events:
        print(f"  {_describe_event(s, e)}")
    from ctaf.capability.model import FAILURE_RATES
    rates = [f"{r.id} {name.split('_')[0]} {r.capability.param(name):g}/h"
             for r in s.robots for name in FAILURE_RATES if r.capability.param(name) > 0]
    if rates:
        print(f"failures   at a rate: {', '.join(rates)}")
    relays = [f"{r.id} {r.capability.param('relays'):g}" for r in s.robots
              if r.capability.param("relays")]
    if relays:
        print(f"relays     to drop (docs/relays.md): {', '.join(relays)}")
    return 0


def _describe_event(s, e) -> str:
    """One line: when, what, and whom or where."""
    if e.time_dist == "uniform":
        when = f"uniform in [{e.time_params[0]:g}, {e.time_params[-1]:g}] s"
    elif e.time_dist == "exponential":
        when = f"exponential, mean {e.time_params[0]:g} s"
    else:
        when = f"at {e.time_s:g} s"
    if e.kind in ("perception_failure", "mobility_failure"):
        what = s.robots[e.robot].id if e.robot >= 0 else \
            f"any {e.robot_type} robot" if e.robot_type else "any robot"
    elif e.kind == "collapse":
        p = s.passages[e.passage]
        what = f"{s.sectors[p.a].id}-{s.sectors[p.b].id}"
    else:
        cut = ",".join(s.sectors[k].id for k in e.sectors)
        what = f"{e.duration_s:g} s, range x{e.range_factor:g}" + (f", cut {cut}" if cut else "")
    return f"{e.kind:18s} {when}: {what}"


def _scenario_show(args) -> int:
    from ctaf.experiments.figures import draw_scenario
    path = draw_scenario(_load(args.scenario), args.out)
    print(f"wrote {path}")
    return 0


def _scenario_import(args) -> int:
    from ctaf.world.subt import import_subt, write_scenario
    from ctaf.world.team import parse_team
    team = parse_team(args.team) if args.team else None
    data, warnings = import_subt(args.dot, sdf_path=args.sdf, team=team,
                                 tile_types_path=args.tile_types)
    for w in warnings:
        sys.stderr.write(f"warning: {w}\n")
    write_scenario(data, args.out)
    from ctaf.world.scenario import load_scenario
    s = load_scenario(args.out)
    print(f"wrote {args.out}: {len(s.sectors)} sectors, {len(s.passages)} passages, "
          f"{s.total_artifacts_expected:g} artifacts, {len(s.robots)} robots")
    return 0


def _scenario_generate(args) -> int:
    from ctaf.world.generate import (check_output, generate_scenario, hazard_counts,
                                     parse_hazard_shares)
    from ctaf.world.subt import write_scenario
    shares = parse_hazard_shares(args.hazards)
    check_output(args.out)
    data = generate_scenario(args.sectors, shares, args.artifacts, args.seed, team=args.team,
                             name=args.name)
    write_scenario(data, args.out)
    counts = hazard_counts(data)
    drawn = ", ".join(f"{t}: {counts.get(t, 0)}" for t in shares)
    artifacts = sum(sec["artifacts"] for sec in data["sectors"])
    print(f"wrote {args.out}: {len(data['sectors'])} sectors, {len(data['passages'])} "
          f"passages, {artifacts} artifacts, hazards {{{drawn}}}")
    return 0


def _simulate(args) -> int:
    import json
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.metrics import METRICS, fmt_ci, format_table, summarize
    from ctaf.experiments.runner import run_episodes
    scenario = _load(args.scenario, args.team, args.events)
    capability = load_model(args.calibration, args.prior)  # validates the file early
    options = {}
    if args.policy == "mcts":
        options = _mcts_options(args)
    elif args.mcts:
        raise InputError("argument", "--mcts", f"only for --policy mcts, not {args.policy}")
    _check_epistemic(args, capability)
    rows = run_episodes(scenario, args.policy, args.episodes, args.seed, args.workers,
                        policy_options=options, calibration=args.calibration,
                        prior=args.prior, log_dir=args.log, epistemic=args.epistemic)
    summary = summarize(rows)
    team = ",".join(f"{r.id}:{r.type}" for r in scenario.robots)
    print(f"{scenario.name}: policy {args.policy}, {args.episodes} episodes, seed {args.seed}, "
          f"team {team}, capability {capability.label}")
    body = [[m, fmt_ci(summary[m])] for m in METRICS]
    print(format_table(["metric", "mean [95% CI]"], body))
    shares = {}
    if args.epistemic is not None:
        from ctaf.experiments.metrics import epistemic_share, fmt_share
        shares = {m: epistemic_share(rows, m) for m in METRICS}
        print(f"calibration uncertainty: {args.epistemic} episodes per posterior draw "
              "(CIs above treat draws as the units)")
        for m in METRICS:
            print(f"{m}: {fmt_share(shares[m])}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"scenario": scenario.name, "policy": args.policy,
                       "episodes": args.episodes, "seed": args.seed,
                       "team": [{"id": r.id, "type": r.type} for r in scenario.robots],
                       "capability": capability.label, "metrics": summary,
                       **({"epistemic": {"episodes_per_draw": args.epistemic,
                                         "metrics": shares}} if shares else {})},
                      fh, indent=2)
    return 0


def _policy_list(text: str) -> list[str]:
    """A ``--policies`` list; an unknown name is one line and exit code 2."""
    policies = [p.strip() for p in text.split(",") if p.strip()]
    if not policies:
        raise InputError("argument", "--policies", f"no policy named in {text!r}")
    for p in policies:
        if p not in POLICY_NAMES:
            raise InputError("argument", "--policies", f"unknown policy {p!r} "
                             f"(known: {', '.join(sorted(POLICY_NAMES))})")
    return policies


def _compare(args) -> int:
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.compare import compare_policies
    policies = _policy_list(args.policies)
    scenario = _load(args.scenario, args.team, args.events)
    capability = load_model(args.calibration, args.prior)
    options = {"mcts": _mcts_options(args)} if "mcts" in policies else None
    if args.mcts and "mcts" not in policies:
        raise InputError("argument", "--mcts", "given but mcts is not in --policies")
    _check_epistemic(args, capability)
    _provenance(args, args.out, policy_options=options)
    table, _ = compare_policies(scenario, policies, args.episodes, args.seed, args.workers,
                                args.out, args.calibration, args.prior,
                                policy_options=options, epistemic=args.epistemic)
    print(f"{scenario.name}: {args.episodes} episodes per policy, seed {args.seed}, "
          f"capability {capability.label}")
    print(table)
    return 0


def _formations(args) -> int:
    from pathlib import Path
    from ctaf.experiments.formations import (check_writable, default_formations,
                                             formation_scenarios, parse_teams, run_formations)
    _check_backend(args)
    if args.policy and args.policies:
        raise InputError("argument", "--policy", "give --policy or --policies, not both")
    policies = _policy_list(args.policies or args.policy or "mcts")
    if args.mcts and "mcts" not in policies:
        raise InputError("argument", "--mcts", "given but mcts is not in --policies")
    options = {"mcts": _mcts_options(args)} if "mcts" in policies else None
    formations = parse_teams(args.teams) if args.teams else None
    scenario = _load(args.scenario)
    if formations is None:
        formations = default_formations(scenario)
    events = args.events or []
    formation_scenarios(scenario, formations, events)  # every team and event file, now
    from ctaf.capability.defaults import load_model
    capability = load_model(args.calibration, args.prior)
    _check_epistemic(args, capability)
    check_writable(args.out)
    _provenance(args, args.out, formations=formations, policy_options=options)
    cluster = _connect(args)
    try:
        table, summaries = run_formations(scenario, formations, policies, args.episodes,
                                          args.seed, args.workers, args.out,
                                          policy_options=options, events=events,
                                          backend=args.backend,
                                          calibration=args.calibration, prior=args.prior,
                                          epistemic=args.epistemic)
        nominal = None
        if events:  # the same teams and seeds without the events: how the ranking moves
            nominal_table, nominal = run_formations(
                scenario, formations, policies, args.episodes, args.seed, args.workers,
                f"{args.out}/nominal", policy_options=options, backend=args.backend,
                calibration=args.calibration, prior=args.prior, epistemic=args.epistemic)
    finally:
        if cluster is not None and hasattr(cluster, "close"):
            cluster.close()
    print(f"{scenario.name}: policies {','.join(policies)}, {args.episodes} paired episodes "
          f"per team, seed {args.seed}, capability {capability.label}"
          + (f", events {','.join(events)}" if events else ""))
    print(table)
    print(f"wrote {args.out}/formations.csv, formations.md, formations.png "
          f"(rows in {args.out}/rows/)")
    if nominal is not None:
        from ctaf.experiments.formations import ranking_shift, write_ranking
        print("nominal (no events), same seeds:")
        print(nominal_table)
        write_ranking(ranking_shift(nominal, summaries), args.out,
                      f"{scenario.name}: team ranking, nominal and under "
                      f"{', '.join(Path(e).name for e in events)}")
        print(f"wrote {args.out}/ranking.png, ranking.md (nominal tables in {args.out}/nominal/)")
    return 0


def _formation_search(args) -> int:
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.formations import check_writable
    from ctaf.experiments.search import candidates, parse_costs, parse_types, run_search
    types = parse_types(args.types)
    costs = parse_costs(args.cost, types)
    if args.budget is not None and not args.budget >= 0:
        raise InputError("argument", "--budget", f"must be >= 0, got {args.budget:g}")
    teams = candidates(types, args.max_robots, costs, args.budget)
    from ctaf.validation import check_limit
    check_limit("teams", len(teams), "argument", "--max-robots")
    if args.min_episodes > args.max_episodes:
        raise InputError("argument", "--min-episodes", "must not exceed --max-episodes")
    if args.mcts and args.policy != "mcts":
        raise InputError("argument", "--mcts", f"only for --policy mcts, not {args.policy}")
    options = _mcts_options(args) if args.policy == "mcts" else None
    scenario = _load(args.scenario)  # the events join each team in the race
    capability = load_model(args.calibration, args.prior)
    _check_epistemic(args, capability, {"--min-episodes": args.min_episodes,
                                        "--max-episodes": args.max_episodes})
    check_writable(args.out)
    _provenance(args, args.out, types=types, costs=costs, policy_options={args.policy: options})
    cluster = _connect(args)
    try:
        text, _, _ = run_search(scenario, types, args.max_robots, costs, args.budget,
                                args.policy, args.min_episodes, args.max_episodes, args.seed,
                                args.workers, args.out, args.events or (), options,
                                args.backend, args.calibration, args.prior,
                                epistemic=args.epistemic)
    finally:
        if cluster is not None and hasattr(cluster, "close"):
            cluster.close()
    print(f"{scenario.name}: {len(teams)} teams of {', '.join(types)} (at most "
          f"{args.max_robots} robots" + (f", cost <= {args.budget:g}" if args.budget is not None
                                         else "") + f"), policy {args.policy}, seed "
          f"{args.seed}, capability {capability.label}")
    print(text)
    print(f"wrote {args.out}/search.csv, search.md, search.png (rows in {args.out}/rows/)")
    return 0


def _subt_survey(args) -> int:
    from ctaf.experiments.survey import run_survey
    from ctaf.world.subt import DEFAULT_TEAM
    from ctaf.world.team import parse_team
    policies = _policy_list(args.policies)
    team = args.team or DEFAULT_TEAM
    parse_team(team)  # a bad spec is one line, before any world is imported
    if args.mcts and "mcts" not in policies:
        raise InputError("argument", "--mcts", "given but mcts is not in --policies")
    options = {"mcts": _mcts_options(args)} if "mcts" in policies else None
    only = [w.strip() for w in args.only.split(",") if w.strip()] if args.only else None
    from ctaf.capability.defaults import load_model
    capability = load_model(args.calibration, args.prior)  # a bad file: one line, now
    _provenance(args, args.out, team=team, only=only, policy_options=options)
    text, _ = run_survey(args.worlds, policies, args.episodes, args.seed, args.workers,
                         team, args.out, options, only, args.calibration, args.prior)
    print(f"SubT worlds under {args.worlds}: team {team}, {args.episodes} paired "
          f"episodes per world and policy, seed {args.seed}, capability {capability.label}")
    print(text)
    print(f"wrote {args.out}/survey.csv, survey.md, survey.png (rows in {args.out}/rows.jsonl)")
    return 0


def _design(args) -> int:
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.design import (RunSettings, claims_table, plan_design, ranking_table,
                                         run_design, sobol_tables)
    from ctaf.experiments.formations import check_writable
    if args.sobol < 0 or (args.sobol and args.sobol & (args.sobol - 1)) or args.sobol == 1:
        raise InputError("argument", "--sobol", f"must be 0 or a power of 2 >= 2, "
                         f"got {args.sobol}")
    if args.mcts and args.policy != "mcts":
        raise InputError("argument", "--mcts", f"only for --policy mcts, not {args.policy}")
    options = _mcts_options(args) if args.policy == "mcts" else {}
    scenario = _load(args.scenario, args.team, args.events)
    capability = load_model(args.calibration, args.prior)
    settings = RunSettings(args.policy, args.episodes, args.seed, tuple(sorted(options.items())),
                           args.calibration, args.prior)
    names = [n.strip() for n in args.factors.split(",") if n.strip()] if args.factors else None
    plan_design(scenario, settings, names)  # a bad factor name: one line, now
    check_writable(args.out, stores="points")
    _provenance(args, args.out, policy_options=options)
    result = run_design(scenario, settings, args.out, args.workers, args.sobol,
                        args.sobol_episodes, names=names)
    print(f"{scenario.name}: policy {args.policy}, {args.episodes} paired episodes per point, "
          f"seed {args.seed}, capability {capability.label}")
    for note in result["notes"]:
        print(f"note: {note}")
    print(ranking_table(result["ranking"]))
    print(claims_table(result["claims"]))
    if result["sobol"] is not None:
        main, pairs = sobol_tables(result["factors"], result["sobol"])
        print(f"Sobol' indices ({args.sobol} base samples x {args.sobol_episodes} episodes):")
        print(main)
        print(pairs)
    print(f"wrote {args.out}/response.png, ranking.csv, ranking.md, oat.csv, claims.md"
          + (", sobol.csv, sobol.md, sobol_pairs.csv, sobol.png" if args.sobol else "")
          + f" (rows in {args.out}/points/)")
    return 0


def _case_study(args) -> int:
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.case_study import run_case_study
    from ctaf.experiments.formations import check_writable
    policies = list(dict.fromkeys(_policy_list(args.policies)))
    if not policies:
        raise InputError("argument", "--policies", "empty list")
    if args.mcts and "mcts" not in policies:
        raise InputError("argument", "--mcts", "given but mcts is not in --policies")
    scenario = _load(args.world, args.team)
    options = {"mcts": _mcts_options(args)} if "mcts" in policies else None
    capability = load_model(args.calibration, args.prior)  # a bad file: one line, now
    check_writable(args.out, stores=None)  # the rows go to OUT/rows.jsonl
    _provenance(args, args.out, policy_options=options)
    result = run_case_study(scenario, policies, args.episodes, args.seed, args.out,
                            args.workers, options, args.calibration, args.prior)
    print(f"{scenario.name}: {args.episodes} episodes per policy, seed {args.seed}, "
          f"capability {capability.label}")
    print(result["text"])
    print(f"wrote {args.out}/case_study.csv, case_study.md, terrain.csv, deployment.csv, "
          f"returns.csv and explored/terrain/timeline/returns.png (rows in "
          f"{args.out}/rows.jsonl, event logs in {args.out}/logs/)")
    return 0


def _sweep(args) -> int:
    from ctaf.experiments.sweep import load_sweep, point_scenarios, run_sweep
    _check_backend(args)
    spec = load_sweep(args.spec)
    out = args.out or f"out/{spec['name']}"
    from ctaf.validation import output_dir
    output_dir(out, "--out")
    events = args.events or []
    point_scenarios(spec, events)  # every point's team and events, before any episode
    _provenance(args, out, spec=spec)
    workers = args.workers or spec.get("workers") or 1
    cluster = _connect(args)
    try:
        table, _ = run_sweep(spec, out, workers, backend=args.backend, events=events)
    finally:
        if cluster is not None and hasattr(cluster, "close"):
            cluster.close()
    print(f"sweep {spec['name']}: {spec['scenario']}, {spec['episodes']} episodes per point "
          f"and policy, seed {spec['seed']}")
    print(table)
    print(f"wrote {out}/summary.csv and summary.md (rows in {out}/points/)")
    return 0


def _table1(args) -> int:
    from ctaf.experiments.table1 import format_rows, run_table1
    options = _mcts_options(args) or None
    _provenance(args, args.out, policy_options={"mcts": options or {}})
    rows = run_table1(args.episodes, args.workers, args.seed, args.out, mcts_options=options)
    print(f"Table I (urban): {args.episodes} episodes per policy, seed {args.seed}")
    print(format_rows(rows))
    print(f"wrote {args.out}/table1.csv, table1.md, table1.png")
    return 0


def _plan(args) -> int:
    from ctaf.experiments.plan import run_plan
    _load(args.scenario)  # validate first: one line on bad input
    _, text = run_plan(args.scenario, args.seed, args.out, tries=args.tries,
                       workers=args.workers)
    print(text)
    print(f"wrote {args.out}")
    return 0


# --- end mission commands -----------------------------------------------------

# --- report commands (report, results export) and provenance -------------------
def _register_report(sub: argparse._SubParsersAction) -> None:
    """Register ``report`` and ``results`` (issue 25)."""
    p = sub.add_parser("report", help="one HTML page of an experiment's output folder")
    p.add_argument("folder", help="output folder of experiment table1/formations/subt/"
                                  "formation-search/case-study, compare --out or sweep")
    p.add_argument("-o", "--out", help="HTML file to write (default FOLDER/report.html)")
    p.add_argument("--replays", action="store_true",
                   help="re-run the best, the worst and one lost-robot episode with a log "
                        "and link their replays")
    p.set_defaults(func=_report)
    res = sub.add_parser("results", help="result stores")
    rsub = res.add_subparsers(dest="results_command", required=True, parser_class=_Parser)
    p = rsub.add_parser("export", help="every JSONL result store under a folder into Parquet")
    p.add_argument("folder")
    p.add_argument("-o", "--out", help="Parquet file to write (default FOLDER/rows.parquet)")
    p.set_defaults(func=_results_export)


def _report(args) -> int:
    from pathlib import Path
    from ctaf.report.experiment import detect, write_report
    from ctaf.world.generate import check_output
    detect(args.folder)
    out = check_output(args.out or Path(args.folder) / "report.html")
    info = write_report(args.folder, out, replays=args.replays)
    print(f"wrote {out}: {info['kind']} report, {info['tables']} tables, "
          f"{info['figures']} figures, {sum('href' in r for r in info['replays'])} replays")
    for note in info["notes"] + [f"{r['label']}: {r['note']}" for r in info["replays"]
                                 if "note" in r and r["label"] != "all"]:
        print(f"note: {note}")
    return 0


def _results_export(args) -> int:
    from pathlib import Path
    from ctaf.report.experiment import export_parquet
    from ctaf.world.generate import check_output
    if not Path(args.folder).is_dir():
        raise InputError(args.folder, "folder", "no such folder")
    out = check_output(args.out or Path(args.folder) / "rows.parquet")
    n = export_parquet(args.folder, out)
    print(f"wrote {out}: {n} episode rows")
    return 0


def _provenance(args, out, **extra) -> None:
    """Record the command line and configuration in ``out/provenance.json`` (out may be None)."""
    from ctaf.experiments.provenance import write_provenance
    write_provenance(out, getattr(args, "argv", None) or sys.argv, {**vars(args), **extra})


# --- end report commands -------------------------------------------------------

# --- replay command (issue 25, item 1) ----------------------------------------
def _register_replay(sub: argparse._SubParsersAction) -> None:
    """Register ``replay``: an episode log as an HTML page or an animation."""
    p = sub.add_parser("replay", help="mission replay page (HTML) or animation (GIF, MP4) "
                                      "of an episode log (simulate --log DIR)")
    p.add_argument("log", help="one episode's JSONL log")
    p.add_argument("--scenario", help="scenario (built-in name or path; default: the "
                                      "log header's scenario file)")
    _add_events_option(p, "the episode's events files, to show coverage during outages")
    p.add_argument("-o", "--out", default="replay.html", help="replay.html, replay.gif or "
                                                              "replay.mp4 (needs ffmpeg)")
    p.set_defaults(func=_replay)


def _replay(args) -> int:
    from ctaf.report.replay import write_replay
    replay = write_replay(args.log, args.out, args.scenario, args.events)
    tl = replay.timeline
    print(f"wrote {args.out} ({len(tl['robots'])} robots, {len(tl['map']['sectors'])} "
          f"sectors, {tl['duration']:g} s)")
    return 0


# --- end replay command ---------------------------------------------------------


# --- checks of every command's arguments, before any work (ctaf/validation.py) ---
_OUTPUTS = {  # command function -> (attribute, flag, kind): "file", "figure" (an image),
    "_terrain_build": [("out", "--out", "dir")],  # "...+" (its folder is made by the
    # writer) or "dir"
    "_calibrate": [("out", "--out", "file+"), ("log", "--log", "file+"),
                   ("record", "--record", "dir")],
    "_calibration_show": [("out", "-o", "figure+")],
    "_scenario_show": [("out", "-o", "figure")],
    "_scenario_import": [("out", "-o", "file")],
    "_scenario_generate": [("out", "-o", "file")],
    "_simulate": [("json", "--json", "file"), ("log", "--log", "dir")],
    "_compare": [("out", "--out", "dir")],
    "_sweep": [("out", "--out", "dir")],
    "_plan": [("out", "-o", "figure")],
    "_table1": [("out", "--out", "dir")],
    "_formations": [("out", "--out", "dir")],
    "_formation_search": [("out", "--out", "dir")],
    "_subt_survey": [("out", "--out", "dir")],
    "_case_study": [("out", "--out", "dir")],
    "_report": [("out", "-o", "file")],
    "_results_export": [("out", "-o", "file")],
    "_replay": [("out", "-o", "file")],
}
_LIMITED = {"episodes": ("episodes", "--episodes"), "min_episodes": ("episodes", "--min-episodes"),
            "max_episodes": ("episodes", "--max-episodes"), "max_robots": ("robots", "--max-robots"),
            "sectors": ("sectors", "--sectors"), "workers": ("workers", "--workers")}


def _check_arguments(args) -> None:
    """Limits and output paths of the parsed arguments; outputs are created or refused now."""
    from ctaf.validation import check_limit, output_dir, output_figure, output_file
    for attr, (key, flag) in _LIMITED.items():
        value = getattr(args, attr, None)
        if isinstance(value, int):
            check_limit(key, value, "argument", flag)
    for attr, flag, kind in _OUTPUTS.get(args.func.__name__, ()):
        path = getattr(args, attr, None)
        if path is None:
            continue
        if kind == "dir":
            output_dir(path, flag)
        else:
            check = output_figure if kind.startswith("figure") else output_file
            check(path, flag, new_folder=kind.endswith("+"))


# --- check command (issue 26, item 6) -------------------------------------------
def _register_check(sub: argparse._SubParsersAction) -> None:
    """Register ``check``: episode invariants and determinism on a user's scenario."""
    p = sub.add_parser("check", help="run episodes and check their invariants and determinism "
                                     "(exit 1 if any fails)")
    p.add_argument("scenario")
    p.add_argument("--policies", default="naive,random,supervision,mcts")
    p.add_argument("--episodes", type=_positive_int, default=50, help="episodes per policy")
    p.add_argument("--repeats", type=_int, default=3,
                   help="episodes per policy run twice to compare logs (default 3)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--team", help="replace the team, e.g. legged:1,wheeled:1")
    _add_events_option(p)
    p.add_argument("--calibration", help="capability calibration JSON (default: shipped)")
    p.add_argument("--prior", action="store_true", help="use the labelled PRIOR table")
    p.add_argument("--iterations", type=_positive_int, help="mcts: iterations per decision")
    p.set_defaults(func=_check)


def _check(args) -> int:
    from ctaf.capability.defaults import load_model
    from ctaf.experiments.check import check_scenario
    from ctaf.experiments.metrics import format_table
    scenario = _load(args.scenario, args.team, args.events)
    load_model(args.calibration, args.prior)  # validates the file before any episode
    policies = _policy_list(args.policies)
    if args.repeats < 0:
        raise InputError("argument", "--repeats", f"must be >= 0, got {args.repeats}")
    options = {"iterations": args.iterations} if args.iterations else {}
    from tqdm import tqdm
    with tqdm(total=args.episodes * len(policies), unit="ep", desc=scenario.name,
              disable=not sys.stderr.isatty()) as bar:
        report = check_scenario(scenario, policies, args.episodes, args.seed,
                                min(args.repeats, args.episodes), args.calibration,
                                args.prior, options, progress=bar)
    rows = []
    for policy in policies:
        broken = report.violations[policy]
        rows.append([policy, str(report.episodes[policy]), str(len({i for i, _ in broken})),
                     "yes" if not report.nondeterministic[policy] else
                     "NO: episodes " + ",".join(map(str, report.nondeterministic[policy]))])
    print(f"{scenario.name}: invariants (reported <= found <= total, failures <= robots, "
          f"time <= limit, supervisor <= capacity {scenario.supervisor_capacity}, "
          "nothing acts once lost) and determinism")
    print(format_table(["policy", "episodes", "breaking an invariant", "deterministic"], rows))
    for policy in policies:
        for index, what in report.violations[policy][:5]:
            print(f"  {policy} episode {index} (seed {args.seed}): {what}")
    print("ok" if report.ok else "FAILED")
    return 0 if report.ok else 1


# --- end check command ------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ctaf", description=__doc__.splitlines()[0])
    parser.add_argument("--limit", action="append", metavar="KEY=N",
                        help="raise a resource limit (repeatable; keys and defaults in "
                             "docs/inputs.md), e.g. --limit episodes=5000000")
    parser.add_argument("--fresh", action="store_true",
                        help="start over when a result store in the output folder holds "
                             "rows of another configuration (it is moved to *.old) instead "
                             "of refusing it")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _register_mission(sub)
    _register_physics(sub)
    _register_report(sub)
    _register_replay(sub)
    _register_check(sub)
    return parser


@functools.lru_cache(maxsize=1)
def _parser() -> argparse.ArgumentParser:
    """The parser, built once per process (building it costs more than most commands)."""
    return build_parser()


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    import warnings
    warnings.formatwarning = _one_line_warning
    warnings.simplefilter("once")
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # a bad argument (one line written) or --help
        return exc.code if isinstance(exc.code, int) else 2
    args.argv = ["ctaf", *(sys.argv[1:] if argv is None else argv)]  # for provenance.json
    try:
        from ctaf.validation import set_limits, start_fresh
        set_limits(args.limit)
        start_fresh(args.fresh)
        _check_arguments(args)
        return int(args.func(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"{exc}\n")
        return 2
    except TrialErrors as exc:
        sys.stderr.write(f"{exc}\n")
        return 1
    except EpisodeErrors as exc:
        if exc.store is None:
            sys.stderr.write(exc.rows[0]["traceback"])
        sys.stderr.write(f"{exc}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except BrokenPipeError:  # the reader (e.g. `| head`) stopped: nothing left to say
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:  # limits and --fresh hold for this call only (main may run in-process again)
        from ctaf.validation import set_limits, start_fresh
        set_limits(None)
        start_fresh(False)


if __name__ == "__main__":
    raise SystemExit(main())
