"""One vocabulary (flexjoint.vocabulary): every command's parser, the TOML schema, the sweep
keys and docs/config.md speak it; the error prefixes, "did you mean" and the removed
spellings."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from flexjoint import vocabulary as V
from flexjoint.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _walk(parser, path=()):
    """Every (command path, action) of ``parser`` and its subparsers."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*path, name))
        else:
            yield path, action


def _values(action) -> tuple[str, ...]:
    """The value spellings an option offers: argparse choices, or a ``{a,b}`` metavar."""
    if action.choices:
        return tuple(str(c) for c in action.choices)
    mv = action.metavar
    if isinstance(mv, str) and mv.startswith("{") and mv.endswith("}"):
        return tuple(v for v in mv[1:-1].split(",") if "." not in v)  # PATH.urdf is a file
    return ()


ACTIONS = [(" ".join(path), a) for path, a in _walk(build_parser()) if a.option_strings]


def test_walk_sees_every_command():
    commands = {p for p, _ in ACTIONS}
    for c in ("track", "vibration", "optimize", "compare", "montecarlo", "sweep", "reproduce",
              "arm info", "arm track", "arm compare", "arm gains", "app", "export-c"):
        assert c in commands


@pytest.mark.parametrize("command,action", ACTIONS,
                         ids=[f"{p}:{a.option_strings[-1]}" for p, a in ACTIONS])
def test_every_option_and_value_is_in_the_vocabulary(command, action):
    for option in action.option_strings:
        assert option in V.OPTIONS, f"{command} {option}: not declared in flexjoint.vocabulary"
    long = [o for o in action.option_strings if o.startswith("--")]
    if not long:
        return
    c = V.by_option(long[0])
    for v in _values(action):
        assert v in c.values, f"{command} {long[0]}: value {v!r} is not one of {c.values}"
        assert "_" not in v, f"{command} {long[0]}: value {v!r} is not hyphenated"


def test_a_parser_option_outside_the_table_fails_the_walk():
    """The walk can fail: an option the table does not declare is caught."""
    p = argparse.ArgumentParser()
    p.add_argument("--initial-condition", choices=("rest_at_zero",))
    (_, action), = [(path, a) for path, a in _walk(p) if a.option_strings and a.dest != "help"]
    assert "--initial-condition" not in V.OPTIONS
    assert "rest_at_zero" not in V.concept("x0").values


def test_concepts_are_declared_once():
    options = [c.option for c in V.CONCEPTS if c.option]
    assert len(options) == len(set(options))
    tomls = [t for c in V.CONCEPTS for t in c.toml]
    assert len(tomls) == len(set(tomls))
    sweeps = [c.sweep_key for c in V.CONCEPTS if c.sweep_key]
    assert len(sweeps) == len(set(sweeps))
    for c in V.CONCEPTS:
        assert all("_" not in v for v in c.values if c.name != "perturb"), c.name


def test_toml_schema_is_built_from_the_vocabulary():
    from flexjoint.config import SCHEMA

    for section, fields in SCHEMA.items():
        for key, f in fields.items():
            c = V.by_toml(f"{section}.{key}")
            assert f.flag == c.option
            assert f.unit == c.unit
            assert f.doc.startswith(c.help)


def test_sweep_keys_are_spelled_like_the_options():
    from flexjoint.cli.sweep import ARM_SWEEP_KEYS, TRACK_SWEEP_KEYS
    from flexjoint.studies.sweep import sweep_command

    sweep_keys = {c.sweep_key for c in V.CONCEPTS if c.sweep_key}
    for table, command in ((TRACK_SWEEP_KEYS, "track"), (ARM_SWEEP_KEYS, "arm-track")):
        for key, study in table.items():
            assert key.split(".")[0] in sweep_keys, key
            assert study in sweep_command(command).options, study


def test_one_x0_default_and_hyphenated_values():
    from flexjoint.config import SCHEMA

    assert V.concept("x0").default == "rest-at-zero"
    assert SCHEMA["simulation"]["x0"].default == "rest-at-zero"
    assert V.library_value("x0", "on-reference") == "on_reference"
    assert V.cli_value("x0", "rest_at_zero") == "rest-at-zero"


def test_docs_config_md_lists_the_vocabulary():
    text = (ROOT / "docs" / "config.md").read_text(encoding="utf-8")
    assert V.markdown_table() in text, (
        "docs/config.md is stale: python -m flexjoint.config docs/config.md")


