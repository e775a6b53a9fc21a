"""``flexjoint app``: an interactive Panel (HoloViz) app for the flexible joint.

Tune a plan (HOTP, quintic, cubic, flatness, shaped), a controller and its gains, the plant
(± mismatch), a disturbance and the initial condition, and see the joint respond. The
numbers shown are those of ``flexjoint track`` (same library calls).

- :func:`create` returns the servable Panel object (also renders in Jupyter).
- :mod:`flexjoint.app.model` is the Panel-free model layer (settings -> numbers, TOML export).

Needs the optional extra: ``pip install "flexjoint[app]"``.
"""

from __future__ import annotations

from typing import Any

from flexjoint.errors import FlexjointError

__all__ = ["create", "serve", "MissingDependencyError", "INSTALL_HINT"]

INSTALL_HINT = 'pip install "flexjoint[app]"'


class MissingDependencyError(FlexjointError, ImportError):
    """An optional dependency of the app is not installed (the message names the fix)."""


def _require_panel():
    try:
        import panel  # noqa: F401
    except ImportError as exc:
        raise MissingDependencyError(
            f"the interactive app needs Panel ({exc.name or 'panel'} is not installed); "
            f"install it with: {INSTALL_HINT}") from None


def create(settings: dict[str, Any] | None = None, *, sync_url: bool = True):
    """The app as a Panel layout (servable; renders in Jupyter after ``pn.extension()``).

    Parameters
    ----------
    settings : dict, optional
        Initial settings, field -> value (see :data:`flexjoint.app.model.FIELDS`; angles in
        degrees). Defaults: the paper's section 4.2, Case 1, T_s = 1 s.
    sync_url : bool
        When served, mirror the settings in the URL query so a link reproduces the view.
    """
    _require_panel()
    from flexjoint.app.ui import create as _create

    return _create(settings, sync_url=sync_url)


def serve(port: int = 5006, host: str = "127.0.0.1", *, show: bool = True,
          **kwargs):
    """Serve the app (blocking) on ``host:port``; one session per browser tab."""
    _require_panel()
    import panel as pn

    pn.extension()
    from flexjoint.app.model import evaluate

    evaluate({})  # compile the numba kernels before the first page is served
    origins = [f"{host}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
    return pn.serve({"/": create}, port=port,
                    address=host, show=show, websocket_origin=origins,
                    title="flexjoint app", threaded=False, **kwargs)
