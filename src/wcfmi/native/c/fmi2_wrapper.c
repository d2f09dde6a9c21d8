/* The FMI 2.0 Co-Simulation and Model Exchange interface of every native wcfmi FMU, over one kernel
 * (wcfmi_kernel.h) and the FMU's variable table (wcfmi_fmu.h, generated per FMU); fmi3_wrapper.c includes it and
 * gives the same instance the FMI 3.0 entry points.
 *
 * It does for a kernel what wcfmi.fmi.slave.ModelSlave and Model.step do for a Python model (models.md, "The
 * step contract"): parameters are checked when initialization ends (declared range, choices, then the kernel's
 * cross-field checks), a step refuses a non-finite input or h <= 0 with fmi2Discard and the state kept, advances
 * a copy of the state and refuses a non-finite one with fmi2Error (after which the instance refuses every step
 * until reset). Every function first checks that the instance's FMI state is one its mask allows (LEGAL: the
 * standard's state machine as data), else it is an fmi2Error naming both. It never returns fmi2Fatal. An
 * instance allocates all it needs when it is instantiated (through the host's callbacks); doStep allocates nothing.
 * There is no static mutable data: instances are independent.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "wcfmi_fmu.h"
#include "wcfmi_py.h"

#define MSG_LEN 1024

/* The instance's states (FMI 2.0, 4.2.4, the Co-Simulation state machine), one bit each so that the states in
 * which a function may be called are one mask. A Discard keeps STEPPING: the step is refused with the state kept and
 * the next one runs (as the Python FMU does), so there is no separate stepFailed; doStep is synchronous, so there is
 * no stepInProgress or stepCanceled. FAILED is the standard's error state: refused parameters, a non-finite or
 * refused state; only getters, the FMU state, reset and free are left. */
enum mode { INSTANTIATED = 1, INITIALIZING = 2, STEPPING = 4, TERMINATED = 8, FAILED = 16, EVENT = 32, CONTINUOUS = 64 };

/* EVENT and CONTINUOUS are Model Exchange's event mode and continuous-time mode (FMI 2.0, 3.2.3): an instance
 * for Model Exchange goes from initialization to EVENT, never to STEPPING. */
#define ANY_STATE (INSTANTIATED | INITIALIZING | STEPPING | TERMINATED | FAILED | EVENT | CONTINUOUS)
#define RUNNING (STEPPING | EVENT | CONTINUOUS)

/* Where each function may be called: the Reference FMUs' masks (src/fmi2Functions.c, MASK_fmi2*) for
 * Co-Simulation, their stepComplete, stepFailed and stepCanceled being STEPPING and their modelError FAILED. */
#define MASK_fmi2SetDebugLogging ANY_STATE
#define MASK_fmi2SetupExperiment INSTANTIATED
#define MASK_fmi2EnterInitializationMode INSTANTIATED
#define MASK_fmi2ExitInitializationMode INITIALIZING
#define MASK_fmi2Terminate RUNNING
#define MASK_fmi2Reset ANY_STATE
#define MASK_fmi2GetReal (INITIALIZING | RUNNING | TERMINATED | FAILED)
#define MASK_fmi2GetInteger MASK_fmi2GetReal
#define MASK_fmi2GetBoolean MASK_fmi2GetReal
#define MASK_fmi2GetString MASK_fmi2GetReal
#define MASK_fmi2SetReal (INSTANTIATED | INITIALIZING | RUNNING)
#define MASK_fmi2SetInteger MASK_fmi2SetReal
#define MASK_fmi2SetBoolean MASK_fmi2SetReal
#define MASK_fmi2SetString MASK_fmi2SetReal
#define MASK_fmi2GetFMUstate ANY_STATE
#define MASK_fmi2SetFMUstate ANY_STATE
#define MASK_fmi2FreeFMUstate ANY_STATE
#define MASK_fmi2SerializedFMUstateSize ANY_STATE
#define MASK_fmi2SerializeFMUstate ANY_STATE
#define MASK_fmi2DeSerializeFMUstate ANY_STATE
#define MASK_fmi2GetDirectionalDerivative (INITIALIZING | RUNNING | TERMINATED | FAILED)
#define MASK_fmi2SetRealInputDerivatives (INSTANTIATED | INITIALIZING | STEPPING)
#define MASK_fmi2GetRealOutputDerivatives (STEPPING | TERMINATED | FAILED)
#define MASK_fmi2DoStep STEPPING
#define MASK_fmi2CancelStep STEPPING /* the standard's stepInProgress: never, as doStep is synchronous */
#define MASK_fmi2GetStatus (STEPPING | TERMINATED)
#define MASK_fmi2GetRealStatus MASK_fmi2GetStatus
#define MASK_fmi2GetIntegerStatus MASK_fmi2GetStatus
#define MASK_fmi2GetBooleanStatus MASK_fmi2GetStatus
#define MASK_fmi2GetStringStatus MASK_fmi2GetStatus
/* Model Exchange (the Reference FMUs' masks, their eventMode EVENT and continuousTimeMode CONTINUOUS). */
#define MASK_fmi2EnterEventMode (EVENT | CONTINUOUS)
#define MASK_fmi2NewDiscreteStates EVENT
#define MASK_fmi2EnterContinuousTimeMode EVENT
#define MASK_fmi2CompletedIntegratorStep CONTINUOUS
#define MASK_fmi2SetTime (EVENT | CONTINUOUS)
#define MASK_fmi2SetContinuousStates CONTINUOUS
#define MASK_fmi2GetEventIndicators (INITIALIZING | EVENT | CONTINUOUS | TERMINATED | FAILED)
#define MASK_fmi2GetContinuousStates MASK_fmi2GetEventIndicators
#define MASK_fmi2GetDerivatives (EVENT | CONTINUOUS | TERMINATED | FAILED)
#define MASK_fmi2GetNominalsOfContinuousStates (INSTANTIATED | EVENT | CONTINUOUS | TERMINATED | FAILED)

