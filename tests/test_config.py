"""TOML configs: schema validation, precedence, resolved-config round trip, examples."""

from __future__ import annotations

import argparse
import math
import tomllib
import warnings
from pathlib import Path

import pytest

from flexjoint import (
    DoubtfulSettingWarning,
    InvalidParameterError,
    InvalidTypeError,
    JointParams,
    UnknownOptionError,
)
from flexjoint.cli._common import (
    add_config_option,
    apply_config,
    ensure_out_dir,
    explicit_options,
)
from flexjoint.config import (
    COMMAND_SECTIONS,
    RESOLVED_FILENAME,
    SCHEMA,
    config_hash,
    load_config,
    parse_config,
    resolved_config,
    save_resolved,
    schema_markdown,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------- examples
def test_examples_cover_every_paper_scenario():
    names = {p.name for p in EXAMPLES}
    expected = {"section41-optimize.toml", "montecarlo.toml",
                "section42-finite-time-eta0-5.toml", "section42-finite-time-eta0-15.toml"}
    expected |= {f"section42-case{c}-Ts{t}.toml" for c in (1, 2) for t in (1, 2)}
    assert expected <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_loads_and_round_trips(path, tmp_path):
    command = tomllib.loads(path.read_text(encoding="utf-8"))["command"]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cfg = load_config(path, command)
    ctrl = cfg.get("controller", {})
    # the paper's xi = 0.55 is outside (0, 1/e): warned, not rejected
    doubtful = (ctrl.get("kind") == "fixed-time" and not 0 < ctrl["xi"] < 1 / math.e
                and ctrl["xi"] != 0.55)  # the paper's own 0.55 is documented, not repeated
    assert any(issubclass(w.category, DoubtfulSettingWarning) for w in rec) == doubtful
    full = resolved_config(command, cfg)
    for section, table in cfg.items():
        for key, value in table.items():
            assert full[section][key] == value
    out = save_resolved(tmp_path, full)
    assert out == tmp_path / RESOLVED_FILENAME
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        again = resolved_config(command, load_config(out, command))
    assert again == full


def test_paper_scenario_values():
    c = load_config(ROOT / "examples/section42-case2-Ts2.toml", "track")
    assert (c["trajectory"]["start_deg"], c["trajectory"]["goal_deg"]) == (15.0, 45.0)
    assert (c["controller"]["Ts"], c["controller"]["Te"]) == (2.0, 0.3)
    f = load_config(ROOT / "examples/section42-finite-time-eta0-15.toml", "track")
    assert f["controller"]["kind"] == "finite-time"
    assert (f["controller"]["q1"], f["controller"]["q2"]) == (70.0, 90.0)


def test_plant_defaults_are_the_paper_values():
    assert {k: f.default for k, f in SCHEMA["plant"].items()} == JointParams.paper().to_dict()


def test_docs_contain_generated_schema():
    text = (ROOT / "docs" / "config.md").read_text(encoding="utf-8")
    assert schema_markdown() in text
    for command in COMMAND_SECTIONS:
        assert f"`{command}`" in text


# ---------------------------------------------------------------- rejection
def test_unknown_key_named_with_suggestion(tmp_path):
    p = _write(tmp_path, "[controller]\nTss = 2.0\n")
    with pytest.raises(UnknownOptionError,
                       match=r"unknown key 'Tss' in \[controller\]; did you mean 'Ts'\?"):
        load_config(p, "track")


def test_unknown_section_named_with_suggestion(tmp_path):
    p = _write(tmp_path, "[controler]\nTs = 2.0\n")
    with pytest.raises(UnknownOptionError, match="'controler'.*did you mean 'controller'"):
        load_config(p, "track")


@pytest.mark.parametrize(("command", "text", "pattern"), [
    ("track", "[trajectory]\nplan = 'cubic'\n",
     "'plan' in \\[trajectory\\] is not used by 'track'"),
    ("montecarlo", "[controller]\nTs = 2.0\n", "'controller'"),
    ("montecarlo", "[simulation]\nduration = 8.0\n", "'duration' .* not used by 'montecarlo'"),
    ("compare", "[simulation]\ndt = 1e-3\n", "'simulation'"),
    ("optimize", "[trajectory]\ntf = 3.0\n", "'tf' in \\[trajectory\\] is not used"),
])
def test_keys_a_command_would_ignore_are_rejected(tmp_path, command, text, pattern):
    with pytest.raises(UnknownOptionError, match=pattern):
        load_config(_write(tmp_path, text), command)


def test_resolved_config_holds_only_the_keys_the_command_uses():
    from flexjoint.config import command_keys

    full = resolved_config("montecarlo")
    assert "controller" not in full and list(full["simulation"]) == ["dt", "x0", "tol"]
    assert full["simulation"]["x0"] == "rest-at-zero"  # one default in every command
    assert full["simulation"]["dt"] == 1e-3  # documented exception (COMMAND_DEFAULTS)
    assert list(full["trajectory"]) == list(command_keys("montecarlo", "trajectory"))
    assert "plan" not in resolved_config("track")["trajectory"]


def test_section_not_allowed_for_command(tmp_path):
    p = _write(tmp_path, "[pso]\nparticles = 10\n")
    with pytest.raises(UnknownOptionError, match="'pso'"):
        load_config(p, "track")
    assert load_config(p, "optimize") == {"pso": {"particles": 10}}


@pytest.mark.parametrize(
    ("text", "exc", "pattern"),
    [
        ("[controller]\nTs = 0.2\n", InvalidParameterError, r"\[controller\] Ts must be > Te"),
        ("[controller]\nTe = 1.0\nTs = 1.0\n", InvalidParameterError, "Ts must be > Te"),
        ("[controller]\nkind = 'finite-time'\nTs = 1.0\n", InvalidParameterError,
         r"\[controller\] Ts in config .* does not apply to \[controller\] kind finite-time"),
        ("[controller]\nalpha = 1.0\n", InvalidParameterError, r"alpha must lie in \(0.0, 1.0\)"),
        ("[controller]\nalpha_s = 0.0\n", InvalidParameterError, "alpha_s"),
        ("[controller]\nxi = -0.1\n", InvalidParameterError, r"xi must lie in \[1e-06"),
        ("[controller]\nkind = 'fixed'\n", InvalidParameterError, "did you mean 'fixed-time'"),
        ("[simulation]\ndt = 0.09\nduration = 0.05\n", InvalidParameterError,
         r"\[simulation\] dt must be < duration"),
        ("[simulation]\ndt = 0.0\n", InvalidParameterError, r"dt must lie in \(0.0, 0.1\]"),
        ("[simulation]\nmethod = 'euler'\n", InvalidParameterError, "method must be one of"),
        ("[simulation]\nduration = nan\n", InvalidParameterError, "must be finite"),
        ("[trajectory]\ntf = -1\n", InvalidParameterError, r"tf must lie in \[0.001"),
        ("[trajectory]\ntf = inf\n", InvalidParameterError, "must be finite"),
        ("[trajectory]\ntf = '3'\n", InvalidTypeError, "tf must be a real number"),
        ("[trajectory]\nstart_deg = true\n", InvalidTypeError, "start_deg"),
        ("[plant]\nK = 0\n", InvalidParameterError, r"K must lie in \(1e-06"),
        ("[plant]\nMgl = -1\n", InvalidParameterError, "Mgl must lie in"),
        ("plant = 3\n", InvalidTypeError, r"\[plant\] must be a table"),
        ("command = 'optimize'\n", InvalidParameterError, "for command 'optimize', not 'track'"),
        ("command = 'trak'\n", UnknownOptionError, "did you mean 'track'"),
        ("seed = 1\n", UnknownOptionError, "unknown key 'seed'"),
    ],
)
def test_bad_values_rejected_track(tmp_path, text, exc, pattern):
    with pytest.raises(exc, match=pattern):
        load_config(_write(tmp_path, text), "track")


@pytest.mark.parametrize(
    ("text", "exc", "pattern"),
    [
        ("[pso]\ntf_bounds = [5.0, 1.0]\n", InvalidParameterError, "LO < HI"),
        ("[pso]\neps6_bounds = [1.0, 1.0]\n", InvalidParameterError, "LO < HI"),
        ("[pso]\ntf_bounds = [-1.0, 1.0]\n", InvalidParameterError, "LO must be > 0"),
        ("[pso]\ntf_bounds = [0.0, 1.0]\n", InvalidParameterError, "LO must be > 0"),
        ("[pso]\ntf_bounds = 3.0\n", InvalidTypeError, r"list \[LO, HI\]"),
        ("[pso]\ntf_bounds = [1.0, 2.0, 3.0]\n", InvalidParameterError, "pair"),
        ("[pso]\nparticles = 0\n", InvalidParameterError, "particles must be an integer >= 1"),
        ("[pso]\niterations = 10.0\n", InvalidTypeError, "without a decimal point"),
        ("[pso]\nseed = -1\n", InvalidParameterError, "seed must be an integer >= 0"),
        ("[pso]\nw_min = 0.9\n", InvalidParameterError, r"\[pso\] w_min must be <= w_max"),
    ],
)
def test_bad_values_rejected_optimize(tmp_path, text, exc, pattern):
    with pytest.raises(exc, match=pattern):
        load_config(_write(tmp_path, text), "optimize")


@pytest.mark.parametrize(
    ("text", "exc", "pattern"),
    [
        ("[montecarlo]\nsamples = 0\n", InvalidParameterError, "samples"),
        ("[montecarlo]\nspread = 1.0\n", InvalidParameterError, "spread"),
        ("[montecarlo]\nperturb = []\n", InvalidTypeError, "non-empty list"),
        ("[montecarlo]\nperturb = ['K', 'J_ll']\n", InvalidParameterError, "'J_l'"),
        ("[montecarlo]\nperturb = ['K', 'K']\n", InvalidParameterError, "repeat"),
        ("[montecarlo]\nsin_band = [2.0, 1.0]\n", InvalidParameterError, "LO < HI"),
        ("[montecarlo]\nnoise_band = [0.0, 1.0]\n", InvalidParameterError, "LO must be > 0"),
        ("[simulation]\nx0 = 'rest_at_zero'\n", InvalidParameterError,
         "did you mean 'rest-at-zero'"),
        ("[montecarlo]\nchunk_size = 0\n", InvalidParameterError, "chunk_size"),
    ],
)
def test_bad_values_rejected_montecarlo(tmp_path, text, exc, pattern):
    with pytest.raises(exc, match=pattern):
        load_config(_write(tmp_path, text), "montecarlo")


def test_file_problems(tmp_path):
    with pytest.raises(InvalidParameterError, match="not found"):
        load_config(tmp_path / "missing.toml", "track")
    with pytest.raises(InvalidParameterError, match="is a directory"):
        load_config(tmp_path, "track")
    with pytest.raises(InvalidParameterError, match="not valid TOML"):
        load_config(_write(tmp_path, "[plant\nK = 1\n"), "track")
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"# \xff\xfe\n")
    with pytest.raises(InvalidParameterError, match="config file"):
        load_config(bad, "track")
    with pytest.raises(UnknownOptionError, match="did you mean 'track'"):
        load_config(_write(tmp_path, ""), "trak")


