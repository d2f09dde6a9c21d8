/* Native kernel of the PushrimCompensator FMU: the C99 twin of wcfmi.models.pushrim (models.md §3, offsets (O1)
 * o(theta) = A sin theta + B cos theta + C, samples of the wheel's own clock brought to the step's rate).
 *
 * The same operations in the same order as the Python model, so that both give the same doubles: numpy's
 * [sin, cos, 1] @ coefficients is (sin A + cos B) + 1 C per channel, the elementwise difference is a plain one.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>

#include "PushrimCompensator_layout.h"
#include "wcfmi_kernel.h"

typedef wc_pushrim_compensator_params params_t;
typedef wc_pushrim_compensator_state state_t;
typedef wc_pushrim_compensator_inputs inputs_t;
typedef wc_pushrim_compensator_outputs outputs_t;

#define CHANNELS 6
/* Where a run of six channels starts in a struct seen as the plain array of doubles it is (wcfmi_kernel.h). */
#define AT(type, field) (offsetof(type, field) / sizeof(double))

/* What PushrimCompensator.__init__ keeps of its parameters beyond the fields themselves. */
typedef struct {
    int linear; /* interpolate the last two samples (else hold the latest) */
} derived_t;

/* Fraction of a sensor period by which a step's end may pass a sample instant and the sample still belong to the
 * next step (pushrim._SAMPLE_SLACK: absorbs the rounding of the accumulated time on a shared grid). */
static const double SAMPLE_SLACK = 1e-3;

/* Setup: PushrimParams has no cross-field check; keep the rate conversion as a flag (models.md §3: held or
 * interpolated). */
static int pushrim_setup(const double *params, void *derived, char *msg, size_t len)
{
    const params_t *p = (const params_t *)params;
    derived_t *k = (derived_t *)derived;
    (void)msg;
    (void)len;
    k->linear = p->rate_conversion == WC_PUSHRIM_COMPENSATOR_RATE_CONVERSION_LINEAR;
    return WC_OK;
}

/* Initial state: the Python FMU's, the model at rest (no time elapsed, no sample taken, zeros). */
static void pushrim_init(const double *params, const void *derived, const double *inputs, double *state)
{
    size_t i;
    (void)params;
    (void)derived;
    (void)inputs;
    for (i = 0; i < sizeof(state_t) / sizeof(double); ++i) {
        state[i] = 0.0;
    }
}

/* One step over [t, t + h) (PushrimCompensator.advance): the samples k / f_s inside it are the held inputs
 * less their offsets (O1) at the input angle; keep the last two (the previous one is the new one too after the
 * first sample, or when the step spans more than one sample). WC_ERROR where the sample count is not a finite
 * number (Python's math.ceil raises there). */
static int pushrim_advance(const double *params, const void *derived, double *state, const double *inputs,
                           double h, char *msg, size_t len)
{
    const params_t *p = (const params_t *)params;
    state_t *x = (state_t *)state;
    const inputs_t *in = (const inputs_t *)inputs;
    const double t_end = x->t + h, samples = t_end * p->f_s - SAMPLE_SLACK;
    const double *a = params + AT(params_t, A_Fx), *raw = inputs + AT(inputs_t, Fx_raw);
    double *prev = state + AT(state_t, Fx_prev), *last = state + AT(state_t, Fx_last), n_end, s, c;
    int first;
    size_t j;
    (void)derived;
    if (!isfinite(samples)) {
        snprintf(msg, len, "PushrimCompensator: sample count t f_s = %.17g at t = %.17g s with f_s = %.17g Hz is "
                 "not finite", samples, t_end, p->f_s);
        return WC_ERROR;
    }
    n_end = ceil(samples);
    x->t = t_end;
    if (n_end <= x->n) {
        return WC_OK;
    }
    first = x->n == 0.0 || n_end - x->n > 1.0;
    x->n = n_end;
    s = sin(in->theta);
    c = cos(in->theta);
    for (j = 0; j < CHANNELS; ++j) {
        /* A, B, C of channel j are three consecutive parameters; 1 C is C exactly */
        const double sample = raw[j] - ((s * a[3 * j] + c * a[3 * j + 1]) + a[3 * j + 2]);
        prev[j] = first ? sample : last[j];
        last[j] = sample;
    }
    return WC_OK;
}

/* Outputs (PushrimCompensator.outputs): the latest sample (hold), or the line through the last two evaluated one
 * sensor period back, its fraction clamped to [0, 1] as Python's min(1, max(0, .)) clamps it (linear). */
static void pushrim_outputs(const double *params, const void *derived, const double *state, double *outputs)
{
    const params_t *p = (const params_t *)params;
    const derived_t *k = (const derived_t *)derived;
    const state_t *x = (const state_t *)state;
    const double *prev = state + AT(state_t, Fx_prev), *last = state + AT(state_t, Fx_last);
    double fraction;
    size_t j;
    if (!k->linear) {
        for (j = 0; j < CHANNELS; ++j) {
            outputs[j] = last[j];
        }
        return;
    }
    fraction = x->t * p->f_s - (x->n - 1.0);
    fraction = fraction > 0.0 ? fraction : 0.0;
    fraction = fraction < 1.0 ? fraction : 1.0;
    for (j = 0; j < CHANNELS; ++j) {
        outputs[j] = prev[j] + fraction * (last[j] - prev[j]);
    }
}

const wc_kernel wc_pushrim_compensator_kernel = {
    "PushrimCompensator",
    sizeof(params_t) / sizeof(double),
    sizeof(state_t) / sizeof(double),
    sizeof(inputs_t) / sizeof(double),
    sizeof(outputs_t) / sizeof(double),
    sizeof(derived_t),
    pushrim_setup,
    pushrim_init,
    pushrim_advance,
    pushrim_outputs,
    NULL, /* advance_at: the step does not depend on time */
    NULL, /* load: no table in the resources */
    0, 0, NULL, NULL, /* no Model Exchange: not a continuous model */
};
