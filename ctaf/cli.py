"""The ``ctaf`` command line: argument parsing and printing only.

Every command is a thin call into the package rooms. Bad input (a scenario, a
calibration file, an argument) prints one line and exits with code 2.
"""

from __future__ import annotations

import argparse
import sys

from ctaf.errors import InputError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"argument: {message}\n")
        raise SystemExit(2)


# --- physics commands (terrain, calibrate, calibration) -------------------------
def _register_physics(sub: argparse._SubParsersAction) -> None:
    """Register ``terrain``, ``calibrate`` and ``calibration`` (issue 4)."""


# --- end physics commands --------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ctaf", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _register_physics(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"{exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
