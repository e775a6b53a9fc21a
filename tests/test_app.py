"""The app's model layer without a browser: settings -> numbers, errors, TOML export, URL."""

from __future__ import annotations

import contextlib
import io
import json
import math
import sys
import tomllib
import warnings

import numpy as np
import pytest

import flexjoint as fj
from flexjoint.app import model as M
from flexjoint.cli import main
from flexjoint.errors import DoubtfulSettingWarning


def _paper_ctrl(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        return fj.FixedTimeNTSMC(**{"alpha": 0.6, "xi": 0.55, "T_e": 0.3, "T_s": 1.0,
                                    "alpha_s": 0.1, **kw})


def _cli_json(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        code = main(argv)
    assert code == 0
    return json.loads(buf.getvalue())


@pytest.mark.slow
def test_defaults_equal_a_direct_library_run():
    out = M.evaluate({})
    assert out.ok and not out.warnings
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
    res = fj.simulate(fj.JointParams.paper(), _paper_ctrl(), ref, t_span=(0, 6), dt=5e-4)
    lib = fj.metrics.tracking_metrics(res, 2.928, tol=1e-3)
    assert out.metrics == lib
    assert out.result.metadata["integrator"].endswith("-compiled")  # the fast path
    assert out.plan_residual_rad == pytest.approx(
        fj.hotp_residual(4.2146e-3, 2.928, fj.JointParams.paper().omega) * math.radians(40),
        rel=1e-12)


def test_mismatch_and_disturbance_reach_the_true_plant():
    s = {"dK_pct": 20.0, "dJ_l_pct": -10.0, "disturbance": "sinusoid", "d_amp": 2.0,
         "d_freq": 0.5, "controller": "finite_time", "initial": "on_reference"}
    out = M.evaluate(s)
    assert out.ok, out.errors
    model = fj.JointParams.paper()
    true = model.replace(K=120.0 * 1.2, J_l=8.0 * 0.9)
    assert out.plant == true and out.model == model
    ref = fj.HOTP(4.2146e-3, 2.928, math.radians(5), math.radians(45))
    dist = fj.Disturbance(sin_amplitudes=[2.0], sin_frequencies=[math.pi])
    res = fj.simulate(true, fj.FiniteTimeNTSMC(), ref, t_span=(0, 6), dt=5e-4, model=model,
                      disturbance=dist, initial_condition="on_reference")
    assert out.metrics == fj.metrics.tracking_metrics(res, 2.928)
    # the mismatch matters (the test can fail)
    assert out.metrics != M.evaluate({**s, "dK_pct": 0.0, "dJ_l_pct": 0.0}).metrics


@pytest.mark.slow
@pytest.mark.parametrize("plan", ["quintic", "cubic", "flatness", "shaped"])
def test_every_plan_runs(plan):
    out = M.evaluate({"plan": plan, "shaper": "zvd", "duration": 6.0})
    assert out.ok, out.errors
    assert out.reference.t_f >= 2.928
    assert out.metrics["t_f_s"] == out.reference.t_f


@pytest.mark.parametrize("settings, field, build", [
    ({"K": -5.0}, "K", lambda: fj.JointParams(K=-5.0, J_m=10.0, J_l=8.0, Mgl=10.0)),
    ({"tf": 0.0}, "tf", lambda: fj.HOTP(4.2146e-3, 0.0, 0.1, 0.8)),
    ({"Ts": 0.2}, "Ts", lambda: _paper_ctrl(T_s=0.2)),
    ({"alpha": 1.5}, "alpha", lambda: _paper_ctrl(alpha=1.5)),
    ({"controller": "finite_time", "alpha2": 0.0}, "alpha2",
     lambda: fj.FiniteTimeNTSMC(alpha2=0.0)),
])
def test_bad_input_carries_the_library_message_on_its_field(settings, field, build):
    with pytest.raises(fj.InvalidParameterError) as info:
        build()
    out = M.evaluate(settings)
    assert not out.ok and out.result is None
    assert out.errors == {field: str(info.value)}


def test_bad_input_that_is_not_a_constructor_argument():
    out = M.evaluate({"dK_pct": -100.0})
    assert set(out.errors) == {"dK_pct"} and "JointParams.K must be > 0" in out.errors["dK_pct"]
    assert "duration must exceed" in M.evaluate({"duration": 2.0}).errors["duration"]
    assert M.evaluate({"eps6": "abc"}).errors == {"eps6": "eps6 must be a number, got 'abc'"}
    assert "finite" in M.evaluate({"tf": float("nan")}).errors["tf"]
    assert set(M.evaluate({"plan": "spline"}).errors) == {"plan"}
    assert "exceeds the app's limit" in M.evaluate({"duration": 2000.0}).errors["duration"]
    diverged = M.evaluate({"alpha_s": 1e-6})  # the driver's own message, not a field's
    assert set(diverged.errors) == {"_"} and "diverge" in diverged.errors["_"]


@pytest.mark.slow
def test_defaults_are_those_of_track():
    """The README's claim: at its defaults the app's verdict is `flexjoint track`'s at its
    defaults (same duration, step, integrator and numbers)."""
    cli = _cli_json(["track", "--json"])
    out = M.evaluate({})
    for key in ("convergence_time_s", "reaching_time_s", "peak_motor_torque_Nm",
                "residual_vibration_amplitude_rad", "residual_vibration_mean_rad", "iae",
                "chattering_index"):
        assert cli[key] == out.metrics[key], key


def test_doubtful_xi_is_a_warning_not_an_error():
    out = M.evaluate({"xi": 0.9})
    assert out.ok and len(out.warnings) == 1 and "xi" in out.warnings[0]


@pytest.mark.parametrize("settings", [
    {"Ts": 2.0, "eps6": 0.01, "K": 100.0, "dt": 5e-4},
    {"plan": "quintic", "controller": "finite_time", "q1": 60.0, "duration": 4.0},
    {"initial": "on_reference", "fe1": "literal", "tol": 2e-3,
     "gravity_compensation": True},
])
def test_toml_export_replays_with_track(settings, tmp_path):
    text = M.track_toml(settings)
    assert "NOT an exact replay" not in text
    cfg = tomllib.loads(text)
    assert cfg["command"] == "track"
    path = tmp_path / "app.toml"
    path.write_text(text, encoding="utf-8")
    _, extra, missing = M.track_config(settings)
    assert not missing
    cli = _cli_json(["track", "--config", str(path), "--json", *extra])
    out = M.evaluate(settings)
    for key in ("convergence_time_s", "reaching_time_s", "peak_motor_torque_Nm",
                "residual_vibration_amplitude_rad", "residual_vibration_mean_rad", "iae"):
        assert cli[key] == out.metrics[key], key
    replay = next(line for line in text.splitlines() if line.startswith("# replay:"))
    assert replay.endswith(" ".join(["app.toml".replace("app", "flexjoint-app"), *extra]))


def test_export_ignores_the_inactive_law():
    # finite-time run with fixed-time fields that would be invalid (T_s < T_e): still exports
    cfg, _, missing = M.track_config({"controller": "finite_time", "Ts": 0.1, "q1": 50.0})
    assert not missing
    assert cfg["controller"]["kind"] == "finite-time" and cfg["controller"]["q1"] == 50.0
    # the unused fixed-time T_s is not exported (or only as its default), never the 0.1
    assert cfg["controller"].get("Ts", 1.0) == 1.0


def test_export_names_what_track_cannot_replay():
    _, _, missing = M.track_config({"plan": "cubic", "dK_pct": 10.0,
                                    "disturbance": "step"})
    assert len(missing) == 3
    assert "NOT an exact replay" in M.track_toml({"plan": "flatness"})
    with pytest.raises(fj.InvalidParameterError):
        M.track_config({"K": "x"})


def test_url_query_round_trip():
    s = {"Ts": 2.0, "plan": "shaped", "shaper": "ei", "gravity_compensation": True}
    q = M.to_query(s)
    assert q == {"Ts": "2.0", "plan": "shaped", "shaper": "ei",
                 "gravity_compensation": "true"}
    back, errors = M.from_query({**{k: [v] for k, v in q.items()}, "bogus": ["1"]})
    assert back == M.coerce(s)[0]
    assert set(errors) == {"_"} and "bogus" in errors["_"]


def test_landscape_is_the_closed_form():
    e, t, a = M.landscape(3.0, 0.5, eps6_range=(0.0, 1.0), tf_range=(1.0, 4.0), n=11)
    assert a.shape == (11, 11)
    assert a[3, 7] == pytest.approx(fj.hotp_residual(e[7], t[3], 3.0) * 0.5, rel=1e-14)


# ------------------------------------------------------------------ Panel object, no server
@pytest.mark.slow
def test_create_returns_a_panel_object_that_updates():
    pn = pytest.importorskip("panel")
    import flexjoint.app

    root = flexjoint.app.create(sync_url=False)
    assert isinstance(root, pn.viewable.Viewable)
    app = root._flexjoint_app
    first = app.last_good.metrics
    app.set(Ts=2.0)
    assert app.last_good.settings["Ts"] == 2.0
    assert app.last_good.metrics["convergence_time_s"] != first["convergence_time_s"]
    good = app.last_good
    app.set(K=-1.0)
    assert app.last_good is good  # the last valid result stays
    assert app.error_panes["K"].visible and "JointParams.K must be &gt; 0" in (
        app.error_panes["K"].object)
    assert app._png_bytes().getvalue().startswith(b"\x89PNG")
    assert b"[controller]" in app._toml_bytes().getvalue()


def test_cli_app_without_panel_exits_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "panel", None)  # import panel -> ImportError
    assert main(["app", "--no-browser", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'pip install "flexjoint[app]"' in err[0]


def test_create_without_panel_names_the_extra(monkeypatch):
    import flexjoint.app

    monkeypatch.setitem(sys.modules, "panel", None)
    with pytest.raises(flexjoint.app.MissingDependencyError, match=r"flexjoint\[app\]"):
        flexjoint.app.create()


@pytest.mark.parametrize("argv", [["--port", "70000"], ["--port", "x"],
                                  ["--host", "no-such-host.invalid"]])
def test_cli_app_bad_options_exit_2(argv, capsys):
    try:
        code = main(["app", "--no-browser", *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


def test_url_query_is_applied_validated_and_written_back(monkeypatch):
    pn = pytest.importorskip("panel")
    from panel.io.location import Location

    from flexjoint.app.ui import SingleJointApp

    loc = Location(search="?Ts=2.0&plan=bogus&K=abc")
    monkeypatch.setattr(pn.state, "_location", loc)
    app = SingleJointApp()
    assert app.last_good.settings["Ts"] == 2.0  # applied
    assert app.last_good.settings["plan"] == "hotp" and app.last_good.settings["K"] == 120.0
    for name in ("plan", "K"):  # not applied, and said so at the field
        assert app.error_panes[name].visible
        assert f"URL setting {name}=" in app.error_panes[name].object
    app.set(Ts=1.5, eta0_deg=10.0)
    assert loc.search == "?eta0_deg=10.0&Ts=1.5"
    app.set(Ts=1.0, eta0_deg=5.0)  # back to the defaults: an empty query
    assert loc.search == ""


# ------------------------------------------------------------------ never a traceback
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -1.0, 1e-300, 1e300, "", "abc", "1e3", None, True]),
    st.integers(-10**6, 10**6))
_FAST_FIELDS = [n for n, f in M.FIELDS.items() if f.kind == "float" and n not in
                ("duration", "dt")]


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_FAST_FIELDS), _VALUES, max_size=4),
       st.sampled_from(["hotp", "quintic", "cubic"]),
       st.sampled_from(["fixed_time", "finite_time"]),
       st.sampled_from(["none", "step", "sinusoid"]))
