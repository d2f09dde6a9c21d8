/* The native Wheelchair kernel: the C99 twin of wcfmi.models.wheelchair (WSL, IRE, WSC; models.md §0-§2).
 *
 * Same equations, same integrator (backward Euler in (v, omega) with the Coulomb resistances implicit, solved by
 * damped Newton; the saturated fast path; trapezoidal pose and wheel angles), and the same floating-point
 * operations in the same order as the Python model, so that both give the same numbers (every expression below
 * keeps the Python association: a * b * c is (a * b) * c). Function comments name the Python function each one
 * mirrors.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "Wheelchair_layout.h"
#include "wcfmi_kernel.h"
#include "wcfmi_py.h"

/* Fixed resistances of IRE and WSL (at most two); WSC's rear wheels, yaw scrub and two casters. */
#define MAX_FIXED 2
#define MAX_RESISTANCES 5

/* A Coulomb resistance F s(w) acting on the contact speed w = a_v v + a_w omega (Python's Resistance). */
typedef struct {
    double f;   /* [N] */
    double a_v; /* [1] */
    double a_w; /* [m] */
} resistance;

/* What Coefficients holds (models.md §2), the Python model's _reach and h_max: derived once by setup. */
typedef struct {
    int wsl, ire;
    double r, b, m_v, m_w, m_xg, drag, f_slope, x_s, y_s, d, v_eps;
    double weight, half_moment, mu_r, mu_c, c_s; /* WSC's loads at the contacts (contact_resistances) */
    double reach; /* largest |a_w| of any resistance [m] */
    double h_max; /* [s] */
    size_t n_fixed;
    resistance fixed[MAX_FIXED];
} derived;

/* static_loads (models.md §0): total normal loads on the rear wheels and on the trailing casters, whose contacts
 * are at x_s - d: N_c = N x_G / (x_s - d), N = m g cos(slope). */
static void static_loads(const wc_wheelchair_params *p, double *n_r, double *n_c)
{
    double weight = p->m * p->g * cos(p->slope);
    *n_c = weight * p->x_G / (p->x_s - p->d);
    *n_r = weight - *n_c;
}

/* Appends a resistance to the fixed ones of coefficients, in the Python tuple's order (sums follow it). */
static void add_fixed(derived *c, double f, double a_v, double a_w)
{
    resistance *k = &c->fixed[c->n_fixed++];
    k->f = f;
    k->a_v = a_v;
    k->a_w = a_w;
}

/* ChairParams.check (the casters' contacts ahead of O, the centre of mass behind them; WSL does not turn), then
 * coefficients (models.md §2: inertias m_v, m_w of (W1), (W2) or of the IRE / WSL forms, and the resistances)
 * and Wheelchair._reach. */
static size_t resistances(const derived *c, double phi_L, double phi_R, resistance *res);

