"""studies.sweeps."""
