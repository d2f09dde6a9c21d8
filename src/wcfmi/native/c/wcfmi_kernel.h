/* The contract between a native model kernel and the FMI wrapper shared by every native wcfmi FMU (FMI 2.0, and
 * FMI 3.0 over it; co-simulation, and Model Exchange for a continuous kernel).
 *
 * A kernel is the C99 twin of one Python model (wcfmi.models.*): the same equations, the same integrator, the
 * same operations in the same order, so that it equals the Python model, which stays the reference and the test
 * oracle. Its variables are laid out by the header that wcfmi.native.layout generates from the Python FMU's
 * variable table (<Name>_layout.h: parameters, state, inputs and outputs as structs of doubles, in the order of
 * the Python tables), so that both FMUs have one interface.
 *
 * The wrapper does what Model.step does in Python: it checks every parameter against its declared range and
 * choices, refuses a non-finite input or a step h <= 0 (fmi2Discard, state kept), advances a copy of the state,
 * refuses a non-finite new state (fmi2Error, state kept), then commits the copy and computes the outputs. A kernel
 * therefore only does the physics; where advance itself refuses a step it says how: WC_DISCARD for a step the
 * model refuses for its inputs or its size (Python's InputError: fmi2Discard, state kept), WC_ERROR for
 * parameters that do not fit the step or a state far outside the model's range (fmi2Error, state kept, the
 * instance refuses every later step). Kernels hold no global state and allocate nothing: all they keep is in the
 * state struct (saved and restored with the FMU state) and in the derived struct (recomputed from the parameters
 * by setup, and filled by load with what the parameters need of the FMU's resources).
 */
#ifndef WCFMI_KERNEL_H
#define WCFMI_KERNEL_H

#include <stddef.h>

/* Status of setup and advance: OK, or a refusal whose message (naming variable, value and unit) is in msg. */
#define WC_OK 0
#define WC_ERROR 1   /* bad parameters or a state out of range: fmi2Error */
#define WC_DISCARD 2 /* advance only: the step refused for its inputs or size, the state kept: fmi2Discard */

typedef struct wc_kernel {
    const char *name;        /* the FMU's model name, e.g. "Wheelchair" */
    size_t n_params;         /* doubles in the params struct */
    size_t n_state;          /* doubles in the state struct */
    size_t n_inputs;         /* doubles in the inputs struct */
    size_t n_outputs;        /* doubles in the outputs struct */
    size_t derived_size;     /* bytes of the kernel's derived data (coefficients computed once from the params) */
    /* Cross-field checks of the parameters and the derived data; WC_ERROR with a message if they are refused. */
    int (*setup)(const double *params, void *derived, char *msg, size_t len);
    /* The state at the start of the run (the Python model's initial state for these params and inputs). */
    void (*init)(const double *params, const void *derived, const double *inputs, double *state);
    /* One step of h [s] with the inputs held: the Python model's advance(state, inputs, h). NULL in a kernel
     * whose step depends on time (it has advance_at). */
    int (*advance)(const double *params, const void *derived, double *state, const double *inputs, double h,
                   char *msg, size_t len);
    /* The outputs of a state (the Python model's outputs(state)). */
    void (*outputs)(const double *params, const void *derived, const double *state, double *outputs);
    /* The step from the communication point t [s] by h: the Python model's advance_at(state, inputs, t, h), in
     * the kernels that schedule on time (pushes); the others leave it out (NULL) and the wrapper calls advance. */
    int (*advance_at)(const double *params, const void *derived, double *state, const double *inputs, double t,
                      double h, char *msg, size_t len);
    /* After setup, read what these params need of the FMU's resources folder into the derived data (resources:
     * fmi2Instantiate's fmuResourceLocation, a file URI, or NULL); WC_ERROR with a message naming the file. NULL in
     * a kernel that reads none. */
    int (*load)(const double *params, void *derived, const char *resources, char *msg, size_t len);
    /* Model Exchange (models.md: the ODE that advance integrates), in a kernel whose model is continuous; 0 and
     * NULL in the others. The continuous states are the first n_continuous fields of the state struct. */
    size_t n_continuous;
    size_t n_indicators; /* event indicators: each changes sign where the model or an output is discontinuous */
    /* The time derivative dx of the continuous states for the inputs (held), and, in place, the state's other
     * fields as the inputs and continuous states give them (the caster's rolling speeds); WC_ERROR with a message
     * where these parameters have no continuous form. */
    int (*derivatives)(const double *params, const void *derived, double *state, const double *inputs, double *dx,
                       char *msg, size_t len);
    /* The event indicators z of a state and inputs. */
    void (*indicators)(const double *params, const void *derived, const double *state, const double *inputs,
                       double *z);
} wc_kernel;

#endif
