"""The tracking laws of :mod:`flexjoint.control` exported as self-contained C99 (issue 27).

:func:`export_c` turns one controller, its reference and its model into a header and a source
file (strings) that a drive links into its sampled control loop:

* ``<p>_init(state*)``: zero the controller's internal states (``z(0) = 0``);
* ``<p>_step(state*, const measurement*, t, tau[n])``: one sample -- the plan and its
  derivatives at ``t`` (the polynomial evaluated by Horner's rule, held after ``t_f``), the
  error system ``(e1, e2, φ)`` of the model (eqs. 3-5), the law, the motor torque ``τ = −B u``,
  and the internal states advanced by one sample period (``z ← z + T ż``, the update of the
  sampled ``rk4-zoh`` loop: the law is held for one period and ``z`` moves by ``T ż(t_k)``);
* ``<p>_evaluate(const state*, const measurement*, t, output*)``: the same law without
  advancing the state, with every intermediate signal (for logging and the tests);
* ``<p>_reference(t, ref)``: the motor reference ``(θ_r, θ̇_r, θ̈_r)``.

Only ``<math.h>``; no allocation; no mutable globals (every number of the model, plan and gains
is a compile-time constant written with 17 significant digits, so the C reads the same doubles
as Python). The arithmetic follows the Python laws operation by operation
(:meth:`flexjoint.control.fixed_time.FixedTimeNTSMC._law` etc.) so that the two agree to
rounding (the tests require <= 1e-12 relative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexjoint.errors import InvalidParameterError, check_int, check_positive

__all__ = ["CLaw", "export_c", "timing_harness_c", "CONTROLLERS"]

#: controllers :func:`export_c` can write (Controller.name)
CONTROLLERS = ("fixed-time", "finite-time", "pd-feedforward")
#: motor references of the NTSMC exports (``simulate(feedforward=...)``)
_FEEDFORWARD = ("none", "static")


@dataclass(frozen=True)
class CLaw:
    """An exported law: file names and contents plus what was exported.

    Attributes
    ----------
    prefix : str
        C identifier prefix (functions ``<prefix>_step`` ..., macros ``<PREFIX>_...``).
    header, source : str
        Contents of ``<prefix>_law.h`` and ``<prefix>_law.c``.
    controller : str
        The controller's name (``"fixed-time"``, ...).
    sample_time : float
        Sample period ``T`` [s] the internal states advance by per step.
    sample_time_source : str
        Where ``T`` came from (``"controller.sample_time"`` or ``"explicit"``).
    n_joints, n_states : int
        Joints and internal states per joint.
    description : dict
        Gains, plan and model (JSON friendly) as written into the header comment.
    """

    prefix: str
    header: str
    source: str
    controller: str
    sample_time: float
    sample_time_source: str
    n_joints: int
    n_states: int
    description: dict[str, Any] = field(default_factory=dict)

    @property
    def header_name(self) -> str:
        return f"{self.prefix}_law.h"

    @property
    def source_name(self) -> str:
        return f"{self.prefix}_law.c"

    def files(self) -> dict[str, str]:
        """``{file name: contents}`` of the two files."""
        return {self.header_name: self.header, self.source_name: self.source}


# ----------------------------------------------------------------------------- helpers
def _lit(x: float) -> str:
    """A C double literal that reads back as exactly ``x`` (shortest round-trip repr)."""
    x = float(x)
    if not math.isfinite(x):
        raise InvalidParameterError(f"cannot export the non-finite constant {x!r}")
    text = repr(x)
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def _horner(coeffs, var: str) -> str:
    """``c0 + x*(c1 + x*(...))`` as numpy's ``polyval`` evaluates it (``c[i] + acc*x``)."""
    cs = [float(c) for c in np.atleast_1d(coeffs)]
    expr = _lit(cs[-1])
    for c in reversed(cs[:-1]):
        expr = f"({_lit(c)} + ({expr}) * {var})"
    return expr


def _check_prefix(prefix: str) -> str:
    if not isinstance(prefix, str) or not prefix.isidentifier() or not prefix.isascii() or \
            prefix.startswith("_"):
        raise InvalidParameterError(
            f"prefix must be a C identifier (letters, digits, '_', not starting with a digit or "
            f"'_'), got {prefix!r}; use e.g. 'fj'")
    return prefix


