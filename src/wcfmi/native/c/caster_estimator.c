/* Native kernel of the CasterEstimator FMU: the C99 twin of wcfmi.models.caster (models.md §1, (C1) and (C2)).
 *
 * The same exact Riccati step as the Python model's advance_angle, with the same operations in the same order,
 * so that both give the same doubles (the build forbids fused multiply-add and fast math). The caster angles in
 * the state are continuous; they are wrapped to (-pi, pi] only for output.
 */
#include <math.h>
#include <stdio.h>

#include "CasterEstimator_layout.h"
#include "wcfmi_kernel.h"

typedef wc_caster_estimator_params params_t;
typedef wc_caster_estimator_state state_t;
typedef wc_caster_estimator_inputs inputs_t;
typedef wc_caster_estimator_outputs outputs_t;

/* What CasterEstimator.__init__ keeps of its parameters beyond the fields themselves. */
typedef struct {
    int angle_feed; /* fed by wheel angles (their first differences) rather than by wheel speeds */
} derived_t;

/* Most pieces a step is cut into: beyond 2^53 a double no longer counts them (the Python loop would run for
 * years there); such a step is refused as the Python model refuses a non-finite count. */
#define MAX_PIECES 9007199254740992.0

/* Setup: CasterParams has no cross-field check; keep the feed as a flag (models.md §1: speeds, or angles
 * differentiated). */
static int caster_setup(const double *params, void *derived, char *msg, size_t len)
{
    const params_t *p = (const params_t *)params;
    derived_t *k = (derived_t *)derived;
    (void)msg;
    (void)len;
    k->angle_feed = p->feed == WC_CASTER_ESTIMATOR_FEED_ANGLE;
    return WC_OK;
}

/* Initial state: the Python FMU's, the casters at phi_L0, phi_R0 (the initial guess the observer of models.md §1
 * integrates from), at rest, with the wheel angles set at initialization (the angle feed's first difference
 * starts from them). */
static void caster_init(const double *params, const void *derived, const double *inputs, double *state)
{
    const params_t *p = (const params_t *)params;
    const inputs_t *in = (const inputs_t *)inputs;
    state_t *x = (state_t *)state;
    (void)derived;
    x->phi_L = p->phi_L0;
    x->phi_R = p->phi_R0;
    x->theta_L = in->theta_L;
    x->theta_R = in->theta_R;
    x->u_L = 0.0;
    x->u_R = 0.0;
}

/* Exact solution of (C1) over h with (v, omega) held, from the angle *phi: the new continuous angle in *phi and
 * the rolling speed u_c of (C2) in *u (advance_angle of caster.py: the flow of the Riccati equation of
 * u = tan(chi/2) in homogeneous coordinates, applied as the turn of (q, p) by Delta = atan2(...), in pieces of
 * |Delta chi| < 3 rad). WC_ERROR where the count of pieces is not a finite number (Python raises there). */
static int advance_angle(double *phi, double *u, double v, double omega, double x_s, double y, double d,
                         double h, char *msg, size_t len)
{
    const double v_sx = v - omega * y, v_sy = omega * x_s;
    const double r2 = (v_sx * v_sx + v_sy * v_sy) / (d * d); /* R^2 */
    const double spin = (sqrt(r2) + (omega > 0.0 ? omega : -omega)) * h; /* bounds |Delta chi| */
    double pieces = 1.0, kh2, big_c, big_s, cos_phi, sin_phi, u_c, angle = *phi, i;
    if (!(spin <= 3.0)) {
        pieces = ceil(spin / 3.0);
        if (!(pieces <= MAX_PIECES)) {
            snprintf(msg, len, "CasterEstimator: the caster would turn by up to %.17g rad within a step of %.17g s "
                     "(swivel speed %.17g m/s, omega = %.17g rad/s): far outside the model's range", spin, h,
                     sqrt(v_sx * v_sx + v_sy * v_sy), omega);
            return WC_ERROR;
        }
        h /= pieces;
    }
    kh2 = 0.25 * (r2 - omega * omega) * h * h; /* (k h)^2 = a c h^2 */
    if (kh2 > 1e-12) {
        const double kh = sqrt(kh2), e = exp(kh);
        big_c = 0.5 * (e + 1.0 / e);
        big_s = 0.5 * h * (e - 1.0 / e) / kh;
    } else if (kh2 < -1e-12) {
        const double kh = sqrt(-kh2);
        big_c = cos(kh);
        big_s = h * sin(kh) / kh;
    } else {
        big_c = 1.0 + 0.5 * kh2;
        big_s = h * (1.0 + kh2 / 6.0);
    }
    cos_phi = cos(angle);
    sin_phi = sin(angle);
    u_c = v_sx * cos_phi + v_sy * sin_phi;
    for (i = 0.0; i < pieces; i += 1.0) {
        const double y_half = 0.5 * big_s * ((v_sy * cos_phi - v_sx * sin_phi) / d - omega);
        const double x_half = big_c + 0.5 * big_s * u_c / d;
        double n, cos_d, sin_d, c;
        angle += 2.0 * atan2(y_half, x_half);
        n = x_half * x_half + y_half * y_half;
        cos_d = (x_half * x_half - y_half * y_half) / n;
        sin_d = 2.0 * x_half * y_half / n;
        c = cos_phi * cos_d - sin_phi * sin_d;
        sin_phi = sin_phi * cos_d + cos_phi * sin_d;
        cos_phi = c;
        u_c = v_sx * cos_phi + v_sy * sin_phi;
    }
    *phi = angle;
    *u = u_c;
    return WC_OK;
}

