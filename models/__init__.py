"""trackwear: models."""
