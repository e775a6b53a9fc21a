"""The link-state observer of :mod:`flexjoint.control.observer` as C99 (issue 27, item 4).

:func:`export_observer_c` writes ``<p>_observer.h`` / ``<p>_observer.c`` next to the law of
:func:`flexjoint.codegen.export_c`: a drive with only a motor encoder calls, once per sample,

``<p>_observer_update(obs*, theta_measured, tau_applied_last_period, measurement*)``

which predicts the state over the period with the torque it applied (the linear ``Φ x̂ + Γ τ``
or RK4 of the nonlinear model with its gravity term, ``substeps`` steps), corrects with
``M (θ̃ − θ̄)`` and fills the law's ``<p>_measurement`` (q̂, q̂̇, θ̂, θ̂̇). The arithmetic is
that of the simulation kernel (:mod:`flexjoint._compiled.digital`) operation by operation,
so the C estimate equals the simulated one to rounding (tested <= 1e-12). Only ``<math.h>``,
no allocation, the state in a struct.
"""

from __future__ import annotations

from dataclasses import dataclass

from flexjoint.codegen.c_law import _check_prefix, _lit
from flexjoint.errors import InvalidParameterError, check_int, check_positive

__all__ = ["CObserver", "export_observer_c", "observer_timing_harness_c"]


@dataclass(frozen=True)
class CObserver:
    """An exported observer: file contents and its design (``design.describe()``)."""

    prefix: str
    header: str
    source: str
    design: object
    substeps: int

    @property
    def header_name(self) -> str:
        return f"{self.prefix}_observer.h"

    @property
    def source_name(self) -> str:
        return f"{self.prefix}_observer.c"

    def files(self) -> dict[str, str]:
        return {self.header_name: self.header, self.source_name: self.source}


def export_observer_c(observer, model, sample_time: float, *, substeps: int = 1,
                      prefix: str = "fj") -> CObserver:
    """The observer ``observer`` (a LuenbergerObserver or NonlinearObserver) designed for
    ``model`` (JointParams) at ``sample_time`` [s] as C; ``substeps`` RK4 steps per period
    for the nonlinear prediction (``simulate``'s ``metadata["substeps"]``)."""
    from flexjoint.control.observer import ObserverSpec

    prefix = _check_prefix(prefix)
    if not isinstance(observer, ObserverSpec):
        raise InvalidParameterError(f"observer must be a LuenbergerObserver or "
                                    f"NonlinearObserver, got {type(observer).__name__}")
    if hasattr(model, "n_joints") and not hasattr(model, "Mgl"):
        raise InvalidParameterError(
            f"export_observer_c: the arm {type(observer).__name__} is not exported to C (the "
            f"C export is the single joint's: model must be a JointParams, got a "
            f"{model.n_joints}-joint {type(model).__name__}); simulate it with "
            "flexjoint.simulate")
    T = check_positive("sample_time", sample_time, unit="s")
    m = check_int("substeps", substeps, minimum=1)
    des = observer.design(model, T)
    P = prefix.upper()
    L = _lit
    Phi, G, M = des.Phi, des.Gamma, des.M
    if des.kind == "luenberger":
        rows = []
        for i in range(4):
            expr = f"{L(G[i])} * tau"
            for j in range(4):
                expr = f"({expr}) + {L(Phi[i, j])} * o->x[{j}]"
            rows.append(f"        xb[{i}] = {expr};")
        predict = "\n".join(rows)
        model_fn = ""
    else:
        K, Jm, Jl, Mgl = (float(model.K), float(model.J_m), float(model.J_l),
                          float(model.Mgl))
        h = T / m
        model_fn = f"""
/* the controller's model (no friction):
   J_l q'' + Mgl sin q = K (th - q),  J_m th'' = tau - K (th - q) */
static void {prefix}_observer_model(const double *y, double tau, double *out)
{{
    const double eta = y[0];
    const double spring = {L(K)} * (y[2] - eta);
    out[0] = y[1];
    out[1] = (spring - {L(Mgl)} * sin(eta)) / {L(Jl)};
    out[2] = y[3];
    out[3] = (tau - spring) / {L(Jm)};
}}
"""
        predict = f"""        int n, i;
        double k1[4], k2[4], k3[4], k4[4], yt[4];
        const double h = {L(h)};
        for (i = 0; i < 4; ++i) xb[i] = o->x[i];
        for (n = 0; n < {m}; ++n) {{
            {prefix}_observer_model(xb, tau, k1);
            for (i = 0; i < 4; ++i) yt[i] = xb[i] + 0.5 * h * k1[i];
            {prefix}_observer_model(yt, tau, k2);
            for (i = 0; i < 4; ++i) yt[i] = xb[i] + 0.5 * h * k2[i];
            {prefix}_observer_model(yt, tau, k3);
            for (i = 0; i < 4; ++i) yt[i] = xb[i] + h * k3[i];
            {prefix}_observer_model(yt, tau, k4);
            for (i = 0; i < 4; ++i)
                xb[i] = xb[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }}"""
    header = f"""\
/* {prefix}_observer.h -- the {des.kind} link-state observer of flexjoint (generated).
 * {des.describe()}
 * Call {prefix}_observer_init once, then {prefix}_observer_update once per sample with the
 * measured motor angle and the torque applied during the period that just ended; pass the
 * filled measurement to {prefix}_step. Units: SI, radians.
 */
#ifndef {P}_OBSERVER_H
#define {P}_OBSERVER_H
#include "{prefix}_law.h"

#define {P}_OBSERVER_SAMPLE_TIME {L(T)}

typedef struct {{
    double x[4];          /* estimate (q, q', theta, theta') */
    unsigned long k;      /* samples since init */
}} {prefix}_observer;

void {prefix}_observer_init({prefix}_observer *o);
void {prefix}_observer_update({prefix}_observer *o, double theta_measured, double tau,
                         {prefix}_measurement *m);

#endif /* {P}_OBSERVER_H */
"""
    gains = "\n".join(f"        o->x[{i}] = xb[{i}] + {L(M[i])} * nu;" for i in range(4))
    source = f"""\
/* {prefix}_observer.c -- generated; do not edit. C99, <math.h>. */
#include <math.h>
#include "{prefix}_observer.h"
{model_fn}
void {prefix}_observer_init({prefix}_observer *o)
{{
    int i;
    for (i = 0; i < 4; ++i) o->x[i] = 0.0;
    o->k = 0;
}}

void {prefix}_observer_update({prefix}_observer *o, double theta_measured, double tau,
                         {prefix}_measurement *m)
{{
    double xb[4];
    if (o->k == 0) {{   /* at rest, spring unloaded */
        xb[0] = theta_measured; xb[1] = 0.0; xb[2] = theta_measured; xb[3] = 0.0;
        (void)tau;
    }} else {{
{predict}
    }}
    {{
        const double nu = theta_measured - xb[2];
{gains}
    }}
    o->k += 1;
    m->q[0] = o->x[0];
    m->qd[0] = o->x[1];
    m->theta[0] = o->x[2];
    m->thetad[0] = o->x[3];
}}
"""
    return CObserver(prefix=prefix, header=header, source=source, design=des, substeps=m)