typedef struct instance {
    const wc_model *m;
    const wc_kernel *k;
    fmi2CallbackFunctions cb;
    char *name;
    char *resources;       /* fmuResourceLocation as the host gave it (a file URI or a path), for the kernel's load */
    const char *standard;  /* "FMI 2.0" or "FMI 3.0", for messages */
    int me;                /* instantiated for Model Exchange: the host integrates the kernel's derivatives */
    /* FMI 3.0's logger (fmi3_wrapper.c), in place of the FMI 2.0 callbacks' one when set */
    void (*log_message)(void *environment, int status, const char *category, const char *message);
    void *environment;
    int logging;           /* fmi2SetDebugLogging: also log OK messages */
    int mode;              /* the FMI state, one bit of enum mode (`state` is the model's) */
    double time;
    double *values;        /* every variable by value reference (Integer, Enumeration, Boolean as doubles) */
    size_t n_in, n_out;    /* the inputs and outputs by value reference, found once (doStep runs through them) */
    size_t *in_vr, *out_vr;
    char **texts;          /* the value of every String variable (instance-owned copies), NULL for the others */
    double *params, *state, *next, *inputs, *outputs;
    double *dx, *z;        /* Model Exchange: the derivatives of the continuous states, the event indicators */
    void *derived;
    char msg[MSG_LEN];
    char escaped[2 * MSG_LEN];
    char kernel_msg[MSG_LEN];
} instance;

/* ---- logging --------------------------------------------------------------------------------------------- */

static const char *category(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Log through the host's logger: errors and discards always, the rest with debug logging on. The host formats
 * the message as printf does (FMI 2.0, 2.1.5), and many a host (a ctypes callback) reads only the format: the
 * message is the format, with '%' doubled, as the Python FMU does it. */
static void report(instance *c, fmi2Status status, const char *fmt, ...) {
    va_list args;
    size_t i, j;
    if ((c->cb.logger == NULL && c->log_message == NULL) || (status == fmi2OK && !c->logging)) {
        return;
    }
    va_start(args, fmt);
    vsnprintf(c->msg, sizeof c->msg, fmt, args);
    va_end(args);
    for (i = j = 0; c->msg[i] != '\0'; ++i) {
        c->escaped[j++] = c->msg[i];
        if (c->msg[i] == '%') {
            c->escaped[j++] = '%';
        }
    }
    c->escaped[j] = '\0';
    if (c->log_message != NULL) { /* FMI 3.0: the message as it is, no format */
        c->log_message(c->environment, (int)status, category(status), c->msg);
        return;
    }
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category(status), c->escaped);
}

/* The names of the states, in bit order, for messages. */
static const char *const state_names[] = {"instantiated", "initialization mode", "step complete", "terminated",
                                          "error", "event mode", "continuous-time mode"};

/* The one entry check of every function on an instance: whether its state is in the function's mask; if not, an
 * fmi2Error is logged naming the function, the state and the states the function is allowed in. */
static int legal(instance *c, const char *function, int mask) {
    char allowed[128] = "";
    size_t bit, used;
    if (c == NULL) {
        return 0;
    }
    if (c->mode & mask) {
        return 1;
    }
    for (bit = 0; bit < sizeof state_names / sizeof *state_names; ++bit) {
        if (mask & (1 << bit)) {
            used = strlen(allowed);
            snprintf(allowed + used, sizeof allowed - used, "%s%s", used ? ", " : "", state_names[bit]);
        }
    }
    for (bit = 0; bit + 1 < sizeof state_names / sizeof *state_names && !(c->mode & (1 << bit)); ++bit) {
    }
    report(c, fmi2Error, "%s '%s': %s is not allowed in the state %s (%s: only in %s)", c->k->name, c->name,
           function, state_names[bit], c->standard, allowed);
    return 0;
}

#define LEGAL(c, function) legal((c), #function, MASK_##function)

/* ---- memory: only through the host's callbacks, only outside doStep ------------------------------------- */

static void *allocate(const fmi2CallbackFunctions *cb, size_t n) {
    return cb->allocateMemory(n == 0 ? 1 : n, 1);
}

static char *copy_text(const fmi2CallbackFunctions *cb, const char *text) {
    size_t n = strlen(text) + 1;
    char *copy = allocate(cb, n);
    if (copy != NULL) {
        memcpy(copy, text, n);
    }
    return copy;
}

static double *doubles(const fmi2CallbackFunctions *cb, size_t n) {
    return allocate(cb, n * sizeof(double));
}

/* Every variable back to its start value (instantiation and reset); 0 if a copy could not be allocated. */
static int load_starts(instance *c) {
    size_t vr;
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        const wc_variable *v = &c->m->variables[vr];
        c->values[vr] = v->start;
        if (v->type == WC_STRING) {
            c->cb.freeMemory(c->texts[vr]);
            c->texts[vr] = copy_text(&c->cb, v->start_text);
            if (c->texts[vr] == NULL) {
                return 0;
            }
        }
    }
    return 1;
}

static void free_instance(instance *c) {
    size_t vr;
    void (*release)(void *) = c->cb.freeMemory;
    if (c->texts != NULL) {
        for (vr = 0; vr < c->m->n_variables; ++vr) {
            release(c->texts[vr]);
        }
    }
    release(c->texts);
    release(c->values);
    release(c->in_vr);
    release(c->out_vr);
    release(c->params);
    release(c->state);
    release(c->next);
    release(c->inputs);
    release(c->outputs);
    release(c->dx);
    release(c->z);
    release(c->derived);
    release(c->name);
    release(c->resources);
    release(c);
}

