"""ctaf.physics."""
