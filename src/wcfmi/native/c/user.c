/* The User kernel: the C twin of the User FMU. With source = "synthetic", wcfmi.models.propulsion.synthetic
 * (models.md §4, "Synthetic user"): the push clock, half-sine pushes scaled at each onset by the cruising PI
 * regulator, and the hand impedance Z_h = m_h s + b_h + k_h/s of wcfmi.models.hand (models.md §3, "Passivity and
 * minimal virtual mass") when hand_impedance is set. Without it the impedance is zero, as the Python model makes
 * it (HandImpedance(0, 0, 0)), so that both do the same operations on the same doubles. Every expression is the
 * Python one, operation for operation. With source = "playback", wcfmi.models.propulsion.playback: a recording
 * the FMU carries (resources/<name>.wctable, written by wcfmi.native.recording) sampled at each step's end, as
 * RecordingPlayback._sample does it, on both hands. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "User_layout.h"
#include "wcfmi_kernel.h"
#include "wcfmi_resources.h"

/* Python's math.pi, the double nearest to π (C99 has no M_PI). */
#define WC_PI 3.141592653589793

/* Fraction of a step by which a step's end may fall short of an event and still reach it (base.EVENT_TOLERANCE). */
#define EVENT_TOLERANCE 1e-6

/* The rows a recording's table may hold (the one the FMU carries has 7776), and its columns: time [s], Mz [N.m],
 * Fx, Fy, Fz [N] and |F| [N] (the contact threshold is a parameter, F_contact, compared with |F| here). */
#define TABLE_ROWS 10000
#define TABLE_COLUMNS 6
#define TABLE_MAGIC "WCTABLE1"

/* What SyntheticUser.__init__ derives once: the HandConstants it keeps and its regulator tuple; for playback, the
 * table read from the FMU's resources (kept over setups: read once per instance and recording). */
typedef struct {
    double w_p;       /* π / T_p = π f / duty [rad/s], the rate of the half-sine */
    double cos_beta;  /* cos β, sin β of the non-tangential force's angle out of the wheel plane */
    double sin_beta;
    double K;         /* k_h r_h², b_h r_h², m_h r_h²: the impedance about the axle (0 without the hand) */
    double B;
    double I_h;
    double v_target;  /* the target speed, 0 (no regulation) when a push adds no speed (gain 0) [m/s] */
    double gain;      /* r M̄_peak T_p (2/π) / I_plan: the speed a push at scale 1 adds, as planned [m/s] */
    double r_cadence; /* r f: the mean speed over a cycle per radian of mean wheel angle turned [m/s/rad] */
    int playback;     /* source = playback */
    double loaded;    /* the recording whose table is in table (its index), or 0 (files: none) */
    size_t rows;
    double table[TABLE_ROWS][TABLE_COLUMNS];
} user_derived;

/* The table the FMU carries for this index of the recording parameter (resources/<name>.wctable, one per item of
 * Python's BUNDLED, by the item's name), NULL for files or an index out of range. */
static const char *recording_name(double recording) {
    return recording == WC_USER_RECORDING_PROPULSION ? "propulsion" : NULL;
}

/* user_model and SyntheticUser.__init__: the synthetic constants and regulator (models.md §4); for playback, the
 * recording checked (its table is read by load). */
