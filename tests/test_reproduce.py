"""Tests of ``flexjoint reproduce`` (issue 4): files, finiteness, offline HTML, panels, claims."""

from __future__ import annotations

import csv
import json
import math
import re
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint import FixedTimeNTSMC
from flexjoint.cli import main
from flexjoint.errors import DoubtfulSettingWarning, InvalidParameterError
from flexjoint.experiments import reproduction as rp
from flexjoint.presentation.plotting.paper import FIGURE_FUNCTIONS, figure_bytes, make_figure
from flexjoint.presentation.report import errata_markdown, markdown_to_html

pytestmark = pytest.mark.slow  # slow tier (README, Run the tests)

VERDICTS = {"reproduced", "differs", "cannot be checked"}


@pytest.fixture(scope="module")
def data():
    """One quick reproduction, in-process (the numbers behind the files)."""
    return rp.run_reproduction(rp.ReproductionConfig(quick=True))


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """The quick reproduction written through the CLI entry point."""
    d = tmp_path_factory.mktemp("repro")
    rc = main(["reproduce", "--quick", "--quiet", "--out", str(d)])
    assert rc == 0
    return d


def _expected_files(data) -> set[str]:
    names = {"summary.json", "timings.json", "report.html", "claims.csv"}
    for key, fd in data.figures.items():
        names.add(f"{key}.png")
        for table in fd.tables:
            names.add(f"{key}.csv" if table == "" else f"{key}_{table}.csv")
    return names


def test_every_listed_file_is_written(out, data):
    expected = _expected_files(data)
    present = {p.name for p in out.iterdir()}
    assert expected <= present, sorted(expected - present)
    # one figure per paper figure 3-12 plus the fixed-time property figure
    assert set(data.figures) == set(rp.FIGURE_KEYS)
    for n in (3, 4, 5, 6, 7, 8, 9, 10, 11, 12):
        assert any(k.startswith(f"fig{n:02d}_") for k in data.figures), n
    for name in expected:
        assert (out / name).stat().st_size > 0, name


