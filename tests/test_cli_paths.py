"""Every CLI command path runs end to end in some test (issue 22, item 4).

:data:`CLI_PATHS` names, for every leaf subcommand of ``flexjoint`` (and ``sweep --config`` of
both sweepable commands, whose config readers differ), the one test that runs it to
completion with small settings and checks what it printed or wrote.
:func:`test_every_cli_path_names_a_test_that_runs_it` fails when a subcommand is added
without one, or when a named test disappears. The paths no other test ran to completion
(``sweep --config`` of a track sweep was broken by a renamed helper and no test noticed) are
tested here.
"""

from __future__ import annotations

import argparse
import ast
import json
from pathlib import Path

import pytest

TESTS = Path(__file__).parent

#: command path -> "file::function" of a test (or the fixture it runs) that completes it
CLI_PATHS = {
    ("reproduce",): "test_reproduce.py::out",
    ("vibration",): "test_cli_core.py::test_config_file_sets_options_and_cli_wins",
    ("optimize",): "test_cli_core.py::test_config_file_sets_options_and_cli_wins",
    ("track",): "test_cli_track.py::test_json_keys_and_agreement_with_library",
    ("compare",): "test_beyond_mc.py::test_cli_compare_json_and_files",
    ("montecarlo",): "test_resume.py::test_montecarlo_cli_killed_and_resumed",
    ("sweep",): "test_sweep.py::test_sweep_rows_equal_the_reduced_run_alone",
    ("sweep", "--config", "track"): "test_cli_paths.py::test_sweep_config_of_a_track_sweep",
    ("sweep", "--config", "arm-track"):
        "test_cli_paths.py::test_sweep_config_of_an_arm_track_sweep",
    ("arm", "info"): "test_cli_arm.py::test_arm_info_planar2_json",
    ("arm", "track"): "test_cli_arm.py::test_arm_track_planar2_json_keys_and_numbers",
    ("arm", "compare"): "test_arm_planners.py::test_cli_arm_compare_json_keys",
    ("arm", "gains"): "test_arm_gains.py::test_cli_arm_gains_json",
    ("export-c",): "test_export_c.py::test_cli_writes_files_and_reports_timing",
    ("app",): "test_app_browser.py::server",
    ("digital",): "test_digital.py::test_cli_digital_small_grid_writes_tables_and_figures",
}
#: paths that are variants of a subcommand, not parser leaves
VARIANTS = {("sweep", "--config", "track"), ("sweep", "--config", "arm-track")}


