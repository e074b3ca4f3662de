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
