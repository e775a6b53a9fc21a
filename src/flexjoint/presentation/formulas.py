"""Math in one way for the report, the figures and the docs: matplotlib's mathtext.

Chosen by screenshot in headless Chromium (issue 24): MathML from latex2mathml drew
``\\left( ... \\right)^2`` with unstretched parentheses and detached primes and squares
unless the reader has an OpenType math font; mathtext renders every formula to glyph
outlines on the server, so the page shows the same formula in every browser and needs
no font, and the figures (matplotlib) already use the same engine for their labels.

Three entry points:

* :func:`prose_pieces` splits plain text into text and formulas: the ASCII and Unicode
  notation of the package's prose (``T_s``, ``f_e1``, ``p_id^k``, ``rad^(1−α)``, ``ε6``,
  ``η0``, ``e1``) becomes LaTeX; code identifiers (``time_bounds``, ``rest_at_zero``)
  stay text;
* :func:`label` returns a matplotlib label with those formulas in ``$...$``;
* :class:`SvgMath` renders LaTeX to inline SVG: each distinct formula once as an SVG
  ``<symbol>`` (:meth:`SvgMath.defs`), each use a small ``<svg><use/></svg>`` sized in
  ``em`` and aligned on the text's baseline (:meth:`SvgMath.inline`).
"""

from __future__ import annotations

import functools
import html
import re

__all__ = ["prose_pieces", "to_latex", "label", "mathify", "SvgMath"]

_GREEK = {"α": r"\alpha", "β": r"\beta", "γ": r"\gamma", "δ": r"\delta", "ε": r"\varepsilon",
          "ζ": r"\zeta", "η": r"\eta", "θ": r"\theta", "ϑ": r"\vartheta", "ι": r"\iota",
          "κ": r"\kappa", "λ": r"\lambda", "μ": r"\mu", "ν": r"\nu", "ξ": r"\xi",
          "π": r"\pi", "ρ": r"\rho", "σ": r"\sigma", "τ": r"\tau", "φ": r"\varphi",
          "χ": r"\chi", "ψ": r"\psi", "ω": r"\omega", "Δ": r"\Delta", "Ω": r"\Omega",
          "Φ": r"\Phi", "Ψ": r"\Psi", "Σ": r"\Sigma", "Γ": r"\Gamma", "Λ": r"\Lambda"}
_SUPERS = {"⁰": "0", "¹": "1", "²": "2", "³": "3", "⁴": "4", "⁵": "5", "⁶": "6", "⁷": "7",
           "⁸": "8", "⁹": "9", "⁻": "-", "⁺": "+"}
_SUBS = {"₀": "0", "₁": "1", "₂": "2", "₃": "3", "₄": "4", "₅": "5", "₆": "6", "₇": "7",
         "₈": "8", "₉": "9"}
_GREEK_CHARS = "".join(_GREEK)
# a word of the prose: letters, digits, underscores, Unicode super/subscripts, primes, ^
_WORD = re.compile(r"[\w′^" + "".join(_SUPERS) + "".join(_SUBS) + r"]+")
# e1, e2, ε6, η0, ηf, κ1, ε1 .. : the paper's indexed symbols written without underscore
_INDEXED = re.compile(r"^(e[12]|[εηκμξλ][0-9]|ηf|εi)$")
_POWER_PAREN = re.compile(r"([\w′]*)\^\(([^()]{1,12})\)")


def _ascii_letters(seg: str) -> int:
    return sum(ch.isascii() and ch.isalpha() for ch in seg)


def _is_formula(word: str) -> bool:
    if _INDEXED.match(word):
        return True
    if "_" not in word and "^" not in word:
        return False
    if word.startswith("_") or word.endswith("_") or "__" in word:
        return False
    segs = re.split(r"[_^]", word)
    counts = [_ascii_letters(s) for s in segs]
    if any(c > 3 for c in counts) or sum(c == 3 for c in counts) > 1:
        return False
    first = segs[0].rstrip("′" + "".join(_SUPERS))
    if not first or first[-1].isdigit():       # x86_64, figs_3_4
        return False
    return not all(s.isdigit() for s in segs[1:])


def _symbol(ch: str) -> str:
    return _GREEK.get(ch, ch)