static int setup(const double *params, void *out, char *msg, size_t len)
{
    const wc_wheelchair_params *p = (const wc_wheelchair_params *)params;
    derived *c = (derived *)out;
    double n_r, n_c, total, weight, reach;
    int wsc = p->dynamics == WC_WHEELCHAIR_DYNAMICS_WSC;
    resistance res[MAX_RESISTANCES];
    size_t k, n_res;
    if (p->d >= p->x_s) {
        char d[WC_REPR_LEN], x_s[WC_REPR_LEN];
        wc_py_repr(p->d, d, sizeof d);
        wc_py_repr(p->x_s, x_s, sizeof x_s);
        snprintf(msg, len, "ChairParams.d = %s m: must be < x_s = %s m (the casters' contacts ahead of the rear "
                 "axle)", d, x_s);
        return WC_ERROR;
    }
    if (p->x_G > p->x_s - p->d) {
        char x_g[WC_REPR_LEN], arm[WC_REPR_LEN];
        wc_py_repr(p->x_G, x_g, sizeof x_g);
        wc_py_repr(p->x_s - p->d, arm, sizeof arm);
        snprintf(msg, len, "ChairParams.x_G = %s m: must be <= x_s - d = %s m (centre of mass behind the trailing "
                 "casters' contacts, else the caster load exceeds the weight)", x_g, arm);
        return WC_ERROR;
    }
    if (p->dynamics == WC_WHEELCHAIR_DYNAMICS_WSL && p->omega0 != 0.0) {
        char omega0[WC_REPR_LEN];
        wc_py_repr(p->omega0, omega0, sizeof omega0);
        snprintf(msg, len, "ChairParams.omega0 = %s rad/s: must be 0 with dynamics = WSL (the straight-line model "
                 "has no yaw)", omega0);
        return WC_ERROR;
    }
    static_loads(p, &n_r, &n_c);
    memset(c, 0, sizeof *c);
    c->wsl = p->dynamics == WC_WHEELCHAIR_DYNAMICS_WSL;
    c->ire = p->dynamics == WC_WHEELCHAIR_DYNAMICS_IRE;
    c->m_v = p->m + 2.0 * p->I_w / wc_py_pow(p->r, 2.0);
    total = p->mu_r * n_r + p->mu_c * n_c;
    weight = p->m * p->g * cos(p->slope);
    if (wsc) {
        c->m_w = p->J_G + p->m * wc_py_pow(p->x_G, 2.0) + 2.0 * p->I_w * wc_py_pow(p->b, 2.0) / wc_py_pow(p->r, 2.0);
    } else if (c->ire) {
        c->m_w = c->m_v * wc_py_pow(p->b, 2.0);
        add_fixed(c, total / 2, 1.0, -p->b);
        add_fixed(c, total / 2, 1.0, p->b);
    } else {
        c->m_w = INFINITY;
        add_fixed(c, total, 1.0, 0.0);
    }
    c->r = p->r;
    c->b = p->b;
    c->m_xg = wsc ? p->m * p->x_G : 0.0;
    c->drag = 0.5 * p->rho * p->CdA;
    c->f_slope = p->m * p->g * sin(p->slope);
    c->x_s = p->x_s;
    c->y_s = p->y_s;
    c->d = p->d;
    c->v_eps = p->v_eps;
    c->h_max = p->h_max;
    c->weight = weight;
    c->half_moment = wsc ? weight * p->x_G / 2.0 : 0.0;
    c->mu_r = p->mu_r;
    c->mu_c = wsc ? p->mu_c : 0.0;
    c->c_s = wsc ? p->c_s : 0.0;
    /* Python's max over [|a_w| of the resistances at phi = 0] + [hypot(x_s, y_s)]: the first largest. */
    n_res = resistances(c, 0.0, 0.0, res);
    reach = fabs(res[0].a_w);
    for (k = 1; k < n_res; ++k)
        if (fabs(res[k].a_w) > reach)
            reach = fabs(res[k].a_w);
    if (hypot(c->x_s, c->y_s) > reach)
        reach = hypot(c->x_s, c->y_s);
    c->reach = reach;
    return WC_OK;
}

/* Appends a resistance to res[*n]. */
static void add(resistance *res, size_t *n, double f, double a_v, double a_w)
{
    res[*n].f = f;
    res[*n].a_v = a_v;
    res[*n].a_w = a_w;
    ++*n;
}

/* contact_resistances (models.md §0-§2): IRE and WSL, the fixed resistances; WSC, with the loads where the casters
 * touch the floor (caster_loads: each carries half_moment / (x_s - d cos phi)), the rear wheels (mu_r N_r / 2),
 * the yaw scrub (c_s N_r) and, unless mu_c or x_G is 0, the casters' drag along their headings. Returns how many
 * resistances res holds. */
static size_t resistances(const derived *c, double phi_L, double phi_R, resistance *res)
{
    size_t n = 0;
    double c_l, s_l, c_r, s_r, n_l, n_r, rear, f_r;
    if (c->n_fixed) {
        memcpy(res, c->fixed, c->n_fixed * sizeof *res);
        return c->n_fixed;
    }
    c_l = cos(phi_L);
    s_l = sin(phi_L);
    c_r = cos(phi_R);
    s_r = sin(phi_R);
    n_l = c->half_moment / (c->x_s - c->d * c_l);
    n_r = c->half_moment / (c->x_s - c->d * c_r);
    rear = c->weight - n_l - n_r;
    f_r = c->mu_r * rear / 2;
    add(res, &n, f_r, 1.0, -c->b);
    add(res, &n, f_r, 1.0, c->b);
    if (c->c_s > 0.0)
        add(res, &n, c->c_s * rear, 0.0, 1.0);
    if (c->mu_c * c->half_moment == 0.0)
        return n;
    add(res, &n, c->mu_c * n_l, c_l, c->x_s * s_l - c->y_s * c_l);
    add(res, &n, c->mu_c * n_r, c_r, c->x_s * s_r + c->y_s * c_r);
    return n;
}

