"""The README's and the docs' hero figure: Fig. 11 exactly as ``flexjoint reproduce`` draws it.

``python -m flexjoint.presentation.hero docs/img`` regenerates ``fig11_tracking.png``
and ``fig11_tracking.json`` (samples of the data behind the picture and the picture's
hash). ``tests/test_readme.py`` recomputes the data (the four tracking scenarios of the
full reproduction, a few seconds on the compiled kernels) and fails if the committed
samples or picture are stale; the fix is this command.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["HERO_KEY", "hero_figure_data", "data_fingerprint", "render", "write"]

#: the reproduction figure the README shows
HERO_KEY = "fig11_tracking"
_FIGURE = "fig11_track_eta15_ts1"


def hero_figure_data():
    """The :class:`FigureData` of Fig. 11 with the full reproduction's settings."""
    from flexjoint.experiments.reproduction._context import BuildContext
    from flexjoint.experiments.reproduction.config import ReproductionConfig, backend_for
    from flexjoint.experiments.reproduction.tracking import build_tracking_figure
    from flexjoint.models.params import JointParams

    cfg = ReproductionConfig()
    ctx = BuildContext(cfg, JointParams.paper(), backend_for(cfg.method, True),
                       lambda stage, frac: None)
    return build_tracking_figure(ctx, _FIGURE)


#: the columns the fingerprint keeps (smooth signals; the chattering ones would make a
#: byte comparison depend on the last bits of the arithmetic)
_COLUMNS = ("reference_deg", "theta_deg_fixed", "E_deg_fixed", "e1_deg_fixed",
            "tau_Nm_fixed", "s_rad_s_fixed", "theta_deg_finite", "E_deg_finite",
            "e1_deg_finite")


def data_fingerprint(fd, n: int = 121) -> dict[str, list[float]]:
    """``n`` evenly spaced samples of the figure's smooth columns (and the time): what a
    test compares, with a tolerance, to tell whether the committed picture is current."""
    cols = fd.tables[""]
    t = np.asarray(cols["t_s"], dtype=float)
    idx = np.unique(np.linspace(0, t.size - 1, n).round().astype(int))
    out = {"t_s": [float(f"{v:.9g}") for v in t[idx]]}
    for name in _COLUMNS:
        col = np.asarray(cols[name], dtype=float)
        out[name] = [float(f"{v:.9g}") for v in col[idx]]
    return out


def render(fd) -> bytes:
    """The PNG bytes of the figure (``make_figure`` + ``figure_bytes``, as reproduce)."""
    from flexjoint.presentation.plotting.paper import figure_bytes, make_figure

    return figure_bytes(make_figure(fd), "png")


def write(folder: Path) -> dict:
    """Write ``fig11_tracking.png`` and its fingerprint ``fig11_tracking.json``."""
    import matplotlib

    folder = Path(folder)
    fd = hero_figure_data()
    png = render(fd)
    (folder / f"{HERO_KEY}.png").write_bytes(png)
    import platform

    meta = {"figure": _FIGURE, "command": "python -m flexjoint.presentation.hero docs/img",
            "png_sha256": hashlib.sha256(png).hexdigest(), "png_bytes": len(png),
            "matplotlib": matplotlib.__version__, "machine": platform.machine(),
            "samples": data_fingerprint(fd)}
    (folder / f"{HERO_KEY}.json").write_text(json.dumps(meta) + "\n")
    return meta


if __name__ == "__main__":  # pragma: no cover - a maintenance command
    print(json.dumps(write(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img")), indent=1))
