"""Adversarial regression matrix of issues 14/15: one vocabulary, exact replay, one
precedence rule, every user-input error exit 2 with one line, budgets up front.

Each row of :data:`ROWS` runs ``flexjoint.cli.main`` in-process; the property of every
exit-2 row is: exactly one non-empty stderr line, no traceback, nothing on stdout, and the
line matches the row's pattern (which names the option and what to change). Library rows
(:data:`LIBRARY`) call public constructors with the same hostile values.
"""

from __future__ import annotations

import errno
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexjoint.cli as cli
from flexjoint import HOTP, InvalidParameterError, InvalidTypeError, JointParams
from flexjoint.config import (
    COMMAND_SECTIONS,
    SCHEMA,
    command_keys,
    config_diff,
    resolved_config,
)

ROOT = Path(__file__).resolve().parents[1]
BIG_INT = "7" * 5000
FAST = ["--duration", "3.5", "--dt", "2e-3"]

# (id, argv, exit code, regex of the single stderr line). Placeholders: {cfg:TEXT} a TOML
# file holding TEXT ('\n' for newlines), {tmp} the test's temporary folder.
ROWS: list = [
    # ---- issue 14 "Others": overflow / underflow of single values -> budget or range
    ("track-dt-denormal", ["track", "--dt", "5e-324"], 2,
     r"too long: ~inf integration steps.*--max-steps.*increase --dt"),
    ("track-duration-1e308", ["track", "--duration", "1e308"], 2,
     r"too long: .*integration steps.*shorten --duration"),
    ("track-tf-1e-200", ["track", "--tf", "1e-200"], 2, r"--tf must lie in \[0\.001, 10000\.0\] s"),
    ("track-dt-1e-9", ["track", "--dt", "1e-9"], 2,
     r"too long: ~6e\+09 integration steps, .* \(limit --max-steps 20000000\)"),
    ("track-duration-1e9", ["track", "--duration", "1e9"], 2,
     r"too long: ~2e\+12 integration steps.*B,"),
    ("track-memory", ["track", "--dt", "1e-5", "--duration", "60", "--max-memory", "10"], 2,
     r"too much memory: .*[KMGTPE]B.*limit --max-memory 10 MB"),
    ("track-big-int-text", ["track", "--dt", BIG_INT], 2, r"--dt: expected a number, got 5000"),
    ("optimize-seed-5000-digits", ["optimize", "--seed", BIG_INT], 2,
     r"--seed: expected an integer, got '7{20}\.\.\.\(5000 characters\)'"),
    ("optimize-particles-1e9", ["optimize", "--particles", "1000000000"], 2,
     r"too long: ~1\.01e\+11 residual evaluations.*use fewer --particles"),
    ("optimize-particles-1e22-toml", ["optimize", "--config",
                                      "{cfg:[pso]\nparticles = 10000000000000000000000}"], 2,
     r"\[pso\] particles must be an integer <= 1000000000000000"),
    ("optimize-seed-5000-digits-toml", ["optimize", "--config",
                                        "{cfg:[pso]\nseed = " + BIG_INT + "}"], 2,
     r"holds a value Python cannot read"),
    ("vibration-tf-1e308", ["vibration", "--tf", "1e308"], 2, r"--tf must lie in"),
    ("vibration-eps6-1.43e305", ["vibration", "--eps6=1.43e305"], 2,
     r"--eps6 must lie in \[-1000\.0, 1000\.0\]"),
    ("vibration-tf-1e6-simulate", ["vibration", "--tf", "1e6", "--simulate"], 2,
     r"--tf must lie in"),
    ("vibration-simulate-budget", ["vibration", "--tf", "1e4", "--simulate", "--K", "1e9"], 2,
     r"too long: .*solver steps.*oscillation periods.*drop --simulate"),
    ("vibration-K-1e300", ["vibration", "--K", "1" + "0" * 300], 2, r"--K must lie in"),
    ("vibration-K-10**400-toml", ["vibration", "--config", "{cfg:[plant]\nK = 1" + "0" * 400
                                  + "}"], 2, r"\[plant\] K must be a finite number, got an "
                                             r"integer of 401 digits"),
    ("track-rk4-stability", ["track", "--K", "1e9"], 2,
     r"--dt 0\.0005 s is beyond the fixed-step RK4 stability limit .*use --dt <="),
    ("track-start-huge", ["track", "--start", "1e300"], 2, r"--start must lie in \[-3600"),
    ("track-xi-denormal", ["track", "--xi", "5e-324"], 2, r"--xi must lie in \[1e-06"),
    # ---- --out "" never means the current folder
    ("compare-out-empty", ["compare", "--out", ""], 2, r"--out: expected a folder name"),
    ("montecarlo-out-empty", ["montecarlo", "--out", ""], 2, r"--out: expected a folder name"),
    ("reproduce-out-empty", ["reproduce", "--out", "", "--quick"], 2,
     r"--out needs a folder name"),
    ("config-empty-name", ["track", "--config", ""], 2, r"--config needs a file name"),
    # ---- options that do not apply are rejected, never silently ignored
    ("track-Ts-finite-time", ["track", "--controller", "finite-time", "--Ts", "2"], 2,
     r"--Ts does not apply to --controller finite-time \(only to fixed-time\)"),
    ("track-q1-fixed-time", ["track", "--q1", "50"], 2,
     r"--q1 does not apply to --controller fixed-time"),
    ("track-fe1-finite-time", ["track", "--controller", "finite-time", "--fe1", "literal"], 2,
     r"--fe1 does not apply"),
    ("track-config-Ts-finite-time", ["track", "--config",
                                     "{cfg:[controller]\nkind = \"finite-time\"\nTs = 2.0}"], 2,
     r"\[controller\] Ts in config file .* does not apply to \[controller\] kind finite-time"),
    ("track-file-Ts-cli-finite", ["track", "--controller", "finite-time", "--config",
                                  "{cfg:[controller]\nTs = 2.0}"], 2,
     r"\[controller\] Ts in config file .* does not apply to --controller finite-time"),
    ("vibration-cubic-eps6-toml", ["vibration", "--config",
                                   "{cfg:[trajectory]\nplan = \"cubic\"\neps6 = 0.1}"], 2,
     r"\[trajectory\] eps6 in config file .* does not apply to \[trajectory\] plan cubic"),
    ("vibration-quintic-eps6", ["vibration", "--plan", "quintic", "--eps6", "0.1"], 2,
     r"--eps6 does not apply to --plan quintic"),
    ("reproduce-trajectory-section", ["reproduce", "--config", "{cfg:[trajectory]\ntf = 3.0}"],
     2, r"\[trajectory\] cannot be set for 'reproduce' .*the paper fixes the plans"),
    ("reproduce-Ts", ["reproduce", "--config", "{cfg:[controller]\nTs = 2.0}"], 2,
     r"'Ts' in \[controller\] is not used by 'reproduce'"),
    ("reproduce-stiff-plant", ["reproduce", "--config", "{cfg:[plant]\nK = 1e9}", "--out",
                               "{tmp}/r"], 2,
     r"the default step 0\.0005 s is beyond the fixed-step RK4 stability limit .*pass --dt <="),
    ("reproduce-method-adaptive", ["reproduce", "--method", "scipy", "--out", "{tmp}/r"], 2,
     r"--method must be one of .auto., .rk4-zoh-compiled.*got .scipy."),
    # ---- one precedence rule, validated after merging
    ("merged-Ts-Te-invalid", ["track", "--Te", "2.5", "--config", "{cfg:[controller]\nTs = 2.0}"],
     2, r"\[controller\] Ts in config file .* must be > --Te .*got Ts=2\.0 s, Te=2\.5 s"),
    ("merged-dt-duration", ["track", "--dt", "0.09", "--config",
                            "{cfg:[simulation]\nduration = 0.05}"], 2,
     r"--dt must be < \[simulation\] duration in config file"),
    # ---- removed spellings are unknown options, named with the new one
    ("removed-alias", ["track", "--initial-condition", "on-reference", "--Ts", "0.1"], 2,
     r"unrecognized arguments: --initial-condition on-reference; did you mean --x0\?"),
    ("x0-bad-value", ["track", "--x0", "sideways"], 2,
     r"--x0 must be one of 'rest-at-zero', 'on-reference', got 'sideways'"),
    ("doubtful-warning-on-error", ["track", "--Ts", "0.1", "--config",
                                   "{cfg:[controller]\nxi = 0.5}"], 2, r"--Ts must be >"),
    ("removed-toml-value", ["track", "--Ts", "0.1", "--config",
                            "{cfg:[controller]\nkind = \"fixed_time\"}"], 2,
     r"kind must be one of 'fixed-time', 'finite-time', got 'fixed_time'; did you mean "
     r"'fixed-time'"),
    # ---- value spellings: the CLI's everywhere
    ("toml-euler-rejected", ["track", "--config", "{cfg:[simulation]\nmethod = \"euler\"}"], 2,
     r"\[simulation\] method must be one of .*got 'euler'"),
    ("mc-x0-typo", ["montecarlo", "--x0", "on-refrence"], 2,
     r"--x0 must be one of 'rest-at-zero', 'on-reference', got 'on-refrence'; did you mean"),
]