/* ---- instantiation --------------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

/* Whether every variable's field is within the kernel's struct of its causality (a table and a kernel compiled
 * from different layouts would read and write past them). */
static int fits(const wc_model *m) {
    size_t vr;
    for (vr = 0; vr < m->n_variables; ++vr) {
        const wc_variable *v = &m->variables[vr];
        size_t n = v->causality == WC_PARAMETER ? m->kernel->n_params
                   : v->causality == WC_INPUT   ? m->kernel->n_inputs
                   : v->causality == WC_OUTPUT  ? m->kernel->n_outputs
                   : v->causality == WC_INDICATOR ? m->kernel->n_indicators
                                                : m->kernel->n_continuous;
        if (v->field >= 0 && (size_t)v->field >= n) {
            return 0;
        }
    }
    return 1;
}

/* A new instance of the FMU (me: for Model Exchange), its memory from the host's callbacks; NULL if out of memory.
 * The caller has checked the GUID or token and the table (fits). */
static instance *create(const fmi2CallbackFunctions *functions, const char *name, const char *fmuResourceLocation,
                        int loggingOn, int me, const char *standard) {
    const wc_model *m = &wc_model_of_fmu;
    const wc_kernel *k = m->kernel;
    instance *c = allocate(functions, sizeof *c);
    if (c == NULL) {
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->m = m;
    c->k = k;
    c->cb = *functions;
    c->standard = standard;
    c->me = me;
    c->logging = loggingOn != 0;
    c->name = copy_text(functions, name);
    c->resources = fmuResourceLocation != NULL ? copy_text(functions, fmuResourceLocation) : NULL;
    c->values = doubles(functions, m->n_variables);
    c->in_vr = allocate(functions, k->n_inputs * sizeof(size_t));
    c->out_vr = allocate(functions, k->n_outputs * sizeof(size_t));
    c->texts = allocate(functions, m->n_variables * sizeof(char *));
    c->params = doubles(functions, k->n_params);
    c->state = doubles(functions, k->n_state);
    c->next = doubles(functions, k->n_state);
    c->inputs = doubles(functions, k->n_inputs);
    c->outputs = doubles(functions, k->n_outputs);
    c->dx = doubles(functions, k->n_continuous);
    c->z = doubles(functions, k->n_indicators);
    c->derived = allocate(functions, k->derived_size);
    if (c->texts != NULL) {
        memset(c->texts, 0, m->n_variables * sizeof(char *));
    }
    if (c->in_vr != NULL && c->out_vr != NULL) {
        size_t vr;
        for (vr = 0; vr < m->n_variables; ++vr) {
            if (m->variables[vr].causality == WC_INPUT && c->n_in < k->n_inputs) {
                c->in_vr[c->n_in++] = vr;
            } else if (m->variables[vr].causality == WC_OUTPUT && c->n_out < k->n_outputs) {
                c->out_vr[c->n_out++] = vr;
            }
        }
    }
    if (c->name == NULL || (fmuResourceLocation != NULL && c->resources == NULL) || c->values == NULL || c->in_vr == NULL || c->out_vr == NULL || c->texts == NULL || c->params == NULL || c->state == NULL
        || c->next == NULL || c->inputs == NULL || c->outputs == NULL || c->dx == NULL || c->z == NULL
        || c->derived == NULL || !load_starts(c)) {
        free_instance(c);
        return NULL;
    }
    memset(c->state, 0, k->n_state * sizeof(double));
    c->mode = INSTANTIATED;
    return c;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    const wc_model *m = &wc_model_of_fmu;
    const wc_kernel *k = m->kernel;
    const char *name = instanceName != NULL ? instanceName : "";
    const int me = fmuType == fmi2ModelExchange;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if ((me && k->derivatives == NULL) || fmuGUID == NULL || strcmp(fmuGUID, m->guid) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "%s: this FMU is the native %s, GUID %s, for Co-Simulation%s: not instantiated "
                              "as GUID %s, type %d", k->name, k->name, m->guid,
                              k->derivatives != NULL ? " and Model Exchange" : " only",
                              fmuGUID ? fmuGUID : "(none)", (int)fmuType);
        }
        return NULL;
    }
    if (!fits(m)) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "%s: the variable table does not fit the kernel's structs: rebuild the FMU", k->name);
        }
        return NULL;
    }
    return create(functions, name, fmuResourceLocation, loggingOn != fmi2False, me, "FMI 2.0");
}

void fmi2FreeInstance(fmi2Component component) {
    if (component != NULL) {
        free_instance(component);
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    instance *c = component;
    (void)nCategories;
    (void)categories;
    if (!LEGAL(c, fmi2SetDebugLogging)) {
        return fmi2Error;
    }
    c->logging = loggingOn != fmi2False;
    return fmi2OK;
}

/* ---- initialization: the parameter checks of wcfmi.models.base.Parameters, then the kernel's ------------- */

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    instance *c = component;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!LEGAL(c, fmi2SetupExperiment)) {
        return fmi2Error;
    }
    c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    instance *c = component;
    if (!LEGAL(c, fmi2EnterInitializationMode)) {
        return fmi2Error;
    }
    c->mode = INITIALIZING;
    return fmi2OK;
}

/* The kernel's params from the variables: each parameter checked against its declared range and choices, in
 * value-reference order (the order of the parameter class's fields), worded as Python's ParameterError. */
