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
