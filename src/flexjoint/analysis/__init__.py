"""Analysis: residual vibration, metrics, robustness (pure numerics, no I/O)."""
