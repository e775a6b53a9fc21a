"""The report's "What a drive needs" section: the digital study in its fast form, computed
live by ``flexjoint reproduce`` (:func:`flexjoint.experiments.digital.digital_summary`).

:func:`digital_section` turns the summary into a section of
:func:`flexjoint.presentation.report.beyond_studies`: what was run, the one-line answers
(for the tested combinations), one table of the runs and a figure per scenario, and the
command of the full grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["digital_section"]

_TITLE = "What a drive needs: rate, delay, encoders, observer, friction (fast form)"


def _v(x, fmt: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    return format(x, fmt)


def _answer(line: str, scenario: str) -> str:
    """The study's answer without its repeated scenario prefix."""
    return line[len(scenario) + 2:] if line.startswith(scenario + ", ") else line


def digital_section(d: Mapping[str, Any]) -> dict[str, Any]:
    """The section dict (id, title, paragraphs, table, figures) of a ``digital_summary``."""
    sid = "beyond-digital"
    if "error" in d:
        return {"id": sid, "title": _TITLE, "paragraphs": [f"Not available: {d['error']}"],
                "table": None, "figures": []}
    from flexjoint.experiments.digital import study_from_dict
    from flexjoint.presentation.plotting.digital import digital_axis_figure
    from flexjoint.presentation.report import _b64, _png

    single, planar2 = d["single"], d["planar2"]
    g1, g2 = d["grids"]["single"], d["grids"]["planar2"]

    def grid_txt(g):
        return (f"{', '.join(f'{r / 1e3:g}' for r in g['rate_hz'])} kHz × "
                f"{', '.join(map(str, g['delay']))}-sample delay × "
                f"{', '.join(map(str, g['bits']))}"
                f"-bit encoders × sensing {' / '.join(g['sensing'])} × friction "
                f"{' / '.join(g['friction'])}")

    def secs(key):
        t = (d.get("seconds") or {}).get(key)
        return "" if t is None else f", {t:.1f} s"

    n1, n2 = len(single["rows"]), len(planar2["rows"])
    c1 = single["continuous"]
    paras = [
        "The paper's laws run on a drive: sampled, a sample of computation delay, quantised "
        "encoders with rates by backward difference, only the motor encoder with a "
        "link-state observer, unmodelled motor friction. Each run is flexjoint.simulate "
        "(the digital backend) reduced to the metrics of flexjoint.simulation.reduce; a run "
        "passes when it does not diverge and its convergence time, residual vibration and "
        "peak torque stay within 10 % of the continuous loop's (or an absolute floor where "
        "that is ~0). This is the study's fast form, computed now: "
        f"§4.2 single joint {grid_txt(g1)} ({n1} runs{secs('single')}) and "
        f"the planar2 move {grid_txt(g2)} ({n2} runs{secs('planar2')}). "
        f"Continuous §4.2 loop: convergence {_v(c1['convergence_time_s'], '.4g')} s, "
        f"residual {_v(c1['residual_rad'], '.4g')} rad, peak torque "
        f"{_v(c1['peak_torque_Nm'], '.4g')} N·m.",
        "The answers, for the tested combinations only (the full grid can move them):",
    ]
    for st in (single, planar2):
        scen = st["settings"]["scenario"]
        paras.append(f"In the scenario {scen}:")
        paras.extend(f"• {_answer(a, scen)}." for a in st["answers"])
    paras.append(f"The full grid (0.5-10 kHz × 0-2 samples of delay × 12-20 bit × sensing × "
                 f"friction, 240 + 240 runs, about 42 s of CPU): run {d['full_command']}; "
                 "docs/digital.md explains the model and how to read the study.")
    head = ["scenario", "rate [kHz]", "delay", "bits", "sensing", "friction", "t_conv [s]",
            "residual [rad]", "peak τ [N·m]", "chattering [N·m]", "passes"]
    rows = []
    for name, st in (("§4.2", single), ("planar2", planar2)):
        for r in st["rows"]:
            rows.append([name, f"{r['rate_hz'] / 1e3:g}", str(r["delay"]), str(r["bits"]),
                         r["sensing"], r["friction"], _v(r["convergence_time_s"], ".4g"),
                         _v(r["residual_rad"], ".3g"), _v(r["peak_torque_Nm"], ".4g"),
                         _v(r["chattering_Nm"], ".3g"),
                         "diverged" if r["diverged"] else ("yes" if r["passes"] else "no")])
    figs = []
    for st, axis, base, cap in (
            (single, "rate_hz", {"bits": 17, "delay": 1, "friction": "off"},
             "§4.2 against the sample rate (17 bit where run, 1-sample delay, friction off), "
             "one line per sensing, the grey band the 10 % acceptance. Convergence, residual "
             "and peak torque stay in the band; the chattering (RMS torque step after t_f) "
             "grows with the rate under full sensing (the rate by difference of a quantised "
             "angle has noise Δ/T) and falls with the observer's estimate."),
            (planar2, "bits", {"rate_hz": 2000.0, "delay": 0, "friction": "off"},
             "planar2 at 2 kHz without delay, against the encoder resolution: the "
             "vibration-free move's residual must stay under the 1e-4 rad floor (grey)"
             + ("; the table has the 1-sample-delay rows, where no encoder brings it back."
                if 1 in g2["delay"] else "."))):
        fig = digital_axis_figure(study_from_dict(st), axis, figsize=(12, 3.4), baseline=base)
        if fig is not None:
            figs.append({"alt": f"digital study, {axis}", "b64": _b64(_png(fig)),
                         "caption": cap})
    return {"id": sid, "title": _TITLE, "paragraphs": paras,
            "table": {"head": head, "rows": rows}, "figures": figs}