def _sample_time(controller, sample_time) -> tuple[float, str]:
    """``T`` from the argument, else from ``controller.sample_time``; > 0 either way."""
    if sample_time is not None:
        return check_positive("sample_time", sample_time, unit="s"), "explicit"
    own = getattr(controller, "sample_time", None)
    if own is None or float(own) == 0.0:
        raise InvalidParameterError(
            f"sample_time is required: the {controller.name} controller has "
            f"{'no sample_time' if own is None else 'sample_time=0 (continuous)'}; pass the "
            "drive's sample period, e.g. sample_time=5e-4 s (2 kHz)")
    return check_positive("controller.sample_time", own, unit="s"), "controller.sample_time"


def _plan_function(prefix: str, traj, orders: int) -> str:
    """C function ``<p>_plan(t, out[orders+1])`` of a PolynomialTrajectory (held outside)."""
    from flexjoint.trajectories.polynomial import PolynomialTrajectory

    if not isinstance(traj, PolynomialTrajectory):
        raise InvalidParameterError(
            f"the plan must be a polynomial trajectory (HOTP, quintic or Cubic) to be exported "
            f"as C, got {type(traj).__name__}")
    c = traj.coefficients
    tf = traj.t_f
    amp = traj.amplitude
    lines = [
        f"/* plan r(t) = start + (end - start) p(t/t_f), p of degree {c.size - 1} (ascending "
        f"normalised coefficients {', '.join(_lit(v) for v in c)}), held before 0 and after "
        "t_f */",
        f"static void {prefix}_plan(double t, double out[{orders + 1}])",
        "{",
        "    int k;",
        "    if (t < 0.0 || t > " + _lit(tf) + ") {",
        f"        out[0] = t < 0.0 ? {_lit(traj.start)} : {_lit(traj.end)};",
        f"        for (k = 1; k <= {orders}; ++k) out[k] = 0.0;",
        "        return;",
        "    }",
        "    {",
        f"        const double x = t / {_lit(tf)};",
        f"        out[0] = {_lit(traj.start)} + {_lit(amp)} * {_horner(c, 'x')};",
    ]
    for k in range(1, orders + 1):
        dk = np.polynomial.polynomial.polyder(c, k) if k < c.size else np.zeros(1)
        lines.append(f"        out[{k}] = {_lit(amp)} * {_horner(dk, 'x')} / {_lit(tf ** k)};")
    lines += ["    }", "}"]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the laws
def _fixed_time_law(ctrl) -> tuple[str, dict]:
    a, b = ctrl.fe1_coefficients
    al, xi, als = ctrl.alpha, ctrl.xi, ctrl.alpha_s
    body = f"""
    /* eqs. 49-54 with c = pi/(2 (T_s - T_e) alpha) (eq. 49, sign resolved) and the
       {ctrl.fe1!r} form of f(e1) on |e1| <= xi (eq. 50; docs/paper-errata.md) */
    const double ae = fabs(e1);
    const double sg = (double)((e1 > 0.0) - (e1 < 0.0));
    const double xi_ae = pow({_lit(xi)}, ae);
    const double ae_al = pow(ae, {_lit(al)});
    double f, fp, s, as_, reach;
    if (ae <= {_lit(xi)}) {{
        f = ({_lit(a)} * pow(ae, {_lit(2.0 - al)}) + {_lit(b)} * ae * xi_ae) * sg;
        fp = {_lit(a)} * {_lit(2.0 - al)} * pow(ae, {_lit(1.0 - al)})
             + {_lit(b)} * xi_ae * (1.0 + ae * {_lit(float(np.log(xi)))});
    }} else {{
        f = pow(ae, {_lit(1.0 - al)}) * sg;
        fp = {_lit(1.0 - al)} * pow(fmax(ae, {_lit(xi)}), {_lit(-al)});
    }}
    s = e2 + {_lit(ctrl.c)} * (f + ae * ae_al * sg);              /* eq. 49 */
    as_ = fabs(s);
    reach = (double)((s > 0.0) - (s < 0.0))
            * (pow(as_, {_lit(1.0 + als)}) + pow(as_, {_lit(1.0 - als)}));
    *s_out = s;
    (void)z; (void)z_dot; (void)t; (void)ref; (void)p;
    return -phi - {_lit(ctrl.c)} * (fp + {_lit(1.0 + al)} * ae_al) * e2
           - {_lit(ctrl.k_s)} * reach;                               /* eq. 54 */"""
    desc = {**ctrl.gains(), "c_per_s": ctrl.c, "k_s_per_s": ctrl.k_s, "fe1_a": a, "fe1_b": b}
    return body, desc


