"""neuroedge."""