static int check_parameters(instance *c) {
    char text[40];
    size_t vr, i;
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        const wc_variable *v = &c->m->variables[vr];
        double x = c->values[vr];
        if (v->causality != WC_PARAMETER || v->field < 0) {
            continue;
        }
        if (v->n_choices > 0) { /* an Enumeration: its item's value 1..n; the kernel takes the item's index */
            if (!(x >= 1.0 && x <= (double)v->n_choices)) {
                snprintf(c->kernel_msg, sizeof c->kernel_msg, "%s = %.0f: must be one of", v->where, x);
                for (i = 0; i < v->n_choices; ++i) {
                    size_t used = strlen(c->kernel_msg);
                    snprintf(c->kernel_msg + used, sizeof c->kernel_msg - used, "%s %lu (%s)", i ? "," : "",
                             (unsigned long)(i + 1), v->choices[i]);
                }
                i = strlen(c->kernel_msg);
                snprintf(c->kernel_msg + i, sizeof c->kernel_msg - i, " (%s)", v->note);
                return 0;
            }
            x -= 1.0;
        } else if (!isfinite(x)) {
            snprintf(c->kernel_msg, sizeof c->kernel_msg, "%s = %s %s: must be a finite number (%s)", v->where,
                     wc_py_repr(x, text, sizeof text), v->unit, v->note);
            return 0;
        } else if ((v->has_lo && (v->lo_strict ? !(x > v->lo) : !(x >= v->lo)))
                   || (v->has_hi && (v->hi_strict ? !(x < v->hi) : !(x <= v->hi)))) {
            if (v->type == WC_REAL) {
                wc_py_repr(x, text, sizeof text);
            } else { /* an Integer or Boolean, as Python's repr of an int */
                snprintf(text, sizeof text, "%.0f", x);
            }
            snprintf(c->kernel_msg, sizeof c->kernel_msg, "%s = %s %s: must be %s (%s)", v->where, text, v->unit,
                     v->range, v->note);
            return 0;
        }
        c->params[v->field] = x;
    }
    return c->k->setup(c->params, c->derived, c->kernel_msg, sizeof c->kernel_msg) == WC_OK;
}

/* What the parameters need of the FMU's resources, into the kernel's derived data (its message names the file). */
static int load_resources(instance *c) {
    return c->k->load == NULL
           || c->k->load(c->params, c->derived, c->resources, c->kernel_msg, sizeof c->kernel_msg) == WC_OK;
}

/* The inputs into the kernel's struct; the value reference of the first non-finite one, or n_variables. */
static size_t read_inputs(instance *c) {
    size_t i, bad = c->m->n_variables;
    for (i = 0; i < c->n_in; ++i) {
        const size_t vr = c->in_vr[i];
        const double x = c->values[vr];
        c->inputs[c->m->variables[vr].field] = x;
        if (!isfinite(x) && bad == c->m->n_variables) {
            bad = vr;
        }
    }
    return bad;
}

static void write_outputs(instance *c) {
    size_t i;
    c->k->outputs(c->params, c->derived, c->state, c->outputs);
    for (i = 0; i < c->n_out; ++i) {
        const size_t vr = c->out_vr[i];
        c->values[vr] = c->outputs[c->m->variables[vr].field];
    }
}

/* Model Exchange: the derivatives, event indicators and outputs of the present state, time and inputs, and the
 * values of the state and derivative variables; 0 (the kernel's message in kernel_msg) if the kernel refuses. A
 * non-finite input shows as non-finite derivatives, which the host's solver refuses. */
