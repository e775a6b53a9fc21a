"""Whether a problem needs the ``"digital"`` backend (a hook of every other backend).

A controller with a non-ideal :class:`~flexjoint.control.interface.DigitalInterface` or a
plant with :mod:`friction <flexjoint.models.friction>` is modelled by
:mod:`flexjoint.simulation.backends.digital` only; every other backend's ``supports()``
returns :func:`needs_digital`'s reason, so ``solver="auto"`` picks the digital one and an
explicit other solver is refused by name instead of silently ignoring the effect.
"""

from __future__ import annotations

__all__ = ["needs_digital"]


def needs_digital(problem) -> str | None:
    """None when the problem has the ideal chain and no friction, else the reason."""
    from flexjoint.models.friction import plant_friction

    for c in problem.controllers:
        iface = getattr(c, "interface", None)
        if iface is not None and not iface.is_ideal:
            return (f"the controller's digital interface ({iface.describe()}) is modelled "
                    "by solver='digital' only (solver='auto' picks it)")
    plants = getattr(problem, "plants", ()) or (getattr(problem, "plant", None),)
    if getattr(plants, "friction", "") is None:     # a JointParamsBatch: no friction
        return None
    if any(plant_friction(p) is not None for p in plants):
        return ("the plant's motor friction is modelled by solver='digital' only "
                "(solver='auto' picks it)")
    return None
