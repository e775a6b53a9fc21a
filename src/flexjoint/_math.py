"""Small numerical helpers shared by the models and the compiled kernels.

Every function here is written so that it works on numpy arrays *and* can be
compiled unchanged by numba (scalars): this is the single source of truth for
the non-smooth functions used in the control laws.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sig", "smooth_sign"]


def sig(x, p):
    """Signed power ``|x|**p * sign(x)`` (the ``sig(x)^p`` of eqs. 8, 49, 54, 59).

    Continuous for ``p > 0`` and equal to 0 at ``x = 0``. Not a sigmoid: see
    ``docs/paper-errata.md`` (the paper's definition after eq. 8 is a typo).
    """
    return np.abs(x) ** p * np.sign(x)


def smooth_sign(s, omega):
    """Smoothed sign of eq. 59: ``2*(1/(1+exp(-omega*s)) - 1/2)``.

    Algebraically identical to ``tanh(omega*s/2)``, which is what is computed:
    it never overflows (the literal form overflows ``exp`` for ``omega*s < -709``).
    """
    return np.tanh(0.5 * omega * s)
