"""ctaf.mission."""