def to_latex(word: str) -> str:
    """LaTeX of one formula word (``T_s`` -> ``T_{s}``, ``t_f⁴ω⁴`` ->
    ``t_{f}^{4}\\omega^{4}``, ``ε6`` -> ``\\varepsilon_{6}``)."""
    m = _INDEXED.match(word)
    if m:
        return f"{_symbol(word[0])}_{{{word[1:]}}}"
    out, i, n = [], 0, len(word)
    while i < n:
        ch = word[i]
        if ch in "_^":
            j = i + 1
            if ch == "_":   # subscript: ASCII letters/digits, at most 3 (t_f⁴ω⁴: 'f')
                while j < n and j - i <= 3 and ((word[j].isascii() and word[j].isalnum())
                                                or (j == i + 1 and word[j] in _GREEK_CHARS)):
                    j += 1
            else:
                while j < n and (word[j].isalnum() or word[j] in _GREEK_CHARS):
                    j += 1
            body = "".join(_symbol(c) + (" " if c in _GREEK else "") for c in word[i + 1:j])
            out.append(f"{ch}{{{body.strip()}}}")
            i = j
            continue
        if ch in _SUPERS:
            j = i
            while j < n and word[j] in _SUPERS:
                j += 1
            out.append("^{" + "".join(_SUPERS[c] for c in word[i:j]) + "}")
            i = j
            continue
        if ch in _SUBS:
            j = i
            while j < n and word[j] in _SUBS:
                j += 1
            out.append("_{" + "".join(_SUBS[c] for c in word[i:j]) + "}")
            i = j
            continue
        if ch == "′":
            out.append("'")
        elif ch in _GREEK:
            out.append(_GREEK[ch] + " ")
        elif ch.isascii() and ch.isalpha() and i + 1 < n and word[i + 1].isalpha() \
                and word[i + 1].isascii() and _ascii_letters(word.split("_")[0]) >= 3 \
                and not out:
            # an operator name such as 'sgn' or 'rad' before the index: upright
            j = i
            while j < n and word[j].isascii() and word[j].isalpha():
                j += 1
            out.append(r"\mathrm{" + word[i:j] + "}")
            i = j
            continue
        else:
            out.append(ch)
        i += 1
    return "".join(out).replace(" _", "_").replace(" ^", "^").strip()


def prose_pieces(text: str) -> list[tuple[bool, str]]:
    """``text`` as ``(is_formula, piece)`` pairs: formulas as LaTeX, the rest verbatim.

    ``x^(a)`` and ``x^{a}`` become ``x^{a}``; words with an index (``T_s``, ``J_m``,
    ``p_id^k``, ``2T_sα_s``) or the paper's indexed symbols (``e1``, ``ε6``, ``η0``,
    ``ηf``) become formulas; identifiers with longer parts (``time_bounds``,
    ``figures_and_csv_s``) stay text."""
    out: list[tuple[bool, str]] = []
    pos = 0
    text = _POWER_PAREN.sub(lambda m: f"{m.group(1)}^{{{m.group(2)}}}", text)
    pattern = re.compile(r"(\w)\u0303|([\w′]*)\^\{([^{}]{1,24})\}|" + _WORD.pattern)
    for m in pattern.finditer(text):
        word = m.group(0)
        if m.group(1) is not None:      # ϑ̃ (combining tilde): mathtext drops the accent
            latex = r"\tilde{" + _symbol(m.group(1)) + "}"
        elif m.group(2) is not None:      # x^{...}: the base may itself carry an index
            base = m.group(2)
            exp = m.group(3)
            b = "{}" if not base else to_latex(base) if _is_formula(base) else (
                r"\mathrm{" + base + "}" if base.isascii() and len(base) > 1
                else "".join(_symbol(c) for c in base))
            e = "".join(_symbol(c) + (" " if c in _GREEK else "") for c in exp)
            e = e.replace("−", "-").strip()
            latex = f"{b}^{{{e}}}"
        elif _is_formula(word):
            latex = to_latex(word)
        elif word.startswith("^") and len(word) > 1:    # |L(0)|^μ: the power alone
            latex = "{}^{" + "".join(_symbol(c) + (" " if c in _GREEK else "")
                                     for c in word[1:]).strip() + "}"
        else:
            continue
        if m.start() > pos:
            out.append((False, text[pos:m.start()]))
        out.append((True, latex))
        pos = m.end()
    if pos < len(text):
        out.append((False, text[pos:]))
    return out


