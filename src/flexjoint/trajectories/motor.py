"""The gravity-compensated motor command of eq. 18."""

from __future__ import annotations

import numpy as np

from flexjoint.errors import InvalidTypeError, check_array
from flexjoint.models.params import JointParams

__all__ = ["gravity_compensated_motor_angle"]


def gravity_compensated_motor_angle(theta_tilde, eta, params: JointParams) -> np.ndarray:
    """Motor angle ``ϑ = ϑ̃ + (Mgl/K) sin η`` (eq. 18) [rad].

    With this command the link equation of eq. 1, ``J_l η̈ + K(η − ϑ) = −Mgl sin η``,
    becomes exactly the linear eq. 17, ``η̈ = ω²(ϑ̃ − η)``: the gravity torque is cancelled
    through the spring. ``eta`` is the *actual* link angle (the printed eq. 18 writes the
    plan as a polynomial in ``ω = t/t_f``; that ω is not the joint frequency, see the errata).

    Parameters
    ----------
    theta_tilde : array_like
        Planned (gravity-free) motor angle ϑ̃ of eq. 19 [rad].
    eta : array_like
        Link angle η [rad]; broadcasts against ``theta_tilde``.
    params : JointParams
        Supplies ``Mgl`` [N·m] and ``K`` [N·m/rad].

    Returns
    -------
    ndarray
        ϑ [rad], shape ``broadcast(theta_tilde, eta)``.

    Raises
    ------
    InvalidTypeError
        ``params`` is not a :class:`JointParams`.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> p = fj.JointParams.paper()                    # Mgl/K = 10/120
    >>> float(fj.gravity_compensated_motor_angle(0.5, math.pi / 2, p))   # rad
    0.5833333333333334
    """
    if not isinstance(params, JointParams):
        raise InvalidTypeError(
            f"params must be a JointParams, got {type(params).__name__}; "
            "use flexjoint.JointParams.paper()"
        )
    theta_tilde = check_array("theta_tilde", theta_tilde)
    eta = check_array("eta", eta)
    from flexjoint.models.plant import FlexibleJoint

    # eq. 18 in its one place (the plant): the static joint deflection K⁻¹ g(η), plus the plan
    return theta_tilde + FlexibleJoint(params).static_deflection(eta)