def test_xi_outside_open_interval_warns_only_for_fixed_time(tmp_path):
    with pytest.warns(DoubtfulSettingWarning, match=r"outside \(0, 1/e\)"):
        load_config(_write(tmp_path, "[controller]\nxi = 0.5\n"), "track")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_config(_write(tmp_path, "[controller]\nxi = 0.3\n"), "track")
        # the paper's own 0.55 (in every resolved file) is documented, not warned each replay
        load_config(_write(tmp_path, "[controller]\nxi = 0.55\n"), "track")
    # xi does not apply to the finite-time controller: an error, not a silent drop
    with pytest.raises(InvalidParameterError, match="does not apply"):
        load_config(_write(tmp_path, "[controller]\nkind='finite-time'\nxi = 0.55\n"), "track")


def test_old_spellings_are_refused(tmp_path):
    """The package is unreleased: no deprecated key or value is read."""
    with pytest.raises(InvalidParameterError, match="did you mean 'fixed-time'"):
        load_config(_write(tmp_path, "[controller]\nkind = 'fixed_time'\n"), "track")
    with pytest.raises(UnknownOptionError, match="x0"):
        load_config(_write(tmp_path, "[montecarlo]\nx0 = 'on-reference'\n"), "montecarlo")
    with pytest.raises(InvalidParameterError, match="did you mean 'scipy'|one of"):
        load_config(_write(tmp_path, "[simulation]\nmethod = 'rk45'\n"), "track")
    with pytest.raises(UnknownOptionError, match="eta0_deg"):
        load_config(_write(tmp_path, "[trajectory]\neta0_deg = 5.0\n"), "track")
    with pytest.raises(UnknownOptionError, match="planner"):
        load_config(_write(tmp_path, "[montecarlo]\nplanner = 'paper'\n"), "montecarlo")


