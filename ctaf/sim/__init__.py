"""ctaf.sim."""
