/* The Compensator kernel: the C twin of wcfmi.models.compensator (models.md §3, "Compensators"), per side a
 * lead pre-filter (Tustin), the speed and acceleration limits of the command, and the feed-forward (F1).
 * Every expression is the Python one, operation for operation, so both give the same doubles. */
#include <math.h>
#include <stdio.h>

#include "Compensator_layout.h"
#include "wcfmi_kernel.h"

/* CompensatorParams.check: the pre-filter leads, tau_v >= tau_f (models.md §3, "Compensators"). */
static int setup(const double *params, void *derived, char *msg, size_t len) {
    const wc_compensator_params *p = (const wc_compensator_params *)params;
    (void)derived;
    if (p->tau_v < p->tau_f) {
        snprintf(msg, len, "CompensatorParams.tau_v = %.17g s: must be >= tau_f = %.17g s (a lead pre-filter; "
                 "tau_v = tau_f disables it)", p->tau_v, p->tau_f);
        return WC_ERROR;
    }
    return WC_OK;
}

/* The state at rest (ModelSlave.initial_state: Model.initial_state() with no field overridden). */
static void init(const double *params, const void *derived, const double *inputs, double *state) {
    wc_compensator_state *x = (wc_compensator_state *)state;
    const wc_compensator_state rest = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    (void)params;
    (void)derived;
    (void)inputs;
    *x = rest;
}

/* One sample y = b0 u + b1 u⁻ − a1 y⁻ of the lead pre-filter, direct form I (lead_step, models.md §3). */
static double lead_step(double u, double u_prev, double y_prev, double b0, double b1, double a1) {
    return b0 * u + b1 * u_prev - a1 * y_prev;
}

/* Clip y to ±ω_max, then to previous ± step_max; the flags say which clip acted (limit_command, models.md §3). */
static double limit_command(double y, double previous, double omega_max, double step_max, double *v_flag,
                            double *a_flag) {
    *v_flag = 0.0;
    if (y > omega_max) {
        y = omega_max;
        *v_flag = 1.0;
    } else if (y < -omega_max) {
        y = -omega_max;
        *v_flag = 1.0;
    }
    *a_flag = 0.0;
    if (y > previous + step_max) {
        y = previous + step_max;
        *a_flag = 1.0;
    } else if (y < previous - step_max) {
        y = previous - step_max;
        *a_flag = 1.0;
    }
    return y;
}

/* τ_ff of (F1): I (ω_cmd − ω_cmd⁻)/h + T_c tanh(ω_cmd/ω_ε) + b_v ω_cmd − k_M M (feedforward_torque, models.md
 * §3). */
static double feedforward_torque(const wc_compensator_params *p, double command, double previous, double h,
                                 double M) {
    return p->I_dev * (command - previous) / h + p->T_c * tanh(command / p->omega_eps) + p->b_v * command
           - p->k_M * M;
}

/* Compensator.advance: the Tustin coefficients of (τ_v s + 1)/(τ_f s + 1) at h (lead_coefficients), the lead
 * pre-filter, the limits, then the feed-forward (F1), per side (models.md §3, "Compensators"). The Python model
 * caches the coefficients per h; recomputing them gives the same doubles. */
static int advance(const double *params, const void *derived, double *state, const double *inputs, double h,
                   char *msg, size_t len) {
    const wc_compensator_params *p = (const wc_compensator_params *)params;
    const wc_compensator_inputs *u = (const wc_compensator_inputs *)inputs;
    wc_compensator_state *x = (wc_compensator_state *)state;
    const double k = 2.0 / h;
    const double den = p->tau_f * k + 1.0;
    const double b0 = (p->tau_v * k + 1.0) / den, b1 = (1.0 - p->tau_v * k) / den, a1 = (1.0 - p->tau_f * k) / den;
    const double step_max = p->alpha_max * h;
    const double y_L = lead_step(u->omega_ref_L, x->u_L, x->y_L, b0, b1, a1);
    const double y_R = lead_step(u->omega_ref_R, x->u_R, x->y_R, b0, b1, a1);
    double v_L, a_L, v_R, a_R;
    const double c_L = limit_command(y_L, x->cmd_L, p->omega_max, step_max, &v_L, &a_L);
    const double c_R = limit_command(y_R, x->cmd_R, p->omega_max, step_max, &v_R, &a_R);
    const double f_L = feedforward_torque(p, c_L, x->cmd_L, h, u->M_L);
    const double f_R = feedforward_torque(p, c_R, x->cmd_R, h, u->M_R);
    (void)derived;
    (void)msg;
    (void)len;
    x->u_L = u->omega_ref_L;
    x->u_R = u->omega_ref_R;
    x->y_L = y_L;
    x->y_R = y_R;
    x->cmd_L = c_L;
    x->cmd_R = c_R;
    x->ff_L = f_L;
    x->ff_R = f_R;
    x->v_lim_L = v_L;
    x->v_lim_R = v_R;
    x->a_lim_L = a_L;
    x->a_lim_R = a_R;
    return WC_OK;
}

/* Compensator.outputs: the last commands and flags (state fields cmd_L onwards). */
static void outputs(const double *params, const void *derived, const double *state, double *out) {
    const wc_compensator_state *x = (const wc_compensator_state *)state;
    wc_compensator_outputs *y = (wc_compensator_outputs *)out;
    (void)params;
    (void)derived;
    y->omega_cmd_L = x->cmd_L;
    y->omega_cmd_R = x->cmd_R;
    y->tau_ff_L = x->ff_L;
    y->tau_ff_R = x->ff_R;
    y->v_lim_L = x->v_lim_L;
    y->v_lim_R = x->v_lim_R;
    y->a_lim_L = x->a_lim_L;
    y->a_lim_R = x->a_lim_R;
}

const wc_kernel wc_compensator_kernel = {
    "Compensator",
    sizeof(wc_compensator_params) / sizeof(double),
    sizeof(wc_compensator_state) / sizeof(double),
    sizeof(wc_compensator_inputs) / sizeof(double),
    sizeof(wc_compensator_outputs) / sizeof(double),
    0,
    setup,
    init,
    advance,
    outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    0, 0, NULL, NULL, /* no Model Exchange: not a continuous model */
};
