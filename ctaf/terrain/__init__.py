"""ctaf.terrain."""
