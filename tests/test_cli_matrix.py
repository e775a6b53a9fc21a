"""A matrix of bad command-line inputs: exit code 2, one line on stderr naming the problem.

Runs in-process through :func:`flexjoint.cli.main` (capsys). A row is skipped only when
its command or one of its options does not exist in :func:`flexjoint.cli.build_parser`
(a command not built yet in this checkout); the last test lists what ran.
Internal failures must give exit code 1 (traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import re

import pytest

import flexjoint.cli as cli
from flexjoint.errors import SimulationDivergedError

_TS_GT_TE = r"(--)?T_?s must be > (--)?T_?e"

# (id, argv, exit code, regex the single stderr line must match)
# Placeholders: {missing} a non-existent file, {dir} a directory, {badtoml} a TOML syntax
# error, {cfg:SECTION.KEY=VALUE} a config file with that one entry.
ROWS: list = [
    # ---- dispatcher
    ("no-command", [], 2, r"usage"),
    ("unknown-command", ["frobnicate"], 2, r"invalid choice: 'frobnicate'"),
    # ---- vibration
    ("vib-tf-zero", ["vibration", "--tf", "0"], 2,
     r"--tf must lie in \[0\.001, 10000\.0\] s, got 0\.0"),
    ("vib-tf-negative", ["vibration", "--tf", "-1"], 2, r"--tf must lie in .* got -1\.0"),
    ("vib-tf-nan", ["vibration", "--tf", "nan"], 2, r"--tf.*finite.*'nan'"),
    ("vib-tf-inf", ["vibration", "--tf", "inf"], 2, r"--tf.*finite.*'inf'"),
    ("vib-tf-text", ["vibration", "--tf", "abc"], 2, r"--tf.*number.*'abc'"),
    ("vib-unknown-trajectory", ["vibration", "--tf", "3", "--plan", "spline9"], 2,
     r"--plan must be one of .*hotp.*'spline9'"),
    ("vib-zero-move", ["vibration", "--tf", "3", "--start", "10", "--goal", "10"], 2,
     r"--start and --goal must differ"),
    ("vib-eps6-nan", ["vibration", "--tf", "3", "--eps6", "nan"], 2, r"--eps6.*finite"),
    ("vib-eps6-cubic", ["vibration", "--tf", "3", "--plan", "cubic", "--eps6", "0.1"], 2,
     r"--eps6 does not apply to --plan cubic \(only to hotp\)"),
    ("vib-start-nan", ["vibration", "--tf", "3", "--start", "nan"], 2, r"--start.*finite"),
    ("vib-unknown-option", ["vibration", "--tf", "3", "--tff", "3"], 2,
     r"unrecognized arguments: --tff"),
    ("vib-config-missing", ["vibration", "--tf", "3", "--config", "{missing}"], 2,
     r"config file .*missing\.toml.* not found"),
    ("vib-config-dir", ["vibration", "--tf", "3", "--config", "{dir}"], 2, r"is a directory"),
    ("vib-config-syntax", ["vibration", "--tf", "3", "--config", "{badtoml}"], 2,
     r"not valid TOML"),
    ("vib-config-unknown-key", ["vibration", "--config", "{cfg:trajectory.tff=3.0}"], 2,
     r"unknown key 'tff' in \[trajectory\]; did you mean 'tf'\?"),
    ("vib-config-tf-negative", ["vibration", "--config", "{cfg:trajectory.tf=-3.0}"], 2,
     r"\[trajectory\] tf must lie in \[0\.001"),
    ("vib-config-wrong-section", ["vibration", "--tf", "3", "--config",
                                  "{cfg:controller.Ts=1.0}"], 2, r"unknown key 'controller'"),
    # ---- optimize
    ("opt-eps6-bounds-reversed", ["optimize", "--eps6-bounds", "1", "0"], 2,
     r"--eps6-bounds must satisfy LO < HI, got LO=1\.0, HI=0\.0"),
    ("opt-eps6-bounds-empty", ["optimize", "--eps6-bounds", "0", "0"], 2, r"LO < HI"),
    ("opt-tf-bounds-reversed", ["optimize", "--tf-bounds", "5", "1"], 2,
     r"--tf-bounds must satisfy LO < HI"),
    ("opt-tf-bounds-zero", ["optimize", "--tf-bounds", "0", "5"], 2,
     r"--tf-bounds LO must be > 0"),
    ("opt-tf-bounds-nan", ["optimize", "--tf-bounds", "nan", "5"], 2, r"--tf-bounds.*finite"),
    ("opt-tf-bounds-one-value", ["optimize", "--tf-bounds", "5"], 2,
     r"--tf-bounds.*expected 2 arguments"),
    ("opt-particles-zero", ["optimize", "--particles", "0"], 2,
     r"particles must be an integer >= 1, got 0"),
    ("opt-particles-float", ["optimize", "--particles", "2.5"], 2, r"--particles.*'2\.5'"),
    ("opt-iterations-zero", ["optimize", "--iterations", "0"], 2,
     r"iterations must be an integer >= 1"),
    ("opt-iterations-negative", ["optimize", "--iterations", "-3"], 2, r"iterations"),
    ("opt-seed-negative", ["optimize", "--seed", "-1"], 2, r"--seed must be an integer >= 0"),
    ("opt-config-unknown-key", ["optimize", "--config", "{cfg:pso.particle=10}"], 2,
     r"unknown key 'particle' in \[pso\]; did you mean 'particles'\?"),
    ("opt-config-bounds-reversed", ["optimize", "--config", "{cfg:pso.tf_bounds=[5.0, 1.0]}"],
     2, r"tf_bounds must satisfy LO < HI"),
    ("opt-config-float-count", ["optimize", "--config", "{cfg:pso.iterations=10.5}"], 2,
     r"iterations must be an integer"),
    ("opt-config-missing", ["optimize", "--config", "{missing}"], 2, r"not found"),
    # ---- track (fixed-time / finite-time tracking)
    ("track-animate-suffix", ["track", "--animate", "run.avi"], 2, r"\.gif or \.mp4"),
    # ---- app (never starts a server: each row fails before listening)
    ("app-port-range", ["app", "--port", "70000"], 2, r"port must be in 0\.\.65535"),
    ("app-port-text", ["app", "--port", "x"], 2, r"--port.*integer port"),
    ("app-host-unknown", ["app", "--host", "no-such-host.invalid", "--no-browser"], 2,
     r"--host 'no-such-host\.invalid'.*cannot be resolved"),
    ("track-ts-le-te", ["track", "--Ts", "0.2", "--Te", "0.3"], 2, _TS_GT_TE),
    ("track-ts-eq-te", ["track", "--Ts", "0.3", "--Te", "0.3"], 2, _TS_GT_TE),
    ("track-dt-zero", ["track", "--dt", "0"], 2, r"dt"),
    ("track-dt-nan", ["track", "--dt", "nan"], 2, r"dt.*finite"),
    ("track-dt-too-big", ["track", "--dt", "100", "--duration", "1"], 2, r"dt"),
    ("track-duration-negative", ["track", "--duration", "-1"], 2, r"duration"),
    ("track-tf-zero", ["track", "--tf", "0"], 2, r"--tf must lie in"),
    ("track-start-nan", ["track", "--start", "nan"], 2, r"--start.*finite"),
    ("track-duration-le-tf", ["track", "--duration", "2"], 2, r"--duration must exceed --tf"),
    ("track-unknown-controller", ["track", "--controller", "sliding"], 2,
     r"(--controller|kind) must be one of .*fixed.time.*'sliding'"),
    ("track-unknown-method", ["track", "--method", "euler"], 2, r"--method must be one of"),
    ("track-config-alpha-one", ["track", "--config", "{cfg:controller.alpha=1.0}"], 2,
     r"\[controller\] alpha must lie in \(0\.0, 1\.0\)"),
    ("track-config-alpha-s-zero", ["track", "--config", "{cfg:controller.alpha_s=0.0}"], 2,
     r"alpha_s must lie in"),
    ("track-config-xi-negative", ["track", "--config", "{cfg:controller.xi=-0.5}"], 2,
     r"\[controller\] xi must lie in \[1e-06"),
    ("track-config-dt-nan", ["track", "--config", "{cfg:simulation.dt=nan}"], 2,
     r"dt must be finite"),
    ("track-config-method", ["track", "--config", "{cfg:simulation.method=\"euler\"}"], 2,
     r"\[simulation\] method must be one of .*'rk4-zoh'.*got 'euler'"),
    ("track-config-syntax", ["track", "--config", "{badtoml}"], 2, r"not valid TOML"),
    ("track-config-K-zero", ["track", "--config", "{cfg:plant.K=0.0}"], 2,
     r"\[plant\] K must lie in \(1e-06"),
    ("track-plot-unwritable", ["track", "--tf", "0.5", "--duration", "0.6", "--dt",
                                           "0.01", "--plot", "/proc/flexjoint-x.png"], 2,
                 r"--plot: cannot write into '/proc' .*writable folder"),
    ("track-save-under-file", ["track", "--tf", "0.5", "--duration", "0.6", "--dt",
                                           "0.01", "--save", "{file}/x.npz"], 2,
                 r"--save: .*a-file' is not a folder"),
    ("track-plot-is-dir", ["track", "--tf", "0.5", "--duration", "0.6", "--dt",
                                       "0.01", "--plot", "{pngdir}"], 2,
                 r"--plot: .*adir\.png' exists and is not a regular file"),
    # a legal but unstable step: a loud numerical failure (exit 1), naming time, quantity, fix
    # (the continuous loop, whose step is --dt; a sampled controller bounds it by its period)
    ("track-diverges",
     ["track", "--dt", "0.1", "--duration", "4", "--tf", "3", "--method", "rk4",
      "--sample-time", "0"], 1,
     # the driver's physical envelope (whatever the backend) names the quantity, the time
     # and the fix
     r"failed: the loop diverged: the joint's deflection .* exceeds the link envelope .* "
     r"at t=[0-9.]+ s; reduce dt"),
    # argparse quirk: '--opt=--' became an empty list (found by test_fuzz_cli)
    ("optimize-seed-dashdash", ["optimize", "--seed=--"], 2,
     r"argument --seed: expected one value, got '--'"),
    ("track-tf-dashdash", ["track", "--tf=--"], 2, r"argument --tf: expected one value"),
    ("track-config-unknown-key", ["track", "--config", "{cfg:controller.Tss=2.0}"], 2,
     r"unknown key 'Tss' in \[controller\]; did you mean 'Ts'\?"),
    ("track-config-ts-le-te", ["track", "--config", "{cfg:controller.Ts=0.1}"], 2,
     r"Ts must be > (\[controller\] )?Te"),
    ("track-config-missing", ["track", "--config", "{missing}"], 2, r"not found"),
    ("track-config-wrong-command", ["track", "--config", "{cfg:command=\"optimize\"}"], 2,
     r"configuration for command 'optimize', not 'track'"),
    # ---- compare / montecarlo
    ("compare-tf-zero", ["compare", "--tf", "0"], 2, r"--tf must lie in"),
    ("compare-tf-nan", ["compare", "--tf", "nan"], 2, r"--tf.*finite"),
    ("compare-seed-negative", ["compare", "--seed", "-1"], 2, r"--seed must be an integer >= 0"),
    ("compare-format", ["compare", "--format", "gif"], 2,
     r"--format must be one of 'png', 'svg', 'pdf', got 'gif'"),
    ("compare-out-is-file", ["compare", "--out", "{file}"], 2,
     r"--out .*not a (folder|directory)"),
    ("compare-config-missing", ["compare", "--config", "{missing}"], 2, r"not found"),
    ("mc-samples-zero", ["montecarlo", "--samples", "0"], 2, r"samples"),
    ("mc-samples-negative", ["montecarlo", "--samples", "-5"], 2, r"samples"),
    ("mc-samples-float", ["montecarlo", "--samples", "2.5"], 2, r"samples"),
    ("mc-seed-negative", ["montecarlo", "--seed", "-1"], 2, r"seed"),
    ("mc-config-unknown-key", ["montecarlo", "--config", "{cfg:montecarlo.sample=10}"], 2,
     r"unknown key 'sample' in \[montecarlo\]; did you mean 'samples'\?"),
    ("mc-config-missing", ["montecarlo", "--config", "{missing}"], 2, r"not found"),
    ("mc-resume-without-out", ["montecarlo", "--resume"], 2, r"--resume needs --out"),
    ("mc-spread-one", ["montecarlo", "--spread", "1"], 2, r"spread must lie in \[0\.0, 1\.0\)"),
    ("mc-dt-too-big", ["montecarlo", "--dt", "0.1"], 2, r"dt must lie in"),
    ("mc-chunk-size-zero", ["montecarlo", "--chunk-size", "0"], 2,
     r"chunk.size must be an integer >= 1"),
    ("mc-unknown-distribution", ["montecarlo", "--distribution", "cauchy"], 2,
     r"--distribution must be one of 'uniform', 'normal', got 'cauchy'"),
    ("mc-out-under-file", ["montecarlo", "--samples", "2", "--out", "{file}"], 2,
     r"(not a (directory|folder)|cannot be created)"),
    ("mc-config-perturb", ["montecarlo", "--config", "{cfg:montecarlo.perturb=[\"K\", \"Jl\"]}"],
     2, r"did you mean 'J_l'"),
    ("mc-config-wrong-command", ["montecarlo", "--config", "{cfg:command=\"track\"}"], 2,
     r"configuration for command 'track', not 'montecarlo'"),
    # ---- reproduce
    ("repro-format", ["reproduce", "--format", "gif"], 2, r"--format must be one of .*'gif'"),
    ("repro-seed-negative", ["reproduce", "--seed", "-1"], 2, r"--seed must be"),
    ("repro-link-length-zero", ["reproduce", "--link-length", "0"], 2,
     r"--link-length.*> 0"),
    ("repro-link-length-nan", ["reproduce", "--link-length", "nan"], 2,
     r"--link-length.*finite"),
    ("repro-out-is-file", ["reproduce", "--out", "{file}", "--quick", "--quiet"], 2,
     r"--out .* not a folder"),
    ("repro-config-missing", ["reproduce", "--config", "{missing}"], 2, r"not found"),
    ("repro-out-unwritable", ["reproduce", "--out", "/proc/flexjoint-out", "--quick", "--quiet"],
     2, r"--out .*cannot be created"),
]

RAN: list[str] = []
SKIPPED: list[str] = []


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _missing(argv: list[str]) -> str | None:
    """Why this row cannot run in this checkout (None if it can)."""
    if not argv:
        return None
    subs = _subparsers(cli.build_parser())
    if argv[0] not in subs:
        return None if argv[0] == "frobnicate" else f"command {argv[0]!r} not built"
    known = {s for a in subs[argv[0]]._actions for s in a.option_strings}
    for tok in argv[1:]:
        if tok.startswith("--"):
            opt = tok.split("=", 1)[0]
            if opt not in known and not re.fullmatch(r"--tff", opt):
                return f"option {opt} of {argv[0]!r} not built"
    return None


def _materialise(argv: list[str], tmp_path) -> list[str]:
    out = []
    for tok in argv:
        if tok == "{missing}":
            tok = str(tmp_path / "missing.toml")
        elif tok == "{dir}":
            tok = str(tmp_path)
        elif tok == "{pngdir}":  # a directory whose name looks like a figure file
            (tmp_path / "adir.png").mkdir()
            tok = str(tmp_path / "adir.png")
        elif tok.startswith("{file}"):
            f = tmp_path / "a-file"
            f.write_text("x")
            tok = str(f) + tok[len("{file}"):]
        elif tok == "{badtoml}":
            f = tmp_path / "bad.toml"
            f.write_text("[trajectory\ntf = 3\n")
            tok = str(f)
        elif tok.startswith("{cfg:"):
            entry = tok[5:-1]
            key, value = entry.split("=", 1)
            if "." in key:
                section, k = key.split(".", 1)
                text = f"[{section}]\n{k} = {value}\n"
            else:
                text = f"{key} = {value}\n"
            f = tmp_path / f"cfg-{len(out)}.toml"
            f.write_text(text)
            tok = str(f)
        out.append(tok)
    return out


def _row_id(row) -> str:
    return row.values[0] if hasattr(row, "values") else row[0]


#: rows of the slow tier (a DNS lookup, plots written before the error, > 3 s under load)
SLOW_ROWS = {"app-host-unknown", "track-plot-is-dir", "track-plot-unwritable",
             "vib-config-tf-negative"}


def _tiered(row):
    if _row_id(row) not in SLOW_ROWS:
        return row
    if hasattr(row, "values"):
        return pytest.param(*row.values, marks=[*row.marks, pytest.mark.slow], id=row.id)
    return pytest.param(*row, marks=pytest.mark.slow)


@pytest.mark.parametrize(("row_id", "argv", "code", "pattern"), [_tiered(r) for r in ROWS],
                         ids=[_row_id(r) for r in ROWS])
def test_bad_input(row_id, argv, code, pattern, tmp_path, capsys):
    why = _missing(argv)
    if why:
        SKIPPED.append(f"{row_id}: {why}")
        pytest.skip(why)
    try:
        rc = cli.main(_materialise(argv, tmp_path))
    except SystemExit as exc:  # argparse errors exit through parser.exit
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc == code, f"exit {rc}, stderr: {err!r}"
    assert "Traceback" not in err
    assert out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if argv:  # a bare 'flexjoint' prints the help (several lines) by design
        assert len(lines) == 1, f"expected one stderr line, got {lines!r}"
    assert re.search(pattern, err), f"{pattern!r} not in {err!r}"
    RAN.append(f"{row_id}: exit {rc}")


# ---------------------------------------------------------------- internal failures -> 1
def _boom(*args, **kwargs):
    raise RuntimeError("boom")


def _diverged(*args, **kwargs):
    raise SimulationDivergedError("state non-finite at t = 0.5 s", time=0.5, quantity="x")


@pytest.mark.parametrize("debug", [False, True])
def test_internal_error_exit_1(monkeypatch, capsys, debug):
    import flexjoint.analysis.vibration as vib

    monkeypatch.setattr(vib, "residual_vibration", _boom)
    argv = (["--debug"] if debug else []) + ["vibration", "--tf", "3"]
    assert cli.main(argv) == 1
    out, err = capsys.readouterr()
    assert "internal error: RuntimeError: boom" in err
    assert ("Traceback" in err) == debug
    if not debug:
        assert "--debug" in err and len(err.strip().splitlines()) == 1


def test_loud_numerical_failure_exit_1(monkeypatch, capsys):
    import flexjoint.analysis.vibration as vib

    monkeypatch.setattr(vib, "residual_vibration", _diverged)
    assert cli.main(["vibration", "--tf", "3"]) == 1
    err = capsys.readouterr().err
    assert "failed: state non-finite at t = 0.5 s" in err and "Traceback" not in err


def test_keyboard_interrupt_exit_130(monkeypatch, capsys):
    import flexjoint.analysis.vibration as vib

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(vib, "residual_vibration", interrupted)
    assert cli.main(["vibration", "--tf", "3"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_zz_matrix_summary():
    """Report which rows ran (``pytest -s`` shows it)."""
    print(f"\nCLI matrix: {len(RAN)} rows ran, {len(SKIPPED)} skipped")
    for r in RAN:
        print("  ran ", r)
    for s in SKIPPED:
        print("  skip", s)
    if RAN or SKIPPED:
        assert len(RAN) >= 20


@pytest.mark.parametrize(("exc", "code", "text"), [
    (PermissionError(13, "Permission denied", "/x/out.png"), 2,
     "error: cannot write or read '/x/out.png': Permission denied"),
    (OSError(28, "No space left on device"), 2, "error: no space left on device"),
    (OSError(28, "No space left on device", "/x/summary.json"), 2,
     "no space left on device while writing '/x/summary.json'"),
    (OSError(5, "Input/output error"), 1, "internal error: OSError"),
])
def test_os_errors(monkeypatch, capsys, exc, code, text):
    """A file-system error on a named path is the user's (exit 2); without a path, 1."""
    import flexjoint.analysis.vibration as vib

    def fail(*a, **k):
        raise exc

    monkeypatch.setattr(vib, "residual_vibration", fail)
    assert cli.main(["vibration", "--tf", "3"]) == code
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