# ---------------------------------------------------------------- resolving / saving
def test_precedence_defaults_config_overrides():
    full = resolved_config("track", {"controller": {"Ts": 2.0, "alpha": 0.5}},
                           {"controller": {"Ts": 3.0, "Te": None}})
    # validated after merging: the file's Ts with an explicit Te
    assert resolved_config("track", {"controller": {"Ts": 2.0}},
                           {"controller": {"Te": 1.5}})["controller"]["Te"] == 1.5
    assert full["controller"]["Ts"] == 3.0  # override wins
    assert full["controller"]["alpha"] == 0.5  # from config
    assert full["controller"]["Te"] == SCHEMA["controller"]["Te"].default  # None ignored
    assert set(full) == {"command", *COMMAND_SECTIONS["track"]}
    with pytest.raises(UnknownOptionError, match="did you mean 'Ts'"):
        resolved_config("track", overrides={"controller": {"Tss": 1.0}})


def test_resolved_file_is_deterministic_and_timestamp_free(tmp_path):
    full = resolved_config("montecarlo", {"montecarlo": {"samples": 7}})
    a = save_resolved(tmp_path / "a", full).read_bytes()
    b = save_resolved(tmp_path / "b", resolved_config("montecarlo",
                                                     {"montecarlo": {"samples": 7}})).read_bytes()
    assert a == b
    assert config_hash(full).encode() in a
    text = a.decode()
    assert "20" + "26" not in text and ":" not in text.split("config_hash")[0].split("\n", 1)[1]


