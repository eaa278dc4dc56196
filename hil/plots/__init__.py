"""Pictures of recordings, identifications and sweeps, to files (matplotlib's Agg canvas)."""
