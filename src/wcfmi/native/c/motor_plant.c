/* The native MotorPlant kernel: the C99 twin of wcfmi.models.motor.MotorPlant (models.md §3, "Motor plant").
 *
 * Per side, referred to the wheel axle: I ω̇ = τ + M − T_c s(ω) − b_v ω (P1), τ̇ = (sat(τ_cmd) − τ)/τ_c (P2),
 * τ_cmd = K_p (ω_c − ω) + z + τ_ff, ż = K_i (ω_c − ω) unless saturated (P3), θ̇ = ω; the commands act one
 * communication step late (delay_cycles = 1); the encoder counts N_enc per motor turn. As in Python, the linear
 * loop is advanced exactly on sub-steps of at most h_max (matrix exponential by the model's own expm, below, whose
 * operations and their order are the Python ones), the Coulomb term linearly implicit, bounded by ±T_c.
 *
 * What Python caches per sub-step length (its coefficients) this kernel cannot keep (no state beyond the model's),
 * so setup computes them once for sub-steps of h_max (the usual case) and advance recomputes them, on the stack,
 * for any other sub-step. A hand on the rim (inputs K_h, B_h, I_h, the affine form of (P4)) changes the wheel's
 * inertia and damping: those coefficients are memoised per side in the derived data, a pure function of the
 * sub-step and the impedance (recomputed whenever they change, so no state: a restored FMU state gives the same
 * numbers).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "wcfmi_kernel.h"
#include "wcfmi_py.h"
#include "MotorPlant_layout.h"

#define PI 3.141592653589793
#define NMAX 7        /* the largest matrix exponentiated: the linear loop's Van Loan block, 4 states + 3 inputs */
#define NCOEFFS 32    /* the sub-step coefficients of MotorPlant._coefficients, in its order */

typedef double mat[NMAX][NMAX]; /* no const in parameters: C99 does not convert mat to const mat (C2X does) */

typedef struct {
    double q, inv_q, T_vel, rate; /* encoder: angle quantum [rad], its inverse, velocity sample [s], q/T_vel */
    double key;                   /* round(h_max, 15): the sub-step the coefficients below are for [s] */
    double co[NCOEFFS];           /* coefficients for sub-steps of h_max */
    double memo_key[2], memo_I[2], memo_B[2]; /* per side: the sub-step key and hand impedance of memo_co */
    double memo_co[2][NCOEFFS];   /* coefficients under a hand (I_h or B_h > 0), memoised by advance */
} wc_motor_plant_derived;

/* Coefficients b_0 ... b_13 of the [13/13] Padé approximant of e^x (Higham 2005, eq. 2.1), as motor._PADE13. */
static const double pade13[14] = {
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
    10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
static const double theta13 = 5.371920351148152;

/* Python's round(x, 15) for x > 0 (the cache key of a sub-step): the double nearest to the multiple of 1e-15
 * nearest to x, ties to even, as CPython's correctly rounded dtoa and strtod give it. x 10^15 is formed exactly
 * as p + e (Dekker's product: exact without fused multiply-add), rounded to the integer r, and r / 10^15 is one
 * correctly rounded division. From x = 8 on, doubles are further apart than 1e-15: round(x, 15) is x. */
static double round15(double x) {
    const double t = 1e15, split = 134217729.0; /* 2^27 + 1: Veltkamp's split into 26-bit halves */
    double p, c, xh, xl, th, tl, e, r, g;
    if (!(x < 8.0)) {
        return x;
    }
    p = x * t;
    if (p < 0.25) {
        return 0.0;
    }
    c = split * x;
    xh = c - (c - x);
    xl = x - xh;
    c = split * t;
    th = c - (c - t);
    tl = t - th;
    e = ((xh * th - p) + xh * tl + xl * th) + xl * tl;
    r = floor(p);
    g = (p - r) - 0.5; /* exact: p - r is p's fraction, and g's bits fit (p >= 1) or Sterbenz (p < 1) */
    if (g > -e || (g == -e && fmod(r, 2.0) != 0.0)) {
        r += 1.0;
    }
    return r / t;
}

static void matmul(int n, mat a, mat b, mat out) {
    int i, j, k;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) {
                acc += a[i][k] * b[k][j];
            }
            out[i][j] = acc;
        }
    }
}

