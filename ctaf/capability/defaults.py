"""Which capability model a mission uses by default.

The default is the shipped physics calibration, ``calibration/default.json``; the
hand-set prior table is opt-in (``prior=True``) and labelled as such. If the
shipped file is missing (e.g. a stripped install), the prior is used with a
warning rather than silently.
"""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

from ctaf.capability.calibration import CalibrationTable
from ctaf.capability.model import CapabilityModel
from ctaf.capability.prior import PriorTable
from ctaf.errors import InputError

DEFAULT_CALIBRATION = Path(__file__).resolve().parents[2] / "calibration" / "default.json"


@functools.lru_cache(maxsize=16)
def _table(path: str, mtime: float) -> CalibrationTable:
    return CalibrationTable.load(path)


def load_model(calibration_path: str | None = None, prior: bool = False) -> CapabilityModel:
    """Return the capability model for a run.

    Args:
        calibration_path: a calibration JSON to use instead of the default one.
        prior: use the labelled prior table (opt-in) instead of any calibration.

    Raises:
        InputError: a bad calibration file, or both options at once.
    """
    if prior:
        if calibration_path:
            raise InputError("argument", "--prior", "cannot be combined with --calibration")
        return CapabilityModel(PriorTable())
    path = Path(calibration_path) if calibration_path else DEFAULT_CALIBRATION
    if not calibration_path and not path.exists():
        warnings.warn(f"{path} not found; using the labelled prior table", UserWarning,
                      stacklevel=2)
        return CapabilityModel(PriorTable())
    try:
        mtime = os.stat(path).st_mtime
    except OSError:
        mtime = 0.0
    return CapabilityModel(_table(str(path), mtime))