def _finite_time_law(ctrl) -> tuple[str, dict]:
    body = f"""
    /* eq. 59 with the gains of eq. 60: w = z_dot = q1 sig(e1)^a1 + q2 sig(e2)^a2, s = e2 + z,
       u = -phi - w - kappa1 sgn_omega(s) - kappa2 s, sgn_omega(s) = tanh(omega s / 2) */
    const double w = {_lit(ctrl.q1)} * (pow(fabs(e1), {_lit(ctrl.alpha1)})
                                        * (double)((e1 > 0.0) - (e1 < 0.0)))
                   + {_lit(ctrl.q2)} * (pow(fabs(e2), {_lit(ctrl.alpha2)})
                                        * (double)((e2 > 0.0) - (e2 < 0.0)));
    const double s = e2 + z[0];
    z_dot[0] = w;
    *s_out = s;
    (void)t; (void)ref; (void)p;
    return -phi - w - {_lit(ctrl.kappa1)} * tanh(0.5 * {_lit(ctrl.omega)} * s)
           - {_lit(ctrl.kappa2)} * s;"""
    return body, ctrl.gains()


# ----------------------------------------------------------------------------- the export
def export_c(controller, reference, model, *, sample_time: float | None = None,
             feedforward: str = "none", prefix: str = "fj",
             sample_time_note: str | None = None) -> CLaw:
    """The law of ``controller`` tracking ``reference`` on ``model`` as C99 source.

    Parameters
    ----------
    controller : FixedTimeNTSMC, FiniteTimeNTSMC or MotorPDFeedforward
        The law (gains validated by the controller itself).
    reference : PolynomialTrajectory or ArmMotorReference
        NTSMC: the motor plan (HOTP, quintic, Cubic) of the single joint. pd-feedforward: the
        :class:`~flexjoint.trajectories.arm_feedforward.ArmMotorReference` of a one-joint arm
        over a polynomial link plan (its ``torque`` is the feed-forward when the controller
        was built with it).
    model : JointParams, FlexibleJoint or ElasticJointArm
        The controller's model: a single joint for the NTSMC laws (``φ = (K/J_m)(θ − q) +
        θ̈_r``, eq. 5); ``ElasticJointArm.single_joint(...)`` for pd-feedforward.
    sample_time : float, optional
        Sample period ``T`` [s] of the drive; default ``controller.sample_time`` (an error if
        the controller has none or is continuous).
    feedforward : {"none", "static"}
        NTSMC only: the motor tracks the plan (``"none"``) or ``plan + (Mgl/K) sin plan``
        (``"static"``, eq. 18), as ``simulate(feedforward=...)``.
    prefix : str
        C identifier prefix (default ``"fj"``).
    sample_time_note : str, optional
        Where an explicit ``sample_time`` came from (recorded instead of ``"explicit"``).

    Returns
    -------
    CLaw
    """
    from flexjoint.control.finite_time import FiniteTimeNTSMC
    from flexjoint.control.fixed_time import FixedTimeNTSMC
    from flexjoint.control.pd_feedforward import MotorPDFeedforward

    prefix = _check_prefix(prefix)
    P = prefix.upper()
    if isinstance(controller, (FixedTimeNTSMC, FiniteTimeNTSMC)):
        plan_c, model_desc, consts, ref_body, n_states, law_body, gains = _ntsmc_parts(
            controller, reference, model, feedforward, prefix)
        orders = 2
    elif isinstance(controller, MotorPDFeedforward):
        if feedforward != "none":
            raise InvalidParameterError(
                f"feedforward={feedforward!r} applies to the NTSMC exports; pd-feedforward takes "
                "its reference mode from the ArmMotorReference (mode='exact'|'static'|'none')")
        plan_c, model_desc, consts, ref_body, n_states, law_body, gains, orders = _pd_parts(
            controller, reference, model, prefix)
    else:
        raise InvalidParameterError(
            f"controller must be one of {', '.join(CONTROLLERS)} (FixedTimeNTSMC, "
            f"FiniteTimeNTSMC, MotorPDFeedforward), got {type(controller).__name__}")
    T, T_src = _sample_time(controller, sample_time)
    if sample_time_note and T_src == "explicit":
        T_src = str(sample_time_note)
    t_f = float(reference.t_f)
    if T >= t_f:
        raise InvalidParameterError(
            f"sample_time={T!r} s is not shorter than the move (t_f = {t_f!r} s); choose a "
            "sample period well below t_f (e.g. 5e-4 s)")
    ns_alloc = max(n_states, 1)
    desc = {"controller": controller.name, "gains": gains, "model": model_desc,
            "plan": consts["plan"], "sample_time_s": T, "sample_time_source": T_src}
    header = _HEADER.format(p=prefix, P=P, name=controller.name, T=_lit(T), ns=n_states,
                            ns_alloc=ns_alloc, tf=_lit(t_f), desc=_comment(desc),
                            K=_lit(consts["K"]), Jm=_lit(consts["J_m"]),
                            Jl=_lit(consts["J_l"]), Mgl=_lit(consts["Mgl"]),
                            start=_lit(consts["start"]), end=_lit(consts["end"]))
    source = _SOURCE.format(p=prefix, P=P, name=controller.name, plan=plan_c,
                            orders=orders, orders1=orders + 1, ref_body=ref_body,
                            law_body=law_body, Jm=_lit(consts["J_m"]),
                            phi=consts["phi"])
    return CLaw(prefix=prefix, header=header, source=source, controller=controller.name,
                sample_time=T, sample_time_source=T_src, n_joints=1, n_states=n_states,
                description=desc)