/* out = base + c1 m1 + c2 m2 + c3 m3 + identity I entry by entry, left to right (motor._combine); base may be
 * NULL (then 0.0), and m2, m3 NULL for a single term. */
static void combine(int n, double c1, mat m1, double c2, mat m2, double c3, mat m3,
                    mat base, double identity, mat out) {
    int i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double acc = base ? base[i][j] : 0.0;
            acc += c1 * m1[i][j];
            if (m2) {
                acc += c2 * m2[i][j];
                acc += c3 * m3[i][j];
            }
            out[i][j] = acc + identity * (i == j ? 1.0 : 0.0);
        }
    }
}

/* x with p x = q: Gaussian elimination with partial pivoting (first largest |pivot|), back substitution
 * (motor._solve); p and q are overwritten. */
static void solve(int n, mat p, mat q, mat x) {
    int i, j, k, c, best;
    for (k = 0; k < n; k++) {
        best = k;
        for (i = k + 1; i < n; i++) {
            if (fabs(p[i][k]) > fabs(p[best][k])) {
                best = i;
            }
        }
        for (j = 0; j < n; j++) {
            double t = p[k][j];
            p[k][j] = p[best][j];
            p[best][j] = t;
            t = q[k][j];
            q[k][j] = q[best][j];
            q[best][j] = t;
        }
        for (i = k + 1; i < n; i++) {
            double f = p[i][k] / p[k][k];
            for (j = k + 1; j < n; j++) {
                p[i][j] -= f * p[k][j];
            }
            for (j = 0; j < n; j++) {
                q[i][j] -= f * q[k][j];
            }
        }
    }
    for (i = n - 1; i >= 0; i--) {
        for (c = 0; c < n; c++) {
            double acc = q[i][c];
            for (j = i + 1; j < n; j++) {
                acc -= p[i][j] * x[j][c];
            }
            x[i][c] = acc / p[i][i];
        }
    }
}

/* ‖a‖₁, the largest column sum of |a_ij|, each summed down its column from 0.0 (motor._norm1). */
static double norm1(int n, mat a) {
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double acc = 0.0;
        for (i = 0; i < n; i++) {
            acc += fabs(a[i][j]);
        }
        if (acc > best) {
            best = acc;
        }
    }
    return best;
}

/* a = 2^k a, exactly (motor._scaled). */
static void scale(int n, mat a, int k) {
    int i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            a[i][j] = ldexp(a[i][j], k);
        }
    }
}

/* e = e^a by scaling and squaring with the [13/13] Padé approximant, the scaling from
 * η = min(max(d₆, d₈), max(d₈, d₁₀)), d_k = ‖a^k‖₁^(1/k) (motor.expm: Al-Mohy & Higham 2009, Higham 2005). */
static void expm(int n, mat a0, mat e) {
    mat a, a2, a4, a6, t1, t2, u, v;
    const double *b = pade13;
    double d8, eta;
    int i, j, s = 0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            a[i][j] = a0[i][j];
        }
    }
    matmul(n, a, a, a2);
    matmul(n, a2, a2, a4);
    matmul(n, a4, a2, a6);
    matmul(n, a4, a4, t1);
    d8 = wc_py_pow(norm1(n, t1), 1.0 / 8.0);
    matmul(n, a4, a6, t1);
    eta = wc_py_min(wc_py_max(wc_py_pow(norm1(n, a6), 1.0 / 6.0), d8),
                    wc_py_max(d8, wc_py_pow(norm1(n, t1), 1.0 / 10.0)));
    if (eta > theta13) {
        double mantissa = frexp(eta / theta13, &s); /* ⌈log₂ x⌉ exactly */
        if (mantissa == 0.5) {
            s -= 1;
        }
    }
    scale(n, a, -s);
    scale(n, a2, -2 * s);
    scale(n, a4, -4 * s);
    scale(n, a6, -6 * s);
    combine(n, b[13], a6, b[11], a4, b[9], a2, NULL, 0.0, t1);
    matmul(n, a6, t1, t2);
    combine(n, b[7], a6, b[5], a4, b[3], a2, t2, b[1], t1);
    matmul(n, a, t1, u);
    combine(n, b[12], a6, b[10], a4, b[8], a2, NULL, 0.0, t1);
    matmul(n, a6, t1, t2);
    combine(n, b[6], a6, b[4], a4, b[2], a2, t2, b[0], v);
    combine(n, -1.0, u, 0.0, NULL, 0.0, NULL, v, 0.0, t1);
    combine(n, 1.0, u, 0.0, NULL, 0.0, NULL, v, 0.0, t2);
    solve(n, t1, t2, e);
    for (; s > 0; s--) {
        matmul(n, e, e, t1);
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                e[i][j] = t1[i][j];
            }
        }
    }
}

