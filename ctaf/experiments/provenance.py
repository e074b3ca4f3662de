"""What produced an output folder: ``DIR/provenance.json`` (ctaf-provenance/1).

It holds the command line, the parsed configuration, the ctaf version, the git
revision of the package's repository (with a dirty flag; None outside a checkout),
the python and numpy versions, the working folder and the date. ``ctaf report``
shows it and rebuilds episodes from it.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any, Sequence

FORMAT = "ctaf-provenance/1"
FILENAME = "provenance.json"
_DROP = ("func", "argv")  # argparse plumbing, not configuration


def ctaf_version() -> str | None:
    """``ctaf.__version__``, else the installed distribution's version."""
    import ctaf
    version = getattr(ctaf, "__version__", None)
    if version:
        return version
    from importlib.metadata import PackageNotFoundError, version as dist_version
    try:
        return dist_version("ctaf")
    except PackageNotFoundError:
        return None


def git_revision() -> dict | None:
    """``{"revision", "dirty"}`` of the repository holding the package, or None."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(here), *args], capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()
    try:
        revision = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"revision": revision, "dirty": dirty}


def _plain(value: Any) -> Any:
    """``value`` as JSON-able data (paths and other objects as text)."""
    return json.loads(json.dumps(value, default=str))


def write_provenance(out_dir: str | Path | None, argv: Sequence[str],
                     config: dict) -> Path | None:
    """Write ``out_dir/provenance.json``; return its path (None when ``out_dir`` is None).

    Args:
        out_dir: the command's output folder (created).
        argv: the command line, e.g. ``sys.argv``.
        config: the parsed configuration (e.g. ``vars(args)``); callables and the
            argparse keys ``func``/``argv`` are left out.
    """
    if out_dir is None:
        return None
    import numpy
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "format": FORMAT,
        "command": " ".join(str(a) for a in argv),
        "argv": [str(a) for a in argv],
        "config": _plain({k: v for k, v in config.items()
                          if k not in _DROP and not callable(v)}),
        "ctaf_version": ctaf_version(),
        "git": git_revision(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "cwd": os.getcwd(),  # where relative paths in the command point from
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    path = out / FILENAME
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def read_provenance(out_dir: str | Path) -> dict | None:
    """The folder's provenance document, or None when it has none (or it is unreadable)."""
    path = Path(out_dir) / FILENAME
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("format") == FORMAT else None
