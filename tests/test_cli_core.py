"""CLI: ``flexjoint vibration`` and ``flexjoint optimize`` (in-process, one subprocess)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from flexjoint import HOTP, Cubic, JointParams, quintic, residual_vibration, simulate_residual
from flexjoint.cli import main

P = JointParams.paper()


def run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse-level errors exit from parse_args
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_vibration_default_is_the_eq58_plan(capsys):
    """Defaults shared with track/montecarlo: eq. 58's HOTP (ε6 = 4.2146e-3, t_f = 2.928 s),
    5° -> 45° (section 4.2 Case 1)."""
    d = run_json(capsys, "vibration")
    ref = residual_vibration(HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45)), P)
    assert d["residual_amplitude_normalized"] == pytest.approx(ref.normalized, abs=1e-15)
    assert d["residual_amplitude_rad"] == pytest.approx(ref.rad, abs=1e-15)
    assert d["residual_amplitude_deg"] == pytest.approx(ref.deg, abs=1e-13)
    assert d["start_deg"] == 5.0 and d["goal_deg"] == 45.0 and d["eps6"] == 4.2146e-3
    assert "simulated_residual_amplitude_normalized" not in d
    # the PSO table's value, explicitly
    d = run_json(capsys, "vibration", "--eps6", "0.0039761", "--start", "0", "--goal", "10")
    ref = residual_vibration(HOTP(0.0039761, 2.928, 0.0, math.radians(10)), P)
    assert d["residual_amplitude_normalized"] == pytest.approx(ref.normalized, abs=1e-15)


@pytest.mark.parametrize("name, traj", [
    ("hotp", HOTP(0.7, 1.9, math.radians(5), math.radians(45))),
    ("quintic", quintic(1.9, math.radians(5), math.radians(45))),
    ("cubic", Cubic(1.9, math.radians(5), math.radians(45))),
])
def test_vibration_trajectories_and_simulate(capsys, name, traj):
    args = ["vibration", "--plan", name, "--tf", "1.9", "--start", "5", "--goal", "45",
            "--simulate"]
    if name == "hotp":
        args += ["--eps6", "0.7"]
    d = run_json(capsys, *args)
    ref = residual_vibration(traj, P)
    assert d["residual_amplitude_normalized"] == pytest.approx(ref.normalized, abs=1e-15)
    assert d["residual_amplitude_deg"] == pytest.approx(40 * ref.normalized, abs=1e-12)
    assert d["simulated_residual_amplitude_normalized"] == pytest.approx(
        simulate_residual(traj, P).normalized, abs=1e-15)
    assert abs(d["simulated_residual_amplitude_normalized"] - ref.normalized) < 1e-9


def test_vibration_text_output(capsys):
    code, out, err = run(capsys, "vibration", "--plan", "cubic", "--tf", "3")
    assert code == 0 and err == ""
    assert "per unit move" in out and "rad" in out


def test_optimize_json(capsys):
    d = run_json(capsys, "optimize", "--seed", "3", "--iterations", "40", "--particles", "20")
    assert set(d) >= {"eps6", "tf_s", "residual_amplitude_normalized", "iterations",
                      "evaluations", "seed", "history"}
    assert d["seed"] == 3 and d["iterations"] == 40 and d["evaluations"] == 20 * 41
    assert len(d["history"]) == 41 and d["history"][-1] == d["residual_amplitude_normalized"]
    assert 0.0 <= d["eps6"] <= 1.0 and 0.0 < d["tf_s"] <= 5.0
    # same seed -> same answer
    assert run_json(capsys, "optimize", "--seed", "3", "--iterations", "40", "--particles",
                    "20") == d


def test_optimize_bounds_and_text(capsys):
    d = run_json(capsys, "optimize", "--eps6-bounds", "-2", "2", "--tf-bounds", "1", "2",
                 "--iterations", "30")
    assert -2 <= d["eps6"] <= 2 and 1 <= d["tf_s"] <= 2
    code, out, _ = run(capsys, "optimize", "--iterations", "5")
    assert code == 0 and "optimum" in out


@pytest.mark.parametrize("argv, needle", [
    (["vibration", "--tf", "0"], "--tf must lie in [0.001, 10000.0] s, got 0.0"),
    (["vibration", "--tf", "-1"], "--tf must lie in [0.001, 10000.0] s, got -1.0"),
    (["vibration", "--tf", "nan"], "finite"),
    (["vibration", "--tf", "3", "--start", "inf"], "finite"),
    (["vibration", "--tf", "3", "--plan", "septic"], "'hotp', 'quintic', 'cubic'"),
    (["vibration", "--tf", "3", "--plan", "cubic", "--eps6", "1"], "only to"),
    (["vibration", "--tf", "3", "--start", "10", "--goal", "10"], "must differ"),
    (["vibration", "--tf", "1e-200"], "--tf must lie in"),
    (["optimize", "--tf-bounds", "5", "1"], "LO < HI"),
    (["optimize", "--eps6-bounds", "1", "0"], "LO < HI"),
    (["optimize", "--tf-bounds", "0", "5"], "LO must be > 0"),
    (["optimize", "--tf-bounds", "nan", "5"], "finite"),
    (["optimize", "--particles", "0"], "--particles must be an integer >= 1"),
    (["optimize", "--iterations", "-4"], "iterations"),
    (["optimize", "--seed", "-1"], "seed"),
])
def test_bad_input_exit_2_one_line(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err


@pytest.mark.slow
def test_subprocess_entry_point():
    r = subprocess.run([sys.executable, "-m", "flexjoint", "vibration", "--tf", "0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "flexjoint", "vibration", "--plan",
                        "quintic", "--tf", "2.976237531482475", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["residual_amplitude_normalized"] < 1e-12


def test_config_file_sets_options_and_cli_wins(capsys, tmp_path):
    cfg = tmp_path / "v.toml"
    cfg.write_text('[trajectory]\nplan = "quintic"\ntf = 2.976237531482475\n'
                   '[plant]\nK = 120.0\nJ_m = 10.0\nJ_l = 8.0\nMgl = 10.0\n')
    d = run_json(capsys, "vibration", "--config", str(cfg))
    assert d["plan"] == "quintic" and d["tf_s"] == 2.976237531482475
    assert d["residual_amplitude_normalized"] < 1e-12  # first exact zero of the quintic
    d = run_json(capsys, "vibration", "--config", str(cfg), "--tf", "3")  # explicit wins
    assert d["tf_s"] == 3.0
    # a stiffer plant from the file changes omega
    cfg.write_text('[trajectory]\ntf = 3.0\n[plant]\nK = 480.0\nJ_m = 10.0\nJ_l = 8.0\n'
                   'Mgl = 10.0\n')
    d = run_json(capsys, "vibration", "--config", str(cfg))
    assert d["omega_rad_s"] == pytest.approx(math.sqrt(60.0), abs=1e-15)
    opt = tmp_path / "o.toml"
    opt.write_text("[pso]\nparticles = 10\niterations = 7\nseed = 4\n")
    d = run_json(capsys, "optimize", "--config", str(opt))
    assert d["seed"] == 4 and d["iterations"] == 7 and d["evaluations"] == 80
    opt.write_text('[trajectory]\nplan = "cubic"\n')
    code, _, err = run(capsys, "optimize", "--config", str(opt))
    assert code == 2 and "HOTP only" in err


@pytest.mark.slow
def test_closed_pipe_is_a_quiet_exit():
    """``flexjoint ... | head``: the reader closes the pipe early; the CLI stops quietly with
    141 (SIGPIPE's exit status, as Unix tools), no 'internal error' line."""
    p = subprocess.Popen([sys.executable, "-m", "flexjoint", "sweep", "--list-options"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()                          # nobody reads: the first write breaks the pipe
    with p.stderr:
        err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == "", err
