"""ctaf: Capability-aware Task Allocation Framework."""

__version__ = "0.1.0"