def test_equal_band_edges_allowed():
    cfg = parse_config({"montecarlo": {"sin_band": [1.0, 1.0]}}, "montecarlo")
    assert cfg["montecarlo"]["sin_band"] == [1.0, 1.0]


def test_config_hash_ignores_key_order_and_sees_values():
    a = {"x": {"a": 1, "b": 2.0}, "y": [1, 2]}
    b = {"y": [1, 2], "x": {"b": 2.0, "a": 1}}
    assert config_hash(a) == config_hash(b)
    assert config_hash(a) != config_hash({"x": {"a": 1, "b": 2.5}, "y": [1, 2]})


def test_parse_config_rejects_non_mapping():
    with pytest.raises(InvalidTypeError):
        parse_config([1, 2], "track")


# ---------------------------------------------------------------- CLI helpers
def _parser():
    p = argparse.ArgumentParser()
    p.add_argument("--ts", type=float, default=1.0)
    p.add_argument("--te", type=float, default=0.3)
    p.add_argument("--start", type=float, default=5.0)
    p.add_argument("--quiet", action="store_true")
    add_config_option(p)
    return p


MAPPING = {"controller.Ts": "ts", "controller.Te": "te", "trajectory.start_deg": "start"}


def test_apply_config_explicit_options_win(tmp_path):
    cfgfile = _write(tmp_path, "[controller]\nTs = 2.0\nTe = 0.5\n[trajectory]\nstart_deg=15.0\n")
    args = _parser().parse_args(["--config", str(cfgfile), "--ts", "3", "--quiet"])
    assert explicit_options(args) >= {"ts", "quiet", "config"}
    assert "te" not in explicit_options(args)
    full = apply_config(args, "track", MAPPING)
    assert args.ts == 3.0  # explicit beats file
    assert args.te == 0.5 and args.start == 15.0  # file beats default
    assert full["controller"]["Ts"] == 3.0 and full["controller"]["Te"] == 0.5
    assert full["trajectory"]["start_deg"] == 15.0


def test_apply_config_without_file_and_explicit_default_value(tmp_path):
    args = _parser().parse_args([])
    full = apply_config(args, "track", MAPPING)
    assert (args.ts, args.te) == (1.0, 0.3)
    assert full["controller"]["Ts"] == 1.0
    # an explicit option equal to its default still wins over the file
    cfgfile = _write(tmp_path, "[controller]\nTs = 2.0\n")
    args = _parser().parse_args(["--config", str(cfgfile), "--ts", "1.0"])
    apply_config(args, "track", MAPPING)
    assert args.ts == 1.0


def test_apply_config_validates_the_merged_result(tmp_path):
    cfgfile = _write(tmp_path, "[controller]\nTs = 2.0\nTe = 0.5\n")
    args = _parser().parse_args(["--config", str(cfgfile), "--ts", "0.4"])
    with pytest.raises(InvalidParameterError, match=r"--ts must be > \[controller\] Te in"):
        apply_config(args, "track", MAPPING)


def test_ensure_out_dir(tmp_path):
    assert ensure_out_dir(tmp_path / "a" / "b").is_dir()
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InvalidParameterError, match="--out .* exists and is not a folder"):
        ensure_out_dir(f)
    with pytest.raises(InvalidParameterError, match="--save-dir .* cannot be created"):
        ensure_out_dir(f / "sub", option="--save-dir")


