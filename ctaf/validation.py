"""The one gate every user input passes before any work starts (docs/inputs.md).

Reading files (regular files only, a size limit, UTF-8, bounded nesting), output
paths (the folder created or refused before a run), names that become file names,
numeric arguments (finite, in range) and the limits a user can raise with
``ctaf --limit KEY=N``. Every refusal is an :class:`InputError`: one line naming the
file or flag and the field; the CLI turns it into exit code 2.

This module sits just above :mod:`ctaf.errors` in the import order, so every loader
(scenario, events, sweep, calibration, SubT, result stores) can use it.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ctaf.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


@dataclass(frozen=True)
class Limit:
    """A resource limit: its default and what it bounds."""

    default: int
    what: str


LIMITS = {
    "robots": Limit(64, "robots in a team"),
    "sectors": Limit(20000, "sectors in a map"),
    "passages": Limit(100000, "passages in a map"),
    "episodes": Limit(1_000_000, "episodes per policy and team"),
    "grid": Limit(10000, "points in a sweep grid"),
    "teams": Limit(10000, "teams in a formation search"),
    "events": Limit(10000, "events in a scenario"),
    "file_mb": Limit(64, "MB in one input file"),
    "workers": Limit(256, "parallel workers"),
}
_fresh = {"on": False}  # ctaf --fresh: a result store of another configuration is moved aside


def start_fresh(on: bool) -> None:
    """Whether a result store of another configuration is moved aside (True) or refused."""
    _fresh["on"] = bool(on)


def fresh_stores() -> bool:
    """The setting of :func:`start_fresh`."""
    return _fresh["on"]


MAX_DEPTH = 32  # nesting of tables and lists in an input file (not a user limit)
_current: dict[str, int] = {}


def set_limits(items: list[str] | None) -> None:
    """Reset every limit to its default, then apply ``KEY=N`` items (``--limit``)."""
    _current.clear()
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in LIMITS:
            raise InputError("argument", "--limit", f"expected KEY=N with KEY one of "
                             f"{', '.join(LIMITS)}, got {item!r}")
        if not (text.strip().isascii() and text.strip().isdigit()) or int(text) < 1:
            raise InputError("argument", "--limit", f"{key} must be a positive integer, "
                             f"got {text!r}")
        _current[key] = int(text)


def limit(key: str) -> int:
    """The current value of limit ``key``."""
    return _current.get(key, LIMITS[key].default)


def check_limit(key: str, value: int, source: str, field: str) -> None:
    """Refuse ``value`` above limit ``key``, naming the flag that raises it."""
    cap = limit(key)
    if value > cap:
        raise InputError(source, field, f"{value} {LIMITS[key].what} exceeds the limit "
                         f"{cap} (raise it with ctaf --limit {key}=N)")


# --- reading files ---------------------------------------------------------------
def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """The bytes of a regular file no larger than the ``file_mb`` limit."""
    src = str(path)
    cap = check_regular(path, what) and limit("file_mb") * 1024 * 1024
    try:
        with open(path, "rb") as fh:
            data = fh.read(cap + 1)
    except OSError as exc:
        raise InputError(src, "file", f"cannot read ({exc.strerror or exc})") from None
    if len(data) > cap:  # the file grew while we read it
        raise InputError(src, "file", f"exceeds the limit of {limit('file_mb')} MB")
    return data


def check_regular(path: str | Path, what: str = "file") -> bool:
    """True if ``path`` is a regular file within the size limit; else InputError."""
    src = str(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(src, "file", f"no such file ({what})") from None
    except OSError as exc:
        raise InputError(src, "file", f"cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(src, "file", f"is a folder, not a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(src, "file", "not a regular file (a device, FIFO or socket)")
    cap = limit("file_mb") * 1024 * 1024
    if info.st_size > cap:
        raise InputError(src, "file", f"{info.st_size} bytes exceeds the limit of "
                         f"{limit('file_mb')} MB (raise it with ctaf --limit file_mb=N)")
    return True


def read_text(path: str | Path, what: str = "file") -> str:
    """A regular file's text (UTF-8), refused past the size limit or when binary."""
    data = read_bytes(path, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(str(path), "file", f"not UTF-8 text (byte {exc.start})") from None
    if "\x00" in text:
        raise InputError(str(path), "file", "not a text file (holds NUL bytes)")
    return text


def read_toml(path: str | Path, what: str = "file") -> dict:
    """Parse a TOML file (see :func:`read_text`); nesting is bounded."""
    return loads_toml(read_text(path, what), str(path))


def loads_toml(text: str, source: str) -> dict:
    """Parse TOML ``text`` read from ``source``; nesting is bounded."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "toml", f"not valid TOML ({_one_line(exc)})") from None
    except RecursionError:
        raise InputError(source, "toml", "nested too deeply") from None
    check_depth(data, source)
    return data


def read_json(path: str | Path, what: str = "file") -> Any:
    """Parse a JSON file (see :func:`read_text`); nesting is bounded."""
    text = read_text(path, what)
    try:
        doc = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"(json line {exc.lineno})",
                         f"not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise InputError(str(path), "(json)", "nested too deeply") from None
    except ValueError as exc:
        raise InputError(str(path), "(json)", str(exc)) from None
    check_depth(doc, str(path))
    return doc


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def check_depth(value: Any, source: str, depth: int = 0) -> None:
    """Refuse tables and lists nested deeper than :data:`MAX_DEPTH`."""
    if depth > MAX_DEPTH:
        raise InputError(source, "(structure)", f"nested deeper than {MAX_DEPTH} levels")
    children = value.values() if isinstance(value, dict) else \
        value if isinstance(value, list) else ()
    for child in children:
        if isinstance(child, (dict, list)):
            check_depth(child, source, depth + 1)


# --- outputs ---------------------------------------------------------------------
def output_file(path: str | Path, flag: str, new_folder: bool = False) -> Path:
    """A file path that can be written: not a folder; its folder exists (or, with
    ``new_folder``, can be created by the writer)."""
    out = Path(path)
    if str(path) == "" or out.is_dir():
        raise InputError("argument", flag, f"{str(path)!r} is a folder, not a file")
    if out.exists() and not out.is_file():
        raise InputError("argument", flag, f"{out} is not a regular file")
    folder = out.parent
    if new_folder and not folder.exists():
        output_dir(folder, flag)
        return out
    if not folder.is_dir():
        raise InputError("argument", flag, f"folder {folder} does not exist")
    if not os.access(folder, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise InputError("argument", flag, f"cannot write to {out}")
    return out


FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".tif", ".tiff")


def output_figure(path: str | Path, flag: str, new_folder: bool = False) -> Path:
    """An :func:`output_file` whose suffix names an image format matplotlib writes."""
    out = output_file(path, flag, new_folder)
    if out.suffix.lower() not in FIGURE_SUFFIXES:
        raise InputError("argument", flag, f"{out.name!r}: a figure must end in one of "
                         f"{', '.join(FIGURE_SUFFIXES)}")
    return out


def output_dir(path: str | Path, flag: str) -> Path:
    """An output folder that exists or can be created (nothing is created here)."""
    out = Path(path)
    if str(path) == "":
        raise InputError("argument", flag, "empty folder name")
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError("argument", flag, f"{existing} exists and is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError("argument", flag, f"cannot write to {existing}")
    return out


_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+=-]{0,99}")


def safe_name(name: Any, source: str, field: str) -> str:
    """``name`` if it can be a file name as is (letters, digits, ``_ . + = -``; no
    leading dot, no separators, at most 100 characters); else InputError."""
    if not isinstance(name, str) or not _SAFE_NAME.fullmatch(name):
        raise InputError(source, field, f"{name!r} cannot be a file name (use letters, "
                         "digits and _ . + = -, not starting with a dot; at most 100)")
    return name


# --- argument values -------------------------------------------------------------
def seed_value(text: str) -> int:
    """A ``--seed``: an integer in [0, 2**63)."""
    value = _integer(text)
    if value is None or not 0 <= value < 2**63:
        raise ValueError(f"expected an integer in [0, 2**63), got {text!r}")
    return value


def finite_float(text: str, lo: float | None = None, strict: bool = False) -> float:
    """A finite number (``> lo`` when strict, ``>= lo`` otherwise)."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"must be finite, got {text!r}")
    if lo is not None and (value <= lo if strict else value < lo):
        raise ValueError(f"must be {'>' if strict else '>='} {lo:g}, got {text!r}")
    return value


def _integer(text: str) -> int | None:
    text = text.strip()
    body = text[1:] if text[:1] in "+-" else text
    if not (body.isascii() and body.isdigit()) or len(body) > 30:
        return None
    return int(text)


def positive_int(text: str) -> int:
    """A positive decimal integer (ASCII digits only)."""
    value = _integer(text)
    if value is None or value < 1:
        raise ValueError(f"expected a positive integer, got {text!r}")
    return value
