"""The command gallery: every ``flexjoint`` command run at build time, with its output.

:func:`write_command_pages` runs each command of :data:`COMMANDS` in a fresh process (in a
temporary folder), and writes ``commands/index.md`` with the command line, what it printed
and the figure it wrote. A command that fails fails the build (its stderr is in the
error), so the gallery cannot show output the current code does not produce.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (command, what it gives, argv after ``flexjoint`` with {tmp} for the scratch folder,
#:  figure written (relative to {tmp}) or None, the figure's caption)
COMMANDS: tuple = (
    ("reproduce", "The paper's simulation figures (Figs. 3-12), their CSV data, the claims "
     "table (paper value, flexjoint value, verdict), summary.json and a self-contained "
     "report.html. `--quick` (shown here) uses a coarser step, a 5 s horizon and 15 PSO "
     "iterations; without it the run is the full reproduction.",
     ["reproduce", "--quick", "--out", "{tmp}/reproduction"],
     "reproduction/fig11_track_eta15_ts1.png",
     "Fig. 11 of this quick run: fixed-time vs finite-time NTSMC."),
    ("vibration", "The residual vibration of a rest-to-rest motor plan from the closed form "
     "(eq. 45, corrected): the paper's HOTP by default.",
     ["vibration"], None, ""),
    ("optimize", "The PSO of the HOTP residual over (ε6, t_f), seeded, against the paper's "
     "optimum.", ["optimize"], None, ""),
    ("track", "One closed-loop run: the fixed-time NTSMC (default) or the finite-time / "
     "PD + feed-forward law tracking the HOTP on the sampled 2 kHz controller; metrics and, "
     "with `--plot`, the figure.",
     ["track", "--plot", "{tmp}/track.png"], "track.png", "The run of `flexjoint track`."),
    ("compare", "Every motor planner on the same move: residual, ±10 % frequency "
     "sensitivity, peak torque, and the shortest duration under a torque budget; `--out` "
     "writes the table and figures.",
     ["compare", "--out", "{tmp}/compare"], "compare/sensitivity.png",
     "Residual versus frequency error per planner (`compare --out`)."),
    ("montecarlo", "The closed loop under parameter spread and disturbances: percentiles of "
     "residual, convergence time, peak torque and error per controller, and histograms.",
     ["montecarlo", "--samples", "200", "--out", "{tmp}/montecarlo"],
     "montecarlo/histograms.png", "Histograms of a 200-sample Monte Carlo."),
    ("sweep", "`track` (or `arm track`) over a grid or random design of its options; one "
     "row per run to Parquet, a summary and figures; seeded, resumable, local or Dask.",
     ["sweep", "--grid", "K=80:160:5", "--out", "{tmp}/sweep", "--quiet"], None, ""),
    ("arm info", "A multi-link elastic-joint arm (planar2, UR5, URDF): mass matrix, gravity, "
     "static motor angles, held-motor and closed-loop mode frequencies, controller gains.",
     ["arm", "info"], None, ""),
    ("arm track", "A closed-loop move of an arm on the compiled arm backend (here planar2 "
     "to (60, -30) deg with the fixed-time NTSMC per joint).",
     ["arm", "track", "--goal", "60", "-30", "--plot", "{tmp}/arm_track.png"],
     "arm_track.png", "planar2 joint angles, deflections and torques (`arm track --plot`)."),
    ("arm gains", "The gains each arm loop would use and the joint-stiffness interval it "
     "is stable over along the move (pd-feedforward linearised, fixed-time simulated).",
     ["arm", "gains"], None, ""),
    ("digital", "What the §4.2 loop needs on a drive: sample rate × computation delay × "
     "encoder resolution × sensing × friction against the continuous loop (here one point "
     "of the grid: 2 kHz, no delay, 17-bit encoder, full state, no friction).",
     ["digital", "--rates", "2", "--delays", "0", "--bits", "17", "--sensing", "full",
      "--friction", "off", "--scenario", "single", "--out", "{tmp}/digital"], None, ""),
    ("export-c", "The fixed-time, finite-time or PD + feed-forward law as C99 for a drive, "
     "with a test harness (`--no-benchmark`: do not compile and time it).",
     ["export-c", "--out", "{tmp}/c", "--no-benchmark"], None, ""),
)


def _run(argv: list[str], tmp: Path, env: dict) -> tuple[str, float]:
    args = [a.replace("{tmp}", str(tmp)) for a in argv]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "flexjoint", *args], cwd=tmp, env=env,
                          capture_output=True, text=True, timeout=900)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"command gallery: 'flexjoint {' '.join(argv)}' exited "
                           f"{proc.returncode}: {proc.stderr.strip()[-2000:]}")
    return proc.stdout.replace(str(tmp), "OUT"), seconds


def write_command_pages(docs: Path, src: Path | None = None) -> Path:
    """Run every command of :data:`COMMANDS` and write ``docs/commands/index.md`` (and the
    figures beside it); returns the page's path."""
    out = docs / "commands"
    out.mkdir(exist_ok=True)
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="100")
    if src is not None:  # document this tree, as conf.py does
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(src),
                                                          env.get("PYTHONPATH", "")]))
    lines = ["# Command gallery", "",
             "Every `flexjoint` command, run when this site was built, with what it printed",
             "(folders shown as `OUT`) and the figure it wrote. `flexjoint COMMAND --help` lists",
             "every option; `flexjoint app` (the interactive browser app) is shown on the",
             "[app page](../app.md); `flexjoint arm compare` (every arm planner judged in",
             "closed and open loop, minutes per move) with its recorded tables on the",
             "[vibration-free arm motion page](../arm-vibration.md).", ""]
    with tempfile.TemporaryDirectory(prefix="flexjoint-docs-") as d:
        tmp = Path(d)
        for name, what, argv, figure, caption in COMMANDS:
            stdout, seconds = _run(argv, tmp, env)
            lines += [f"## `flexjoint {name}`", "", what, "", "```bash",
                      "flexjoint " + " ".join(a.replace("{tmp}", "OUT") for a in argv), "```",
                      ""]
            text = stdout.rstrip() or "(nothing on stdout: it wrote its files)"
            lines += ["```text", text, "```", "",
                      f"*{seconds:.1f} s on the machine that built this page.*", ""]
            if figure:
                png = out / (name.replace(" ", "-") + ".png")
                shutil.copyfile(tmp / figure, png)
                lines += [f"```{{image}} {png.name}", f":alt: {caption}", ":width: 90%", "```",
                          "", f"*{caption}*", ""]
    page = out / "index.md"
    page.write_text("\n".join(lines), encoding="utf-8")
    return page