static int me_refresh(instance *c) {
    size_t vr;
    (void)read_inputs(c);
    if (c->k->derivatives(c->params, c->derived, c->state, c->inputs, c->dx, c->kernel_msg, sizeof c->kernel_msg)
        != WC_OK) {
        return 0;
    }
    c->k->indicators(c->params, c->derived, c->state, c->inputs, c->z);
    write_outputs(c);
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        const wc_variable *v = &c->m->variables[vr];
        if (v->causality == WC_STATE) {
            c->values[vr] = c->state[v->field];
        } else if (v->causality == WC_DERIVATIVE) {
            c->values[vr] = c->dx[v->field];
        } else if (v->causality == WC_INDICATOR) {
            c->values[vr] = c->z[v->field];
        }
    }
    return 1;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    instance *c = component;
    size_t i;
    if (!LEGAL(c, fmi2ExitInitializationMode)) {
        return fmi2Error;
    }
    if (!check_parameters(c)) {
        c->mode = FAILED;
        report(c, fmi2Error, "%s '%s': initialization failed: ParameterError: %s", c->k->name, c->name,
               c->kernel_msg);
        return fmi2Error;
    }
    if (!load_resources(c)) {
        c->mode = FAILED;
        report(c, fmi2Error, "%s '%s': initialization failed: %s", c->k->name, c->name, c->kernel_msg);
        return fmi2Error;
    }
    (void)read_inputs(c); /* a non-finite input shows in the initial state, refused below */
    c->k->init(c->params, c->derived, c->inputs, c->state);
    for (i = 0; i < c->k->n_state; ++i) {
        if (!isfinite(c->state[i])) { /* as the Python model's initial_state refuses it (InputError) */
            char value[40];
            c->mode = FAILED;
            report(c, fmi2Error, "%s '%s': initialization failed: the initial state %s = %s must be finite (the "
                   "inputs set during initialization or the initial-state parameters)", c->k->name, c->name,
                   c->m->state_names[i], wc_py_repr(c->state[i], value, sizeof value));
            return fmi2Error;
        }
    }
    if (c->me && !me_refresh(c)) {
        c->mode = FAILED;
        report(c, fmi2Error, "%s '%s': initialization failed: %s", c->k->name, c->name, c->kernel_msg);
        return fmi2Error;
    }
    write_outputs(c);
    c->mode = c->me ? EVENT : STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    instance *c = component;
    if (!LEGAL(c, fmi2Terminate)) {
        return fmi2Error;
    }
    c->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    instance *c = component;
    if (!LEGAL(c, fmi2Reset)) {
        return fmi2Error;
    }
    c->mode = INSTANTIATED;
    c->time = 0.0;
    memset(c->state, 0, c->k->n_state * sizeof(double));
    if (!load_starts(c)) {
        c->mode = FAILED;
        report(c, fmi2Error, "fmi2Reset: out of memory");
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---- variables ------------------------------------------------------------------------------------------- */

/* Whether every reference is a variable of this type; logs the first that is not. */
static int typed(instance *c, const char *what, const fmi2ValueReference vr[], size_t n, int type) {
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    size_t i;
    for (i = 0; i < n; ++i) {
        if (vr[i] >= c->m->n_variables) {
            report(c, fmi2Error, "%s: value reference %u: no such variable", what, vr[i]);
            return 0;
        }
        if (c->m->variables[vr[i]].type != type) {
            report(c, fmi2Error, "%s: value reference %u (%s) is a %s, not a %s", what, vr[i],
                   c->m->variables[vr[i]].name, names[c->m->variables[vr[i]].type], names[type]);
            return 0;
        }
    }
    return 1;
}

/* Whether every reference may be set now (FMI 2.0, 4.2.4: inputs always, fixed parameters only before
 * initialization ends, outputs never); logs the first that may not. */
static int writable(instance *c, const char *what, const unsigned int vr[], size_t n) {
    size_t i;
    for (i = 0; i < n; ++i) {
        const wc_variable *v = &c->m->variables[vr[i]];
        if (v->causality == WC_OUTPUT) {
            report(c, fmi2Error, "%s: variable %s is an output and cannot be set", what, v->name);
            return 0;
        }
        if (v->causality >= WC_STATE) {
            report(c, fmi2Error, "%s: variable %s is computed (a continuous state, set by SetContinuousStates, "
                   "a derivative, an event indicator or the time)", what, v->name);
            return 0;
        }
        if (v->causality == WC_PARAMETER && !(c->mode & (INSTANTIATED | INITIALIZING))) {
            report(c, fmi2Error, "%s: parameter %s is fixed: it cannot be set after initialization", what,
                   v->name);
            return 0;
        }
    }
    return 1;
}

static int settable(instance *c, const char *what, const fmi2ValueReference vr[], size_t n, int type) {
    return typed(c, what, vr, n, type) && writable(c, what, vr, n);
}

/* The accessors: one body (ACCESSORS) over the type table below, a reader and a writer per FMI type. The values
 * are kept as doubles by value reference: an Integer is exact in one, a Boolean is 1.0 or 0.0, and a String is an
 * instance-owned copy (the host's may not outlive the call); a NaN or infinite input is kept as set, the next step
 * discards it naming it (as the Python FMU does). A writer returns 0 only if out of memory. */

static fmi2Real read_Real(const instance *c, size_t vr) {
    return c->m->variables[vr].causality == WC_INDEPENDENT ? c->time : c->values[vr];
}
static fmi2Integer read_Integer(const instance *c, size_t vr) { return (fmi2Integer)c->values[vr]; }
static fmi2Boolean read_Boolean(const instance *c, size_t vr) { return c->values[vr] != 0.0 ? fmi2True : fmi2False; }
static fmi2String read_String(const instance *c, size_t vr) { return c->texts[vr]; }

static int write_Real(instance *c, size_t vr, fmi2Real x) {
    c->values[vr] = x;
    return 1;
}

static int write_Integer(instance *c, size_t vr, fmi2Integer x) {
    c->values[vr] = (double)x;
    return 1;
}

static int write_Boolean(instance *c, size_t vr, fmi2Boolean x) {
    c->values[vr] = x != fmi2False ? 1.0 : 0.0;
    return 1;
}

static int write_String(instance *c, size_t vr, fmi2String x) {
    char *copy = copy_text(&c->cb, x != NULL ? x : "");
    if (copy == NULL) {
        report(c, fmi2Error, "fmi2SetString: out of memory");
        return 0;
    }
    c->cb.freeMemory(c->texts[vr]);
    c->texts[vr] = copy;
    return 1;
}

/* Model Exchange after initialization: the values of the present state, time and inputs (me_refresh), else an
 * error that puts the instance in FAILED; a Co-Simulation instance's values are those of its last step. */
static int me_current(instance *c) {
    if (!c->me || !(c->mode & (EVENT | CONTINUOUS)) || me_refresh(c)) {
        return 1;
    }
    c->mode = FAILED;
    report(c, fmi2Error, "%s '%s': %s", c->k->name, c->name, c->kernel_msg);
    return 0;
}

/* fmi2Get<T> and fmi2Set<T> of the FMI type T (C type C, wc_type WC): the state, the arguments, every reference's
 * type (a setter: also whether it may be set now), then the reader or writer of T for each. */
#define ACCESSORS(T, C, WC)                                                                                          \
    fmi2Status fmi2Get##T(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, C value[]) {          \
        instance *c = component;                                                                                   \
        size_t i;                                                                                                  \
        if (!LEGAL(c, fmi2Get##T) || (nvr > 0 && (vr == NULL || value == NULL))                                    \
            || !typed(c, "fmi2Get" #T, vr, nvr, WC) || !me_current(c)) {                                            \
            return fmi2Error;                                                                                      \
        }                                                                                                          \
        for (i = 0; i < nvr; ++i) {                                                                                \
            value[i] = read_##T(c, vr[i]);                                                                         \
        }                                                                                                          \
        return fmi2OK;                                                                                             \
    }                                                                                                              \
                                                                                                                   \
    fmi2Status fmi2Set##T(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const C value[]) {    \
        instance *c = component;                                                                                   \
        size_t i;                                                                                                  \
        if (!LEGAL(c, fmi2Set##T) || (nvr > 0 && (vr == NULL || value == NULL))                                    \
            || !settable(c, "fmi2Set" #T, vr, nvr, WC)) {                                                          \
            return fmi2Error;                                                                                      \
        }                                                                                                          \
        for (i = 0; i < nvr; ++i) {                                                                                \
            if (!write_##T(c, vr[i], value[i])) {                                                                  \
                return fmi2Error;                                                                                  \
            }                                                                                                      \
        }                                                                                                          \
        return fmi2OK;                                                                                             \
    }

ACCESSORS(Real, fmi2Real, WC_REAL)
ACCESSORS(Integer, fmi2Integer, WC_INTEGER)
ACCESSORS(Boolean, fmi2Boolean, WC_BOOLEAN)
ACCESSORS(String, fmi2String, WC_STRING)

/* ---- the step: Model.step's contract (models.md, "The step contract") ------------------------------------ */

/* The step h from t as its whole number of nanoseconds when only the rounding of the master's time keeps it off that
 * number (models.base.grid_step): within 1e-9 h (libcosim's t_(k+1) − t_k, one rounding of t) or within the one
 * rounding per step of a summed time, (t + h)² / h · 2⁻⁵², at most 1e-6 h (OMSimulator's clipped last step). */
static double grid_step(double t, double h) {
    const double grid = round(h * 1e9) / 1e9;
    const double summed = (t + h) * (t + h) / h * DBL_EPSILON;
    return fabs(h - grid) <= fmax(1e-9 * h, fmin(1e-6 * h, summed)) ? grid : h;
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    instance *c = component;
    char text[40];
    size_t vr, i;
    int refused;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!LEGAL(c, fmi2DoStep)) {
        return fmi2Error;
    }
    if (!(h > 0.0) || isinf(h)) {
        report(c, fmi2Discard, "%s '%s': step from t = %s s discarded, state kept: step h = %s s must be finite "
               "and > 0 (time cannot go backwards or stand still)", c->k->name, c->name, wc_py_repr(t, text, sizeof text),
               wc_py_repr(h, c->kernel_msg, sizeof c->kernel_msg));
        return fmi2Discard;
    }
    vr = read_inputs(c);
    if (vr < c->m->n_variables) {
        const wc_variable *v = &c->m->variables[vr];
        report(c, fmi2Discard, "%s '%s': step from t = %s s discarded, state kept: input %s = %s %s must be "
               "finite (%s)", c->k->name, c->name, wc_py_repr(t, text, sizeof text), v->name,
               wc_py_repr(c->values[vr], c->kernel_msg, sizeof c->kernel_msg), v->unit, v->note);
        return fmi2Discard;
    }
    memcpy(c->next, c->state, c->k->n_state * sizeof(double));
    refused = c->k->advance_at != NULL
                  ? c->k->advance_at(c->params, c->derived, c->next, c->inputs, t, grid_step(t, h), c->kernel_msg,
                                     sizeof c->kernel_msg)
                  : c->k->advance(c->params, c->derived, c->next, c->inputs, grid_step(t, h), c->kernel_msg,
                                  sizeof c->kernel_msg);
    if (refused == WC_DISCARD) {
        report(c, fmi2Discard, "%s '%s': step from t = %s s discarded, state kept: %s", c->k->name, c->name,
               wc_py_repr(t, text, sizeof text), c->kernel_msg);
        return fmi2Discard;
    }
    if (refused != WC_OK) { /* as the Python FMU's error state after an exception in the model */
        c->mode = FAILED;
        report(c, fmi2Error, "%s '%s': step from t = %s s refused, state kept: %s. The instance refuses every "
               "later step", c->k->name, c->name, wc_py_repr(t, text, sizeof text), c->kernel_msg);
        return fmi2Error;
    }
    for (i = 0; i < c->k->n_state; ++i) {
        if (!isfinite(c->next[i])) {
            char value[40];
            c->mode = FAILED;
            report(c, fmi2Error, "%s '%s': the state became non-finite in the step from t = %s s of h = %s s "
                   "(%s = %s); inputs or step are far outside the model's range. The state is kept; the "
                   "instance refuses every later step", c->k->name, c->name, wc_py_repr(t, text, sizeof text),
                   wc_py_repr(h, c->kernel_msg, sizeof c->kernel_msg), c->m->state_names[i],
                   wc_py_repr(c->next[i], value, sizeof value));
            return fmi2Error;
        }
    }
    memcpy(c->state, c->next, c->k->n_state * sizeof(double));
    write_outputs(c);
    c->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    instance *c = component;
    if (LEGAL(c, fmi2CancelStep)) {
        report(c, fmi2Error, "fmi2CancelStep: doStep is synchronous, nothing to cancel");
    }
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    instance *c = component;
    (void)vr;
    (void)order;
    (void)value;
    if (!LEGAL(c, fmi2SetRealInputDerivatives)) {
        return fmi2Error;
    }
    if (nvr > 0) {
        report(c, fmi2Error, "fmi2SetRealInputDerivatives: the inputs are held over the step "
               "(canInterpolateInputs=false)");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    instance *c = component;
    (void)vr;
    (void)order;
    (void)value;
    if (!LEGAL(c, fmi2GetRealOutputDerivatives)) {
        return fmi2Error;
    }
    if (nvr > 0) {
        report(c, fmi2Error, "fmi2GetRealOutputDerivatives: no output derivatives (maxOutputDerivativeOrder=0)");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return LEGAL((instance *)component, fmi2GetStatus) ? fmi2Discard : fmi2Error; /* doStep is never pending */
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    instance *c = component;
    if (!LEGAL(c, fmi2GetRealStatus)) {
        return fmi2Error;
    }
    if (value == NULL || s != fmi2LastSuccessfulTime) {
        return fmi2Discard;
    }
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return LEGAL((instance *)component, fmi2GetIntegerStatus) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!LEGAL((instance *)component, fmi2GetBooleanStatus)) {
        return fmi2Error;
    }
    if (value == NULL || s != fmi2Terminated) {
        return fmi2Discard;
    }
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return LEGAL((instance *)component, fmi2GetStringStatus) ? fmi2Discard : fmi2Error;
}

/* ---- FMU state: one byte layout for get/set and serialize/deserialize ------------------------------------
 *
 * A saved state is its serialized form: a header (magic, the FMU's GUID, the counts and the total size), then
 * the time, the FMI state (one bit of enum mode), an unused 0, every variable's value and the kernel state as doubles, then each String's
 * length and bytes. A state restores into any instance of the same FMU (the header is checked), also a fresh
 * one: the kernel's params and derived data are rebuilt from the restored parameters. */

#define MAGIC "WCFMIST2" /* 1: the phase as 0..3 and a failure flag */
#define GUID_LEN 40

typedef struct header {
    char magic[8];
    char guid[GUID_LEN];
    unsigned long long size, n_variables, n_state;
} header;

static size_t state_size(const instance *c) {
    size_t vr, n = sizeof(header) + (3 + c->m->n_variables + c->k->n_state) * sizeof(double);
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        if (c->m->variables[vr].type == WC_STRING) {
            n += sizeof(unsigned long long) + strlen(c->texts[vr]);
        }
    }
    return n;
}

static void put(char **at, const void *data, size_t n) {
    memcpy(*at, data, n);
    *at += n;
}

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    instance *c = component;
    header h;
    double flags[3];
    size_t vr, n;
    char *data, *at;
    if (!LEGAL(c, fmi2GetFMUstate) || FMUstate == NULL) {
        return fmi2Error;
    }
    n = state_size(c);
    data = allocate(&c->cb, n);
    if (data == NULL) {
        report(c, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    memset(&h, 0, sizeof h);
    memcpy(h.magic, MAGIC, sizeof h.magic);
    strncpy(h.guid, c->m->guid, GUID_LEN - 1);
    h.size = n;
    h.n_variables = c->m->n_variables;
    h.n_state = c->k->n_state;
    flags[0] = c->time;
    flags[1] = (double)c->mode;
    flags[2] = 0.0; /* unused: once the failure flag, now the state FAILED */
    at = data;
    put(&at, &h, sizeof h);
    put(&at, flags, sizeof flags);
    put(&at, c->values, c->m->n_variables * sizeof(double));
    put(&at, c->state, c->k->n_state * sizeof(double));
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        if (c->m->variables[vr].type == WC_STRING) {
            unsigned long long len = strlen(c->texts[vr]);
            put(&at, &len, sizeof len);
            put(&at, c->texts[vr], (size_t)len);
        }
    }
    c->cb.freeMemory(*FMUstate); /* FMI 2.0, 2.1.8: a state given back is overwritten (its size may differ) */
    *FMUstate = data;
    return fmi2OK;
}

/* Whether data[0, n) is a state of this FMU: the header's magic, GUID, counts and size, and each String's
 * length within the data. */
static int valid_state(instance *c, const char *data, size_t n) {
    header h;
    double mode;
    size_t vr, at;
    if (data == NULL || n < sizeof h + 2 * sizeof mode) {
        report(c, fmi2Error, "FMU state: %u bytes, not a state of this FMU", (unsigned)n);
        return 0;
    }
    memcpy(&h, data, sizeof h);
    if (memcmp(h.magic, MAGIC, sizeof h.magic) != 0 || strncmp(h.guid, c->m->guid, GUID_LEN) != 0
        || h.size != n || h.n_variables != c->m->n_variables || h.n_state != c->k->n_state) {
        report(c, fmi2Error, "FMU state: not a state of the native %s, GUID %s (another FMU, version or a "
               "corrupted copy)", c->k->name, c->m->guid);
        return 0;
    }
    memcpy(&mode, data + sizeof h + sizeof mode, sizeof mode);
    if (mode != INSTANTIATED && mode != INITIALIZING && mode != STEPPING && mode != TERMINATED && mode != FAILED
        && mode != EVENT && mode != CONTINUOUS) {
        report(c, fmi2Error, "FMU state: not a state of the native %s: no FMI state %g", c->k->name, mode);
        return 0;
    }
    at = sizeof h + (3 + c->m->n_variables + c->k->n_state) * sizeof(double);
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        unsigned long long len;
        if (c->m->variables[vr].type != WC_STRING) {
            continue;
        }
        if (at + sizeof len > n) {
            report(c, fmi2Error, "FMU state: truncated");
            return 0;
        }
        memcpy(&len, data + at, sizeof len);
        at += sizeof len;
        if (len > n - at) {
            report(c, fmi2Error, "FMU state: truncated");
            return 0;
        }
        at += (size_t)len;
    }
    return at == n;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate) {
    instance *c = component;
    const char *data = FMUstate;
    header h;
    double flags[3];
    size_t vr, at;
    if (!LEGAL(c, fmi2SetFMUstate)) {
        return fmi2Error;
    }
    if (data == NULL) {
        report(c, fmi2Error, "fmi2SetFMUstate: no state");
        return fmi2Error;
    }
    memcpy(&h, data, sizeof h);
    if (!valid_state(c, data, (size_t)h.size)) {
        return fmi2Error;
    }
    at = sizeof h;
    memcpy(flags, data + at, sizeof flags);
    at += sizeof flags;
    memcpy(c->values, data + at, c->m->n_variables * sizeof(double));
    at += c->m->n_variables * sizeof(double);
    memcpy(c->state, data + at, c->k->n_state * sizeof(double));
    at += c->k->n_state * sizeof(double);
    for (vr = 0; vr < c->m->n_variables; ++vr) {
        unsigned long long len;
        char *copy;
        if (c->m->variables[vr].type != WC_STRING) {
            continue;
        }
        memcpy(&len, data + at, sizeof len);
        at += sizeof len;
        copy = allocate(&c->cb, (size_t)len + 1);
        if (copy == NULL) {
            report(c, fmi2Error, "fmi2SetFMUstate: out of memory");
            return fmi2Error;
        }
        memcpy(copy, data + at, (size_t)len);
        copy[len] = '\0';
        at += (size_t)len;
        c->cb.freeMemory(c->texts[vr]);
        c->texts[vr] = copy;
    }
    c->time = flags[0];
    c->mode = (int)flags[1];
    if ((c->mode & RUNNING) && !(check_parameters(c) && load_resources(c))) {
        c->mode = FAILED;
        report(c, fmi2Error, "fmi2SetFMUstate: the state's parameters are refused: %s", c->kernel_msg);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    instance *c = component;
    if (!LEGAL(c, fmi2FreeFMUstate) || FMUstate == NULL) {
        return fmi2Error;
    }
    c->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size) {
    instance *c = component;
    header h;
    if (!LEGAL(c, fmi2SerializedFMUstateSize) || FMUstate == NULL || size == NULL) {
        return fmi2Error;
    }
    memcpy(&h, FMUstate, sizeof h);
    *size = (size_t)h.size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    instance *c = component;
    header h;
    if (!LEGAL(c, fmi2SerializeFMUstate) || FMUstate == NULL || serializedState == NULL) {
        return fmi2Error;
    }
    memcpy(&h, FMUstate, sizeof h);
    if (size < h.size) {
        report(c, fmi2Error, "fmi2SerializeFMUstate: %u bytes given, the state has %u", (unsigned)size,
               (unsigned)h.size);
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, (size_t)h.size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    instance *c = component;
    char *copy;
    if (!LEGAL(c, fmi2DeSerializeFMUstate) || FMUstate == NULL) {
        return fmi2Error;
    }
    if (!valid_state(c, serializedState, size)) {
        return fmi2Error;
    }
    copy = allocate(&c->cb, size);
    if (copy == NULL) {
        report(c, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(copy, serializedState, size);
    c->cb.freeMemory(*FMUstate);
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    instance *c = component;
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (LEGAL(c, fmi2GetDirectionalDerivative)) {
        report(c, fmi2Error, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    }
    return fmi2Error;
}

/* ---- Model Exchange: the host integrates the kernel's derivatives (FMI 2.0, 3.2) ------------------------------
 *
 * The kernel's continuous states are set and got as one vector, its derivatives and event indicators computed from
 * them, the time and the inputs whenever they are read (me_refresh). Nothing changes at an event: the
 * discontinuities the indicators locate are the signs and wraps of the model's own functions, so the event
 * iteration ends at once, and the model schedules no time event and never asks to terminate. */

/* Whether the instance is for Model Exchange and nx is the kernel's number of continuous states (n_indicators:
 * of event indicators); logs it if not. */
static int counted(instance *c, const char *what, size_t nx, size_t expected) {
    if (!c->me) {
        report(c, fmi2Error, "%s: the instance is for Co-Simulation, not Model Exchange", what);
        return 0;
    }
    if (nx == expected) {
        return 1;
    }
    report(c, fmi2Error, "%s: %u values given, the FMU has %u", what, (unsigned)nx, (unsigned)expected);
    return 0;
}

fmi2Status fmi2EnterEventMode(fmi2Component component) {
    instance *c = component;
    if (!LEGAL(c, fmi2EnterEventMode)) {
        return fmi2Error;
    }
    c->mode = EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo *info) {
    instance *c = component;
    if (!LEGAL(c, fmi2NewDiscreteStates) || info == NULL) {
        return fmi2Error;
    }
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) {
    instance *c = component;
    if (!LEGAL(c, fmi2EnterContinuousTimeMode)) {
        return fmi2Error;
    }
    c->mode = CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    instance *c = component;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!LEGAL(c, fmi2CompletedIntegratorStep) || enterEventMode == NULL || terminateSimulation == NULL) {
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
    instance *c = component;
    if (!LEGAL(c, fmi2SetTime)) {
        return fmi2Error;
    }
    c->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    instance *c = component;
    if (!LEGAL(c, fmi2SetContinuousStates) || !counted(c, "fmi2SetContinuousStates", nx, c->k->n_continuous)
        || (nx > 0 && x == NULL)) {
        return fmi2Error;
    }
    memcpy(c->state, x, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
    instance *c = component;
    if (!LEGAL(c, fmi2GetContinuousStates) || !counted(c, "fmi2GetContinuousStates", nx, c->k->n_continuous)
        || (nx > 0 && x == NULL)) {
        return fmi2Error;
    }
    memcpy(x, c->state, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    instance *c = component;
    size_t i;
    if (!LEGAL(c, fmi2GetNominalsOfContinuousStates)
        || !counted(c, "fmi2GetNominalsOfContinuousStates", nx, c->k->n_continuous) || (nx > 0 && x_nominal == NULL)) {
        return fmi2Error;
    }
    for (i = 0; i < nx; ++i) {
        x_nominal[i] = 1.0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    instance *c = component;
    if (!LEGAL(c, fmi2GetDerivatives) || !counted(c, "fmi2GetDerivatives", nx, c->k->n_continuous)
        || (nx > 0 && derivatives == NULL) || !me_current(c)) {
        return fmi2Error;
    }
    memcpy(derivatives, c->dx, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni) {
    instance *c = component;
    if (!LEGAL(c, fmi2GetEventIndicators) || !counted(c, "fmi2GetEventIndicators", ni, c->k->n_indicators)
        || (ni > 0 && eventIndicators == NULL)) {
        return fmi2Error;
    }
    if (c->mode & (INITIALIZING | TERMINATED | FAILED)) { /* the indicators of the state as it is */
        c->k->indicators(c->params, c->derived, c->state, c->inputs, c->z);
    } else if (!me_current(c)) {
        return fmi2Error;
    }
    memcpy(eventIndicators, c->z, ni * sizeof(double));
    return fmi2OK;
}
