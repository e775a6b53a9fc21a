"""Models: physical parameters, the plant (eq. 1-2) and disturbances (pure numerics)."""
