/* The native Biofeedback kernel: the C99 twin of wcfmi.models.biofeedback.Biofeedback (models.md §4).
 *
 * Per side, during hand contact only: M_BF = ε(θ_p) · max(0, MEF_T(θ_p) − MEF) · tanh(ω/ω_ε), M_eff = Mz − M_BF,
 * MEF = (Mz/r_h)/F_tot · 100 %, FEF = F_t/F_tot · 100 % with F_t the force tangent to the rim at the hand, θ_p the
 * wheel angle turned since push onset. A direct-feedthrough block: a step evaluates the held inputs (h does not
 * enter) and the state keeps the outputs, the contact memory and the wheel angle at push onset. The tables are
 * the FMU's node parameters theta_T_k, MEF_T_k, theta_eps_k, eps_k.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

#include "wcfmi_kernel.h"
#include "wcfmi_py.h"
#include "Biofeedback_layout.h"

/* The nodes of each table, and where each table starts among the parameters (the params struct is an array of
 * doubles for the wrapper, so the nodes of a table are consecutive doubles of it). */
#define AT(field) (offsetof(wc_biofeedback_params, field) / sizeof(double))
#define NODES (AT(MEF_T_0) - AT(theta_T_0))

/* The piecewise-linear table y(x) through (xs, ys), xs increasing, the end values held outside
 * (biofeedback.interpolate; bisect_right is the first node beyond x). */
static double interpolate(double x, const double *xs, const double *ys) {
    size_t i = 1;
    double x0, y0;
    if (x <= xs[0]) {
        return ys[0];
    }
    if (x >= xs[NODES - 1]) {
        return ys[NODES - 1];
    }
    while (!(x < xs[i])) {
        i++;
    }
    x0 = xs[i - 1];
    y0 = ys[i - 1];
    return y0 + (ys[i] - y0) * (x - x0) / (xs[i] - x0);
}

/* 100 F / F_tot [%], 0 when F_tot <= F_min (biofeedback._percent: MEF and FEF, models.md §4). */
static double percent(double F, double F_tot, double F_min) { return F_tot > F_min ? 100.0 * F / F_tot : 0.0; }

/* One side (Biofeedback._side, models.md §4): from the contact memory *on and the onset angle *theta_on, and the
 * inputs, the new memory and onset angle and the outputs M_eff, M_BF, MEF, FEF, θ_p. */
static void side(const wc_biofeedback_params *p, double *on, double *theta_on, double Mz, double Fx, double Fy,
                 double Fz, double theta, double omega, double contact, double *out) {
    const double *nodes = (const double *)p;
    const double F_tot = sqrt(Fx * Fx + Fy * Fy + Fz * Fz); /* total_force */
    const double MEF = percent(Mz / p->r_h, F_tot, p->F_min); /* mef */
    double theta_p, phi_h, M_BF = 0.0;
    if (contact < 0.5) {
        *on = 0.0;
        out[0] = Mz;
        out[1] = 0.0;
        out[2] = MEF;
        out[3] = 0.0;
        out[4] = 0.0;
        return;
    }
    if (*on < 0.5) {
        *theta_on = theta;
    }
    theta_p = theta - *theta_on;
    phi_h = p->phi_on + theta_p;
    if (F_tot > p->F_min) {
        /* biofeedback_moment: ε · deficit · tanh(ω/ω_ε) while MEF falls short of the target */
        const double deficit = interpolate(theta_p, nodes + AT(theta_T_0), nodes + AT(MEF_T_0)) - MEF;
        if (deficit > 0.0) {
            M_BF = interpolate(theta_p, nodes + AT(theta_eps_0), nodes + AT(eps_0)) * deficit *
                   tanh(omega / p->omega_eps);
        }
    }
    *on = 1.0;
    out[0] = Mz - M_BF;
    out[1] = M_BF;
    out[2] = MEF;
    out[3] = percent(Fx * cos(phi_h) - Fy * sin(phi_h), F_tot, p->F_min); /* fef of tangential_force */
    out[4] = theta_p;
}

/* The tables' breakpoints must be finite and strictly increasing (BiofeedbackTables.__post_init__; the ranges of
 * the values, MEF_T in [0, 100] and eps >= 0, are the node parameters' declared ranges, checked by the wrapper). */