def _comment(desc: dict) -> str:
    import json

    text = json.dumps(desc, indent=1, sort_keys=True, default=float)
    return "\n".join(" * " + line for line in text.replace("*/", "* /").splitlines())


def _single_joint(model):
    from flexjoint.models.params import JointParams
    from flexjoint.models.plant import FlexibleJoint

    if isinstance(model, JointParams):
        return FlexibleJoint(model)
    if isinstance(model, FlexibleJoint) and not model.batched:
        return model
    raise InvalidParameterError(
        f"model must be the single joint (JointParams or an unbatched FlexibleJoint) for the "
        f"NTSMC exports, got {type(model).__name__}; arms are not exported yet")


def _ntsmc_parts(ctrl, reference, model, feedforward, prefix):
    from flexjoint.control.fixed_time import FixedTimeNTSMC

    m = _single_joint(model)
    if feedforward not in _FEEDFORWARD:
        raise InvalidParameterError(
            f"feedforward must be one of {', '.join(map(repr, _FEEDFORWARD))} for the C export, "
            f"got {feedforward!r}")
    plan_c = _plan_function(prefix, reference, 2)
    K, Jm, Jl, Mgl = float(m.K), float(m.J_m), float(m.J_l), float(m.Mgl)
    if feedforward == "none":
        ref_body = "    ref[0] = p[0]; ref[1] = p[1]; ref[2] = p[2];"
    else:
        g = Mgl / K
        ref_body = f"""    /* eq. 18 along the plan: r + (Mgl/K) sin r and two time derivatives */
    const double sn = sin(p[0]), cs = cos(p[0]);
    ref[0] = p[0] + {_lit(g)} * sn;
    ref[1] = p[1] * (1.0 + {_lit(g)} * cs);
    ref[2] = p[2] * (1.0 + {_lit(g)} * cs) - {_lit(g)} * sn * p[1] * p[1];"""
    if isinstance(ctrl, FixedTimeNTSMC):
        law_body, gains = _fixed_time_law(ctrl)
    else:
        law_body, gains = _finite_time_law(ctrl)
    consts = {"K": K, "J_m": Jm, "J_l": Jl, "Mgl": Mgl, "start": reference.start,
              "end": reference.end,
              "plan": {"type": repr(reference), "t_f_s": reference.t_f,
                       "feedforward": feedforward},
              "phi": f"{_lit(K / Jm)} * (m->theta[0] - m->q[0]) + ref[2]"}
    desc = {"K": K, "J_m": Jm, "J_l": Jl, "Mgl": Mgl}
    return plan_c, desc, consts, ref_body, ctrl.n_states, law_body, gains


