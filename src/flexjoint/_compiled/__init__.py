"""numba kernels: closed-loop integrators and the compiled PSO (private)."""