# ------------------------------------------------------------------ errors


def _err(capsys, argv) -> str:
    """Exit 2 with one stderr line (argparse errors exit, validation errors return 2)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    return err


@pytest.mark.parametrize("argv,prefix,hint", [
    (["track", "--duraton", "5"], "flexjoint track: error:", "did you mean --duration?"),
    (["arm", "track", "--goal", "10", "10", "--pln", "quintic"], "flexjoint arm track: error:",
     "did you mean --plan?"),
    (["montecarlo", "--samplse", "3"], "flexjoint montecarlo: error:",
     "did you mean --samples?"),
])
def test_unknown_option_is_named_with_its_command_and_the_closest_option(capsys, argv, prefix,
                                                                        hint):
    err = _err(capsys, argv)
    assert err.startswith(prefix), err
    assert hint in err, err


@pytest.mark.parametrize("argv,new", [
    (["track", "--initial-condition", "on-reference"], "--x0"),
    (["track", "--eta0", "5"], "--start"),
    (["track", "--etaf", "45"], "--goal"),
    (["vibration", "--trajectory", "quintic"], "--plan"),
    (["montecarlo", "--planner", "paper"], "--plan"),
    (["montecarlo", "--step", "1"], "--step-amplitude"),
    (["montecarlo", "--noise", "1"], "--noise-rms"),
    (["montecarlo", "--command", "plan"], "--motor-command"),
    (["arm", "compare", "--goal", "10", "10", "--planners", "quintic"], "--plan"),
    (["arm", "gains", "--goal", "10", "10", "--band", "0.8", "1.2"], "--stiffness-band"),
    (["export-c", "--out", "x", "--motor-reference", "exact"], "--feedforward"),
])
def test_removed_spellings_are_unknown_options(capsys, argv, new):
    err = _err(capsys, argv)
    assert "unrecognized arguments" in err and f"did you mean {new}?" in err, err


@pytest.mark.parametrize("argv,value,new", [
    (["track", "--x0", "rest_at_zero"], "rest_at_zero", "rest-at-zero"),
    (["track", "--controller", "fixed_time"], "fixed_time", "fixed-time"),
    (["arm", "track", "--goal", "10", "10", "--x0", "on_reference"], "on_reference",
     "on-reference"),
])
def test_underscore_values_are_refused_with_the_hyphenated_spelling(capsys, argv, value, new):
    err = _err(capsys, argv)
    assert value in err and new in err, err


def test_config_file_old_keys_and_values_are_refused(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text('[controller]\nkind = "fixed_time"\n')
    assert main(["track", "--config", str(f)]) == 2
    assert "did you mean 'fixed-time'" in capsys.readouterr().err
    f.write_text("[trajectory]\neta0_deg = 5.0\n")
    assert main(["track", "--config", str(f)]) == 2
    assert "eta0_deg" in capsys.readouterr().err
    f.write_text("[montecarlo]\ntol = 1e-3\n")
    assert main(["montecarlo", "--config", str(f)]) == 2


def test_no_abbreviated_options(capsys):
    err = _err(capsys, ["track", "--dur", "5"])
    assert "did you mean --duration?" in err or "unrecognized arguments: --dur" in err


@pytest.mark.parametrize("argv", [
    ["track", "--tf", "-1"],
    ["arm", "track", "--goal", "10", "10", "--tf", "-1"],
    ["export-c", "--out", "x", "--start", "1e9"],
])
def test_one_range_wording(capsys, argv):
    err = _err(capsys, argv)
    assert re.search(r"must lie in [\[(]", err), err


def test_help_texts(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    assert "model information (arm info)" not in top
    assert "arm-track" in top or "'arm track'" in top
    with pytest.raises(SystemExit):
        main(["arm", "compare", "--help"])
    assert "(issue 12)" not in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["arm", "track", "--help"])
    text = capsys.readouterr().out
    usage = text.split("\n\n")[0]
    assert re.search(r" --goal DEG", usage) and "[--goal" not in usage
    assert "pd-feedforward" in text
    with pytest.raises(SystemExit):
        main(["track", "--help"])
    text = capsys.readouterr().out
    assert "arm-compiled" not in text and "--initial-condition" not in text
    assert "rk4-zoh" not in text.split("--method")[1].split("\n")[0]