def _pd_parts(ctrl, reference, model, prefix):
    from flexjoint.models.arm import ElasticJointArm
    from flexjoint.models.links import SingleLink
    from flexjoint.trajectories.arm_feedforward import ArmMotorReference

    if not (isinstance(model, ElasticJointArm) and model.n_joints == 1
            and isinstance(model.links, SingleLink)):
        raise InvalidParameterError(
            f"pd-feedforward exports the one-joint arm (ElasticJointArm.single_joint(params)), "
            f"got {type(model).__name__}"
            f"{'' if not hasattr(model, 'n_joints') else f' with {model.n_joints} joints'}; "
            "multi-link arms are not exported yet")
    if not isinstance(reference, ArmMotorReference) or reference.arm is not model:
        raise InvalidParameterError(
            "pd-feedforward needs reference = ArmMotorReference(model, plan, mode) of the same "
            f"model, got {type(reference).__name__}")
    if ctrl.reference is not None and ctrl.reference is not reference:
        raise InvalidParameterError(
            "the controller's feed-forward reference is not the exported reference; build it "
            "with MotorPDFeedforward.for_arm(model, reference)")
    if np.any(np.asarray(model.D) != 0.0):
        raise InvalidParameterError(
            f"joint damping D = {model.D.tolist()} is not exported; use D = 0")
    traj = reference.plan.trajectories[0]
    mode = reference.mode
    orders = 4 if mode == "exact" else 2
    plan_c = _plan_function(prefix, traj, orders)
    K, B = float(model.K[0]), float(model.B[0])
    Fm, Dl = float(model.F_m[0]), float(model.D_l[0])
    Jl, Mgl = float(model.links.J_l), float(model.links.Mgl)
    if mode == "none":
        ref_body = "    ref[0] = p[0]; ref[1] = p[1]; ref[2] = p[2];"
    else:
        if mode == "exact":  # tau_l = J_l q'' + Mgl sin q + D_l q' and two derivatives
            tl = (f"{_lit(Jl)} * p[2] + {_lit(Mgl)} * sn + {_lit(Dl)} * p[1]",
                  f"{_lit(Jl)} * p[3] + {_lit(Mgl)} * (cs * p[1]) + {_lit(Dl)} * p[2]",
                  f"{_lit(Jl)} * p[4] + {_lit(Mgl)} * (cs * p[2] - sn * p[1] * p[1])"
                  f" + {_lit(Dl)} * p[3]")
            what = "exact (flatness): theta_d = q_d + K^-1 (J_l q_d'' + Mgl sin q_d + D_l q_d')"
        else:
            tl = (f"{_lit(Mgl)} * sn", f"{_lit(Mgl)} * (cs * p[1])",
                  f"{_lit(Mgl)} * (cs * p[2] - sn * p[1] * p[1])")
            what = "static (eq. 18): theta_d = q_d + K^-1 Mgl sin q_d"
        ref_body = (f"    /* motor reference, {what} */\n"
                    "    const double sn = sin(p[0]), cs = cos(p[0]);\n"
                    + "".join(f"    ref[{k}] = p[{k}] + ({tl[k]}) / {_lit(K)};\n"
                              for k in range(3)))
    if ctrl.reference is None:
        ff = "0.0"
        ffdesc = "none"
    else:
        ff = f"{_lit(B)} * ref[2] + {_lit(K)} * (ref[0] - p[0]) + {_lit(Fm)} * ref[1]"
        ffdesc = "B theta_d'' + K (theta_d - q_d) + F_m theta_d'"
    kp, kd = float(ctrl.kp[0]), float(ctrl.kd[0])
    b_hat = float(ctrl.motor_inertia[0])
    law_body = f"""
    /* collocated motor PD + nominal feed-forward: tau = kp e1 + kd e2 + tau_ff(t),
       tau_ff = {ffdesc}; u = -tau / B */
    const double tau = {_lit(kp)} * e1 + {_lit(kd)} * e2 + ({ff});
    *s_out = 0.0;
    (void)phi; (void)z; (void)z_dot; (void)t; (void)ref; (void)p;
    return -tau / {_lit(b_hat)};"""
    consts = {"K": K, "J_m": B, "J_l": Jl, "Mgl": Mgl, "start": traj.start, "end": traj.end,
              "plan": {"type": repr(traj), "t_f_s": traj.t_f, "motor_reference": mode},
              "phi": "0.0"}
    desc = {"K": K, "B": B, "J_l": Jl, "Mgl": Mgl, "F_m": Fm, "D_l": Dl}
    gains = {**ctrl.gains(), "kp": kp, "kd": kd}
    return plan_c, desc, consts, ref_body, 0, law_body, gains, orders


