/* The master's fixed-step loop in C, for a system whose FMUs are all native (wcfmi.native.loop drives it).
 *
 * It makes the FMI calls that wcfmi.master.execution.Execution._loop and FmuComponent.do_step make, in their
 * order and on the same buffers: each communication step k at t = t0 + k h (k an integer, as in Python), every
 * FMU in the stepping order gathers its inputs from y (Gauss-Seidel) or from the copy of y taken at the start of
 * the step (Jacobi), overridden by the manipulators' values of the step (given ahead for the block, in the
 * order the Python loop applies them), then fmi2SetReal, fmi2DoStep, fmi2GetReal (and fmi2GetBoolean, as 1.0/0.0) into y. So the
 * numbers are those of the Python loop, bit for bit. One call runs up to n steps and writes the outputs after
 * each into a block of rows for the Python side's observers; it stops early at a status above Warning (which it
 * names, for the Python side to raise as FmuComponent would) or after a step that left an output non-finite.
 * No allocation, no global state.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef int (*wc_set_real)(void *, const unsigned *, size_t, const double *);
typedef int (*wc_get_real)(void *, const unsigned *, size_t, double *);
typedef int (*wc_get_boolean)(void *, const unsigned *, size_t, int *);
typedef int (*wc_do_step)(void *, double, double, int);

typedef struct wc_unit { /* one FMU instance, in the stepping order */
    void *instance;
    wc_set_real set_real;
    wc_do_step do_step;
    wc_get_real get_real;
    wc_get_boolean get_boolean;
    size_t n_in;
    const unsigned *in_vr;
    const ptrdiff_t *gather; /* inputs[i] = source[gather[i]] */
    double *inputs;
    size_t n_real;
    const unsigned *real_vr;
    const ptrdiff_t *real_at; /* y[real_at[i]] = the i-th Real output */
    double *reals;
    size_t n_bool;
    const unsigned *bool_vr;
    const ptrdiff_t *bool_at;
    int *bools;
} wc_unit;

typedef struct wc_stop { /* why a block ended early */
    long unit;     /* the unit whose call failed, or -1 */
    int status;    /* its FMI status */
    int function;  /* 0 fmi2SetReal, 1 fmi2DoStep, 2 fmi2GetReal, 3 fmi2GetBoolean */
    int nonfinite; /* the last step done left an output non-finite */
} wc_stop;

typedef struct wc_overrides { /* the manipulated inputs of each step of a block: entries first[j] .. first[j+1] */
    const ptrdiff_t *first;     /* n + 1 offsets, or NULL: none */
    const ptrdiff_t *unit;      /* the unit and its input, by entry */
    const ptrdiff_t *input;
    const double *value;
} wc_overrides;

/* Steps k .. k + n - 1; the number done (a failed step is not done). rows: n_out doubles per step done. */
long wc_run_block(const wc_unit *units, size_t n_units, double *y, double *previous, size_t n_y, size_t n_out,
                  int jacobi, double t0, double h, long k, long n, const wc_overrides *over, double *rows,
                  wc_stop *stop)
{
    const double *source = jacobi ? previous : y;
    long done;
    size_t u, i;
    stop->unit = -1;
    stop->status = 0;
    stop->function = 0;
    stop->nonfinite = 0;
    for (done = 0; done < n; ++done) {
        const double t = t0 + (double)(k + done) * h;
        if (jacobi) {
            memcpy(previous, y, n_y * sizeof(double));
        }
        for (u = 0; u < n_units; ++u) {
            const wc_unit *c = &units[u];
            int status;
            for (i = 0; i < c->n_in; ++i) {
                c->inputs[i] = source[c->gather[i]];
            }
            if (over->first != NULL) {
                ptrdiff_t o;
                for (o = over->first[done]; o < over->first[done + 1]; ++o) {
                    if (over->unit[o] == (ptrdiff_t)u) {
                        c->inputs[over->input[o]] = over->value[o];
                    }
                }
            }
            stop->function = 0;
            status = c->set_real(c->instance, c->in_vr, c->n_in, c->inputs);
            if (status <= 1) {
                stop->function = 1;
                status = c->do_step(c->instance, t, h, 1);
            }
            if (status <= 1) {
                stop->function = 2;
                status = c->get_real(c->instance, c->real_vr, c->n_real, c->reals);
            }
            if (status <= 1 && c->n_bool > 0) {
                stop->function = 3;
                status = c->get_boolean(c->instance, c->bool_vr, c->n_bool, c->bools);
            }
            if (status > 1) {
                stop->unit = (long)u;
                stop->status = status;
                return done;
            }
            for (i = 0; i < c->n_real; ++i) {
                y[c->real_at[i]] = c->reals[i];
            }
            for (i = 0; i < c->n_bool; ++i) {
                y[c->bool_at[i]] = c->bools[i] != 0 ? 1.0 : 0.0;
            }
        }
        memcpy(rows + (size_t)done * n_out, y, n_out * sizeof(double));
        for (i = 0; i < n_out; ++i) {
            if (!isfinite(y[i])) {
                stop->nonfinite = 1;
                return done + 1;
            }
        }
    }
    return done;
}
