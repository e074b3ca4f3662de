"""ctaf.capability."""
