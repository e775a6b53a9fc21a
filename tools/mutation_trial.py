# ruff: noqa: E501  (the mutant table keeps one snippet per line)
"""A reproducible mutation trial of the test suite (issue 22, item 7): not a test.

Each mutant is one realistic bug (off-by-one, wrong sign, wrong exponent, ``>`` for ``>=``,
swapped arguments, missing ``abs``, dropped term, changed range): a file, an exact snippet
that occurs once in it, its replacement, the test files a developer would run after
touching that file (and the obvious neighbours), and a one-line description. For each
mutant the script applies the change in this working tree, runs the selected tests
(``pytest -x -q -p no:cacheprovider -m "not slow"`` under ``timeout``), records
killed/survived and the time, and restores the file byte for byte (and its mtime, so that
numba's and Python's caches of the original stay valid). A mutant is *killed* when the
selection fails, *survives* when it passes; a selection that runs out of time is reported as
``timeout`` and counted as neither (rerun it with a longer ``--timeout``).

Kernel mutants (``src/flexjoint/_compiled/``): numba caches a kernel by its own source file
only, so a kernel that inlines a callee of the mutated module (``lanes`` inlines
``closed_loop``'s law) would run stale cached code. For these the script empties the cache
entries of the mutated module and of every ``_compiled`` module that imports it before the
run, and puts the original cache files back afterwards.

Usage (from the repository root; writes nothing into the repository)::

    python tools/mutation_trial.py --list
    python tools/mutation_trial.py                      # every mutant
    python tools/mutation_trial.py cl-dop853-exp red-rms --json /tmp/trial.json
    python tools/mutation_trial.py --check              # every snippet occurs exactly once

The outcome of the last trial is in ``docs/testing.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "flexjoint"
COMPILED = SRC / "_compiled"


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str            # relative to src/flexjoint
    old: str             # occurs exactly once in the file
    new: str
    tests: tuple[str, ...]
    what: str
    slow_too: bool = False   # run the selection's slow tests too
    equivalent: str = ""     # why the mutant cannot change any result (not counted)


def M(id, file, old, new, tests, what, **kw) -> Mutant:  # noqa: N802 (a table)
    return Mutant(id, file, old, new, tuple(f"tests/{t}" for t in tests.split()), what, **kw)


MUTANTS: list[Mutant] = [
    # ----------------------------------------------------------------- numba kernels
    M("cl-s-sign", "_compiled/closed_loop.py",
      "s = e2 + c * (f + sg * ae * p_al)", "s = e2 + c * (f - sg * ae * p_al)",
      "test_kernels.py test_simfast.py", "compiled fixed-time law: sign of the sig(e1)^(1+a) term of s"),
    M("cl-check-abs", "_compiled/closed_loop.py",
      "        if abs(v) > bound:", "        if v > bound:",
      "test_kernels.py test_simulate_divergence.py test_pins_mutants.py",
      "compiled state guard: missing abs (a state running to -inf is not out of bound)"),
    M("cl-dop853-exp", "_compiled/closed_loop.py",
      "err_norm ** (-0.117)", "err_norm ** (-0.2)",
      "test_pins.py test_kernels.py test_simulate.py",
      "compiled DOP853 step controller: accepted-step exponent -0.117 -> -0.2 (the order)"),
    M("cl-rdd-tf", "_compiled/closed_loop.py",
      "rdd = amp * _horner(refc, 2, tau) / (t_f**2)", "rdd = amp * _horner(refc, 2, tau) / t_f",
      "test_kernels.py test_simfast.py",
      "compiled reference: plan acceleration divided by t_f, not t_f^2"),
    M("sk-window", "_compiled/study_kernels.py",
      "    if t >= t_f:\n        if E > acc[0]:", "    if t > t_f:\n        if E > acc[0]:",
      "test_study_kernels.py test_reduce.py",
      "in-kernel residual window: t > t_f instead of t >= t_f"),
    M("sk-iae", "_compiled/study_kernels.py",
      "out_m[4] = h * (acc[5] - 0.5 * (acc[6] + acc[7]))", "out_m[4] = h * acc[5]",
      "test_study_kernels.py test_reduce.py",
      "in-kernel IAE: rectangle sum (trapezoid end correction dropped)"),
    M("lanes-chat", "_compiled/lanes.py",
      "math.sqrt(S[_CH * W + l] / n_ch) if n_ch > 0", "math.sqrt(S[_CH * W + l] / (n_ch + 1)) if n_ch > 0",
      "test_lanes.py", "lanes kernel: chattering RMS over n+1 pairs (off by one)"),
    M("arm-pd-sign", "_compiled/arm.py",
      "return -(gains[j, 3] + gains[j, 1] * e1 + gains[j, 2] * e2) / gains[j, 4], 0.0, 0.0",
      "return -(gains[j, 3] + gains[j, 1] * e1 - gains[j, 2] * e2) / gains[j, 4], 0.0, 0.0",
      "test_arms.py test_arm_pd_feedforward.py",
      "arm kernel: PD + gravity law with the derivative term's sign flipped"),
    M("dig-quant", "_compiled/digital.py",
      "return dq * math.floor(x / dq + 0.5)", "return dq * math.floor(x / dq)",
      "test_digital.py", "digital kernel: encoder quantisation truncates instead of rounding"),
    # ----------------------------------------------------------------- controller laws
    M("ft-s-sign", "control/fixed_time.py",
      "s = e2 + c * (f + ae * ae_al * sg)", "s = e2 + c * (f - ae * ae_al * sg)",
      "test_control.py test_simulate.py", "fixed-time law (numpy): sign of the sig(e1)^(1+a) term"),
    M("ft-fp-exp", "control/fixed_time.py",
      "fp_out = (1.0 - al) * np.maximum(ae, xi) ** (-al)",
      "fp_out = (1.0 - al) * np.maximum(ae, xi) ** (1.0 - al)",
      "test_control.py test_simulate.py", "fixed-time law: exponent of f'(e1) outside xi"),
    M("ft-ks", "control/fixed_time.py",
      "return math.pi / (2.0 * self.T_s * self.alpha_s)", "return math.pi / (self.T_s * self.alpha_s)",
      "test_control.py test_control_section42.py", "fixed-time gain k_s: factor 2 dropped"),
    M("fin-alpha-swap", "control/finite_time.py",
      "w = self.q1 * sig(e1, self.alpha1) + self.q2 * sig(e2, self.alpha2)",
      "w = self.q1 * sig(e1, self.alpha2) + self.q2 * sig(e2, self.alpha1)",
      "test_control.py test_simulate.py test_pins_mutants.py", "finite-time law: alpha1/alpha2 swapped"),
    M("fin-kappa2", "control/finite_time.py",
      "u = -phi - w - self.kappa1 * smooth_sign(s, self.omega) - self.kappa2 * s",
      "u = -phi - w - self.kappa1 * smooth_sign(s, self.omega)",
      "test_control.py test_simulate.py", "finite-time law: the -kappa2 s term dropped"),
    M("pd-kd", "control/pd_feedforward.py",
      "kd = 2.0 * zeta * np.sqrt((kp + K) * B)", "kd = 2.0 * zeta * np.sqrt(kp * B)",
      "test_arm_pd_feedforward.py", "PD feed-forward gains: the joint stiffness dropped from K_d"),
    M("pd-law-sign", "control/pd_feedforward.py",
      "tau = self.kp * e1 + self.kd * np.asarray(e2, dtype=float)",
      "tau = self.kp * e1 - self.kd * np.asarray(e2, dtype=float)",
      "test_arm_pd_feedforward.py test_arms.py", "PD feed-forward law: derivative sign"),
    M("err-e2-swap", "control/error_system.py",
      "e2 = ref[1] - x[..., 3 * n:4 * n]", "e2 = x[..., 3 * n:4 * n] - ref[1]",
      "test_control.py test_arms.py", "error system: e2 operands swapped"),
    M("err-phi", "control/error_system.py",
      "phi = model.motor_drift(x) + ref[2]", "phi = model.motor_drift(x) - ref[2]",
      "test_control.py test_arms.py", "error system: reference acceleration enters phi with - sign"),
    # ----------------------------------------------------------------- trajectories
    M("hotp-eps5", "trajectories/polynomial.py",
      "6.0 - 3.0 * e6, e6]", "6.0 - 2.0 * e6, e6]",
      "test_trajectories.py test_vibration.py", "HOTP coefficient eps5 = 6 - 2 eps6 (end condition broken)"),
    M("traj-deriv-tf", "trajectories/polynomial.py",
      "polyval(tau, self._derivative_coefficients(k)) \\\n                / self._tf**k",
      "polyval(tau, self._derivative_coefficients(k)) \\\n                / self._tf",
      "test_trajectories.py", "polynomial plan: k-th derivative divided by t_f, not t_f^k"),
    M("traj-hold", "trajectories/base.py",
      "out[1:] = np.where(before | after, 0.0, out[1:])",
      "out[1:] = np.where(before, 0.0, out[1:])",
      "test_trajectories.py", "plan after t_f: derivatives not zeroed (held at their t_f value)"),
    # ----------------------------------------------------------------- per-run metrics
    M("red-window", "simulation/reduce.py",
      "m = tt >= tf", "m = tt > tf", "test_reduce.py test_metrics.py",
      "metrics window: t > t_f instead of t >= t_f"),
    M("red-rms", "simulation/reduce.py",
      "np.sqrt(ss / np.maximum(cnt, 1))", "np.sqrt(ss / np.maximum(cnt + 1, 1))",
      "test_reduce.py test_metrics.py", "chattering RMS over n+1 pairs (off by one)"),
    M("red-trap", "simulation/reduce.py",
      "return h * (np.sum(a, axis=0) - 0.5 * (a[0] + a[-1]))", "return h * np.sum(a, axis=0)",
      "test_reduce.py test_metrics.py", "IAE on a uniform grid: end correction of the trapezoid dropped"),
    M("red-settle-abs", "simulation/reduce.py",
      "above = np.abs(y) >= tol", "above = y >= tol",
      "test_reduce.py test_metrics.py test_pins_mutants.py",
      "convergence time: missing abs (negative errors never count)"),
    M("red-resid-half", "simulation/reduce.py",
      "np.where(np.any(win, axis=0), 0.5 * (mx - mn), np.nan)",
      "np.where(np.any(win, axis=0), (mx - mn), np.nan)",
      "test_reduce.py test_metrics.py", "residual: peak-to-peak instead of half of it"),
    M("red-peak-abs", "simulation/reduce.py",
      '"peak_torque_Nm": np.max(np.max(np.abs(tau), axis=0), axis=-1)',
      '"peak_torque_Nm": np.max(np.max(tau, axis=0), axis=-1)',
      "test_reduce.py test_metrics.py test_pins_mutants.py", "peak torque: missing abs"),
    # ----------------------------------------------------------------- driver / backends
    M("drv-envelope", "simulation/driver.py",
      "lim = ENVELOPE_RAD + e[0]", "lim = 2.0 * ENVELOPE_RAD + e[0]",
      "test_simulate_divergence.py test_pins_mutants.py", "divergence envelope: 2 pi instead of pi"),
    M("drv-underflow", "simulation/driver.py",
      "            collapsed = (st == Status.MAX_STEPS) | (st == Status.STEP_UNDERFLOW)",
      "            collapsed = st == Status.MAX_STEPS",
      "test_simulate_divergence.py test_pins_mutants.py test_simfast.py",
      "auto policy: a step underflow does not trigger the fixed-step fallback"),
    M("drv-fallback-silent", "simulation/driver.py",
      "return build_result(problem, fixed.name, t, y, info, requested=solver,\n"
      "                            fallback=fallback)",
      "return build_result(problem, fixed.name, t, y, info, requested=solver,\n"
      "                            fallback=None)",
      "test_simulate_divergence.py test_simfast.py", "auto fallback not named in the result"),
    M("np-guard-nan", "simulation/backends/numpy_fixed.py",
      "if np.abs(y).max() <= lim:", "if not np.abs(y).max() > lim:",
      "test_simulate.py test_simulate_divergence.py test_pins.py",
      "numpy divergence guard lets NaN pass (the earlier trial's survivor)"),
    M("np-flag-nan", "simulation/backends/numpy_fixed.py",
      "bad = ~np.all(np.abs(y) <= lim, axis=-1)", "bad = np.any(np.abs(y) > lim, axis=-1)",
      "test_simulate.py test_simulate_divergence.py test_pins.py",
      "numpy flag branch: a NaN member is never flagged"),
    # ----------------------------------------------------------------- PSO
    M("pso-inertia-swap", "_pso.py",
      "weights = np.linspace(w_start, w_end, iters)", "weights = np.linspace(w_end, w_start, iters)",
      "test_pso.py test_pins_mutants.py", "PSO inertia schedule reversed (swapped arguments)"),
    M("pso-gbest", "_pso.py",
      "            if pcost[g] < gcost:", "            if pcost[g] > gcost:",
      "test_pso.py", "PSO global best replaced by a worse one (wrong comparison)"),
    M("pso-r-index", "_pso.py",
      "        tmp *= r[1]", "        tmp *= r[0]",
      "test_pso.py", "PSO social term reuses r1 (the cognitive draw) instead of r2"),
    M("pso-wall", "_pso.py",
      "            v[out_of_box] = 0.0\n", "            pass\n",
      "test_pso.py", "PSO absorbing wall: velocity not zeroed"),
    # ----------------------------------------------------------------- vibration objective
    M("vib-hypot", "analysis/vibration.py",
      "a = math.hypot(y - 1.0, yd / params.omega)", "a = math.hypot(y - 1.0, yd)",
      "test_vibration.py", "simulated residual: velocity not divided by omega"),
    M("vib-eps6-sign", "analysis/vibration.py",
      "return np.abs(f[..., 0] + eps6 * f[..., 1])", "return np.abs(f[..., 0] - eps6 * f[..., 1])",
      "test_vibration.py test_pso.py test_pins_mutants.py", "HOTP residual objective: sign of the eps6 term",
      equivalent="F0 and F1 are orthogonal (Re F0 conj F1 = 0: the eps6 part of p' is antisymmetric "
                 "about t_f/2), so |F0 - e F1| = |F0 + e F1|: no test can tell"),
    # ----------------------------------------------------------------- CLI / config / report
    M("cli-inf", "cli/_common.py",
      "    if not math.isfinite(v):\n        raise argparse.ArgumentTypeError(f\"expected a finite",
      "    if math.isnan(v):\n        raise argparse.ArgumentTypeError(f\"expected a finite",
      "test_cli_vocabulary.py test_cli_core.py test_pins_cli.py", "CLI numbers: inf accepted (only nan refused)"),
    M("voc-particles", "vocabulary.py",
      "range=(1, 10**15, False, False), help=\"swarm size",
      "range=(0, 10**15, False, False), help=\"swarm size",
      "test_cli_vocabulary.py test_cli_core.py test_config.py test_pins_cli.py", "--particles range admits 0 (off by one)"),
    M("voc-tol-open", "vocabulary.py",
      "range=(0.0, 1.0, True, False)", "range=(0.0, 1.0, False, False)",
      "test_cli_vocabulary.py test_cli_core.py test_config.py", "--tol range closed at 0 (tol = 0 admitted)"),
    M("cfg-int-float", "config.py",
      "        if isinstance(v, float):  # TOML", "        if isinstance(v, bool):  # TOML",
      "test_config.py", "config ints: a TOML float (50.0) accepted"),
    M("cfg-ts-te", "config.py",
      "if not ts > te:", "if not ts >= te:",
      "test_config.py", "config: T_s = T_e admitted (> vs >=)"),
    M("claims-mm", "experiments/reproduction/claims.py",
      "mm = rad * cfg.link_length_m * 1000", "mm = rad * cfg.link_length_m * 100",
      "test_claims_errata.py test_pins_mutants.py", "claims: rad -> mm conversion off by 10"),
    M("claims-at-abs", "experiments/reproduction/claims.py",
      "abs(measured - paper_s) <= AT_TOL_S", "measured - paper_s <= AT_TOL_S",
      "test_claims_errata.py", "claims: 'at X s' verdict without abs (any early time reproduces)"),
    M("report-escape", "presentation/report.py",
      'rows.append("| " + " | ".join(x.replace("|", "\\\\|") for x in cells) + " |")',
      'rows.append("| " + " | ".join(x for x in cells) + " |")',
      "test_claims_errata.py test_readme.py", "claims table: | in a cell not escaped"),
]


def _cache_files(modules: set[str]) -> list[Path]:
    cache = COMPILED / "__pycache__"
    if not cache.is_dir():
        return []
    return [p for p in cache.iterdir() if p.suffix in (".nbi", ".nbc")
            and p.name.split(".", 1)[0] in modules]


def _dependents(module: str) -> set[str]:
    """``module`` and every ``_compiled`` module that imports it (transitively)."""
    out = {module}
    changed = True
    while changed:
        changed = False
        for f in COMPILED.glob("*.py"):
            if f.stem in out:
                continue
            text = f.read_text()
            if any(f"flexjoint._compiled.{m} import" in text or f"_compiled import {m}" in text
                   for m in out):
                out.add(f.stem)
                changed = True
    return out


def check(mutants) -> list[str]:
    bad = []
    for m in mutants:
        text = (SRC / m.file).read_text()
        n = text.count(m.old)
        if n != 1:
            bad.append(f"{m.id}: snippet occurs {n} times in {m.file}")
        for t in m.tests:
            if not (ROOT / t).is_file():
                bad.append(f"{m.id}: no test file {t}")
    return bad


def run_one(m: Mutant, timeout: float, extra: list[str]) -> dict:
    path = SRC / m.file
    original = path.read_bytes()
    st = path.stat()
    kernel = m.file.startswith("_compiled/")
    backup = None
    if kernel:
        backup = Path(tempfile.mkdtemp(prefix="mutant-cache-"))
        for p in _cache_files(_dependents(Path(m.file).stem)):
            shutil.move(str(p), backup / p.name)
    cmd = ["timeout", str(int(timeout)), sys.executable, "-m", "pytest", "-x", "-q",
           "-p", "no:cacheprovider", *([] if m.slow_too else ["-m", "not slow"]), *extra,
           *m.tests]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    t0 = time.monotonic()
    try:
        path.write_text(original.decode().replace(m.old, m.new, 1))
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
        if kernel:
            for p in _cache_files(_dependents(Path(m.file).stem)):
                p.unlink()
            for p in backup.iterdir():
                shutil.move(str(p), COMPILED / "__pycache__" / p.name)
            backup.rmdir()
    elapsed = time.monotonic() - t0
    diff = subprocess.run(["git", "diff", "--quiet", "--", str(path)], cwd=ROOT)
    if diff.returncode != 0:
        raise SystemExit(f"{m.id}: {m.file} not restored; stop")
    rc = proc.returncode
    tail = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    failed = [ln.split(" ")[1] for ln in tail if ln.startswith("FAILED ")]
    if rc == 0:
        verdict = "survived"
    elif rc == 124:
        verdict = "timeout"             # not counted as killed: rerun with a longer timeout
    elif rc in (1, 2):
        verdict = "killed"
    else:
        verdict = f"error (pytest exit {rc})"
    return {"id": m.id, "file": m.file, "what": m.what, "tests": list(m.tests),
            "verdict": verdict, "seconds": round(elapsed, 1),
            "by": failed[0] if failed else (tail[-1] if tail else ""), "rc": rc}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ids", nargs="*", help="mutant ids (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--check", action="store_true", help="check every snippet and exit")
    ap.add_argument("--timeout", type=float, default=600.0, help="per mutant [s]")
    ap.add_argument("--json", help="write the records to this file (outside the repo)")
    ap.add_argument("--pytest-arg", action="append", default=[], help="extra pytest argument")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.ids or m.id in args.ids]
    unknown = set(args.ids) - {m.id for m in MUTANTS}
    if unknown:
        ap.error(f"unknown mutant ids: {sorted(unknown)}")
    if args.list:
        for m in chosen:
            print(f"{m.id:22s} {m.file:38s} {m.what}")
        return 0
    bad = check(chosen)
    if bad or args.check:
        print("\n".join(bad) or f"{len(chosen)} mutants: every snippet occurs once")
        return 1 if bad else 0
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    if dirty:
        raise SystemExit(f"src/ has uncommitted changes; commit or stash them first:\n{dirty}")
    rows = []
    for m in chosen:
        r = run_one(m, args.timeout, args.pytest_arg)
        rows.append(r)
        print(f"{r['id']:22s} {r['verdict']:18s} {r['seconds']:7.1f} s  {r['by'][:70]}",
              flush=True)
    equivalent = {m.id for m in chosen if m.equivalent}
    counted = [r for r in rows if r["id"] not in equivalent]
    killed = sum(r["verdict"] == "killed" for r in counted)
    print(f"\n{killed}/{len(counted)} killed ({100.0 * killed / max(len(counted), 1):.0f} %)"
          + (f"; not counted (equivalent): {', '.join(sorted(equivalent))}" if equivalent
             else ""))
    for r in rows:
        if r["verdict"] == "survived":
            print(f"  survived: {r['id']} ({r['file']}): {r['what']}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