def _leaf_paths(parser: argparse.ArgumentParser, prefix=()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix
        return
    for name, sub in subs[0].choices.items():
        yield from _leaf_paths(sub, (*prefix, name))


def _function_source(ref: str) -> tuple[str, str | None]:
    """``(file text, function source)`` of ``file::function``."""
    file, name = ref.split("::")
    text = (TESTS / file).read_text(encoding="utf-8")
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return text, ast.get_source_segment(text, node)
    return text, None


def test_every_cli_path_names_a_test_that_runs_it():
    from flexjoint.cli import build_parser

    leaves = set(_leaf_paths(build_parser()))
    assert leaves, "the parser has no subcommands?"
    missing = sorted(leaves - set(CLI_PATHS))
    assert not missing, f"add an end-to-end test of {missing} to CLI_PATHS"
    stale = sorted(set(CLI_PATHS) - leaves - VARIANTS)
    assert not stale, f"CLI_PATHS names commands the CLI no longer has: {stale}"
    for path, ref in CLI_PATHS.items():
        text, src = _function_source(ref)
        assert src is not None, f"{path}: {ref} does not exist"
        # the command word is in the file (tests may prepend it in a helper), the rest of
        # the path in the function itself
        words = [w for w in path if not w.startswith("-")]
        assert f'"{words[0]}"' in text and all(f'"{w}"' in src for w in words[1:]) and all(
            w in src for w in path), f"{path}: {ref} does not run {' '.join(path)}"


def _rows(out_dir: Path):
    pd = pytest.importorskip("pandas")
    return pd.read_parquet(out_dir / "runs.parquet")


@pytest.mark.slow
def test_sweep_config_of_a_track_sweep(run_cli, tmp_path):
    """``sweep --config FILE`` reads a ``track`` config as the base of every run: the rows
    equal ``track --config FILE`` with the swept option on its command line."""
    cfg = tmp_path / "track.toml"
    cfg.write_text('command = "track"\n[plant]\nK = 100.0\n[simulation]\nduration = 3.5\n'
                   'dt = 1e-3\nx0 = "on-reference"\n', encoding="utf-8")
    out = tmp_path / "sw"
    rc, stdout, err = run_cli("sweep", "--config", str(cfg), "--grid", "Ts=1.5,2",
                              "--out", str(out), "--json", "--quiet")
    assert rc == 0, err
    summary = json.loads(stdout)
    base = summary["design"]["base"]
    assert base["plant.K"] == 100.0 and base["simulation.duration"] == 3.5
    assert base["simulation.initial_condition"] == "on_reference"
    assert summary["n_runs"] == 2 and summary["diverged"] == 0
    assert json.loads((out / "summary.json").read_text(encoding="utf-8"))["n_runs"] == 2
    rows = _rows(out)
    assert list(rows["controller.Ts"]) == [1.5, 2.0]
    assert (rows["status"] == 0).all() and (rows["fallback"] == "").all()
    for i, ts in enumerate((1.5, 2.0)):
        # both sample the controller at track's default 2 kHz; track's residual amplitude,
        # peak torque and IAE are the reduce= metrics of the same run (same definitions)
        rc, stdout, err = run_cli("track", "--config", str(cfg), "--Ts", repr(ts), "--json")
        assert rc == 0, err
        ref = json.loads(stdout)
        for key, col in (("residual_vibration_amplitude_rad", "residual_rad"),
                         ("peak_motor_torque_Nm", "peak_torque_Nm"), ("iae", "iae_rad_s")):
            assert rows[col][i] == pytest.approx(ref[key], rel=1e-9, abs=1e-15), key
    # the same file with a key track does not know: one line, exit 2
    cfg.write_text("[plant]\nKK = 1.0\n", encoding="utf-8")
    rc, _, err = run_cli("sweep", "--config", str(cfg), "--grid", "Ts=1,2")
    assert rc == 2 and "KK" in err and len(err.strip().splitlines()) == 1


def test_sweep_config_of_an_arm_track_sweep(run_cli, tmp_path):
    """``sweep --command arm-track --config FILE`` reads an ``arm track`` config: the row
    equals ``arm track --config FILE``."""
    cfg = tmp_path / "arm.toml"
    cfg.write_text('goal_deg = [30.0, -10.0]\ntf = 0.8\nduration = 1.2\nfeedforward = "static"\n'
                   'controller = "fixed-time"\n', encoding="utf-8")
    out = tmp_path / "asw"
    rc, stdout, err = run_cli("sweep", "--command", "arm-track", "--config", str(cfg),
                              "--grid", "payload-scale=1", "--out", str(out),
                              "--json", "--quiet")
    assert rc == 0, err
    summary = json.loads(stdout)
    base = summary["design"]["base"]
    assert base["move.goal_deg.1"] == 30.0 and base["move.goal_deg.2"] == -10.0
    assert base["move.tf"] == 0.8 and base["controller.feedforward"] == "static"
    assert base["controller.kind"] == "fixed-time"
    assert summary["n_runs"] == 1 and summary["diverged"] == 0
    row = _rows(out).iloc[0]
    rc, stdout, err = run_cli("arm", "track", "--config", str(cfg), "--json")
    assert rc == 0, err
    ref = json.loads(stdout)
    assert ref["feedforward"] == "static" and ref["tf_s"] == 0.8
    assert ref["controller"] == "fixed-time"
    # (the row's residual_rad is the deflection's, reduce='s definition; arm track reports
    # the links' residual about the goal: tests/test_arm_sweep.py pins the row to track_arm)
    assert row["status"] == 0 and row["message"] == ""
    assert row["peak_torque_Nm"] == pytest.approx(max(ref["peak_motor_torque_Nm"]), rel=1e-9)
