"""ctaf.experiments."""