/* driving_forces: the smooth right-hand sides of (W1), (W2): hand moments, gyroscopic terms m x_G omega^2 and
 * -m x_G v omega (WSC), air drag (split on the two wheels for IRE) and slope (models.md §2). */
static void driving_forces(const derived *c, double v, double omega, double M_L, double M_R, double *q_v,
                           double *q_w)
{
    *q_v = (M_L + M_R) / c->r + c->m_xg * omega * omega - c->f_slope;
    *q_w = c->b * (M_R - M_L) / c->r - c->m_xg * v * omega;
    if (c->drag == 0.0)
        return;
    if (c->ire) {
        double drag_l = (v - c->b * omega) * fabs(v - c->b * omega);
        double drag_r = (v + c->b * omega) * fabs(v + c->b * omega);
        *q_v = *q_v - 0.5 * c->drag * (drag_l + drag_r);
        *q_w = *q_w - 0.5 * c->drag * c->b * (drag_r - drag_l);
        return;
    }
    *q_v = *q_v - c->drag * v * fabs(v);
}

/* resistance_forces (models.md §2): Q_res = -sum F_k s(w_k) a_k with s(u) = tanh(u / v_eps), its Jacobian
 * -dQ_res/d(v, omega) in j[0..2] = (J_vv, J_vw, J_ww), and min_k |w_k| / v_eps. Beyond |u| = 19, tanh is +-1 to
 * the last bit and its slope 0: that case skips the transcendental. */
static double resistance_forces(double v, double omega, const resistance *res, size_t n, double v_eps,
                                double *q_v, double *q_w, double *j)
{
    double u_min = INFINITY;
    size_t i;
    *q_v = *q_w = j[0] = j[1] = j[2] = 0.0;
    for (i = 0; i < n; ++i) {
        double f = res[i].f, a_v = res[i].a_v, a_w = res[i].a_w;
        double u = (a_v * v + a_w * omega) / v_eps;
        if (u > 19.0) {
            *q_v -= f * a_v;
            *q_w -= f * a_w;
            if (u < u_min)
                u_min = u;
        } else if (u < -19.0) {
            *q_v += f * a_v;
            *q_w += f * a_w;
            if (-u < u_min)
                u_min = -u;
        } else {
            double s = tanh(u), k;
            *q_v -= f * s * a_v;
            *q_w -= f * s * a_w;
            k = f * (1.0 - s * s) / v_eps;
            j[0] += k * a_v * a_v;
            j[1] += k * a_v * a_w;
            j[2] += k * a_w * a_w;
            u_min = 0.0;
        }
    }
    return u_min;
}

/* _newton_direction: solve [[a11, a12], [a12, a22]] d = -g (a22 = inf: omega frozen, WSL). */
static void newton_direction(double g_v, double g_w, double a11, double a12, double a22, double *d_v, double *d_w)
{
    double det;
    if (a22 == INFINITY) {
        *d_v = -g_v / a11;
        *d_w = 0.0;
        return;
    }
    det = a11 * a22 - a12 * a12;
    *d_v = (a12 * g_w - a22 * g_v) / det;
    *d_w = (a12 * g_v - a11 * g_w) / det;
}

/* Wheelchair._newton: solve M (q+ - q)/h = Q + Q_res(q+) for q+ = (v+, omega+) by damped Newton, halving the step
 * on the residual's energy norm (the regularised form of Moreau's implicit Coulomb step, models.md §2);
 * (a_v, a_w) = M/h. */
static void newton(const derived *c, double v, double w, double q_v, double q_w, const resistance *res, size_t n,
                   double a_v, double a_w, double *v_out, double *w_out)
{
    double v_eps = c->v_eps, tol = 1e-9 * v_eps;
    double v1 = v, w1 = w, r_v, r_w, j[3], g_v, g_w, norm;
    int wsl = c->wsl, iteration;
    resistance_forces(v1, w1, res, n, v_eps, &r_v, &r_w, j);
    g_v = -q_v - r_v;
    g_w = wsl ? 0.0 : -q_w - r_w;
    norm = g_v * g_v / a_v + g_w * g_w / a_w;
    for (iteration = 0; iteration < 60; ++iteration) {
        double d_v, d_w, step = 1.0, vt, wt, trial;
        newton_direction(g_v, g_w, a_v + j[0], j[1], a_w + j[2], &d_v, &d_w);
        for (;;) {
            vt = v1 + step * d_v;
            wt = w1 + step * d_w;
            resistance_forces(vt, wt, res, n, v_eps, &r_v, &r_w, j);
            g_v = a_v * (vt - v) - q_v - r_v;
            g_w = wsl ? 0.0 : a_w * (wt - w) - q_w - r_w;
            trial = g_v * g_v / a_v + g_w * g_w / a_w;
            if (trial <= norm || step < 1e-6)
                break;
            step *= 0.5;
        }
        v1 = vt;
        w1 = wt;
        norm = trial;
        if (fabs(g_v) / (a_v + j[0]) + c->b * fabs(g_w) / (a_w + j[2]) < tol)
            break;
    }
    *v_out = v1;
    *w_out = w1;
}

