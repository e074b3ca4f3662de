"""Input errors reported to the user as one line (file, field, reason)."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input: a scenario, a calibration file or a CLI argument.

    Args:
        source: the file (or "argument") the error is in.
        field: the dotted field path, e.g. ``passages[2].hazard.rise_m``.
        reason: what is wrong, in a few words.
    """

    def __init__(self, source: str, field: str, reason: str):
        self.source = str(source)
        self.field = field
        self.reason = reason
        message = f"{self.source}: {field}: {reason}"
        super().__init__(" ".join(message.splitlines()))  # always one line


class EpisodeErrors(Exception):
    """Episodes that raised: the rest of the run is kept, these are retried on a rerun.

    Args:
        rows: the error rows (``policy``, ``seed``, ``index``, ``error``, ``traceback``).
        store: the results store they were recorded in (None: not stored).
    """

    def __init__(self, rows: list[dict], store: str | None = None):
        self.rows = rows
        self.store = store
        first = rows[0]
        where = f"; tracebacks in {store}, a rerun retries them" if store else ""
        super().__init__(f"{len(rows)} episode(s) raised, first {first['policy']} seed "
                         f"{first['seed']} index {first['index']}: {first['error']}{where}")


class TrialErrors(Exception):
    """Trials that raised or whose worker died: logged with their seeds, retried by a rerun."""

    def __init__(self, records: list[dict], log_path: str):
        self.records = records
        first = records[0]
        super().__init__(f"{len(records)} trial(s) errored, first {first['proxy']}/{first['hazard']} "
                         f"{first['params']} seed {first['seed']} trial {first['trial']}: "
                         f"{first['error']}; logged in {log_path}, a rerun retries them")
