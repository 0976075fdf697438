"""trackwear: reports."""
