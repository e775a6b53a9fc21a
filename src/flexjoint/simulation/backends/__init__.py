"""Integration backends of :func:`flexjoint.simulate` (registered on import).

* :mod:`.numpy_fixed` — ``"rk4"`` (readable fixed-step reference) and ``"rk4-zoh"``
  (sampled controller), any plant with the :class:`~flexjoint.models.plant.Plant` protocol;
* :mod:`.scipy_ivp` — ``"scipy"`` (:func:`scipy.integrate.solve_ivp`, the accuracy reference);
* :mod:`.compiled` — the numba kernels of the single joint (``"rk4-compiled"``,
  ``"rk4-zoh-compiled"``, ``"dopri-compiled"``, ``"dop853-compiled"``);
* :mod:`.arm` — the numba kernels of the elastic-joint arm (``"arm-compiled"``,
  ``"arm-compiled-rk4"``: planar2 closed form and URDF serial chains);
* :mod:`.digital` — ``"digital"``: the single joint's sampled loop with the controller's
  measurement/actuation chain and the plant's motor friction (what the others refuse).
"""

from flexjoint.simulation.backends import (  # noqa: F401
    arm,
    compiled,
    digital,
    numpy_fixed,
    scipy_ivp,
)
