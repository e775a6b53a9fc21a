/* main.c -- the exported flexjoint law in a sampled loop against a simulated flexible joint.
 *
 * Build (after `flexjoint export-c --out law`, which writes law/fj_law.h and law/fj_law.c):
 *
 *     cc -O2 -std=c99 -Ilaw main.c law/fj_law.c -o fj_demo -lm
 *     ./fj_demo [duration_s] [tol_rad]          (defaults 6 s and 1e-3 rad)
 *
 * What a drive does is the loop body marked "DRIVE": read the encoders, call fj_step once per
 * sample period, write the torque to the current loop and hold it until the next sample. Here
 * the "hardware" is the single-link flexible joint of eqs. 1-2,
 *
 *     J_l q'' + Mgl sin q = K (theta - q),     J_m theta'' + K (theta - q) = tau,
 *
 * integrated by one classical RK4 step per sample with the torque held (zero-order hold) --
 * the same sampled loop as flexjoint's `simulate(..., solver="rk4-zoh", dt=T)` -- so the
 * metrics printed at the end can be compared with the Python simulation (tests/test_export_c.py
 * does exactly that). The plant uses the controller's model (FJ_MODEL_*): a nominal run.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "fj_law.h"

/* state x = (q, q', theta, theta') of the simulated plant */
static void plant(const double x[4], double tau, double dx[4])
{
    dx[0] = x[1];
    dx[1] = (FJ_MODEL_K * (x[2] - x[0]) - FJ_MODEL_MGL * sin(x[0])) / FJ_MODEL_J_L;
    dx[2] = x[3];
    dx[3] = (tau - FJ_MODEL_K * (x[2] - x[0])) / FJ_MODEL_J_M;
}

/* one RK4 step of length h with the torque held */
static void rk4(double x[4], double tau, double h)
{
    double k1[4], k2[4], k3[4], k4[4], y[4];
    int i;
    plant(x, tau, k1);
    for (i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * h * k1[i];
    plant(y, tau, k2);
    for (i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * h * k2[i];
    plant(y, tau, k3);
    for (i = 0; i < 4; ++i) y[i] = x[i] + h * k3[i];
    plant(y, tau, k4);
    for (i = 0; i < 4; ++i) x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
}

int main(int argc, char **argv)
{
    const double T = FJ_SAMPLE_TIME;                    /* sample period [s] */
    const double duration = argc > 1 ? atof(argv[1]) : 6.0;
    const double tol = argc > 2 ? atof(argv[2]) : 1e-3;
    const long n = (long)ceil(duration / T - 1e-9);     /* samples after t = 0 */
    double x[4] = {0.0, 0.0, 0.0, 0.0};                 /* at rest at 0 rad: e1(0) = r(0) */
    double tau[FJ_N_JOINTS];
    fj_state st;
    fj_measurement m;
    fj_output out;
    /* running metrics (definitions of flexjoint.analysis.metrics.tracking_metrics) */
    double t_conv = -1.0, t_reach = -1.0, peak_u = 0.0, peak_tau = 0.0, chatter = 0.0;
    double iae = 0.0, e_sum = 0.0, e_min = HUGE_VAL, e_max = -HUGE_VAL;
    double u_prev = 0.0, a_prev = 0.0;
    long k, n_res = 0;
    int above_e = 1, above_s = 1;

    fj_init(&st);
    for (k = 0; k <= n; ++k) {
        const double t = (double)k * T;
        /* ---- DRIVE: sample the sensors (here: the simulated plant's exact state) ---- */
        m.q[0] = x[0];
        m.qd[0] = x[1];
        m.theta[0] = x[2];
        m.thetad[0] = x[3];
        /* logging only: the signals at this sample (a drive needs just fj_step) */
        fj_evaluate(&st, &m, t, &out);
        /* ---- DRIVE: one law evaluation per sample; apply tau until the next sample ---- */
        fj_step(&st, &m, t, tau);

        /* metrics at the sample */
        if (fabs(out.e1[0]) >= tol) above_e = 1;
        else if (above_e) { t_conv = t; above_e = 0; }
        if (fabs(out.s[0]) >= tol) above_s = 1;
        else if (above_s) { t_reach = t; above_s = 0; }
        if (fabs(out.u[0]) > peak_u) peak_u = fabs(out.u[0]);
        if (fabs(out.tau[0]) > peak_tau) peak_tau = fabs(out.tau[0]);
        if (k > 0) {
            chatter += fabs(out.u[0] - u_prev);
            iae += 0.5 * (fabs(out.e1[0]) + a_prev) * T;
        }
        u_prev = out.u[0];
        a_prev = fabs(out.e1[0]);
        if (t >= FJ_PLAN_TF) {                          /* residual vibration E = q - theta */
            const double E = x[0] - x[2];
            e_sum += E;
            if (E < e_min) e_min = E;
            if (E > e_max) e_max = E;
            ++n_res;
        }
        if (k == n) break;
        /* ---- the "hardware": the plant moves for one period under the held torque ---- */
        rk4(x, tau[0], T);
    }
    printf("sample_time_s = %.17g\n", T);
    printf("samples = %ld\n", n + 1);
    if (above_e) printf("convergence_time_s = never\n");
    else printf("convergence_time_s = %.17g\n", t_conv);
    if (above_s) printf("reaching_time_s = never\n");
    else printf("reaching_time_s = %.17g\n", t_reach);
    printf("peak_control_input = %.17g\n", peak_u);
    printf("peak_motor_torque_Nm = %.17g\n", peak_tau);
    printf("residual_vibration_mean_rad = %.17g\n", n_res ? e_sum / n_res : NAN);
    printf("residual_vibration_amplitude_rad = %.17g\n", n_res ? 0.5 * (e_max - e_min) : NAN);
    printf("chattering_index = %.17g\n", chatter);
    printf("iae = %.17g\n", iae);
    printf("final_state = %.17g %.17g %.17g %.17g\n", x[0], x[1], x[2], x[3]);
    return 0;
}