/* The exact zero-order-hold discretisation of ẋ = A x + B u over h, n states and m inputs: e = e^{[[A h, B h],
 * [0, 0]]} (Van Loan), Φ = e[:n, :n], Γ = e[:n, n:] (motor.discretise). a and b are row-major n x n and n x m. */
static void discretise(int n, int m, const double *a, const double *b, double h, mat e) {
    mat block;
    int i, j;
    for (i = 0; i < n + m; i++) {
        for (j = 0; j < n + m; j++) {
            double v = 0.0;
            if (i < n) {
                v = j < n ? a[i * n + j] : b[i * m + j - n];
            }
            block[i][j] = v * h;
        }
    }
    expm(n + m, block, e);
}

/* I = I_w + n² I_m, n = r / r_roll (MotorParams.inertia, models.md §3). */
static double inertia(const wc_motor_plant_params *p) { return p->I_w + wc_py_pow(p->r / p->r_roll, 2.0) * p->I_m; }

/* The coefficients of a sub-step hs (MotorPlant._coefficients) under a hand of inertia I_h and damping B_h
 * (P4): linear-mode rows of (Φ, Γ) of (P1)-(P3) (the unsaturated loop, motor.loop_matrices) for ω, τ, z, θ,
 * saturated-mode rows (motor.saturated_matrices), then round(hs, 15), b_v + B_h, K_p, T_c, ω_ε, τ_lim. WC_ERROR if
 * the wheel speed's response to a torque is not positive. */
static int coefficients(const wc_motor_plant_params *p, double hs, double I_h, double B_h, double *co, char *msg,
                        size_t len) {
    const double in = inertia(p) + I_h, key = round15(hs);
    const double lin_a[16] = {0.0, 1.0, 0.0, 0.0,
                              0.0, -(p->b_v + B_h) / in, 1.0 / in, 0.0,
                              0.0, -p->K_p / p->tau_c, -1.0 / p->tau_c, 1.0 / p->tau_c,
                              0.0, -p->K_i, 0.0, 0.0};
    const double lin_b[12] = {0.0, 0.0, 0.0,
                              0.0, 0.0, 1.0 / in,
                              p->K_p / p->tau_c, 1.0 / p->tau_c, 0.0,
                              p->K_i, 0.0, 0.0};
    const double sat_a[9] = {0.0, 1.0, 0.0,
                             0.0, -(p->b_v + B_h) / in, 1.0 / in,
                             0.0, 0.0, -1.0 / p->tau_c};
    const double sat_b[6] = {0.0, 0.0, 0.0, 1.0 / in, 1.0 / p->tau_c, 0.0};
    static const int rows[4] = {1, 2, 3, 0};
    mat e;
    int i, k = 0;
    discretise(4, 3, lin_a, lin_b, key, e);
    for (i = 0; i < 4; i++) {
        co[k++] = e[rows[i]][1];
        co[k++] = e[rows[i]][2];
        co[k++] = e[rows[i]][3];
        co[k++] = e[rows[i]][4 + 2];
    }
    discretise(3, 2, sat_a, sat_b, key, e);
    co[k++] = e[1][1];
    co[k++] = e[1][2];
    co[k++] = e[1][3];
    co[k++] = e[1][4];
    co[k++] = e[2][2];
    co[k++] = e[2][3];
    co[k++] = e[0][1];
    co[k++] = e[0][2];
    co[k++] = e[0][3];
    co[k++] = e[0][4];
    co[k++] = key;
    co[k++] = p->b_v + B_h;
    co[k++] = p->K_p;
    co[k++] = p->T_c;
    co[k++] = p->omega_eps;
    co[k++] = p->r / p->r_roll * p->tau_max;
    if (!(co[3] > 0.0 && co[19] > 0.0)) {
        char a[32], b[32];
        snprintf(msg, len, "MotorParams.h_max = %s s: the wheel speed's response to a torque over a sub-step of "
                 "%s s is not positive; the velocity loop is too fast for h_max (reduce h_max)",
                 wc_py_repr(p->h_max, a, sizeof a), wc_py_repr(hs, b, sizeof b));
        return WC_ERROR;
    }
    return WC_OK;
}