/* Wheelchair.initial_state: the parameters' initial speeds and pose (v0, omega0, x0, y0, psi0), wheel angles 0. */
static void init(const double *params, const void *derived_data, const double *inputs, double *state)
{
    const wc_wheelchair_params *p = (const wc_wheelchair_params *)params;
    wc_wheelchair_state *s = (wc_wheelchair_state *)state;
    (void)derived_data;
    (void)inputs;
    s->v = p->v0;
    s->omega = p->omega0;
    s->x = p->x0;
    s->y = p->y0;
    s->psi = p->psi0;
    s->theta_L = 0.0;
    s->theta_R = 0.0;
}

/* Wheelchair.advance: sub-steps of at most h_max of backward Euler in (v, omega) with the resistances implicit
 * (models.md §2); while every resistance stays saturated along the step the first Newton step is exact (fast
 * path), else newton solves it; pose and wheel angles by the trapezoidal rule of the speeds. */
static int advance(const double *params, const void *derived_data, double *state, const double *inputs, double h,
                   char *msg, size_t len)
{
    const derived *c = (const derived *)derived_data;
    const wc_wheelchair_inputs *u = (const wc_wheelchair_inputs *)inputs;
    wc_wheelchair_state *s = (wc_wheelchair_state *)state;
    resistance res[MAX_RESISTANCES];
    size_t n_res = resistances(c, u->phi_L, u->phi_R, res);
    /* math.ceil gives a Python int, which h / n converts back: n and the count k are whole doubles, exact below
     * 2**53 sub-steps. */
    double n = h <= c->h_max ? 1.0 : ceil(h / c->h_max - 1e-9), k;
    double hs = h / n;
    double v = s->v, w = s->omega, x = s->x, y = s->y, psi = s->psi, th_l = s->theta_L, th_r = s->theta_R;
    double r = c->r, b = c->b, v_eps = c->v_eps, reach = c->reach;
    double a_v = c->m_v / hs, a_w = c->m_w / hs;
    (void)params;
    (void)msg;
    (void)len;
    for (k = 0.0; k < n; k += 1.0) {
        double q_v, q_w, r_v, r_w, j[3], u_min, d_v, d_w, v1, w1, w_sum, heading, v_mean;
        driving_forces(c, v, w, u->M_L, u->M_R, &q_v, &q_w);
        u_min = resistance_forces(v, w, res, n_res, v_eps, &r_v, &r_w, j);
        if (c->wsl) {
            d_v = (q_v + r_v) / (a_v + j[0]);
            d_w = 0.0;
        } else { /* the first Newton step from q: (M/h + J) d = Q + Q_res(q) */
            double a11 = a_v + j[0], a22 = a_w + j[2], g_v = q_v + r_v, g_w = q_w + r_w;
            double det = a11 * a22 - j[1] * j[1];
            d_v = (a22 * g_v - j[1] * g_w) / det;
            d_w = (a11 * g_w - j[1] * g_v) / det;
        }
        if ((u_min - 19.0) * v_eps > fabs(d_v) + reach * fabs(d_w)) {
            v1 = v + d_v;
            w1 = w + d_w;
        } else {
            newton(c, v, w, q_v, q_w, res, n_res, a_v, a_w, &v1, &w1);
        }
        w_sum = w + w1;
        heading = psi + 0.25 * hs * w_sum;
        v_mean = 0.5 * (v + v1);
        x += hs * v_mean * cos(heading);
        y += hs * v_mean * sin(heading);
        psi += 0.5 * hs * w_sum;
        th_l += hs * (v_mean - 0.5 * b * w_sum) / r;
        th_r += hs * (v_mean + 0.5 * b * w_sum) / r;
        v = v1;
        w = w1;
    }
    s->v = v;
    s->omega = w;
    s->x = x;
    s->y = y;
    s->psi = psi;
    s->theta_L = th_l;
    s->theta_R = th_r;
    return WC_OK;
}

