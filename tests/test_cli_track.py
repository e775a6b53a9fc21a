"""``flexjoint track``: JSON keys, agreement with the library, plots, exit codes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint import HOTP, FiniteTimeNTSMC, JointParams, SimulationResult, simulate
from flexjoint.analysis import metrics as M
from flexjoint.cli import main

FAST = ["--duration", "3.5", "--dt", "1e-3"]
KEYS = ("convergence_time_s", "reaching_time_s", "peak_control_input", "peak_motor_torque_Nm",
        "residual_vibration_mean_rad", "residual_vibration_amplitude_rad", "chattering_index",
        "iae")


def _run(capsys, *argv):
    try:
        code = main(["track", *argv])
    except SystemExit as exc:           # argparse type errors
        code = exc.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_json_keys_and_agreement_with_library(capsys):
    code, out, err = _run(capsys, "--controller", "finite-time", "--start", "15", "--goal", "45",
                          *FAST, "--json")
    assert code == 0, err
    data = json.loads(out)
    for k in KEYS:
        assert k in data
    inp = data["inputs"]
    assert inp["start_deg"] == 15.0 and inp["controller"] == "finite-time"
    assert inp["x0"] == "rest-at-zero"
    assert "e1(0)" in inp["initial_condition_reading"]
    assert inp["gains"]["q1"] == 70.0
    ref = HOTP(4.2146e-3, 2.928, math.radians(15), math.radians(45))
    res = simulate(JointParams.paper(), FiniteTimeNTSMC(), ref, t_span=(0.0, 3.5), dt=1e-3,
                   solver=inp["integrator"])
    assert inp["integrator"] == "rk4-zoh-compiled"  # the report's default
    m = M.tracking_metrics(res, 2.928)
    for k in KEYS:
        assert data[k] == pytest.approx(m[k], abs=1e-12), k


def test_fixed_time_options_and_human_output(capsys):
    code, out, err = _run(capsys, "--start", "5", "--Ts", "2", "--Te", "0.5", "--fe1", "literal",
                          *FAST)
    assert code == 0, err
    assert "fixed-time NTSMC" in out and "convergence time" in out and "peak |tau_m|" in out
    code, out, _ = _run(capsys, "--start", "5", "--Ts", "2", "--Te", "0.5", "--fe1", "literal",
                        *FAST, "--json")
    g = json.loads(out)["inputs"]["gains"]
    assert g == {"type": "fixed-time", "alpha": 0.6, "xi": 0.55, "T_e": 0.5, "T_s": 2.0,
                 "alpha_s": 0.1, "fe1": "literal", "sample_time": 5e-4}


@pytest.mark.parametrize(("argv", "match"), [
    (["--Ts", "0.2"], r"--Ts must be > \[controller\] Te .*got Ts=0.2 s, Te=0.3 s"),
    (["--Ts", "1", "--Te", "0"], r"--Te must lie in \[0.001"),
    (["--Te", "-1"], "--Te must lie in"),
    (["--Ts", "2", "--Te", "2"], r"--Ts must be > --Te"),
    (["--controller", "pid"], "--controller must be one of 'fixed-time', 'finite-time'"),
    (["--method", "euler"], "--method must be one of"),
    (["--fe1", "printed"], "--fe1 must be one of"),
    (["--dt", "0"], r"--dt must lie in \(0.0, 0.1\]"),
    (["--duration", "2"], "--duration must exceed --tf"),
    (["--tol", "-1"], "--tol must lie in"),
    (["--tf", "0"], "--tf must lie in"),
    (["--start", "nan"], "expected a finite number"),
    (["--plot", "out.gif"], r"\.png, \.svg or \.pdf"),
])
def test_invalid_input_exits_2_with_one_line(capsys, argv, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, *FAST, *argv)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    import re

    assert re.search(match, err), err


@pytest.mark.slow
def test_plot_and_save_files(capsys, tmp_path):
    png = tmp_path / "fig.png"
    npz = tmp_path / "run.npz"
    code, out, err = _run(capsys, "--start", "15", *FAST, "--plot", str(png), "--save", str(npz),
                          "--json")
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(out)
    assert data["plot"] == str(png) and data["saved"] == str(npz)
    res = SimulationResult.load(npz)
    assert res.e1[0] == pytest.approx(math.radians(15), abs=1e-15)
    assert M.convergence_time(res.t, res.e1) == pytest.approx(data["convergence_time_s"], abs=0)


@pytest.mark.slow
def test_config_file_sets_defaults_and_cli_wins(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('command = "track"\n[trajectory]\nstart_deg = 15.0\n[controller]\n'
                   'kind = "finite-time"\nq1 = 50.0\n[simulation]\ndt = 1e-3\nduration = 3.5\n')
    code, out, err = _run(capsys, "--config", str(cfg), "--json")
    assert code == 0, err
    d = json.loads(out)["inputs"]
    assert d["controller"] == "finite-time" and d["start_deg"] == 15.0
    # dt is the largest step: with the 2 kHz controller the step is its sample time
    assert d["gains"]["q1"] == 50.0 and d["dt_s"] == pytest.approx(5e-4)
    assert d["sample_time_s"] == pytest.approx(5e-4)
    code, out, err = _run(capsys, "--config", str(cfg), "--start", "5", "--json")
    assert json.loads(out)["inputs"]["start_deg"] == 5.0


@pytest.mark.slow
def test_sampled_controller_backend_from_cli(capsys):
    """--method rk4 integrates the sampled loop (the library's rk4-zoh) when --sample-time > 0
    and the continuous loop with --sample-time 0; the adaptive integrators refuse a sampled
    controller in one line (exit 2)."""
    code, out, err = _run(capsys, "--start", "5", *FAST, "--method", "rk4", "--json")
    assert code == 0, err
    zoh = json.loads(out)
    code, out, _ = _run(capsys, "--start", "5", *FAST, "--method", "rk4", "--sample-time", "0",
                        "--json")
    rk4 = json.loads(out)
    assert zoh["inputs"]["method"] == "rk4" and zoh["inputs"]["integrator"] == "rk4-zoh"
    assert rk4["inputs"]["integrator"] == "rk4"
    assert np.isfinite(zoh["convergence_time_s"])
    assert abs(zoh["convergence_time_s"] - rk4["convergence_time_s"]) <= 0.01
    assert zoh["inputs"]["sample_time_s"] > 0 and rk4["inputs"]["sample_time_s"] == 0
    code, _out, err = _run(capsys, "--start", "5", *FAST, "--method", "dop853-compiled",
                           "--json")
    assert code == 2 and "integrates the continuous loop" in err and err.count("\n") == 1


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_plot_bytes_are_deterministic(capsys, tmp_path, fmt):
    files = [tmp_path / f"a.{fmt}", tmp_path / f"b.{fmt}"]
    for f in files:
        code, _, err = _run(capsys, "--duration", "3.0", "--dt", "2e-3", "--plot", str(f))
        assert code == 0, err
    assert files[0].read_bytes() == files[1].read_bytes()