static int setup(const double *params, void *derived, char *msg, size_t len) {
    const wc_user_params *p = (const wc_user_params *)params;
    user_derived *d = (user_derived *)derived;
    const double r2 = p->r_h * p->r_h;
    const int hand = p->hand_impedance != 0.0;
    double gain;
    d->playback = p->source == WC_USER_SOURCE_PLAYBACK;
    if (d->playback && p->recording == WC_USER_RECORDING_FILES) {
        snprintf(msg, len, "recording = files: the native User FMU plays only the recordings it carries "
                 "(propulsion); use the Python FMU to play the files recording_L and recording_R");
        return WC_ERROR;
    }
    if (d->playback && recording_name(p->recording) == NULL) {
        snprintf(msg, len, "recording = %.17g: not the index of one of files, propulsion (what the user plays)",
                 p->recording);
        return WC_ERROR;
    }
    if (d->playback) {
        return WC_OK;
    }
    if (p->source != WC_USER_SOURCE_SYNTHETIC) {
        snprintf(msg, len, "source = %.17g: not the index of one of synthetic, playback (what drives the user)",
                 p->source);
        return WC_ERROR;
    }
    d->w_p = WC_PI * p->cadence / p->duty;
    d->cos_beta = cos(p->beta);
    d->sin_beta = sin(p->beta);
    d->K = (hand ? p->k_h : 0.0) * r2;
    d->B = (hand ? p->b_h : 0.0) * r2;
    d->I_h = (hand ? p->m_h : 0.0) * r2;
    gain = p->r * 0.5 * (p->M_peak_L + p->M_peak_R) * (p->duty / p->cadence) * (2.0 / WC_PI) / p->I_plan;
    d->v_target = gain > 0.0 ? p->v_target : 0.0;
    d->gain = gain;
    d->r_cadence = p->r * p->cadence;
    return WC_OK;
}

/* Read the table of `file`: "WCTABLE1", rows and columns as little-endian 64-bit integers, then the rows of
 * doubles, nothing after; times finite and increasing, values finite. */
static int read_table(const char *file, user_derived *d, char *msg, size_t len) {
    unsigned char head[24], cell[8];
    unsigned long long rows = 0, columns = 0;
    size_t i, j;
    int k;
    FILE *f = fopen(file, "rb");
    if (f == NULL) {
        snprintf(msg, len, "RecordingError: %s: cannot open the recording the FMU carries (%s)", file,
                 strerror(errno));
        return WC_ERROR;
    }
    if (fread(head, 1, sizeof head, f) == sizeof head && memcmp(head, TABLE_MAGIC, 8) == 0) {
        for (k = 7; k >= 0; --k) {
            rows = rows << 8 | head[8 + k];
            columns = columns << 8 | head[16 + k];
        }
    }
    if (rows < 1 || rows > TABLE_ROWS || columns != TABLE_COLUMNS) {
        fclose(f);
        snprintf(msg, len, "RecordingError: %s: not a recording table of 1 to %d rows of %d columns (corrupt "
                 "FMU: rebuild it)", file, TABLE_ROWS, TABLE_COLUMNS);
        return WC_ERROR;
    }
    for (i = 0; i < rows; ++i) {
        for (j = 0; j < TABLE_COLUMNS; ++j) {
            const double x = fread(cell, 1, sizeof cell, f) == sizeof cell ? le_double(cell) : NAN;
            if (!isfinite(x) || (j == 0 && i > 0 && !(x > d->table[i - 1][0]))) {
                fclose(f);
                snprintf(msg, len, "RecordingError: %s: row %lu of %llu is cut short, not finite or not later "
                         "than the one before (corrupt FMU: rebuild it)", file, (unsigned long)i + 1, rows);
                return WC_ERROR;
            }
            d->table[i][j] = x;
        }
    }
    k = fgetc(f);
    fclose(f);
    if (k != EOF) {
        snprintf(msg, len, "RecordingError: %s: bytes after its %llu rows (corrupt FMU: rebuild it)", file, rows);
        return WC_ERROR;
    }
    d->rows = (size_t)rows;
    return WC_OK;
}

/* For playback, the recording's table from the FMU's resources (once per instance and recording). */
static int load(const double *params, void *derived, const char *resources, char *msg, size_t len) {
    const wc_user_params *p = (const wc_user_params *)params;
    user_derived *d = (user_derived *)derived;
    char file[4096];
    const size_t room = sizeof file - 32;
    if (!d->playback || d->loaded == p->recording) {
        return WC_OK;
    }
    d->loaded = 0.0;
    d->rows = 0;
    if (resources == NULL || !resource_folder(resources, file, room)) {
        snprintf(msg, len, "RecordingError: fmuResourceLocation = '%s': not a file URI of this machine, so the "
                 "recording %s.wctable the FMU carries cannot be read", resources != NULL ? resources : "(none)",
                 recording_name(p->recording));
        return WC_ERROR;
    }
    strcat(strcat(file, recording_name(p->recording)), ".wctable");
    if (read_table(file, d, msg, len) != WC_OK) {
        d->rows = 0;
        return WC_ERROR;
    }
    d->loaded = p->recording;
    return WC_OK;
}

