"""Run ``ctaf`` in this process with its output captured and a time limit.

The fuzz tests and the bad-input corpus call :func:`run_cli` instead of starting
a subprocess per case, so thousands of cases fit in a few minutes.
"""

from __future__ import annotations

import contextlib
import io
import signal
import traceback
import warnings
from dataclasses import dataclass

from ctaf import cli


class CaseTimeout(Exception):
    """A case ran past its time limit (a hang or a blow-up)."""


@dataclass
class Outcome:
    code: int | None
    out: str
    err: str
    crash: str = ""  # a traceback when ctaf raised instead of exiting

    @property
    def error_lines(self) -> list[str]:
        """stderr lines that are not warnings."""
        return [ln for ln in self.err.splitlines() if not ln.startswith("warning: ")]


def _alarm(signum, frame):
    raise CaseTimeout()


def run_cli(argv: list[str], timeout_s: float = 20.0, hang_s: float = 180.0) -> Outcome:
    """``cli.main(argv)`` with stdout/stderr captured; a crash or timeout is recorded.

    ``timeout_s`` bounds the CPU time (a blow-up), ``hang_s`` the wall time (a hang
    that uses no CPU, e.g. a read from a FIFO); CPU time keeps the limit fair on a
    busy machine.
    """
    out, err = io.StringIO(), io.StringIO()
    previous = {sig: signal.signal(sig, _alarm) for sig in (signal.SIGALRM, signal.SIGPROF)}
    signal.setitimer(signal.ITIMER_PROF, timeout_s)
    signal.setitimer(signal.ITIMER_REAL, max(hang_s, timeout_s))
    code, crash = None, ""
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                warnings.catch_warnings(record=True) as caught:
            try:
                code = cli.main(list(argv))
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
        for w in caught:  # as the CLI prints them outside pytest
            err.write(f"warning: {w.message}\n")
    except CaseTimeout:
        crash = f"timeout ({timeout_s:g} s of CPU or {hang_s:g} s)"
    except BaseException:  # noqa: BLE001 - any escape is the failure being tested for
        crash = traceback.format_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.setitimer(signal.ITIMER_PROF, 0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return Outcome(code, out.getvalue(), err.getvalue(), crash)


def assert_clean_refusal(outcome: Outcome, *needles: str) -> None:
    """Exit 2, exactly one error line holding every needle, no traceback."""
    assert not outcome.crash, outcome.crash
    assert outcome.code == 2, (outcome.code, outcome.err, outcome.out[-500:])
    lines = outcome.error_lines
    assert len(lines) == 1, outcome.err
    assert "Traceback" not in outcome.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def assert_clean(outcome: Outcome) -> None:
    """Exit 0, or exit 2 with one line; never a traceback or a hang."""
    assert not outcome.crash, outcome.crash
    assert outcome.code in (0, 2), (outcome.code, outcome.err)
    if outcome.code == 2:
        assert len(outcome.error_lines) == 1, outcome.err