def _materialise(argv, tmp_path):
    out = []
    for i, tok in enumerate(argv):
        if tok.startswith("{cfg:"):
            f = tmp_path / f"c{i}.toml"
            f.write_text(tok[5:-1] + "\n", encoding="utf-8")
            tok = str(f)
        out.append(tok.replace("{tmp}", str(tmp_path)))
    return out


def _run(argv):
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize(("row_id", "argv", "code", "pattern"), ROWS,
                         ids=[r[0] for r in ROWS])
def test_adversarial_row(row_id, argv, code, pattern, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = _run(_materialise(argv, tmp_path))
    out, err = capsys.readouterr()
    assert rc == code, f"exit {rc}: {err!r}"
    assert "Traceback" not in err and out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one stderr line, got {lines!r}"
    assert re.search(pattern, lines[0]), f"{pattern!r} not in {lines[0]!r}"
    assert list(tmp_path.iterdir()) == [p for p in tmp_path.iterdir() if p.suffix == ".toml"]


# ------------------------------------------------------------------ library boundary
LIBRARY = [
    ("JointParams(K=10**400)", lambda: JointParams(K=10**400, J_m=10.0, J_l=8.0, Mgl=10.0),
     InvalidParameterError, r"integer of 401 digits"),
    ("JointParams.from_dict(None)", lambda: JointParams.from_dict(None), InvalidTypeError,
     r"needs a mapping"),
    ("JointParams.from_dict({'K': 1})", lambda: JointParams.from_dict({"K": 1.0}),
     InvalidParameterError, r"missing key\(s\) J_m, J_l, Mgl"),
    ("JointParams(K=1e308, J_l=1e-308).omega",
     lambda: JointParams(K=1e308, J_m=10.0, J_l=1e-308, Mgl=0.0).omega,
     InvalidParameterError, r"K/J_l .* leaves the meaningful double range"),
    ("HOTP(0, 1e-300).evaluate", lambda: HOTP(0.0, 1e-300).evaluate(0.5, 2),
     InvalidParameterError, r"derivative of order 6 would reach .* use t_f >="),
    ("HOTP(0, 3, 1e308, -1e308)", lambda: HOTP(0.0, 3.0, 1e308, -1e308),
     InvalidParameterError, r"beyond the meaningful range"),
    ("HOTP(1e305, 3)", lambda: HOTP(1e305, 3.0), InvalidParameterError,
     r"reduce the coefficients \(e\.g\. eps6\)"),
]


@pytest.mark.parametrize(("what", "call", "exc", "pattern"), LIBRARY,
                         ids=[r[0] for r in LIBRARY])
def test_library_rejects_out_of_range(what, call, exc, pattern):
    with pytest.raises(exc, match=pattern):
        call()


def test_library_still_accepts_the_paper_and_edge_values():
    """The new range checks must not reject legitimate plans (independent reference:
    the quintic's closed form 10τ³ − 15τ⁴ + 6τ⁵)."""
    tr = HOTP(0.0, 1e-3, 0.0, 1.0)
    tau = 0.3
    ref = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    assert tr.evaluate(0.3e-3, 0)[0] == pytest.approx(ref, rel=1e-12)
    assert JointParams(K=1e9, J_m=1e-6, J_l=1e-6, Mgl=0.0).omega == pytest.approx(
        math.sqrt(1e15))


# ------------------------------------------------------------------ runs that succeed
def _ok(capsys, argv):
    rc = _run(argv)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return cap


def test_merged_precedence_file_Ts_and_cli_Te_is_valid(tmp_path, capsys):
    """``[controller] Ts = 2.0`` + ``--Te 1.5`` is valid: validated after merging."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller]\nTs = 2.0\n")
    cap = _ok(capsys, ["track", "--Te", "1.5", "--config", str(cfg), *FAST, "--json"])
    g = json.loads(cap.out)["inputs"]["gains"]
    assert (g["T_s"], g["T_e"]) == (2.0, 1.5)


def test_precedence_cli_over_file_over_default(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[trajectory]\nstart_deg = 15.0\ngoal_deg = 30.0\n")
    d = json.loads(_ok(capsys, ["track", "--config", str(cfg), "--goal", "40", *FAST,
                                "--json"]).out)["inputs"]
    assert (d["start_deg"], d["goal_deg"], d["tf_s"]) == (15.0, 40.0, 2.928)


def test_x0_on_reference_reaches_the_library_spelling(capsys):
    cap = _ok(capsys, ["track", "--x0", "on-reference", *FAST, "--json"])
    inp = json.loads(cap.out)["inputs"]
    assert inp["x0"] == "on-reference" and "e1(0) = 0" in inp["initial_condition_reading"]
    assert cap.err == ""


def test_removed_toml_values_are_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[controller]\nkind = "finite_time"\n')
    assert _run(["track", "--config", str(cfg), "--json"]) == 2
    assert "did you mean 'finite-time'" in capsys.readouterr().err
    cfg.write_text('[simulation]\nmethod = "rk45"\n')
    assert _run(["track", "--config", str(cfg), "--json"]) == 2
    assert "got 'rk45'" in capsys.readouterr().err


def test_track_defaults_are_the_reports_integrator(capsys):
    """One scenario, one integrator: track's defaults are the report's (rk4-zoh-compiled,
    dt = 5e-4 s, 6 s; flexjoint.experiments.reproduction.ReproductionConfig)."""
    from flexjoint.experiments.reproduction import ReproductionConfig

    rc = ReproductionConfig()
    d = json.loads(_ok(capsys, ["track", "--controller", "finite-time", "--json"]).out)
    assert d["inputs"]["integrator"] == "rk4-zoh-compiled" and rc.method == "rk4-zoh"
    assert d["inputs"]["dt_s"] == rc.dt_s and d["inputs"]["duration_s"] == rc.t_end_s
    assert d["inputs"]["x0"] == "rest-at-zero"


def test_track_finite_time_equals_the_library_run_of_the_report(capsys):
    """track's numbers are the report's run: same backend, step, horizon, plan (independent
    path: flexjoint.simulate + metrics, as experiments.reproduction calls them)."""
    from flexjoint import FiniteTimeNTSMC, simulate
    from flexjoint.analysis import metrics

    d = json.loads(_ok(capsys, ["track", "--controller", "finite-time", "--json"]).out)
    ref = HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
    # the report's call (experiments.reproduction._tracking): default save_every = 1
    res = simulate(JointParams.paper(), FiniteTimeNTSMC(), ref, t_span=(0.0, 6.0), dt=5e-4,
                   solver="rk4-zoh-compiled")
    m = metrics.tracking_metrics(res, 2.928, tol=1e-3)
    assert d["chattering_index"] == m["chattering_index"]
    assert d["convergence_time_s"] == m["convergence_time_s"]


def test_full_disk_names_the_file_exit_2(tmp_path, capsys, monkeypatch):
    import flexjoint._io as fio

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fio.os, "fsync", full)
    target = tmp_path / "run.json"
    rc = _run(["track", *FAST, "--save", str(target)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip() == (f"flexjoint track: error: no space left on device while writing "
                           f"{str(target)!r}; free disk space or choose another output folder")
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_memory_error_is_exit_2_one_line(capsys, monkeypatch):
    import flexjoint.analysis.vibration as vib

    def boom(*a, **k):
        raise MemoryError

    monkeypatch.setattr(vib, "residual_vibration", boom)
    assert _run(["vibration"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "out of memory" in err


def test_mismatch_names_only_the_differing_fields():
    old = {"seed": 0, "meta": {"config": {"spread": 0.2, "dt": 1e-3}, "plan": "paper"}}
    new = {"seed": 1, "meta": {"config": {"spread": 0.1, "dt": 1e-3}, "plan": "paper"}}
    assert config_diff(old, new) == "meta.config.spread: 0.2 -> 0.1, seed: 0 -> 1"


# ------------------------------------------------------------------ one vocabulary
def _subparsers():
    import argparse

    parser = cli.build_parser()
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    raise AssertionError("no subcommands")


def test_one_flag_one_default_per_config_key_in_every_command():
    """A config key has the same flag (the schema's) and the same default in every command
    that offers it (documented exceptions: flexjoint.config.COMMAND_DEFAULTS)."""
    from flexjoint.cli._common import _KEYS_ATTR
    from flexjoint.config import COMMAND_DEFAULTS, default_value

    seen: dict[tuple[str, str], set] = {}
    for name, sub in _subparsers().items():
        table = sub.get_default(_KEYS_ATTR) or {}
        flags: dict[str, list[str]] = {}
        for a in sub._actions:
            flags.setdefault(a.dest, []).extend(a.option_strings)
        for dest, (section, key) in table.items():
            assert SCHEMA[section][key].flag in flags[dest], (name, dest)
            if (section, key) not in COMMAND_DEFAULTS.get(name, {}):
                seen.setdefault((section, key), set()).add(
                    json.dumps(default_value(name, section, key)))
    assert {k: v for k, v in seen.items() if len(v) > 1} == {}
    # the concepts of issue 15 are offered under their shared names
    track = {s for a in _subparsers()["track"]._actions for s in a.option_strings}
    assert {"--x0", "--alpha", "--xi", "--alpha-s", "--Te", "--Ts", "--q1", "--q2",
            "--alpha1", "--alpha2", "--kappa1", "--kappa2", "--omega-sgn", "--K", "--Jm",
            "--Jl", "--Mgl", "--method", "--max-steps", "--max-memory"} <= track
    mc = {s for a in _subparsers()["montecarlo"]._actions for s in a.option_strings}
    assert {"--x0", "--K", "--Jm", "--Jl", "--Mgl", "--tol"} <= mc


def test_every_method_is_a_library_backend_in_cli_and_toml():
    """Each --method names a backend of flexjoint.simulate for the controller's sample time
    (rk4 with a sampled controller is the library's rk4-zoh); track does not offer the arm
    backends nor the *-zoh names (the sample time says it)."""
    from flexjoint.cli._common import library_solver
    from flexjoint.errors import InvalidParameterError
    from flexjoint.simulation import available_backends
    from flexjoint.vocabulary import METHODS, REPRODUCE_METHODS

    backends = {"auto", *available_backends()}
    for m in METHODS:
        assert library_solver(m, 0.0) in backends
        try:
            assert library_solver(m, 5e-4) in backends
        except InvalidParameterError as exc:   # adaptive: continuous loop only
            assert "--sample-time 0" in str(exc)
        assert resolved_config("track", {"simulation": {"method": m}})["simulation"][
            "method"] == m
    assert not any(m.startswith("arm-") or "zoh" in m for m in METHODS)
    assert set(REPRODUCE_METHODS) <= backends
    with pytest.raises(InvalidParameterError, match="rk4-zoh"):
        resolved_config("track", {"simulation": {"method": "rk4-zoh"}})


def test_docs_config_lists_exactly_the_accepted_sections_and_keys():
    """docs/config.md's schema tables name exactly the keys each section accepts, and its
    command table exactly the sections each command accepts."""
    text = (ROOT / "docs" / "config.md").read_text(encoding="utf-8")
    body = text.split("<!-- schema:begin")[1].split("<!-- schema:end")[0]
    documented: dict[str, set[str]] = {}
    section = None
    for line in body.splitlines():
        m = re.match(r"### \[(\w+)\]", line)
        if m:
            section = m.group(1)
            documented[section] = set()
        m = re.match(r"\| `(\w+)` \|", line)
        if m and section:
            documented[section].add(m.group(1))
    assert documented == {s: set(f) for s, f in SCHEMA.items()}
    for command, sections in COMMAND_SECTIONS.items():
        row = re.search(rf"^\| `{command}` \| (.*) \|$", text, re.M)
        assert row, command
        assert set(re.findall(r"\[(\w+)\]", row.group(1))) == set(sections), command


def test_vocabulary_decisions_are_documented():
    text = (ROOT / "docs" / "config.md").read_text(encoding="utf-8")
    for word in ("--plan", "--start", "--goal", "rest-at-zero", "no old spelling is kept"):
        assert word in text


# ------------------------------------------------------------------ replay is exact
_FIXED_STEP = ("rk4-compiled", "auto", "rk4")


@st.composite
def _track_options(draw):
    ctrl = draw(st.sampled_from(["fixed-time", "finite-time"]))
    opts = {"--controller": ctrl}
    tf = draw(st.floats(1.5, 2.9))
    opts["--tf"] = tf
    opts["--duration"] = tf + draw(st.floats(0.2, 0.6))
    opts["--dt"] = draw(st.sampled_from([2e-3, 2.5e-3, 4e-3]))
    opts["--method"] = draw(st.sampled_from(_FIXED_STEP))
    # the controller's sample time picks the model the method integrates (sampled > 0,
    # continuous 0); it is replayed too
    if draw(st.booleans()):
        opts["--sample-time"] = draw(st.sampled_from([0.0, 1e-3, 2e-3]))
    opts["--start"] = draw(st.floats(-20, 20))
    opts["--goal"] = draw(st.floats(30, 60))
    opts["--eps6"] = draw(st.floats(-1, 1))
    opts["--x0"] = draw(st.sampled_from(["rest-at-zero", "on-reference"]))
    opts["--tol"] = draw(st.sampled_from([1e-3, 1e-4, 5e-3]))
    for flag, lo, hi in (("--K", 100, 140), ("--Jm", 8, 12), ("--Jl", 6, 10), ("--Mgl", 0, 12)):
        if draw(st.booleans()):
            opts[flag] = draw(st.floats(lo, hi))
    if ctrl == "fixed-time":
        opts["--Te"] = draw(st.floats(0.2, 0.5))
        opts["--Ts"] = opts["--Te"] + draw(st.floats(0.3, 1.5))
        for flag, lo, hi in (("--alpha", 0.3, 0.8), ("--alpha-s", 0.05, 0.5),
                             ("--xi", 0.1, 0.6)):
            if draw(st.booleans()):
                opts[flag] = draw(st.floats(lo, hi))
        opts["--fe1"] = draw(st.sampled_from(["c1", "literal"]))
    else:
        for flag, lo, hi in (("--q1", 40, 90), ("--q2", 60, 120), ("--kappa1", 1, 4),
                             ("--omega-sgn", 10, 40)):
            if draw(st.booleans()):
                opts[flag] = draw(st.floats(lo, hi))
    argv = [f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}" for k, v in opts.items()]
    if draw(st.booleans()):
        argv.append("--gravity-compensation")
    return argv


REPLAYED: list[int] = []


@pytest.mark.slow
@settings(max_examples=16, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(_track_options())
def test_track_replays_byte_for_byte_from_resolved_config(tmp_path_factory, argv):
    """Random valid option sets: run, replay from the saved resolved_config.toml only, and
    compare stdout JSON, the saved time histories and the resolved files byte for byte."""
    import contextlib
    import io

    d = tmp_path_factory.mktemp("replay")

    def run(extra, sub):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = _run(["track", *extra, "--save", str(d / sub / "run.json"), "--json"])
        return rc, out.getvalue(), err.getvalue()

    rc1, out1, err1 = run(argv, "a")
    rc2, out2, err2 = run(["--config", str(d / "a" / "resolved_config.toml")], "b") if rc1 == 0 \
        else (None, None, None)
    if rc1 != 0:  # a diverging legal run: loud (exit 1), nothing to replay
        assert rc1 == 1 and "failed" in err1, err1
        return
    assert rc2 == 0, err2
    j1, j2 = json.loads(out1), json.loads(out2)
    j1.pop("saved"), j2.pop("saved")
    assert json.dumps(j1, sort_keys=True) == json.dumps(j2, sort_keys=True)
    assert (d / "a" / "run.json").read_bytes() == (d / "b" / "run.json").read_bytes()
    assert ((d / "a" / "resolved_config.toml").read_bytes()
            == (d / "b" / "resolved_config.toml").read_bytes())
    REPLAYED.append(1)


@pytest.mark.slow
def test_resolved_config_holds_every_result_option(tmp_path, capsys):
    """Every track option that changes the result is in resolved_config.toml (the issue's
    example: rk4, literal fe1, on-reference, gravity compensation, tol)."""
    argv = ["track", "--method", "rk4", "--fe1", "literal", "--x0", "on-reference",
            "--gravity-compensation", "--tol", "1e-4", "--Ts", "2", *FAST,
            "--save", str(tmp_path / "r.npz"), "--json"]
    first = json.loads(_ok(capsys, argv).out)
    cfg = tomllib.loads((tmp_path / "resolved_config.toml").read_text())
    assert cfg["simulation"]["method"] == "rk4" and cfg["controller"]["fe1"] == "literal"
    assert cfg["simulation"]["x0"] == "on-reference" and cfg["simulation"]["tol"] == 1e-4
    assert cfg["simulation"]["gravity_compensation"] is True
    assert "q1" not in cfg["controller"]   # only the keys that apply to the run
    again = json.loads(_ok(capsys, ["track", "--config", str(tmp_path / "resolved_config.toml"),
                                    "--json"]).out)
    assert again["convergence_time_s"] == first["convergence_time_s"]
    assert again["inputs"] == first["inputs"]


@pytest.mark.slow
def test_montecarlo_replays_from_resolved_config(tmp_path, capsys):
    """Monte Carlo's resolved_config.toml holds planner, plan duration, controller
    selection and motor command (issue 14: they were dropped); the replay gives the same
    summary (out_dir, the folder itself, aside)."""
    a, b = tmp_path / "a", tmp_path / "b"
    _ok(capsys, ["montecarlo", "--samples", "4", "--chunk-size", "2", "--dt", "0.005",
                 "--seed", "3", "--plan", "flatness", "--tf", "2.5", "--controller",
                 "finite-time", "--motor-command", "eq18", "--x0", "on-reference", "--out", str(a),
                 "--quiet", "--json"])
    cfg = tomllib.loads((a / "resolved_config.toml").read_text())
    assert {k: cfg["montecarlo"][k] for k in ("plan", "plan_tf", "controller",
                                              "motor_command")} \
        == {"plan": "flatness", "plan_tf": 2.5, "controller": "finite-time",
            "motor_command": "eq18"}
    _ok(capsys, ["montecarlo", "--config", str(a / "resolved_config.toml"), "--out", str(b),
                 "--quiet", "--json"])
    ja = (a / "summary.json").read_text().replace(str(a), "DIR")
    jb = (b / "summary.json").read_text().replace(str(b), "DIR")
    assert ja == jb
    assert (a / "resolved_config.toml").read_bytes() == (b / "resolved_config.toml").read_bytes()


@pytest.mark.slow
def test_compare_replays_byte_for_byte(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _ok(capsys, ["compare", "--tf", "2.5", "--start", "0", "--goal", "30", "--K", "100",
                 "--seed", "2", "--format", "svg", "--out", str(a), "--json"])
    _ok(capsys, ["compare", "--config", str(a / "resolved_config.toml"), "--out", str(b),
                 "--json"])
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and "sensitivity.svg" in names
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


def test_every_command_key_has_a_flag_or_is_documented_as_file_only():
    """Every key a command accepts in TOML is also a command-line option of that command,
    except the list-valued Monte Carlo details (documented as TOML-only)."""
    toml_only = {("montecarlo", k) for k in ("perturb", "sin_band", "noise_band",
                                             "noise_components")} | {("trajectory", "plan")}
    from flexjoint.cli._common import _KEYS_ATTR

    for name, sub in _subparsers().items():
        if name not in COMMAND_SECTIONS:
            continue
        offered = set((sub.get_default(_KEYS_ATTR) or {}).values())
        for section in COMMAND_SECTIONS[name]:
            for key in command_keys(name, section):
                if (section, key) in toml_only and not (name == "vibration"
                                                        and key == "plan"):
                    continue
                assert (section, key) in offered, (name, section, key)


HOSTILE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["5e-324", "1e308", "-1e308", "1e-200", "0", "-0", "1e400", BIG_INT[:400],
                     "nan", "", "abc", "1e9", "--", "0.3", "2", "7", "0.05"]),
)
TRACK_FLAGS = ["--dt", "--duration", "--tf", "--eps6", "--start", "--goal", "--Ts", "--Te",
               "--xi", "--alpha", "--alpha-s", "--q1", "--kappa1", "--K", "--Jm", "--Jl",
               "--Mgl", "--tol", "--omega-sgn"]
FUZZED: list[int] = []


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(TRACK_FLAGS), HOSTILE, min_size=1, max_size=4),
       st.sampled_from(["fixed-time", "finite-time"]))
def test_track_argv_fuzz_exit_0_or_2_one_line(opts, controller):
    """Hostile option values never reach a traceback or an internal error: exit 0 (finite
    JSON), 2 (one line), or 1 only as a loud numerical failure of a legal run."""
    import contextlib
    import io

    argv = ["track", "--json", "--max-steps", "200000", f"--controller={controller}"]
    argv += [f"{k}={v}" for k, v in opts.items()]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = _run(argv)
    text = err.getvalue()
    assert "Traceback" not in text and "internal error" not in text, (argv, text)
    if rc == 2:
        assert len([ln for ln in text.splitlines() if ln.strip()]) == 1, (argv, text)
        assert out.getvalue() == ""
    elif rc == 1:
        assert re.search(r"failed: .*(diverged|failed) at t=", text), (argv, text)
    else:
        assert rc == 0, (argv, rc, text)
        data = json.loads(out.getvalue())
        assert all(v is None or math.isfinite(v) for k, v in data.items()
                   if isinstance(v, float)), argv
    FUZZED.append(rc)


def test_zz_counts():
    print(f"\nadversarial matrix: {len(ROWS)} CLI rows, {len(LIBRARY)} library rows; "
          f"replayed {len(REPLAYED)} random track option sets byte for byte; fuzzed "
          f"{len(FUZZED)} hostile track argv (exit codes {sorted(set(FUZZED))})")
    assert len(ROWS) >= 40
    assert np.isfinite(len(ROWS))
