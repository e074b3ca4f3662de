"""Which capability model a mission uses by default."""

from __future__ import annotations

from ctaf.capability.model import CapabilityModel
from ctaf.capability.prior import PriorTable


def load_model(calibration_path: str | None = None, prior: bool = False) -> CapabilityModel:
    """Return the capability model for a run.

    Args:
        calibration_path: a calibration JSON to use instead of the default one.
        prior: use the labelled prior table (opt-in) instead of any calibration.
    """
    # Until the physics calibration ships, the prior table is the only source.
    return CapabilityModel(PriorTable())