def test_evaluate_never_raises(values, plan, controller, disturbance):
    s = {**values, "plan": plan, "controller": controller, "disturbance": disturbance,
         "duration": 3.5}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no stray warnings either (doubts are collected)
        out = M.evaluate(s)
    if out.ok:
        assert all(math.isfinite(out.metrics[k]) for k in (
            "residual_vibration_amplitude_rad", "peak_motor_torque_Nm"))
    else:
        assert out.errors and all(isinstance(m, str) and m for m in out.errors.values())
        assert set(out.errors) <= set(M.FIELDS) | {"_"}


# ------------------------------------------------------------------ the arm tab (planar2)
def test_arm_numbers_equal_arm_track(capsys):
    from flexjoint.app.arm_model import evaluate_arm

    out = evaluate_arm({"goal1_deg": 45.0, "controller": "pd-gravity",
                        "feedforward": "static"})
    assert out.ok, out.errors
    assert main(["arm", "track", "--robot", "planar2", "--goal", "45", "-30", "--controller",
                 "pd-gravity", "--feedforward", "static", "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    for key in ("convergence_time_s", "residual_vibration_rad", "peak_motor_torque_Nm",
                "solver"):
        assert out.numbers[key] == cli[key], key
    assert out.modes_hz.shape == (25, 2) and np.all(out.modes_hz[:, 0] < out.modes_hz[:, 1])


def test_arm_kinematics_and_exaggeration():
    from flexjoint.app.arm_model import drawn_angles, forward_kinematics

    p = forward_kinematics([0.0, 0.0], 0.5, 0.4)
    assert np.allclose(p, [[0, 0], [0.5, 0], [0.9, 0]])
    p = forward_kinematics([math.pi / 2, -math.pi / 2], 0.5, 0.4)
    assert np.allclose(p, [[0, 0], [0, 0.5], [0.4, 0.5]])
    assert np.allclose(drawn_angles([0.1, 0.2], [0.0, 0.3], 10.0), [1.0, -0.7])


@pytest.mark.slow
def test_arm_tab_builds_on_first_open_and_reports_bad_input():
    pytest.importorskip("panel")
    import flexjoint.app

    root = flexjoint.app.create(sync_url=False)
    assert root._flexjoint_arm is None
    root._flexjoint_tabs.active = 1
    arm = root._flexjoint_arm
    first = arm.out.numbers
    arm.widgets["goal1_deg"].value = 45.0
    assert arm.out.numbers["peak_motor_torque_Nm"] != first["peak_motor_torque_Nm"]
    good = arm.out
    arm.widgets["tf"].value = -1.0
    assert arm.error.visible and "t_f" in arm.error.object and arm.out is good
    arm.player.value = 10
    assert len(arm.stick.data["x"]) == 3


@pytest.mark.parametrize("port,warned", [(5061, True), (6000, True), (5006, False)])
def test_app_warns_on_ports_browsers_refuse(monkeypatch, capsys, port, warned):
    """Issue 24: ``--port 5061`` served silently on a port Chromium and Firefox refuse
    (ERR_UNSAFE_PORT); now one warning line on stderr (the server still starts)."""
    import flexjoint.app as app_pkg
    from flexjoint.cli import app as cli_app

    calls = []
    monkeypatch.setattr(app_pkg, "serve", lambda **kw: calls.append(kw))
    monkeypatch.setattr(cli_app, "_check_bind", lambda host, p: None)
    assert main(["app", "--no-browser", "--port", str(port)]) == 0
    assert calls and calls[0]["port"] == port
    err = capsys.readouterr().err.strip().splitlines()
    if warned:
        assert len(err) == 1 and "ERR_UNSAFE_PORT" in err[0] and str(port) in err[0], err
    else:
        assert not err, err


def test_layout_fixes_of_issue_24():
    """ε6's number box is wide enough for its digits; every time panel has a time label;
    (f)'s legend is outside the map; the gains start folded and the Plant card follows the
    Controller (above the fold); the arm tab's legends sit beside their plots."""
    pytest.importorskip("panel")
    import flexjoint.app

    root = flexjoint.app.create(sync_url=False)
    app = root._flexjoint_app
    assert app.widgets["eps6"]._value_edit.width >= 110
    grid = app.plots.objects[0].object
    figs = [f for row in grid.children for f in ([row[0]] if isinstance(row, tuple) else [])]
    assert len(figs) == 6
    assert all(f.xaxis[0].axis_label for f in figs[:5])
    assert app.landscape_fig.legend[0] in app.landscape_fig.below
    app.panel()
    titles = [c.title for c in app.panel()[0].objects]
    assert titles.index(fj.app.model.GROUPS["plant"]) == 2
    assert app.cards["fixed_time"].collapsed and not app.cards["plant"].collapsed
    root._flexjoint_tabs.active = 1
    arm = root._flexjoint_arm
    figs = [p.object for p in arm.plots.objects[1].objects]
    assert all(f.legend[0] in f.right for f in figs)
