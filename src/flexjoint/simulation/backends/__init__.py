"""Integration backends of :func:`flexjoint.simulate` (registered on import).

* :mod:`.numpy_fixed` — ``"rk4"`` (readable fixed-step reference) and ``"rk4-zoh"``
  (sampled controller), any plant with the :class:`~flexjoint.models.plant.Plant` protocol;
* :mod:`.scipy_ivp` — ``"scipy"`` (:func:`scipy.integrate.solve_ivp`, the accuracy reference);
* :mod:`.compiled` — the numba kernels of the single joint (``"rk4-compiled"``,
  ``"rk4-zoh-compiled"``, ``"dopri-compiled"``, ``"dop853-compiled"``).
"""

from flexjoint.simulation.backends import compiled, numpy_fixed, scipy_ivp  # noqa: F401