/* The friction correction δ, bounded so that the friction it implies, friction − δ, stays within ±T_c
 * (motor._clip, models.md §3 (P1)). */
static double clip(double delta, double friction, double T_c) {
    if (friction - delta > T_c) {
        return friction - T_c;
    }
    if (friction - delta < -T_c) {
        return friction + T_c;
    }
    return delta;
}

/* One side over n sub-steps of (P1)-(P4) with the commands w_c, t_ff and hand moment M held (the stepper of
 * motor._side_stepper): linear mode, the exact update of the deviations from the held inputs' equilibrium and the
 * linearly implicit Coulomb correction; saturated mode (|τ_cmd| > τ_lim at the sub-step's start), the torque lag
 * driven by ±τ_lim with the integrator held. The hand's spring K θ is held over each sub-step at its start (its
 * inertia and damping are in co). *sat is 1 if any sub-step saturated. */
static void side(const double *co, double n, double K, double *w_io, double *th_io, double *tq_io, double *z_io, double w_c,
                 double t_ff, double M, double *sat) {
    const double a11 = co[0], a12 = co[1], a13 = co[2], g1 = co[3], a21 = co[4], a22 = co[5], a23 = co[6],
                 g2 = co[7], a31 = co[8], a32 = co[9], a33 = co[10], g3 = co[11], a41 = co[12], a42 = co[13],
                 a43 = co[14], g4 = co[15], s11 = co[16], s12 = co[17], e11 = co[18], h1 = co[19], s22 = co[20],
                 e21 = co[21], s31 = co[22], s32 = co[23], e31 = co[24], h3 = co[25], hs = co[26], b_v = co[27],
                 K_p = co[28], T_c = co[29], eps = co[30], lim = co[31];
    double w = *w_io, th = *th_io, tq = *tq_io, z = *z_io;
    const double dth = w_c * hs;
    double k;
    *sat = 0.0;
    for (k = 0.0; k < n; k += 1.0) {
        const double m = M - K * th, u = w / eps;
        double d, slope, xw, cmd, w1, tq1, z1, th1, delta;
        if (-19.0 < u && u < 19.0) {
            const double s = tanh(u);
            d = m - T_c * s;
            slope = T_c * (1.0 - s * s) / eps;
        } else {
            d = u > 0.0 ? m - T_c : m + T_c;
            slope = 0.0;
        }
        xw = w_c - w;
        cmd = K_p * xw + z + t_ff;
        if (-lim <= cmd && cmd <= lim) {
            const double te = b_v * w_c - d, xt = tq - te, xz = z + t_ff - te;
            w1 = w_c - a11 * xw + a12 * xt + a13 * xz;
            tq1 = te - a21 * xw + a22 * xt + a23 * xz;
            z1 = te - t_ff - a31 * xw + a32 * xt + a33 * xz;
            th1 = th + dth - a41 * xw + a42 * xt + a43 * xz;
            if (slope != 0.0) {
                delta = clip(-slope * (w1 - w) / (1.0 + g1 * slope), m - d, T_c);
                w1 += g1 * delta;
                tq1 += g2 * delta;
                z1 += g3 * delta;
                th1 += g4 * delta;
            }
        } else {
            const double target = cmd > 0.0 ? lim : -lim;
            *sat = 1.0;
            w1 = s11 * w + s12 * tq + e11 * target + h1 * d;
            tq1 = s22 * tq + e21 * target;
            th1 = th + s31 * w + s32 * tq + e31 * target + h3 * d;
            z1 = z;
            if (slope != 0.0) {
                delta = clip(-slope * (w1 - w) / (1.0 + h1 * slope), m - d, T_c);
                w1 += h1 * delta;
                th1 += h3 * delta;
            }
        }
        w = w1;
        tq = tq1;
        z = z1;
        th = th1;
    }
    *w_io = w;
    *th_io = th;
    *tq_io = tq;
    *z_io = z;
}

