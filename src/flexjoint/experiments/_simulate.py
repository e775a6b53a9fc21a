"""How the paper's experiments call :func:`flexjoint.simulate`: the integrator names the
controller model (the convention they were written in, kept so their numbers stay)."""

from __future__ import annotations

__all__ = ["simulate_model"]


def simulate_model(plant, controller, reference, t_span=(0.0, 5.0), *, method: str | None = None,
                   solver: str | None = None, dt: float | None = None, **kw):
    """:func:`flexjoint.simulate` with the controller model the integrator names, as the
    reproduction has always run it: ``"rk4-zoh"``/``"rk4-zoh-compiled"`` a digital
    controller sampled every ``dt`` (``sample_time=dt``, zero-order hold), every other backend
    the continuous loop (``sample_time=0``)."""
    from flexjoint.simulation import simulate

    name = method or solver or "auto"
    ts = float(dt) if ("zoh" in name and dt is not None) else 0.0
    if isinstance(controller, (list, tuple)):
        controller = [c.with_sample_time(ts) for c in controller]
    else:
        controller = controller.with_sample_time(ts)
    return simulate(plant, controller, reference, t_span, solver=name, dt=dt, **kw)
