"""ctaf.planning."""