_HEADER = """\
/* {p}_law.h -- the {name} tracking law of flexjoint as C99 (generated; do not edit).
 *
 * One joint. Call {p}_init once, then {p}_step once per sample period {P}_SAMPLE_TIME at
 * t = k * {P}_SAMPLE_TIME with the measured state; apply the returned torque until the next
 * sample (zero-order hold). Units: SI, radians.
 *
{desc}
 */
#ifndef {P}_LAW_H
#define {P}_LAW_H

#define {P}_N_JOINTS 1
#define {P}_N_STATES {ns}          /* internal controller states per joint */
#define {P}_SAMPLE_TIME {T}      /* s: the period the internal states advance by per step */
#define {P}_PLAN_TF {tf}         /* s: the plan holds its end point after t_f */
#define {P}_PLAN_START {start}   /* rad */
#define {P}_PLAN_END {end}       /* rad */
/* the controller's model (eq. 2): K [N m/rad], J_m [kg m^2], J_l [kg m^2], Mgl [N m] */
#define {P}_MODEL_K {K}
#define {P}_MODEL_J_M {Jm}
#define {P}_MODEL_J_L {Jl}
#define {P}_MODEL_MGL {Mgl}

typedef struct {{
    double q[{P}_N_JOINTS];       /* link angle [rad] */
    double qd[{P}_N_JOINTS];      /* link rate [rad/s] */
    double theta[{P}_N_JOINTS];   /* motor angle [rad] */
    double thetad[{P}_N_JOINTS];  /* motor rate [rad/s] */
}} {p}_measurement;

typedef struct {{
    double z[{P}_N_JOINTS * {ns_alloc}];  /* internal states (unused if {P}_N_STATES == 0) */
    unsigned long k;                    /* samples taken since {p}_init */
}} {p}_state;

typedef struct {{
    double u[{P}_N_JOINTS];       /* control input u = -tau/J_m [rad/s^2] */
    double tau[{P}_N_JOINTS];     /* motor torque [N m] */
    double s[{P}_N_JOINTS];       /* sliding variable [rad/s] (0 for pd-feedforward) */
    double e1[{P}_N_JOINTS];      /* theta_r - theta [rad] (eq. 3) */
    double e2[{P}_N_JOINTS];      /* theta_r' - theta' [rad/s] */
    double phi[{P}_N_JOINTS];     /* (K/J_m)(theta - q) + theta_r'' [rad/s^2] (eq. 5) */
    double ref[3 * {P}_N_JOINTS]; /* theta_r, theta_r', theta_r'' */
    double z_dot[{P}_N_JOINTS * {ns_alloc}];
}} {p}_output;

void {p}_init({p}_state *st);
void {p}_reference(double t, double ref[3 * {P}_N_JOINTS]);
void {p}_evaluate(const {p}_state *st, const {p}_measurement *m, double t, {p}_output *out);
void {p}_step({p}_state *st, const {p}_measurement *m, double t, double tau[{P}_N_JOINTS]);

#endif /* {P}_LAW_H */
"""

_SOURCE = """\
/* {p}_law.c -- the {name} tracking law of flexjoint (generated; do not edit). C99, <math.h>. */
#include <math.h>
#include "{p}_law.h"

{plan}

void {p}_reference(double t, double ref[3 * {P}_N_JOINTS])
{{
    double p[{orders1}];
    {p}_plan(t, p);
    {{
{ref_body}
    }}
}}

/* the law per joint: returns u [rad/s^2], writes s and the internal-state rates */
static double {p}_law(double t, double e1, double e2, double phi, const double *ref,
                      const double *p, const double *z, double *z_dot, double *s_out)
{{{law_body}
}}

void {p}_init({p}_state *st)
{{
    int i;
    for (i = 0; i < (int)(sizeof st->z / sizeof st->z[0]); ++i) st->z[i] = 0.0;
    st->k = 0;
}}

void {p}_evaluate(const {p}_state *st, const {p}_measurement *m, double t, {p}_output *out)
{{
    double p[{orders1}];
    double *ref = out->ref;
    int i;
    {p}_plan(t, p);
    {{
{ref_body}
    }}
    for (i = 0; i < (int)(sizeof out->z_dot / sizeof out->z_dot[0]); ++i) out->z_dot[i] = 0.0;
    /* error system, eqs. 3-5 */
    out->e1[0] = ref[0] - m->theta[0];
    out->e2[0] = ref[1] - m->thetad[0];
    out->phi[0] = {phi};
    out->u[0] = {p}_law(t, out->e1[0], out->e2[0], out->phi[0], ref, p, st->z, out->z_dot,
                       out->s);
    out->tau[0] = -{Jm} * out->u[0];
}}

void {p}_step({p}_state *st, const {p}_measurement *m, double t, double tau[{P}_N_JOINTS])
{{
    {p}_output out;
    int i;
    {p}_evaluate(st, m, t, &out);
    /* sampled loop: the law is held for one period, z advances by T z_dot(t_k) */
    for (i = 0; i < {P}_N_JOINTS * {P}_N_STATES; ++i)
        st->z[i] = st->z[i] + {P}_SAMPLE_TIME * out.z_dot[i];
    st->k += 1;
    for (i = 0; i < {P}_N_JOINTS; ++i) tau[i] = out.tau[i];
}}
"""


