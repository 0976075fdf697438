"""trackwear: flows."""
