"""ctaf: Capability-aware Task Allocation Framework."""

__version__ = "0.1.0"

from ctaf.api import (Results, compare, formations, load_calibration, load_scenario,  # noqa: E402
                      replay, simulate)

__all__ = ["Results", "compare", "formations", "load_calibration", "load_scenario", "replay",
           "simulate", "__version__"]