/* Cross-field checks (MotorParams.check: the delay is 0 or 1 step), the encoder constants and the coefficients of
 * sub-steps of h_max (MotorPlant.__init__). */
static int setup(const double *params, void *derived, char *msg, size_t len) {
    const wc_motor_plant_params *p = (const wc_motor_plant_params *)params;
    wc_motor_plant_derived *d = (wc_motor_plant_derived *)derived;
    if (p->delay_cycles != 0.0 && p->delay_cycles != 1.0) {
        char a[32];
        snprintf(msg, len, "MotorParams.delay_cycles = %s 1: must be 0 or 1 (transport delay of the commands "
                 "in communication steps)", wc_py_repr(p->delay_cycles, a, sizeof a));
        return WC_ERROR;
    }
    d->q = 2.0 * PI / (p->counts * (p->r / p->r_roll)); /* MotorParams.angle_quantum */
    d->inv_q = 1.0 / d->q;
    d->T_vel = p->T_vel;
    d->rate = d->q / p->T_vel;
    d->key = round15(p->h_max);
    d->memo_key[0] = d->memo_key[1] = -1.0; /* no sub-step has this key: the memo is empty */
    return coefficients(p, p->h_max, 0.0, 0.0, d->co, msg, len);
}

/* At rest: the FMU's initial state whatever the inputs (ModelSlave.initial_state). */
static void init(const double *params, const void *derived, const double *inputs, double *state) {
    size_t i;
    (void)params;
    (void)derived;
    (void)inputs;
    for (i = 0; i < sizeof(wc_motor_plant_state) / sizeof(double); i++) {
        state[i] = 0.0;
    }
}

/* One side's hand impedance (MotorPlant._stepper): refused if negative; *co the memoised coefficients of a
 * sub-step hs under its inertia and damping, or NULL without them (the hand-free coefficients serve). */
static int hand_coefficients(const wc_motor_plant_params *p, const void *derived, int i, double hs, double K,
                             double B, double I, const double **co, char *msg, size_t len) {
    /* The memo is the derived data's own cache, not state: a pure function of (hs, I, B), hence the cast. */
    wc_motor_plant_derived *d = (wc_motor_plant_derived *)derived;
    const char *names[3] = {"K_h", "B_h", "I_h"}, *units[3] = {"N.m/rad", "N.m.s/rad", "kg.m2"};
    const double values[3] = {K, B, I};
    const double key = round15(hs);
    int k;
    for (k = 0; k < 3; k++) {
        if (values[k] < 0.0) {
            char a[32];
            snprintf(msg, len, "MotorPlant: input %s = %s %s must be >= 0 (the hand's impedance)", names[k],
                     wc_py_repr(values[k], a, sizeof a), units[k]);
            return WC_ERROR;
        }
    }
    if (I == 0.0 && B == 0.0) {
        *co = NULL;
        return WC_OK;
    }
    if (!(d->memo_key[i] == key && d->memo_I[i] == I && d->memo_B[i] == B)) {
        d->memo_key[i] = -1.0;
        if (coefficients(p, hs, I, B, d->memo_co[i], msg, len) != WC_OK) {
            return WC_ERROR;
        }
        d->memo_key[i] = key;
        d->memo_I[i] = I;
        d->memo_B[i] = B;
    }
    *co = d->memo_co[i];
    return WC_OK;
}

/* Both sides over h in n sub-steps of h/n ≤ h_max (MotorPlant.advance), the commands through the transport delay
 * (the state keeps those of the last step, acting now when delay_cycles = 1). */