def observer_timing_harness_c(law, observer: CObserver, *, calls: int = 1_000_000,
                              batch: int = 1000) -> str:
    """A C ``main`` timing ``<p>_observer_update`` alone and followed by ``<p>_step`` (one
    sample of a motor-side drive), ``calls`` calls each in batches of ``batch``, the
    readings and torques cycling over 1024 values around the plan (as
    :func:`flexjoint.codegen.timing_harness_c`). Prints one line ``median_ns=<observer>
    min_ns=<observer, fastest batch> sample_median_ns=<observer + law> calls=<calls>``."""
    from flexjoint.codegen.c_law import timing_prelude

    p, P = observer.prefix, observer.prefix.upper()
    return timing_prelude(f"{p}_observer_update and {p}_step",
                          [f"{law.prefix}_law.h", f"{p}_observer.h"], calls, batch) + f"""\

static double elapsed(struct timespec t0, struct timespec t1)
{{
    return (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
}}

int main(void)
{{
    static double th[NM], tq[NM], obs_ns[NB], both_ns[NB];
    {p}_observer o;
    {law.prefix}_state st;
    {law.prefix}_measurement m;
    double tau[{P}_N_JOINTS], sink = 0.0, ref[3 * {P}_N_JOINTS];
    unsigned long seed = 12345UL;
    int b, i;
    struct timespec t0, t1;
    for (i = 0; i < NM; ++i) {{
        double t = 1.2 * {P}_PLAN_TF * i / NM, r;
        {law.prefix}_reference(t, ref);
        seed = seed * 6364136223846793005UL + 1442695040888963407UL;
        r = ((double)(seed >> 11) / 9007199254740992.0 - 0.5);
        th[i] = ref[0] + 0.01 * r;
        tq[i] = 50.0 * r;
    }}
    for (b = 0; b < NB; ++b) {{
        {p}_observer_init(&o);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (i = 0; i < BATCH; ++i) {{
            {p}_observer_update(&o, th[(b * BATCH + i) % NM], tq[(b * BATCH + i) % NM], &m);
            sink += m.q[0];
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        obs_ns[b] = elapsed(t0, t1) / BATCH;
        {p}_observer_init(&o);
        {law.prefix}_init(&st);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (i = 0; i < BATCH; ++i) {{
            int k = (b * BATCH + i) % NM;
            {p}_observer_update(&o, th[k], tq[k], &m);
            {law.prefix}_step(&st, &m, (double)k * (1.2 * {P}_PLAN_TF / NM), tau);
            sink += tau[0];
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        both_ns[b] = elapsed(t0, t1) / BATCH;
    }}
    qsort(obs_ns, NB, sizeof obs_ns[0], cmp);
    qsort(both_ns, NB, sizeof both_ns[0], cmp);
    printf("median_ns=%.3f min_ns=%.3f sample_median_ns=%.3f calls=%d sink=%g\\n",
           0.5 * (obs_ns[(NB - 1) / 2] + obs_ns[NB / 2]), obs_ns[0],
           0.5 * (both_ns[(NB - 1) / 2] + both_ns[NB / 2]), NB * BATCH, sink);
    return 0;
}}
"""