/* RecordingPlayback._sample: (Mz, Fx, Fy, Fz, contact) at recording time t, linear in time between the samples
 * around t (k = numpy's searchsorted(time, t, side="right") − 1, clipped to [0, rows − 2]), the contact
 * (|F| > F_contact) of the nearest one; all zero outside the recording. */
static void sample(const wc_user_params *p, const user_derived *d, double t, double out[5]) {
    const size_t n = d->rows;
    size_t lo = 0, hi = n, k, j;
    double w;
    if (n == 0 || !(d->table[0][0] <= t && t <= d->table[n - 1][0])) {
        out[0] = out[1] = out[2] = out[3] = out[4] = 0.0;
        return;
    }
    if (n == 1) {
        for (j = 0; j < 4; ++j) {
            out[j] = d->table[0][j + 1];
        }
        out[4] = d->table[0][5] > p->F_contact ? 1.0 : 0.0;
        return;
    }
    while (lo < hi) { /* the first sample later than t */
        const size_t mid = lo + (hi - lo) / 2;
        if (d->table[mid][0] <= t) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    k = lo - 1 < n - 2 ? lo - 1 : n - 2;
    w = (t - d->table[k][0]) / (d->table[k + 1][0] - d->table[k][0]);
    for (j = 0; j < 4; ++j) {
        out[j] = d->table[k][j + 1] + w * (d->table[k + 1][j + 1] - d->table[k][j + 1]);
    }
    out[4] = d->table[w < 0.5 ? k : k + 1][5] > p->F_contact ? 1.0 : 0.0;
}

/* RecordingPlayback's state: the sample on both hands, M_free = M, no impedance (θ_ref and the rest of the state 0,
 * as init leaves them). */
static void play(const wc_user_params *p, const user_derived *d, double t, wc_user_state *x) {
    double y[5];
    sample(p, d, t, y);
    x->M_L = x->M_R = x->M_free_L = x->M_free_R = y[0];
    x->Fx_L = x->Fx_R = y[1];
    x->Fy_L = x->Fy_R = y[2];
    x->Fz_L = x->Fz_R = y[3];
    x->contact_L = x->contact_R = y[4];
    x->K_h_L = x->K_h_R = x->B_h_L = x->B_h_R = x->I_h_L = x->I_h_R = 0.0;
}

/* The state at rest (UserState(): hands off, no onset seen, scale 1); for playback the recording at t = 0. */
static void init(const double *params, const void *derived, const double *inputs, double *state) {
    const wc_user_params *p = (const wc_user_params *)params;
    const user_derived *d = (const user_derived *)derived;
    wc_user_state *x = (wc_user_state *)state;
    size_t i;
    (void)inputs;
    for (i = 0; i < sizeof(wc_user_state) / sizeof(double); i++) {
        state[i] = 0.0;
    }
    if (d->playback) {
        play(p, d, -p->t_offset, x);
        return;
    }
    x->scale = 1.0;
}

/* τ since the onset of the push under way at t, or −1 in recovery: onsets at t_start + k/f, pushes of duty/f,
 * a time within tol [s] before an onset or a push's end counting as that event (time_in_push, models.md §4).
 * Python's math.floor gives an int k; as a double it is the same whole number. */
static double time_in_push(double t, double tol, double t_start, double cadence, double duty) {
    const double margin = tol * cadence;
    const double cycles = (t - t_start) * cadence;
    const double k = floor(cycles + margin);
    const double phase = cycles - k;
    if (k < 0.0 || phase >= duty - margin) {
        return -1.0;
    }
    return phase > 0.0 ? phase / cadence : 0.0;
}

/* The step's end t + h, on the step's grid n h counted in whole nanoseconds when within EVENT_TOLERANCE h of it
 * (base.step_end): k h, a running sum and integer nanoseconds give the same bits. n round(h 1e9) is a whole
 * double (exact below 2^53, as Python's int product), divided once. Python's round halves to even, C's away from
 * zero: they differ only half a step (or half a nanosecond) off the grid, where the grid is not taken. */
static double step_end(double t, double h) {
    const double end = t + h, grid = round(end / h) * round(h * 1e9) / 1e9;
    return fabs(end - grid) <= EVENT_TOLERANCE * h ? grid : end;
}

/* One hand τ into a push (hand_on_rim, models.md §3 and §4): M = M_ff + K (θ_ref − θ) + B (ω_ref − ω)
 * + I_h (α_ref − α) about the planned motion of a wheel of inertia I_plan, then F_t = M/r_h, F_n = F_grip
 * + κ_n |F_t| split radially and axially by β, and (Fx, Fy) at the hand angle φ_on + θ − θ_on. A hand not yet
 * touching starts its push now: θ_on, ω_on from the wheel. out = (M, Fx, Fy, Fz, M_free, θ_ref), M_free = M_ff
 * + B ω_ref + I_h α_ref the free term of the affine form M = M_free − K (θ − θ_ref) − B ω − I_h α (models.md §3,
 * (P4)). */
static void hand_on_rim(const wc_user_params *p, const user_derived *d, double tau, double M_peak, double theta,
                        double omega, double alpha, double touching, double *theta_on, double *omega_on,
                        double out[6]) {
    double x, s, a, a_T, M_ff, theta_ref, omega_ref, alpha_ref, M, F_t, F_r, phi_h, cos_h, sin_h, F_in;
    if (touching < 0.5) {
        *omega_on = omega;
        *theta_on = theta - omega * tau;
    }
    x = d->w_p * tau;
    s = sin(x);
    a = M_peak / p->I_plan;
    a_T = a / d->w_p;
    M_ff = M_peak * s;
    theta_ref = *theta_on + *omega_on * tau + a_T * (tau - s / d->w_p);
    omega_ref = *omega_on + a_T * (1.0 - cos(x));
    alpha_ref = a * s;
    M = M_ff + d->K * (theta_ref - theta) + d->B * (omega_ref - omega) + d->I_h * (alpha_ref - alpha);
    F_t = M / p->r_h;
    F_r = -(p->F_grip + p->kappa_n * fabs(F_t));
    phi_h = p->phi_on + theta - *theta_on;
    cos_h = cos(phi_h);
    sin_h = sin(phi_h);
    F_in = F_r * d->cos_beta;
    out[0] = M;
    out[1] = F_t * cos_h + F_in * sin_h;
    out[2] = F_in * cos_h - F_t * sin_h;
    out[3] = -F_r * d->sin_beta;
    out[4] = M_ff + d->B * omega_ref + d->I_h * alpha_ref;
    out[5] = theta_ref;
}

/* The cruising regulator (push_scale, models.md §4): scale = clip(s_int + k_p (v_target − v_now)/g, 0, s_max),
 * s_int ← max(0, s_int + k_i (v_target − v̄)/g), the integral held while the scale clips. */
static void push_scale(const wc_user_params *p, const user_derived *d, double v_now, double v_mean, double *scale,
                       double *s_int) {
    const double next = *s_int + p->k_p * (d->v_target - v_now) / d->gain;
    double learnt;
    if (next > p->s_max) {
        *scale = p->s_max;
        return;
    }
    if (next < 0.0) {
        *scale = 0.0;
        return;
    }
    *scale = next;
    learnt = *s_int + p->k_i * (d->v_target - v_mean) / d->gain;
    *s_int = learnt > 0.0 ? learnt : 0.0; /* Python's max(0.0, x): x only if x > 0 */
}

/* SyntheticUser.advance_at (models.md §4): both hands at the step's end (step_end of the master's t) from the inputs
 * held over it; a push's onset first sets its scale from the regulator. */
static int advance_at(const double *params, const void *derived, double *state, const double *inputs, double t,
                      double h, char *msg, size_t len) {
    const wc_user_params *p = (const wc_user_params *)params;
    const user_derived *d = (const user_derived *)derived;
    const wc_user_inputs *u = (const wc_user_inputs *)inputs;
    wc_user_state *x = (wc_user_state *)state;
    double tau, steer, hand_L[6], hand_R[6];
    (void)msg;
    (void)len;
    if (d->playback) { /* RecordingPlayback.advance_at: the recording at the step's end */
        play(p, d, step_end(t, h) - p->t_offset, x);
        return WC_OK;
    }
    tau = time_in_push(step_end(t, h), EVENT_TOLERANCE * h, p->t_start, p->cadence, p->duty);
    if (tau < 0.0) { /* recovery: hands off, no push memory; the speeds kept for the next onset's ω̇ */
        x->M_L = x->M_R = x->Fx_L = x->Fx_R = x->Fy_L = x->Fy_R = x->Fz_L = x->Fz_R = 0.0;
        x->contact_L = x->contact_R = 0.0;
        x->M_free_L = x->M_free_R = x->K_h_L = x->K_h_R = x->B_h_L = x->B_h_R = x->I_h_L = x->I_h_R = 0.0;
        x->theta_ref_L = x->theta_ref_R = 0.0;
        x->theta_on_L = x->theta_on_R = x->omega_on_L = x->omega_on_R = 0.0;
        x->omega_prev_L = u->omega_L;
        x->omega_prev_R = u->omega_R;
        return WC_OK;
    }
    if (x->contact_L < 0.5 && d->v_target > 0.0) { /* a push starts: its effort from the cycle just ended */
        const double th_onset = 0.5 * (u->theta_L + u->theta_R - (u->omega_L + u->omega_R) * tau);
        const double v_now = 0.5 * p->r * (u->omega_L + u->omega_R);
        const double v_mean = x->cycles > 0.5 ? d->r_cadence * (th_onset - x->theta_cycle) : v_now;
        push_scale(p, d, v_now, v_mean, &x->scale, &x->s_int);
        x->theta_cycle = th_onset;
        x->cycles = 1.0;
    }
    steer = u->steer;
    if (p->turn_start <= t && t < p->turn_stop) { /* the user's own turn: added to the steer input */
        steer = steer + p->turn_steer;
    }
    steer = steer > 1.0 ? 1.0 : steer < -1.0 ? -1.0 : steer;
    hand_on_rim(p, d, tau, x->scale * p->M_peak_L * (1.0 - steer), u->theta_L, u->omega_L,
                (u->omega_L - x->omega_prev_L) / h, x->contact_L, &x->theta_on_L, &x->omega_on_L, hand_L);
    hand_on_rim(p, d, tau, x->scale * p->M_peak_R * (1.0 + steer), u->theta_R, u->omega_R,
                (u->omega_R - x->omega_prev_R) / h, x->contact_R, &x->theta_on_R, &x->omega_on_R, hand_R);
    x->M_L = hand_L[0];
    x->M_R = hand_R[0];
    x->Fx_L = hand_L[1];
    x->Fx_R = hand_R[1];
    x->Fy_L = hand_L[2];
    x->Fy_R = hand_R[2];
    x->Fz_L = hand_L[3];
    x->Fz_R = hand_R[3];
    x->contact_L = x->contact_R = 1.0;
    x->M_free_L = hand_L[4];
    x->M_free_R = hand_R[4];
    x->K_h_L = x->K_h_R = d->K;
    x->B_h_L = x->B_h_R = d->B;
    x->I_h_L = x->I_h_R = d->I_h;
    x->theta_ref_L = hand_L[5];
    x->theta_ref_R = hand_R[5];
    x->omega_prev_L = u->omega_L;
    x->omega_prev_R = u->omega_R;
    return WC_OK;
}

/* SyntheticUser.outputs: the outputs kept in the state (its first twenty fields). */
static void outputs(const double *params, const void *derived, const double *state, double *out) {
    const wc_user_state *x = (const wc_user_state *)state;
    wc_user_outputs *y = (wc_user_outputs *)out;
    (void)params;
    (void)derived;
    WC_USER_OUTPUTS_OF_STATE(y, x); /* every output is a state field */
}

const wc_kernel wc_user_kernel = {
    "User",
    sizeof(wc_user_params) / sizeof(double),
    sizeof(wc_user_state) / sizeof(double),
    sizeof(wc_user_inputs) / sizeof(double),
    sizeof(wc_user_outputs) / sizeof(double),
    sizeof(user_derived),
    setup,
    init,
    NULL,
    outputs,
    advance_at,
    load,
    0, 0, NULL, NULL, /* no Model Exchange: not a continuous model */
};
