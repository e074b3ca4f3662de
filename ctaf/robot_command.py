"""``ctaf calibrate --robot FILE``: the CLI side of a robot file's calibration."""

from __future__ import annotations

import os
from pathlib import Path

from ctaf.errors import InputError


def check_table_output(path: str, flag: str = "--out") -> Path:
    """Make the folder of ``path`` and check a table can be written there (else exit 2)."""
    out = Path(path)
    if out.is_dir():
        raise InputError("argument", flag, f"{out} is a folder, not a file")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("argument", flag, f"cannot create {out.parent} "
                                           f"({exc.strerror or exc})") from None
    if not os.access(out.parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise InputError("argument", flag, f"cannot write to {out}")
    return out


def _base_table(path: str | None):
    """The table whose other robot types are copied, and its path (None: no base)."""
    from ctaf.capability.calibration import load
    from ctaf.capability.defaults import DEFAULT_CALIBRATION

    if path is not None:
        return load(path), path
    if DEFAULT_CALIBRATION.exists():   # named relative to the working folder when inside it
        try:
            name = str(DEFAULT_CALIBRATION.relative_to(Path.cwd()))
        except ValueError:
            name = str(DEFAULT_CALIBRATION)
        return load(DEFAULT_CALIBRATION), name
    return None, None


def calibrate_robot_command(args, hazards: list[str]) -> int:
    """Load the robot file, check the outputs, run (or resume) and write the table."""
    from ctaf.physics.robot_file import load_robot
    from ctaf.physics.runner import calibrate_robot

    if args.proxies:
        raise InputError("argument", "--proxies", "not with --robot (the robot file names "
                                                  "its type)")
    if getattr(args, "axis_trials", None) is not None:
        raise InputError("argument", "--axis-trials", "not with --robot (a robot file's "
                                                      "robot has no parameter axes)")
    if getattr(args, "reuse", None):
        raise InputError("argument", "--reuse", "not with --robot")
    robot = load_robot(args.robot)
    out = args.out or f"calibration/{robot.name}.json"
    check_table_output(out)
    if args.record:
        check_table_output(str(Path(args.record) / "x.gif"), "--record")
    base, base_path = _base_table(args.base)
    log = args.log or str(Path(out).with_suffix(".trials.jsonl"))
    command = (f"ctaf calibrate --robot {args.robot} --hazards {','.join(hazards)} "
               f"--levels {args.levels} --trials {args.trials} --workers {args.workers} "
               f"--seed {args.seed} --out {out}" + (f" --base {args.base}" if args.base else ""))
    doc, st = calibrate_robot(robot, hazards, args.levels, args.trials, args.seed, out, log,
                              base, base_path, args.workers, record_dir=args.record,
                              command=command)
    written = sum(1 for e in doc["entries"] if e.get("robot") == robot.name)
    return report_run(st, log, f"{written} {robot.name} entries ({robot.type})", out, doc,
                      args.record)


def report_run(st, log: str, entries: str, out, doc: dict, record: str | None) -> int:
    """A calibration run's closing lines: trials, what was written, notes, recordings."""
    print(f"{st.ran} trials run, {st.skipped} resumed from {log}, {st.wall_s:.1f} s; "
          f"{entries} written to {out}")
    for note in doc["notes"]:
        print(f"note: {note}")
    if record:
        print(f"recordings in {record}")
    return 0