static int setup(const double *params, void *derived, char *msg, size_t len) {
    static const char *const names[2] = {"theta_T", "theta_eps"};
    static const char *const what[2] = {"target moment effectiveness", "biofeedback intensity"};
    const size_t first[2] = {AT(theta_T_0), AT(theta_eps_0)};
    size_t t, k;
    (void)derived;
    for (t = 0; t < 2; t++) {
        const double *xs = params + first[t];
        for (k = 0; k < NODES; k++) {
            if (!isfinite(xs[k]) || (k && !(xs[k] > xs[k - 1]))) {
                char a[32], b[32];
                if (k) {
                    snprintf(msg, len, "BiofeedbackTables.%s[%u] (node %s_%u) = %s rad: breakpoints must be finite "
                             "and strictly increasing (> %s_%u = %s rad) (%s)", names[t], (unsigned)k, names[t],
                             (unsigned)k, wc_py_repr(xs[k], a, sizeof a), names[t], (unsigned)(k - 1),
                             wc_py_repr(xs[k - 1], b, sizeof b), what[t]);
                } else {
                    snprintf(msg, len, "BiofeedbackTables.%s[0] (node %s_0) = %s rad: breakpoints must be finite "
                             "and strictly increasing (%s)", names[t], names[t], wc_py_repr(xs[0], a, sizeof a), what[t]);
                }
                return WC_ERROR;
            }
        }
    }
    return WC_OK;
}

/* Both sides on the held inputs (Biofeedback.advance: no dynamics, h does not enter). */
static int advance(const double *params, const void *derived, double *state, const double *inputs, double h,
                   char *msg, size_t len) {
    const wc_biofeedback_params *p = (const wc_biofeedback_params *)params;
    const wc_biofeedback_inputs *u = (const wc_biofeedback_inputs *)inputs;
    wc_biofeedback_state *x = (wc_biofeedback_state *)state;
    double left[5], right[5];
    (void)derived;
    (void)h;
    (void)msg;
    (void)len;
    side(p, &x->on_L, &x->theta_on_L, u->Mz_L, u->Fx_L, u->Fy_L, u->Fz_L, u->theta_L, u->omega_L, u->contact_L,
         left);
    side(p, &x->on_R, &x->theta_on_R, u->Mz_R, u->Fx_R, u->Fy_R, u->Fz_R, u->theta_R, u->omega_R, u->contact_R,
         right);
    x->M_eff_L = left[0];
    x->M_eff_R = right[0];
    x->M_BF_L = left[1];
    x->M_BF_R = right[1];
    x->MEF_L = left[2];
    x->MEF_R = right[2];
    x->FEF_L = left[3];
    x->FEF_R = right[3];
    x->theta_p_L = left[4];
    x->theta_p_R = right[4];
    return WC_OK;
}

/* The state at rest holding the outputs of the first inputs, a push may be under way (Biofeedback.initial_state_for,
 * the FMU's initial state). */
static void init(const double *params, const void *derived, const double *inputs, double *state) {
    char unused[1];
    size_t i;
    for (i = 0; i < sizeof(wc_biofeedback_state) / sizeof(double); i++) {
        state[i] = 0.0;
    }
    advance(params, derived, state, inputs, 0.0, unused, sizeof unused);
}

/* The outputs kept in the state (Biofeedback.outputs). */
static void outputs(const double *params, const void *derived, const double *state, double *outputs) {
    const wc_biofeedback_state *x = (const wc_biofeedback_state *)state;
    wc_biofeedback_outputs *y = (wc_biofeedback_outputs *)outputs;
    (void)params;
    (void)derived;
    WC_BIOFEEDBACK_OUTPUTS_OF_STATE(y, x); /* every output is a state field */
}

const wc_kernel wc_biofeedback_kernel = {
    "Biofeedback",
    sizeof(wc_biofeedback_params) / sizeof(double),
    sizeof(wc_biofeedback_state) / sizeof(double),
    sizeof(wc_biofeedback_inputs) / sizeof(double),
    sizeof(wc_biofeedback_outputs) / sizeof(double),
    0,
    setup,
    init,
    advance,
    outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    0, 0, NULL, NULL, /* no Model Exchange: not a continuous model */
};
