"""Figures as the report embeds them (PNG bytes, compact palette PNG, base64 text); shared by
:mod:`flexjoint.presentation.report` and its section modules."""

from __future__ import annotations

import base64
import io


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    from flexjoint.presentation.formulas import mathify

    mathify(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _compact_png(png: bytes) -> bytes:
    """The same picture as a 256-colour palette PNG (about a third of the bytes: the
    figures are flat colours and anti-aliased lines); the pixel size, ≈ the page's
    940 px column at 110 dpi, is unchanged."""
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    q = im.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    # zlib level 6: half the CPU of ``optimize=True`` (level 9) for ~8 % more bytes
    q.save(buf, format="PNG", compress_level=6)
    out = buf.getvalue()
    return out if len(out) < len(png) else png


def embedded_png(png: bytes) -> str:
    """A figure's PNG as the page embeds it: compact palette PNG, base64 text."""
    return base64.b64encode(_compact_png(png)).decode("ascii")