# ---------------------------------------------------------------- examples through the CLI
def _run_cli(argv, capsys):
    import json

    import flexjoint.cli as cli

    rc = cli.main(argv)
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out), err


def test_track_example_through_cli_explicit_option_wins(capsys):
    path = str(ROOT / "examples/section42-case2-Ts2.toml")
    # the controller is sampled (5e-4 s): --dt bounds the plant's RK4 substep (dt = T_s/m),
    # so an explicit 2.5e-4 s (two substeps per sample) is seen in the step the run used
    out, err = _run_cli(["track", "--config", path, "--json", "--dt", "2.5e-4"], capsys)
    inp = out["inputs"]
    assert (inp["start_deg"], inp["goal_deg"], inp["gains"]["T_s"]) == (15.0, 45.0, 2.0)
    assert inp["sample_time_s"] == 5e-4
    assert inp["dt_s"] == inp["sample_time_s"] / 2  # explicit --dt beats the file's 5e-4
    # the paper's xi = 0.55 is documented in the errata, not repeated on every run (the one
    # line a cold numba cache adds, "compiling kernels (first use...)", is no warning)
    assert [ln for ln in err.splitlines() if "compiling kernels (first use" not in ln] == []
    out2, _ = _run_cli(["track", "--config", path, "--json", "--dt", "2e-3", "--Ts", "1"],
                       capsys)
    assert out2["inputs"]["gains"]["T_s"] == 1.0


def test_finite_time_example_through_cli(capsys):
    path = str(ROOT / "examples/section42-finite-time-eta0-15.toml")
    out, err = _run_cli(["track", "--config", path, "--json", "--dt", "2e-3"], capsys)
    assert out["inputs"]["controller"] == "finite-time" and out["inputs"]["start_deg"] == 15.0
    assert out["inputs"]["gains"]["q1"] == 70.0 and err == ""


def test_montecarlo_example_through_cli(capsys):
    path = str(ROOT / "examples/montecarlo.toml")
    out, _ = _run_cli(["montecarlo", "--config", path, "--samples", "2", "--chunk-size", "1",
                       "--dt", "0.01", "--controller", "fixed-time", "--json", "--quiet"],
                      capsys)
    cfg = out["config"]
    assert cfg["perturb"] == ["K", "J_l"] and cfg["spread"] == 0.1  # from the file
    assert cfg["n_samples"] == 2 and cfg["chunk_size"] == 1  # explicit options


# ---------------------------------------------------------------- resolved config next to results
def test_track_saves_resolved_config_next_to_results(tmp_path, capsys):
    import flexjoint.cli as cli

    path = str(ROOT / "examples/section42-finite-time-eta0-15.toml")
    save = tmp_path / "run" / "history.npz"
    assert cli.main(["track", "--config", path, "--dt", "2e-3", "--save", str(save),
                     "--json"]) == 0
    capsys.readouterr()
    resolved = load_config(save.parent / RESOLVED_FILENAME, "track")
    assert resolved["controller"]["kind"] == "finite-time"
    assert "Ts" not in resolved["controller"]  # only the keys that apply
    assert resolved["trajectory"]["start_deg"] == 15.0 and resolved["simulation"]["dt"] == 2e-3


@pytest.mark.slow
def test_montecarlo_saves_resolved_config_next_to_results(tmp_path, capsys):
    import flexjoint.cli as cli

    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "--samples", "2", "--chunk-size", "1", "--dt", "0.01",
                     "--controller", "fixed-time", "--seed", "5", "--out", str(out),
                     "--quiet", "--json"]) == 0
    capsys.readouterr()
    resolved = load_config(out / RESOLVED_FILENAME, "montecarlo")
    assert resolved["montecarlo"]["samples"] == 2 and resolved["montecarlo"]["seed"] == 5


def test_apply_config_rejects_a_broken_mapping():
    args = _parser().parse_args([])
    for bad in ({"controller.Tss": "ts"}, {"pso.seed": "ts"}, {"controller.Ts": "nope"}):
        with pytest.raises(RuntimeError, match="apply_config mapping"):
            apply_config(args, "track", bad)


def test_apply_config_names_the_cli_option_in_errors():
    args = _parser().parse_args(["--ts", "-1"])
    with pytest.raises(InvalidParameterError,
                       match=r"^--ts must lie in \[0.001, 10000.0\] s, got -1\.0"):
        apply_config(args, "track", MAPPING)
