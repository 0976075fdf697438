"""trackwear: pipeline."""