static int advance(const double *params, const void *derived, double *state, const double *inputs, double h,
                   char *msg, size_t len) {
    const wc_motor_plant_params *p = (const wc_motor_plant_params *)params;
    const wc_motor_plant_derived *d = (const wc_motor_plant_derived *)derived;
    const wc_motor_plant_inputs *u = (const wc_motor_plant_inputs *)inputs;
    wc_motor_plant_state *x = (wc_motor_plant_state *)state;
    double n = 1.0, hs, local[NCOEFFS];
    const double *co = d->co, *co_L = NULL, *co_R = NULL;
    double oc_L = u->omega_cmd_L, oc_R = u->omega_cmd_R, ff_L = u->tau_ff_L, ff_R = u->tau_ff_R;
    if (!(h <= p->h_max)) {
        n = ceil(h / p->h_max - 1e-9);
        if (!(n <= 1e12)) {
            char a[32], b[32];
            snprintf(msg, len, "MotorPlant: a step of h = %s s needs more than 1e12 sub-steps of h_max = %s s",
                     wc_py_repr(h, a, sizeof a), wc_py_repr(p->h_max, b, sizeof b));
            return WC_DISCARD; /* the step's size is refused, as Python refuses h <= 0 */
        }
    }
    hs = h / n;
    if (hs != p->h_max && round15(hs) != d->key) {
        if (coefficients(p, hs, 0.0, 0.0, local, msg, len) != WC_OK) {
            return WC_ERROR;
        }
        co = local;
    }
    if (p->delay_cycles != 0.0) {
        const double c_L = x->cmd_L, c_R = x->cmd_R, f_L = x->ff_L, f_R = x->ff_R;
        x->cmd_L = oc_L;
        x->cmd_R = oc_R;
        x->ff_L = ff_L;
        x->ff_R = ff_R;
        oc_L = c_L;
        oc_R = c_R;
        ff_L = f_L;
        ff_R = f_R;
    } else {
        x->cmd_L = oc_L;
        x->cmd_R = oc_R;
        x->ff_L = ff_L;
        x->ff_R = ff_R;
    }
    if (hand_coefficients(p, derived, 0, hs, u->K_h_L, u->B_h_L, u->I_h_L, &co_L, msg, len) != WC_OK
        || hand_coefficients(p, derived, 1, hs, u->K_h_R, u->B_h_R, u->I_h_R, &co_R, msg, len) != WC_OK) {
        return WC_ERROR;
    }
    side(co_L != NULL ? co_L : co, n, u->K_h_L, &x->omega_L, &x->theta_L, &x->tau_L, &x->z_L, oc_L, ff_L, u->M_L,
         &x->sat_L);
    side(co_R != NULL ? co_R : co, n, u->K_h_R, &x->omega_R, &x->theta_R, &x->tau_R, &x->z_R, oc_R, ff_R, u->M_R,
         &x->sat_R);
    return WC_OK;
}

/* The encoder's angle q⌊θ/q⌋ and count-difference speed q (⌊θ/q⌋ − ⌊(θ − ω T_vel)/q⌋)/T_vel, the motor torque at
 * the wheel and the saturation flags (MotorPlant.outputs, motor.encoder_angle and encoder_speed, models.md §3).
 * Counts are whole doubles: exact as Python's integers while |θ/q| < 2^53. */
static void outputs(const double *params, const void *derived, const double *state, double *outputs) {
    const wc_motor_plant_derived *d = (const wc_motor_plant_derived *)derived;
    const wc_motor_plant_state *x = (const wc_motor_plant_state *)state;
    wc_motor_plant_outputs *y = (wc_motor_plant_outputs *)outputs;
    const double k_L = floor(x->theta_L * d->inv_q), k_R = floor(x->theta_R * d->inv_q);
    (void)params;
    y->omega_L = d->rate * (k_L - floor((x->theta_L - x->omega_L * d->T_vel) * d->inv_q));
    y->omega_R = d->rate * (k_R - floor((x->theta_R - x->omega_R * d->T_vel) * d->inv_q));
    y->theta_L = d->q * k_L;
    y->theta_R = d->q * k_R;
    y->tau_m_L = x->tau_L;
    y->tau_m_R = x->tau_R;
    y->sat_L = x->sat_L;
    y->sat_R = x->sat_R;
}

const wc_kernel wc_motor_plant_kernel = {
    "MotorPlant",
    sizeof(wc_motor_plant_params) / sizeof(double),
    sizeof(wc_motor_plant_state) / sizeof(double),
    sizeof(wc_motor_plant_inputs) / sizeof(double),
    sizeof(wc_motor_plant_outputs) / sizeof(double),
    sizeof(wc_motor_plant_derived),
    setup,
    init,
    advance,
    outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    0, 0, NULL, NULL, /* no Model Exchange: not a continuous model */
};