def label(text: str) -> str:
    """A matplotlib label: the formulas of ``text`` as mathtext (``$T_{s}$``)."""
    if "$" in text:       # already mathtext (or a literal dollar): leave it
        return text
    return "".join(f"${p}$" if is_math else p for is_math, p in prose_pieces(text))


@functools.lru_cache(maxsize=4096)
def _outline(latex: str, size: float) -> tuple[str, float, float, float]:
    """SVG path data, width, height and depth [px at ``size`` px] of ``latex``."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    conv = TextToPath()
    prop = FontProperties(family="DejaVu Sans", size=size)
    s = f"${latex}$"
    w, h, d = conv.get_text_width_height_descent(s, prop, ismath=True)
    verts, codes = conv.get_text_path(prop, s, ismath=True)
    scale = size / conv.FONT_SCALE      # the outlines come at FONT_SCALE points
    verts = [(x * scale, y * scale) for x, y in verts]
    parts, k = [], 0
    ops = {1: "M", 2: "L", 3: "Q", 4: "C"}
    npts = {1: 1, 2: 1, 3: 2, 4: 3, 79: 1}
    while k < len(codes):
        c = int(codes[k])
        m = npts.get(c, 1)
        if c == 79:     # CLOSEPOLY
            parts.append("Z")
        else:
            pts = verts[k:k + m]
            parts.append(ops.get(c, "L") + " ".join(
                f"{x:.2f} {h - d - y:.2f}" for x, y in pts))
        k += m
    return "".join(parts), float(w), float(h), float(d)


class SvgMath:
    """LaTeX -> inline SVG, each distinct formula stored once (``<symbol>``)."""

    #: rendering size [px]; the inline SVG is sized in em, so it follows the text
    SIZE = 20.0

    def __init__(self, prefix: str = "m") -> None:
        self.prefix = prefix
        self._ids: dict[str, str] = {}
        self._symbols: list[str] = []

    def _id(self, latex: str) -> tuple[str, float, float, float] | None:
        try:
            d, w, h, dp = _outline(latex, self.SIZE)
        except Exception:  # noqa: BLE001 - mathtext rejects it: the caller shows the source
            return None
        if latex not in self._ids:
            sid = f"{self.prefix}{len(self._ids)}"
            self._ids[latex] = sid
            self._symbols.append(f'<symbol id="{sid}" viewBox="0 0 {w:.2f} {h:.2f}">'
                                 f'<path d="{d}"/></symbol>')
        return self._ids[latex], w, h, dp

    def inline(self, latex: str, *, display: bool = False) -> str:
        """One use of ``latex``: an ``<svg>`` (role img, the LaTeX as its label)."""
        got = self._id(latex)
        if got is None:
            return f"<code>{html.escape(latex)}</code>"
        sid, w, h, dp = got
        scale = 1.25 if display else 1.0
        em = self.SIZE / scale
        cls = "mathd" if display else "math"
        svg = (f'<svg class="{cls}" role="img" aria-label="{html.escape(latex)}" '
               f'width="{w / em:.3f}em" height="{h / em:.3f}em" '
               f'style="vertical-align:{-dp / em:.3f}em"><use href="#{sid}"/></svg>')
        return f'<span class="mathblock">{svg}</span>' if display else svg

    def prose(self, text: str) -> str:
        """Escape ``text`` and render its formulas (:func:`prose_pieces`)."""
        return "".join(self.inline(p) if is_math else html.escape(p, quote=False)
                       for is_math, p in prose_pieces(str(text)))

    def defs(self) -> str:
        """The hidden ``<svg>`` holding every formula used so far (put it in the page)."""
        return ('<svg class="mathdefs" aria-hidden="true" width="0" height="0" '
                'style="position:absolute">' + "".join(self._symbols) + "</svg>")


def mathify(fig) -> None:
    """Turn the notation of every title, axis label, legend entry and note of ``fig``
    into mathtext (:func:`label`), so figures and the report write math the same way."""
    texts = [fig._suptitle] if getattr(fig, "_suptitle", None) is not None else []
    texts += list(fig.texts)
    for leg in fig.legends:
        texts += leg.get_texts()
    stack = list(fig.axes)
    while stack:
        ax = stack.pop()
        stack.extend(getattr(ax, "child_axes", []))
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        texts += list(ax.texts)
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    for t in texts:
        s = t.get_text()
        if s and "$" not in s:
            new = label(s)
            if new != s:
                t.set_text(new)