/* Model Exchange: the ODE that advance integrates (models.md §2, (W1), (W2)), from the same force functions:
 * dv/dt = (Q_v + Q_res,v) / m_v, domega/dt = (Q_w + Q_res,w) / m_w (0 in WSL, m_w infinite), the pose
 * dx/dt = v cos psi, dy/dt = v sin psi, dpsi/dt = omega and the wheel angles dtheta_L,R/dt = (v -+ b omega) / r. */
static int derivatives(const double *params, const void *derived_data, double *state, const double *inputs,
                       double *dx, char *msg, size_t len)
{
    const derived *c = (const derived *)derived_data;
    const wc_wheelchair_inputs *u = (const wc_wheelchair_inputs *)inputs;
    const wc_wheelchair_state *s = (const wc_wheelchair_state *)state;
    wc_wheelchair_state *d = (wc_wheelchair_state *)dx;
    resistance res[MAX_RESISTANCES];
    size_t n_res = resistances(c, u->phi_L, u->phi_R, res);
    double q_v, q_w, r_v, r_w, j[3];
    (void)params;
    (void)msg;
    (void)len;
    driving_forces(c, s->v, s->omega, u->M_L, u->M_R, &q_v, &q_w);
    resistance_forces(s->v, s->omega, res, n_res, c->v_eps, &r_v, &r_w, j);
    d->v = (q_v + r_v) / c->m_v;
    d->omega = c->wsl ? 0.0 : (q_w + r_w) / c->m_w;
    d->x = s->v * cos(s->psi);
    d->y = s->v * sin(s->psi);
    d->psi = s->omega;
    d->theta_L = (s->v - c->b * s->omega) / c->r;
    d->theta_R = (s->v + c->b * s->omega) / c->r;
    return WC_OK;
}

/* The event indicators: the contact speed w_k = a_v v + a_w omega of each Coulomb resistance (models.md §2), whose
 * sign s(w_k) flips where a contact sticks or reverses; 1 for the slots of a dynamics with fewer resistances. */
static void indicators(const double *params, const void *derived_data, const double *state, const double *inputs,
                       double *z)
{
    const derived *c = (const derived *)derived_data;
    const wc_wheelchair_inputs *u = (const wc_wheelchair_inputs *)inputs;
    const wc_wheelchair_state *s = (const wc_wheelchair_state *)state;
    resistance res[MAX_RESISTANCES];
    size_t k, n_res = resistances(c, u->phi_L, u->phi_R, res);
    (void)params;
    for (k = 0; k < MAX_RESISTANCES; ++k)
        z[k] = k < n_res ? res[k].a_v * s->v + res[k].a_w * s->omega : 1.0;
}

/* Wheelchair.outputs: wheel speeds omega_R,L = (v +- b omega)/r (models.md §2), angles and pose as they are. */
static void outputs(const double *params, const void *derived_data, const double *state, double *out)
{
    const derived *c = (const derived *)derived_data;
    const wc_wheelchair_state *s = (const wc_wheelchair_state *)state;
    wc_wheelchair_outputs *y = (wc_wheelchair_outputs *)out;
    (void)params;
    y->omega_L = (s->v - c->b * s->omega) / c->r;
    y->omega_R = (s->v + c->b * s->omega) / c->r;
    y->theta_L = s->theta_L;
    y->theta_R = s->theta_R;
    y->v = s->v;
    y->omega = s->omega;
    y->x = s->x;
    y->y = s->y;
    y->psi = s->psi;
}

const wc_kernel wc_wheelchair_kernel = {
    "Wheelchair",
    sizeof(wc_wheelchair_params) / sizeof(double),
    sizeof(wc_wheelchair_state) / sizeof(double),
    sizeof(wc_wheelchair_inputs) / sizeof(double),
    sizeof(wc_wheelchair_outputs) / sizeof(double),
    sizeof(derived),
    setup,
    init,
    advance,
    outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    sizeof(wc_wheelchair_state) / sizeof(double), /* every state is continuous */
    MAX_RESISTANCES,
    derivatives,
    indicators,
};