def timing_prelude(what: str, headers, calls: int, batch: int) -> str:
    """The start of a generated C timing ``main`` (issue 27: law and observer harnesses):
    ``calls``/``batch`` checked (a multiple), the includes, ``NB``/``BATCH``/``NM`` and the
    ``qsort`` comparator."""
    calls = check_int("calls", calls, minimum=1)
    batch = check_int("batch", batch, minimum=1)
    if calls % batch:
        raise InvalidParameterError(
            f"calls={calls} must be a multiple of batch={batch}; choose e.g. calls=1000000, "
            "batch=1000")
    includes = "".join(f'#include "{h}"\n' for h in headers)
    return f"""\
/* timing harness for {what} (generated) */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
{includes}
#define NB {calls // batch}
#define BATCH {batch}
#define NM 1024

static int cmp(const void *a, const void *b)
{{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}
"""


def timing_harness_c(law: CLaw, *, calls: int = 1_000_000, batch: int = 1000) -> str:
    """A C ``main`` timing ``<p>_step``: ``calls`` calls in batches of ``batch``.

    Each batch cycles over 1024 measurements spread around the plan (both branches of every
    law) and times over the plan's whole duration; the per-call time of a batch is its
    ``clock_gettime(CLOCK_MONOTONIC)`` time over ``batch``. It prints one line
    ``median_ns=<median over batches> min_ns=<fastest batch> calls=<calls>``.
    """
    p, P = law.prefix, law.prefix.upper()
    return timing_prelude(f"{p}_step", [f"{p}_law.h"], calls, batch) + f"""\

int main(void)
{{
    static {p}_measurement ms[NM];
    static double per_call[NB];
    {p}_state st;
    double tau[{P}_N_JOINTS], sink = 0.0, ref[3 * {P}_N_JOINTS];
    unsigned long seed = 12345UL;
    int b, i, j;
    struct timespec t0, t1;
    for (i = 0; i < NM; ++i) {{
        double t = 1.2 * {P}_PLAN_TF * i / NM, r;
        {p}_reference(t, ref);
        for (j = 0; j < {P}_N_JOINTS; ++j) {{
            seed = seed * 6364136223846793005UL + 1442695040888963407UL;
            r = ((double)(seed >> 11) / 9007199254740992.0 - 0.5);
            ms[i].theta[j] = ref[j] + 0.8 * r;
            ms[i].thetad[j] = ref[{P}_N_JOINTS + j] + 2.0 * r;
            ms[i].q[j] = ms[i].theta[j] - 0.05 * r;
            ms[i].qd[j] = ms[i].thetad[j] + 0.3 * r;
        }}
    }}
    for (b = 0; b < NB; ++b) {{
        {p}_init(&st);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (i = 0; i < BATCH; ++i) {{
            double t = (double)((b * BATCH + i) % NM) * (1.2 * {P}_PLAN_TF / NM);
            {p}_step(&st, &ms[(b * BATCH + i) % NM], t, tau);
            sink += tau[0];
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        per_call[b] = ((double)(t1.tv_sec - t0.tv_sec) * 1e9
                       + (double)(t1.tv_nsec - t0.tv_nsec)) / BATCH;
    }}
    qsort(per_call, NB, sizeof per_call[0], cmp);
    printf("median_ns=%.3f min_ns=%.3f calls=%d sink=%g\\n",
           0.5 * (per_call[(NB - 1) / 2] + per_call[NB / 2]), per_call[0], NB * BATCH, sink);
    return 0;
}}
"""
