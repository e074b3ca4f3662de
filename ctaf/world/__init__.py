"""ctaf.world."""
