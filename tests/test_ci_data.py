"""CI never skips for want of data: SubT tests fail when the shared worlds are missing."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO


def test_subt_tests_fail_not_skip_without_the_data(tmp_path):
    env = {**os.environ, "CTAF_SUBT_DATA": str(tmp_path / "nowhere"),
           "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfs",
         "tests/test_subt_import.py::test_every_shared_world_loads",
         "tests/test_subt_import.py::test_counts_match_files", "tests/test_survey.py"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    summary = proc.stdout.strip().splitlines()[-1]
    assert proc.returncode == 1, proc.stdout[-2000:]
    assert ("failed" in summary or "error" in summary) and "skipped" not in summary, summary
    assert "not found at" in proc.stdout


def test_tomllib_is_imported_only_behind_a_version_check():
    """Python 3.10 (which pyproject allows) has no tomllib: every import of it must sit
    under ``if sys.version_info >= (3, 11)`` with tomli as the fallback."""
    import ast
    offenders = []
    for path in sorted(REPO.glob("*/**/*.py")):
        if ".venv" in path.parts:
            continue
        tree = ast.parse(path.read_text(), str(path))
        guarded = {id(node) for branch in ast.walk(tree) if isinstance(branch, ast.If)
                   and "version_info" in ast.unparse(branch.test)
                   for node in ast.walk(branch)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) and any(a.name == "tomllib" for a in node.names) \
                    and id(node) not in guarded:
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not offenders, offenders


def test_tomli_is_a_dependency_where_tomllib_is_missing():
    from ctaf.validation import tomllib
    text = (REPO / "pyproject.toml").read_text()
    deps = tomllib.loads(text)["project"]["dependencies"]
    assert any(d.replace(" ", "").startswith("tomli>=") and "python_version<'3.11'"
               in d.replace(" ", "").replace('"', "'") for d in deps), deps