/* The rear wheels' (v, omega) from the wheel speeds omega_L, omega_R (models.md §1, no slip). */
static void body_speeds(const params_t *p, const inputs_t *in, double *v, double *omega)
{
    *v = p->r * (in->omega_R + in->omega_L) / 2.0;
    *omega = p->r * (in->omega_R - in->omega_L) / (2.0 * p->b);
}

/* One step (CasterEstimator.advance): (v, omega) of the rear wheels (models.md §1, no slip) from the held
 * speeds or from the first differences of the angles, then both casters, left at +y_s and right at -y_s. */
static int caster_advance(const double *params, const void *derived, double *state, const double *inputs,
                          double h, char *msg, size_t len)
{
    const params_t *p = (const params_t *)params;
    const derived_t *k = (const derived_t *)derived;
    state_t *x = (state_t *)state;
    const inputs_t *in = (const inputs_t *)inputs;
    double omega_l = in->omega_L, omega_r = in->omega_R, v, omega;
    if (k->angle_feed) {
        omega_l = (in->theta_L - x->theta_L) / h;
        omega_r = (in->theta_R - x->theta_R) / h;
    }
    v = p->r * (omega_r + omega_l) / 2.0;
    omega = p->r * (omega_r - omega_l) / (2.0 * p->b);
    if (advance_angle(&x->phi_L, &x->u_L, v, omega, p->x_s, p->y_s, p->d, h, msg, len) != WC_OK
        || advance_angle(&x->phi_R, &x->u_R, v, omega, p->x_s, -p->y_s, p->d, h, msg, len) != WC_OK) {
        return WC_ERROR;
    }
    x->theta_L = in->theta_L;
    x->theta_R = in->theta_R;
    return WC_OK;
}

/* Model Exchange: (C1) for both casters, dphi/dt = (v_sy cos phi - v_sx sin phi) / d - omega, which advance_angle
 * solves exactly over a step, and (C2) u_c = v_sx cos phi + v_sy sin phi into the state; the wheel angles as the
 * inputs give them. Only with the speed feed: the angle feed differentiates its inputs over the step. */
static int caster_derivatives(const double *params, const void *derived, double *state, const double *inputs,
                              double *dx, char *msg, size_t len)
{
    const params_t *p = (const params_t *)params;
    const inputs_t *in = (const inputs_t *)inputs;
    state_t *x = (state_t *)state;
    state_t *d = (state_t *)dx;
    double v, omega, v_sx_l, v_sx_r, v_sy;
    if (((const derived_t *)derived)->angle_feed) {
        snprintf(msg, len, "CasterParams.feed = angle: the angle feed differentiates its inputs over a step, so it "
                 "has no Model Exchange form: use feed = speed");
        return WC_ERROR;
    }
    body_speeds(p, in, &v, &omega);
    v_sx_l = v - omega * p->y_s;
    v_sx_r = v + omega * p->y_s;
    v_sy = omega * p->x_s;
    d->phi_L = (v_sy * cos(x->phi_L) - v_sx_l * sin(x->phi_L)) / p->d - omega;
    d->phi_R = (v_sy * cos(x->phi_R) - v_sx_r * sin(x->phi_R)) / p->d - omega;
    x->u_L = v_sx_l * cos(x->phi_L) + v_sy * sin(x->phi_L);
    x->u_R = v_sx_r * cos(x->phi_R) + v_sy * sin(x->phi_R);
    x->theta_L = in->theta_L;
    x->theta_R = in->theta_R;
    return WC_OK;
}

/* The event indicators: cos(phi / 2) of each caster, whose sign flips where the continuous angle passes an odd
 * multiple of pi, there the output angle, wrapped to (-pi, pi], flips from pi to -pi. */
static void caster_indicators(const double *params, const void *derived, const double *state, const double *inputs,
                              double *z)
{
    const state_t *x = (const state_t *)state;
    (void)params;
    (void)derived;
    (void)inputs;
    z[0] = cos(0.5 * x->phi_L);
    z[1] = cos(0.5 * x->phi_R);
}

/* Outputs (CasterEstimator.outputs): angles wrapped to (-pi, pi] by the IEEE remainder (math.remainder), and
 * the caster wheel spins u_c / r_c of (C2). */
static void caster_outputs(const double *params, const void *derived, const double *state, double *outputs)
{
    const params_t *p = (const params_t *)params;
    const state_t *x = (const state_t *)state;
    outputs_t *y = (outputs_t *)outputs;
    const double two_pi = 2.0 * 3.141592653589793;
    (void)derived;
    y->phi_L = remainder(x->phi_L, two_pi);
    y->phi_R = remainder(x->phi_R, two_pi);
    y->omega_c_L = x->u_L / p->r_c;
    y->omega_c_R = x->u_R / p->r_c;
}

const wc_kernel wc_caster_estimator_kernel = {
    "CasterEstimator",
    sizeof(params_t) / sizeof(double),
    sizeof(state_t) / sizeof(double),
    sizeof(inputs_t) / sizeof(double),
    sizeof(outputs_t) / sizeof(double),
    sizeof(derived_t),
    caster_setup,
    caster_init,
    caster_advance,
    caster_outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    2, /* the continuous states: phi_L, phi_R */
    2,
    caster_derivatives,
    caster_indicators,
};