def _walk_numbers(obj, path="summary"):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _walk_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _walk_numbers(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, obj


def test_summary_numbers_are_all_finite(out):
    summary = json.loads((out / "summary.json").read_text())
    numbers = list(_walk_numbers(summary))
    assert len(numbers) > 100
    bad = [(p, v) for p, v in numbers if not math.isfinite(v)]
    assert not bad, bad[:5]
    for key in ("config", "summary", "claims", "versions", "files", "sources"):
        assert key in summary
    assert summary["config"]["seed"] == 2024
    # wall-clock times are kept out of the compared data (they go to timings.json)
    assert not {"run_time_s", "stage_times_s", "timings_s"} & set(summary)
    timings = json.loads((out / "timings.json").read_text())
    assert timings["run_time_s"] > 0 and timings["stage_times_s"]


def test_report_is_self_contained(out, data):
    page = (out / "report.html").read_text(encoding="utf-8")
    attrs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", page, flags=re.I)
    assert attrs, "expected embedded images"
    external = [a for a in attrs if re.match(r"\s*(https?:)?//", a, flags=re.I)]
    assert not external, external
    # only embedded images and in-page anchors (the table of contents)
    images = [a for a in attrs if a.startswith("data:image/png;base64,")]
    anchors = [a for a in attrs if a.startswith("#")]
    assert len(images) + len(anchors) == len(attrs), [
        a for a in attrs if a not in images and a not in anchors][:3]
    assert len(images) >= len(data.figures)
    ids = set(re.findall(r"""\bid\s*=\s*["']([^"']+)["']""", page))
    assert {a[1:] for a in anchors} <= ids  # every TOC link resolves
    assert "<script" not in page.lower() and "<link" not in page.lower()
    # claims table with every claim and verdict, and the errata below it
    for c in data.claims:
        assert f'<td class="cid" data-label="id">{c.id}</td>' in page
    assert page.index("Claims: paper vs flexjoint") < page.index("Paper errata")
    first_heading = next(line for line in errata_markdown().splitlines()
                         if line.startswith("#"))
    assert first_heading.lstrip("# ").split(":")[0] in page
    for word in ("Configuration", "seed", "numpy", "run time of flexjoint reproduce"):
        assert word in page


@pytest.mark.parametrize("key", list(rp.FIGURE_KEYS))
def test_figure_panel_count(data, key):
    fig = make_figure(data.figures[key])
    assert len(fig.axes) == rp.FIGURE_KEYS[key]
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel(), key
        assert "[" in ax.get_ylabel(), f"{key}: y label without unit"
        assert ax.lines, key


def test_tracking_panels_are_the_papers(data):
    fig = make_figure(data.figures["fig11_track_eta15_ts1"])
    labels = [ax.get_ylabel() for ax in fig.axes]
    for word in ("motor angle", "E = η − ϑ", "$e_{1}$", "$e_{2}$", "control input", "sliding"):
        assert any(word in lab for lab in labels), word
    assert all("deg" in lab for lab in labels[:4])  # angles in degrees
    # reference and both controllers in the motor-angle panel
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    for word in ("reference", "fixed-time", "finite-time"):
        assert sum(word in lab for lab in labels) == 1, (word, labels)


def test_csv_matches_summary(out, data):
    with open(out / "fig09_track_eta5_ts1.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], np.array(rows[1:], dtype=float)
    col = dict(zip(head, body.T, strict=True))
    tol = data.config.tol_e1_rad
    above = np.abs(np.radians(col["e1_deg_fixed"])) >= tol
    t_conv = col["t_s"][np.nonzero(above)[0][-1] + 1]
    got = data.summary["tracking"]["fig09_track_eta5_ts1"]["fixed"]["e1_convergence_time_s"]
    assert t_conv == pytest.approx(got, abs=1e-9)
    # motor angle + e1 = reference (eq. 3), read back from the CSV in degrees
    np.testing.assert_allclose(col["theta_deg_fixed"] + col["e1_deg_fixed"],
                               col["reference_deg"], atol=1e-6)


def test_claims_table_is_complete(data):
    ids = [c.id for c in data.claims]
    assert len(ids) == len(set(ids))
    assert {c.verdict for c in data.claims} <= VERDICTS
    for c in data.claims:
        assert c.claim and c.paper and c.flexjoint
        if c.verdict != "reproduced":
            assert c.detail, f"{c.id}: a verdict other than 'reproduced' needs a reason"
    where = " ".join(c.where for c in data.claims)
    for section in ("Abstract", "§4.1", "§4.2", "Conclusion"):
        assert section in where


def test_millimetre_claims_need_a_link_length(data):
    """Without L the mm claims cannot be checked; with L they are converted (L × angle)."""
    mm_ids = ("A1", "T4", "T9")
    no_len = {c.id: c for c in data.claims}
    assert all(no_len[i].verdict == "cannot be checked" for i in mm_ids)
    L = 0.5
    cfg = rp.ReproductionConfig(quick=True, link_length_m=L)
    with_len = {c.id: c for c in rp.build_claims(cfg, data.summary)}
    for i in mm_ids:
        assert with_len[i].verdict in {"reproduced", "differs"}
    rad = data.summary["tracking"]["fig09_track_eta5_ts1"]["fixed"][
        "residual_amplitude_E_after_tf_rad"]
    assert f"{rad * L * 1000:.3g} mm" in with_len["T4"].flexjoint


def test_fixed_time_bound_holds_for_the_sliding_phase(data):
    """Independent check of the bound the reproduction quotes (the controller's own
    ``time_bounds``): integrate the sliding dynamics ė1 = −c(f_e1 + sig(e1)^{1+α}) (s = 0)
    with solve_ivp from small to huge e1(0)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DoubtfulSettingWarning)
        ctrl = FixedTimeNTSMC(alpha=0.6, xi=0.55, T_e=0.3, T_s=1.0, alpha_s=0.1)
    tol = 1e-3
    bounds = ctrl.time_bounds(tol)
    # the reproduction quotes exactly the controller's bounds (no private copy)
    ft = data.summary["fixed_time_property"]
    assert ft["bound_source"] == "flexjoint.FixedTimeNTSMC.time_bounds"
    assert ft["bound_s"] == pytest.approx(bounds["convergence_bound_s"], abs=1e-12)
    assert not hasattr(rp, "fixed_time_bound")
    sliding_budget = bounds["convergence_bound_s"] - bounds["reaching_s"]  # phases 2 + 3

    def rhs(t, y):
        e = y[0]
        return [-ctrl.c * (float(ctrl.fe1_value(e)) + abs(e) ** 1.6 * np.sign(e))]

    def hit(t, y):
        return abs(y[0]) - tol

    hit.terminal = True
    for e0 in (0.05, 0.5, 3.0, 100.0, 1e4, 1e8):
        sol = solve_ivp(rhs, (0.0, 50.0), [e0], events=hit, rtol=1e-10, atol=1e-13,
                        method="LSODA")
        t_hit = sol.t_events[0][0]
        assert t_hit <= sliding_budget + 1e-6, (e0, t_hit, sliding_budget)
    # independence of e1(0): the outer phase alone stays below its bound even for huge e1(0)
    sol = solve_ivp(rhs, (0.0, 50.0), [1e8], events=lambda t, y: abs(y[0]) - ctrl.xi,
                    rtol=1e-10, atol=1e-13, method="LSODA")
    assert sol.t_events[0][0] <= bounds["sliding_outside_s"]


def test_sweep_respects_bound_and_finite_time_depends_on_e1_0(data):
    ft = data.summary["fixed_time_property"]
    assert ft["fixed_within_bound"]
    assert all(v is not None and v <= ft["bound_s"] for v in ft["t_conv_fixed_s"])
    finite = [math.inf if v is None else v for v in ft["t_conv_finite_s"]]
    assert finite[-1] > finite[0]  # finite-time convergence slows with e1(0)


@pytest.mark.parametrize("argv, needle", [
    (["--format", "gif"], "--format"),
    (["--link-length", "-1"], "link-length"),
    (["--seed", "-3"], "--seed"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    rc = main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_out_must_be_a_folder(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    rc = main(["reproduce", "--quick", "--quiet", "--out", str(f)])
    assert rc == 2 and "not a folder" in capsys.readouterr().err


def test_figure_formats(data):
    fig = make_figure(data.figures["fig03_fe1"])
    assert figure_bytes(fig, "png").startswith(b"\x89PNG")
    assert b"<svg" in figure_bytes(fig, "svg")
    assert figure_bytes(fig, "pdf").startswith(b"%PDF")
    with pytest.raises(InvalidParameterError, match="format must be one of"):
        figure_bytes(fig, "gif")
    for fmt in ("png", "svg", "pdf"):  # deterministic bytes for identical figures
        one, two = (figure_bytes(make_figure(data.figures["fig03_fe1"]), fmt)
                    for _ in range(2))
        assert one == two, fmt
    assert set(FIGURE_FUNCTIONS) == set(rp.FIGURE_KEYS)


def test_markdown_escapes_html_and_keeps_links_as_text():
    page = markdown_to_html("# T\n\nSee [the site](https://example.org) <b>x</b> and `a<b`.\n\n"
                            "- item *one*\n- item **two**\n")
    assert "href" not in page and "<b>" not in page and "&lt;b&gt;" in page
    assert "the site" in page and "(https://example.org)" in page
    assert "<code>a&lt;b</code>" in page and "<em>one</em>" in page
    assert "<strong>two</strong>" in page and "**" not in page
    assert re.match(r"<h2 id=\"t\">T</h2>", page)


def test_markdown_math_becomes_inline_svg():
    """Math in one way (issue 24): $...$, $$...$$ and the prose's notation (T_s, x^{..})
    all become inline SVG drawn by matplotlib's mathtext; no MathML."""
    page = markdown_to_html("Inline $c = \\pi/(2(T_s - T_e)\\alpha)$ and\n\n$$\nA^2 = x\n$$\n"
                            "and V^{(2−μ)/2} in text, T_s = 1 s, time_bounds.")
    assert "<math" not in page and "$" not in page
    labels = re.findall(r'aria-label="([^"]*)"', page)
    assert labels[:2] == ["c = \\pi/(2(T_s - T_e)\\alpha)", "A^2 = x"]
    assert "V^{(2-\\mu )/2}" in labels and "T_{s}" in labels
    assert "time_bounds" in page and "T_s" not in re.sub(r'aria-label="[^"]*"', "", page)
    assert page.count('<path d="M') >= 4   # each formula drawn as an outline


def test_config_validation():
    with pytest.raises(InvalidParameterError, match="link_length_m"):
        rp.ReproductionConfig(link_length_m=0.0)
    with pytest.raises(InvalidParameterError, match="dt_s"):
        rp.ReproductionConfig(dt_s=0.5)
    cfg = rp.ReproductionConfig(quick=True)
    assert cfg.dt_s == 2e-3 and cfg.n_sweep == 4


def test_markdown_pipe_tables():
    page = markdown_to_html("x\n\n| a | b |\n|---|---|\n| 1 | `2` |\n| 3 | 4 |\n")
    assert page.count("<table>") == 1 and page.count("<tr>") == 3
    assert "<th>a</th>" in page and "<td><code>2</code></td>" in page
    assert '<div class="scroll"><table>' in page  # wide tables scroll in their own box


def test_errata_tables_render_as_tables():
    md = errata_markdown()
    n_tables = sum(1 for a, b in zip(md.splitlines(), md.splitlines()[1:], strict=False)
                   if a.lstrip().startswith("|") and set(b.strip()) <= set("|-: ") and "---" in b)
    assert markdown_to_html(md).count("<table>") == n_tables


def test_beyond_failure_reported_not_fatal_no_progress_off_tty(tmp_path, monkeypatch, capsys):
    import flexjoint.experiments.beyond as beyond

    def boom(**kwargs):
        raise RuntimeError("synthetic failure")

    monkeypatch.setattr(beyond, "beyond_summary", boom)
    d = tmp_path / "o"
    rc = main(["reproduce", "--quick", "--out", str(d), "--json"])
    cap = capsys.readouterr()
    assert rc == 0
    # stderr is not a terminal under pytest: no progress line, only the one note
    assert "synthetic failure" in cap.err and cap.err.count("\n") == 1
    index = json.loads(cap.out)
    assert "report.html" in index["files"] and sum(index["verdicts"].values()) > 10
    assert "synthetic failure" in json.loads((d / "summary.json").read_text())["beyond"]["error"]
    assert "Not available" in (d / "report.html").read_text(encoding="utf-8")


def test_written_files_are_readable_like_plain_files(out):
    import os

    mask = os.umask(0)
    os.umask(mask)
    for name in ("report.html", "summary.json", "fig09_track_eta5_ts1.csv"):
        assert (out / name).stat().st_mode & 0o777 == 0o666 & ~mask, name


def test_claims_do_not_depend_on_the_integrator(data):
    """Sampled control (rk4-zoh) and continuous control in the RK4 stages (rk4) agree on the
    convergence times the claims quote to within a few time steps."""
    ic = data.summary["integrator_check"]
    assert ic["primary"] == "rk4-zoh" and ic["other"] in {"rk4", "rk4-compiled"}
    assert ic["max_abs_difference_s"] is not None
    assert ic["max_abs_difference_s"] <= 5 * data.config.dt_s
    assert len(ic["fixed"]["primary_s"]) == len(rp.SCENARIOS)


def test_config_file_sets_plant_and_pso_and_cli_wins(tmp_path, capsys):
    cfg = tmp_path / "repro.toml"
    cfg.write_text('command = "reproduce"\n[plant]\nK = 130.0\n[pso]\nseed = 7\n'
                   "iterations = 5\n[controller]\nxi = 0.3\n")
    d = tmp_path / "o"
    rc = main(["reproduce", "--quick", "--quiet", "--no-beyond", "--seed", "9",
               "--config", str(cfg), "--out", str(d)])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((d / "summary.json").read_text())
    assert summary["params"]["K"] == 130.0
    assert summary["config"]["seed"] == 9          # explicit option beats the file
    assert summary["config"]["pso_iterations"] == 5
    assert summary["config"]["xi"] == 0.3
    assert summary["summary"]["doubtful_settings"] == []   # ξ = 0.3 < 1/e: no warning
    assert summary["config_file"] == str(cfg)
    assert len(summary["summary"]["pso"]["global_minima_t_f_s_at_eps6_0"]) >= 1


@pytest.mark.parametrize("text, needle", [
    ("[controller]\nTs = 2.0\n", "'Ts' in [controller] is not used by 'reproduce' (the "
                                 "paper's scenarios use T_s = 1 s and 2 s"),
    ("[trajectory]\ntf = 3.0\n", "[trajectory] cannot be set for 'reproduce'"),
    # the reproduction's own methods (the vocabulary's per-command values): another
    # integrator is refused with the list it can use
    ('[simulation]\nmethod = "scipy"\n', "[simulation] method must be one of 'auto', "
                                         "'rk4-zoh-compiled', 'rk4-compiled', 'rk4-zoh', "
                                         "'rk4', got 'scipy'"),
    ('[simulation]\nmethod = "rk45"\n', "[simulation] method must be one of"),
    ("[controller]\nTss = 2.0\n", "did you mean 'Ts'"),
])
def test_config_keys_reproduce_cannot_honour_are_rejected(tmp_path, capsys, text, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    rc = main(["reproduce", "--quick", "--quiet", "--config", str(cfg),
               "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_claims_csv_is_the_claims_table(out, data):
    with open(out / "claims.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["id"] for r in rows] == [c.id for c in data.claims]
    assert [r["verdict"] for r in rows] == [c.verdict for c in data.claims]


def test_quoted_numbers_match_independent_closed_forms(out, data):
    s = data.summary
    # Fig. 7: the cubic 3τ² − 2τ³ starts with acceleration 6Δ/t_f² (Δ = 10°, t_f = 3 s)
    assert s["case3"]["cubic_acceleration_at_start_rad_s2"] == pytest.approx(
        6 * math.radians(10.0) / 9.0, abs=1e-12)
    assert s["case3"]["hotp_acceleration_at_start_rad_s2"] == pytest.approx(0.0, abs=1e-12)
    # Table 2: closed form vs two independent time-domain simulations
    for row in s["table2"]:
        for key in ("simulated_residual_amplitude_normalized",
                    "simulated_gravity_residual_amplitude_normalized"):
            assert row[key] == pytest.approx(row["residual_amplitude_normalized"], abs=1e-8)
    # Fig. 8(c) CSV: the sampled residual of the paper's optimum matches the closed form
    with open(out / "fig08_pso_residual_hotp_vs_cubic.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    col = dict(zip(rows[0], np.array(rows[1:], dtype=float).T, strict=True))
    y = np.radians(col["deviation_deg_HOTP_paper_optimum"])
    amp = s["hotp_vs_cubic"]["hotp_amplitude_rad"]
    assert 0.5 * (y.max() - y.min()) == pytest.approx(amp, abs=2e-3 * amp)
    # monotonic HOTP exactly for |ε6| <= 10 (sampled check agrees with the interval)
    assert s["monotone_eps6_interval"] == {"min": -10.0, "max": 10.0}
    sampled = s["monotone_eps6_sampled"]
    assert sampled["10.0"] and sampled["-10.0"] and not sampled["10.5"]
    assert not sampled["-10.5"]


def test_run_reproduction_validates_its_arguments():
    from flexjoint.errors import InvalidTypeError

    with pytest.raises(InvalidTypeError, match="config must be a ReproductionConfig"):
        rp.run_reproduction({"quick": True})
    with pytest.raises(InvalidTypeError, match="params must be a JointParams"):
        rp.run_reproduction(rp.ReproductionConfig(quick=True), params=120.0)
    with pytest.raises(InvalidTypeError, match="progress must be a callable"):
        rp.run_reproduction(rp.ReproductionConfig(quick=True), progress="yes")
    with pytest.raises(InvalidParameterError, match="method must be one of"):
        rp.ReproductionConfig(method="euler")
    with pytest.raises(InvalidTypeError, match="quick must be True or False"):
        rp.ReproductionConfig(quick="no")


def test_non_finite_beyond_data_is_reported_not_written(monkeypatch):
    import flexjoint.experiments.beyond as beyond
    from flexjoint.cli import reproduce as cli_rep

    monkeypatch.setattr(beyond, "beyond_summary", lambda **kw: {"x": [1.0, float("nan")]})
    got = cli_rep._beyond(True, 0)
    assert "non-finite number at beyond.x[1]" in got["error"]


def test_same_seed_gives_bit_identical_data_files_in_one_process(out, tmp_path, monkeypatch):
    """Issue 7 determinism: a second run with the same inputs and seed writes byte-identical
    data (summary.json, every CSV and figure, resolved_config.toml, manifest.json); only
    timings.json and the run-time lines of report.html carry wall-clock times.

    The second run is the CLI with no worker processes (``write_reproduction``'s
    ``parallel=False``), ``out`` the CLI's default (the paper's figures and the arm studies
    in forked workers on >= 2 cores): the same files also say that the workers change
    nothing (one reproduction for both claims)."""
    from flexjoint.cli import reproduce as cli_rep

    monkeypatch.setattr(cli_rep, "_workers_available", lambda: False)
    rc = main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path)])
    assert rc == 0
    names = sorted(p.name for p in out.iterdir() if p.name not in {"timings.json",
                                                                   "report.html"})
    assert "summary.json" in names and len(names) > 10
    assert {"resolved_config.toml", "manifest.json"} <= set(names)
    differ = [n for n in names if (out / n).read_bytes() != (tmp_path / n).read_bytes()]
    assert not differ, differ


@pytest.mark.slow
def test_reproduce_replays_from_its_resolved_config(out, tmp_path):
    """reproduce writes resolved_config.toml with the values it used (mode defaults filled
    in); `--config` of that file alone regenerates every figure, CSV and the claims table
    byte for byte (summary.json differs only in the recorded config_file)."""
    import json
    import tomllib

    cfg = tomllib.loads((out / "resolved_config.toml").read_text(encoding="utf-8"))
    assert cfg["command"] == "reproduce"
    assert cfg["reproduce"] == {"quick": True, "beyond": True}
    assert cfg["simulation"] == {"dt": 2e-3, "duration": 5.0, "method": "rk4-zoh-compiled"}
    assert cfg["pso"] == {"particles": 50, "iterations": 15, "seed": 2024}
    again = tmp_path / "again"
    assert main(["reproduce", "--quiet", "--config", str(out / "resolved_config.toml"),
                 "--out", str(again)]) == 0
    # wall-clock times inside; the folder manifest records its own identity (config_file)
    timing = {"timings.json", "report.html", "summary.json", "manifest.json"}
    for f in sorted(p.name for p in out.iterdir()):
        if f not in timing:
            assert (out / f).read_bytes() == (again / f).read_bytes(), f
    ma = json.loads((out / "manifest.json").read_text())
    mb = json.loads((again / "manifest.json").read_text())
    # the replay spells every option out (its identity lists them), same command and seed
    assert (ma["command"], ma["seed"]) == (mb["command"], mb["seed"]) == ("reproduce", 2024)
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((again / "summary.json").read_text())
    assert b.pop("config_file") == str(out / "resolved_config.toml")
    a.pop("config_file")
    assert a == b


def _text_boxes(texts, renderer):
    return [(t.get_text(), t.get_window_extent(renderer)) for t in texts
            if t.get_visible() and t.get_text().strip()]


def _overlapping(boxes):
    out = []
    for i, (ta, a) in enumerate(boxes):
        for tb, b in boxes[i + 1:]:
            if a.overlaps(b) and a.intersection(a, b).width > 0.5 and \
                    a.intersection(a, b).height > 0.5:
                out.append((ta, tb))
    return out


@pytest.mark.parametrize("key", list(rp.FIGURE_KEYS))
def test_figure_tick_labels_do_not_overlap_and_no_duplicate_title(data, key):
    """Issue 24: Fig. 8(b)'s symlog labels 10⁻², 0, −10⁻² overlapped; every figure's title
    was drawn twice in the report (the page's heading and the figure's suptitle)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = make_figure(data.figures[key])
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()
    assert fig._suptitle is None or not fig._suptitle.get_text(), key
    assert fig.get_label(), "the title is kept as the figure's label (file metadata)"
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            boxes = _text_boxes(axis.get_ticklabels(), renderer)
            assert not _overlapping(boxes), (key, _overlapping(boxes))
        ylab = ax.get_ylabel()
        assert not re.match(r"\([a-f]\) ", ylab), f"{key}: y label repeats the panel letter"


@pytest.mark.parametrize("key", [k for k in rp.FIGURE_KEYS if "track" in k])
def test_tracking_insets_stay_inside_their_panel(data, key):
    """Issue 24: the raw-signal insets of panels (d)/(e) had a title drawn over the data and
    connector lines crossing into the neighbouring panel; panel (e)'s second axis ran
    downwards (u = −τ/J_m)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.patches import ConnectionPatch

    fig = make_figure(data.figures[key])
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    assert not fig.findobj(ConnectionPatch)
    n_insets = 0
    for ax in fig.axes:
        box = ax.get_window_extent(r)
        for child in ax.child_axes:
            n_insets += 1
            cb = child.get_window_extent(r)
            assert box.x0 - 1 <= cb.x0 and cb.x1 <= box.x1 + 1, key
            assert box.y0 - 1 <= cb.y0 and cb.y1 <= box.y1 + 1, key
            assert not child.get_title(), "the inset's label sits inside it"
            lo, hi = child.get_ylim()
            assert lo < hi
        lo, hi = ax.get_ylim()
        assert lo < hi, f"{key}: an axis runs downwards"
    assert n_insets >= 1, "the finite-time chattering has a raw-signal inset"
    # panel (e) is scaled to its data: the curves use most of its height
    e = fig.axes[4]
    ys = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in e.lines])
    lo, hi = e.get_ylim()
    for coll in e.collections:
        for path in coll.get_paths():
            ys = np.concatenate([ys, path.vertices[:, 1]])
    assert (np.nanmax(ys) - np.nanmin(ys)) / (hi - lo) > 0.7, key


def test_a_failing_worker_is_rerun_in_this_process():
    """A job that fails in its worker (here: only there) runs again in the parent, so the
    parent's own result (or its own traceback) is what the caller gets."""
    import os

    from flexjoint.cli import reproduce as cli_rep

    if not cli_rep._workers_available():
        pytest.skip("needs fork and >= 2 cores")
    parent = os.getpid()
    seen = []

    def job(x, progress):
        progress(0.5)
        if os.getpid() != parent:
            raise RuntimeError("only in the worker")
        return x * 2

    j = cli_rep._Job(job, (21,), seen.append, parallel=True)
    assert j.result() == 42
    assert 0.5 in seen       # the worker's progress and the rerun's both arrive


def test_a_killed_reproduction_leaves_no_worker_behind(tmp_path):
    """SIGKILL of the command (nothing of it runs any more): its forked workers die with it
    (PR_SET_PDEATHSIG) instead of living on as orphans holding the folder's lock and blocked
    on their result pipe (which hung a folder test for minutes)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    if sys.platform != "linux":   # pragma: no cover
        pytest.skip("parent-death signal is Linux's")
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", "reproduce", "--quick",
                             "--quiet", "--out", str(tmp_path / "r")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[str] = []
    t_end = time.monotonic() + 120
    while not kids and proc.poll() is None and time.monotonic() < t_end:
        time.sleep(0.2)
        kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                              text=True).stdout.split()
    if not kids:   # pragma: no cover - finished first, or no workers on this machine
        proc.kill()
        proc.wait()
        pytest.skip("no worker process seen")
    proc.send_signal(signal.SIGKILL)
    proc.wait()

    def alive(pid):
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split()[2] != "Z"
        except FileNotFoundError:
            return False

    t_end = time.monotonic() + 10
    while any(alive(k) for k in kids) and time.monotonic() < t_end:
        time.sleep(0.1)
    left = [k for k in kids if alive(k)]
    for k in left:   # never leave them to the rest of the suite
        os.kill(int(k), signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"
