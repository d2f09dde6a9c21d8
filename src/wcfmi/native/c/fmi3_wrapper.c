/* The FMI 3.0 interface of every native wcfmi FMU: Co-Simulation, and Model Exchange where the kernel is continuous.
 *
 * It is the FMI 2.0 wrapper's instance with FMI 3.0's entry points: fmi2_wrapper.c is included (one translation
 * unit), so that every check, message, step and saved state is the FMI 2.0 FMU's, to the bit, and each fmi3
 * function only maps its arguments. Each one first checks the instance's state against its own mask (the same
 * state machine, FMI 3.0's names: step mode is STEPPING), then calls the FMI 2.0 body, whose own check then
 * holds. The FMI 2.0 functions stay exported beside them (one binary serves both standards). FMI 3.0's types map
 * to the variable table's: Float64 to Real, Int32 to Integer, Int64 to an Enumeration (FMI 3.0, 2.4.7.7), Boolean
 * and String as they are; there are no other types, no clocks, no event mode in Co-Simulation, no early return,
 * no structural parameters and no scheduled execution: those functions return fmi3Error with a message. Memory
 * comes from calloc and free (FMI 3.0 has no allocator callbacks); the resource path is a plain path, which the
 * kernels' load takes as the FMI 2.0 URI.
 */
#include "fmi2_wrapper.c"

#include "fmi3Functions.h"

/* The host's logger and its environment (FMI 3.0 passes them apart, not in a callback struct). */
typedef struct host3 {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
} host3;

static void log3(void *environment, int status, const char *category, const char *message) {
    const host3 *h = environment;
    h->log(h->environment, (fmi3Status)status, category, message);
}

#define MASK_fmi3SetDebugLogging ANY_STATE
#define MASK_fmi3EnterInitializationMode INSTANTIATED
#define MASK_fmi3ExitInitializationMode INITIALIZING
#define MASK_fmi3EnterEventMode (EVENT | CONTINUOUS)
#define MASK_fmi3Terminate RUNNING
#define MASK_fmi3Reset ANY_STATE
#define MASK_fmi3Get (INITIALIZING | RUNNING | TERMINATED | FAILED)
#define MASK_fmi3Set (INSTANTIATED | INITIALIZING | RUNNING)
#define MASK_fmi3DoStep STEPPING
#define MASK_fmi3EnterStepMode EVENT
#define MASK_fmi3UpdateDiscreteStates EVENT
#define MASK_fmi3EvaluateDiscreteStates (EVENT | CONTINUOUS)
#define MASK_fmi3EnterContinuousTimeMode EVENT
#define MASK_fmi3CompletedIntegratorStep CONTINUOUS
#define MASK_fmi3SetTime (EVENT | CONTINUOUS)
#define MASK_fmi3SetContinuousStates CONTINUOUS
#define MASK_fmi3GetContinuousStateDerivatives (EVENT | CONTINUOUS | TERMINATED | FAILED)
#define MASK_fmi3GetEventIndicators (INITIALIZING | EVENT | CONTINUOUS | TERMINATED | FAILED)
#define MASK_fmi3GetContinuousStates MASK_fmi3GetEventIndicators
#define MASK_fmi3GetNominalsOfContinuousStates (INSTANTIATED | EVENT | CONTINUOUS | TERMINATED | FAILED)

#define LEGAL3(c, function, mask) legal((c), #function, (mask))

/* ---- instantiation --------------------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

static const fmi2CallbackFunctions heap = {NULL, calloc, free, NULL, NULL};

/* A new instance for Co-Simulation or Model Exchange (me), after the token and table checks; NULL if refused. */
static instance *instantiate3(fmi3String instanceName, fmi3String token, fmi3String resourcePath, fmi3Boolean loggingOn,
                              int me, fmi3InstanceEnvironment environment, fmi3LogMessageCallback logMessage,
                              const char *refused) {
    const wc_model *m = &wc_model_of_fmu;
    const wc_kernel *k = m->kernel;
    const char *name = instanceName != NULL ? instanceName : "";
    char text[MSG_LEN];
    host3 *h;
    instance *c;
    if (refused == NULL && (token == NULL || strcmp(token, m->guid) != 0)) {
        snprintf(text, sizeof text, "%s: this FMU is the native %s, instantiation token %s: not instantiated as "
                 "token %s", k->name, k->name, m->guid, token ? token : "(none)");
        refused = text;
    } else if (refused == NULL && me && k->derivatives == NULL) {
        snprintf(text, sizeof text, "%s: the native %s is for Co-Simulation only (its model is not continuous)",
                 k->name, k->name);
        refused = text;
    } else if (refused == NULL && !fits(m)) {
        snprintf(text, sizeof text, "%s: the variable table does not fit the kernel's structs: rebuild the FMU",
                 k->name);
        refused = text;
    }
    if (refused != NULL) {
        if (logMessage != NULL) {
            logMessage(environment, fmi3Error, "logStatusError", refused);
        }
        return NULL;
    }
    h = calloc(1, sizeof *h);
    c = h != NULL ? create(&heap, name, resourcePath, loggingOn, me, "FMI 3.0") : NULL;
    if (c == NULL) {
        free(h);
        return NULL;
    }
    h->log = logMessage;
    h->environment = environment;
    c->environment = h;
    c->log_message = logMessage != NULL ? log3 : NULL;
    return c;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible;
    (void)earlyReturnAllowed; /* the FMU never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate3(instanceName, instantiationToken, resourcePath, loggingOn, 0, instanceEnvironment,
                        logMessage,
                        eventModeUsed ? "the native FMU has no event mode in Co-Simulation (hasEventMode=false)"
                        : nRequiredIntermediateVariables > 0 ? "the native FMU has no intermediate variables"
                                                             : NULL);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate3(instanceName, instantiationToken, resourcePath, loggingOn, 1, instanceEnvironment,
                        logMessage, NULL);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)visible;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    return instantiate3(instanceName, instantiationToken, resourcePath, loggingOn, 0, instanceEnvironment,
                        logMessage, "the native FMU has no scheduled execution");
}

void fmi3FreeInstance(fmi3Instance instance3) {
    instance *c = instance3;
    if (c != NULL) {
        free(c->environment);
        free_instance(c);
    }
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance3, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    instance *c = instance3;
    (void)nCategories;
    (void)categories;
    if (!LEGAL3(c, fmi3SetDebugLogging, MASK_fmi3SetDebugLogging)) {
        return fmi3Error;
    }
    c->logging = loggingOn;
    return fmi3OK;
}

/* ---- initialization, termination, reset: the FMI 2.0 bodies ---------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance3, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    instance *c = instance3;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!LEGAL3(c, fmi3EnterInitializationMode, MASK_fmi3EnterInitializationMode)) {
        return fmi3Error;
    }
    c->time = startTime;
    c->mode = INITIALIZING;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance3) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3ExitInitializationMode, MASK_fmi3ExitInitializationMode)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2ExitInitializationMode(c); /* to step mode (Co-Simulation) or event mode (ME) */
}

fmi3Status fmi3Terminate(fmi3Instance instance3) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3Terminate, MASK_fmi3Terminate)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2Terminate(c);
}

fmi3Status fmi3Reset(fmi3Instance instance3) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3Reset, MASK_fmi3Reset)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2Reset(c);
}

/* No structural parameters, so no configuration mode. */
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance3) {
    instance *c = instance3;
    if (LEGAL3(c, fmi3EnterConfigurationMode, ANY_STATE)) {
        report(c, fmi2Error, "fmi3EnterConfigurationMode: the native FMU has no structural parameters");
    }
    return fmi3Error;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance3) { return fmi3EnterConfigurationMode(instance3); }

/* ---- variables: FMI 3.0's types over the table's ---------------------------------------------------------- */

/* Whether every reference is a variable of the FMI 3.0 type `name` (table type `type`, an Enumeration or not), and
 * as many values as references (scalars only); logs the first mismatch. type -1: a type the FMU has none of. */
static int typed3(instance *c, const char *what, const fmi3ValueReference vr[], size_t n, size_t n_values, int type,
                  int enumeration, const char *name) {
    size_t i;
    if (n > 0 && vr == NULL) {
        return 0;
    }
    if (n_values != n) {
        report(c, fmi2Error, "%s: %u values for %u value references (the variables are scalars)", what,
               (unsigned)n_values, (unsigned)n);
        return 0;
    }
    for (i = 0; i < n; ++i) {
        const wc_variable *v = vr[i] < c->m->n_variables ? &c->m->variables[vr[i]] : NULL;
        if (v == NULL) {
            report(c, fmi2Error, "%s: value reference %u: no such variable", what, vr[i]);
            return 0;
        }
        if (v->type != type || (v->n_choices > 0) != enumeration) {
            report(c, fmi2Error, "%s: value reference %u (%s) is not a%s %s", what, vr[i], v->name,
                   name[0] == 'I' ? "n" : "", name);
            return 0;
        }
    }
    return 1;
}

static fmi3Float64 read3_Float64(const instance *c, size_t vr) { return read_Real(c, vr); }
static fmi3Int32 read3_Int32(const instance *c, size_t vr) { return (fmi3Int32)c->values[vr]; }
static fmi3Int64 read3_Int64(const instance *c, size_t vr) { return (fmi3Int64)c->values[vr]; }
static fmi3Boolean read3_Boolean(const instance *c, size_t vr) { return c->values[vr] != 0.0; }
static fmi3String read3_String(const instance *c, size_t vr) { return c->texts[vr]; }

static int write3_Float64(instance *c, size_t vr, fmi3Float64 x) { return write_Real(c, vr, x); }
static int write3_Int32(instance *c, size_t vr, fmi3Int32 x) { return write_Integer(c, vr, x); }
static int write3_Int64(instance *c, size_t vr, fmi3Int64 x) {
    c->values[vr] = (double)x;
    return 1;
}
static int write3_Boolean(instance *c, size_t vr, fmi3Boolean x) { return write_Boolean(c, vr, x ? fmi2True : fmi2False); }
static int write3_String(instance *c, size_t vr, fmi3String x) { return write_String(c, vr, x); }

/* fmi3Get<T> and fmi3Set<T> of a type the table has (C type C, table type WC, an Enumeration or not). */
#define ACCESSORS3(T, C, WC, ENUMERATION)                                                                            \
    fmi3Status fmi3Get##T(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, C value[],             \
                          size_t nValues) {                                                                        \
        instance *c = instance3;                                                                                   \
        size_t i;                                                                                                  \
        if (!LEGAL3(c, fmi3Get##T, MASK_fmi3Get) || (nvr > 0 && value == NULL)                                     \
            || !typed3(c, "fmi3Get" #T, vr, nvr, nValues, WC, ENUMERATION, #T) || !me_current(c)) {                \
            return fmi3Error;                                                                                      \
        }                                                                                                          \
        for (i = 0; i < nvr; ++i) {                                                                                \
            value[i] = read3_##T(c, vr[i]);                                                                        \
        }                                                                                                          \
        return fmi3OK;                                                                                             \
    }                                                                                                              \
                                                                                                                   \
    fmi3Status fmi3Set##T(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, const C value[],       \
                          size_t nValues) {                                                                        \
        instance *c = instance3;                                                                                   \
        size_t i;                                                                                                  \
        if (!LEGAL3(c, fmi3Set##T, MASK_fmi3Set) || (nvr > 0 && value == NULL)                                     \
            || !typed3(c, "fmi3Set" #T, vr, nvr, nValues, WC, ENUMERATION, #T)                                     \
            || !writable(c, "fmi3Set" #T, vr, nvr)) {                                                              \
            return fmi3Error;                                                                                      \
        }                                                                                                          \
        for (i = 0; i < nvr; ++i) {                                                                                \
            if (!write3_##T(c, vr[i], value[i])) {                                                                 \
                return fmi3Error;                                                                                  \
            }                                                                                                      \
        }                                                                                                          \
        return fmi3OK;                                                                                             \
    }

ACCESSORS3(Float64, fmi3Float64, WC_REAL, 0)
ACCESSORS3(Int32, fmi3Int32, WC_INTEGER, 0)
ACCESSORS3(Int64, fmi3Int64, WC_INTEGER, 1)
ACCESSORS3(Boolean, fmi3Boolean, WC_BOOLEAN, 0)
ACCESSORS3(String, fmi3String, WC_STRING, 0)

/* The types the FMU has no variable of: any reference is an error naming it. */
#define NONE3(T, C)                                                                                                  \
    fmi3Status fmi3Get##T(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, C value[],             \
                          size_t nValues) {                                                                        \
        instance *c = instance3;                                                                                   \
        (void)value;                                                                                               \
        return LEGAL3(c, fmi3Get##T, MASK_fmi3Get) && typed3(c, "fmi3Get" #T, vr, nvr, nValues, -1, 0, #T)         \
                   ? fmi3OK : fmi3Error;                                                                           \
    }                                                                                                              \
                                                                                                                   \
    fmi3Status fmi3Set##T(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, const C value[],       \
                          size_t nValues) {                                                                        \
        instance *c = instance3;                                                                                   \
        (void)value;                                                                                               \
        return LEGAL3(c, fmi3Set##T, MASK_fmi3Set) && typed3(c, "fmi3Set" #T, vr, nvr, nValues, -1, 0, #T)         \
                   ? fmi3OK : fmi3Error;                                                                           \
    }

NONE3(Float32, fmi3Float32)
NONE3(Int8, fmi3Int8)
NONE3(UInt8, fmi3UInt8)
NONE3(Int16, fmi3Int16)
NONE3(UInt16, fmi3UInt16)
NONE3(UInt32, fmi3UInt32)
NONE3(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary value[], size_t nValues) {
    instance *c = instance3;
    (void)valueSizes;
    (void)value;
    return LEGAL3(c, fmi3GetBinary, MASK_fmi3Get) && typed3(c, "fmi3GetBinary", vr, nvr, nValues, -1, 0, "Binary")
               ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary value[], size_t nValues) {
    instance *c = instance3;
    (void)valueSizes;
    (void)value;
    return LEGAL3(c, fmi3SetBinary, MASK_fmi3Set) && typed3(c, "fmi3SetBinary", vr, nvr, nValues, -1, 0, "Binary")
               ? fmi3OK : fmi3Error;
}

/* ---- what the FMU does not have: clocks, dependencies, partial and output derivatives, partitions --------- */

static fmi3Status none3(fmi3Instance instance3, const char *what) {
    instance *c = instance3;
    if (c != NULL) {
        report(c, fmi2Error, "%s: not provided by the native FMU", what);
    }
    return fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return none3(instance3, "fmi3GetClock (no clocks)");
}

fmi3Status fmi3SetClock(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return none3(instance3, "fmi3SetClock (no clocks)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return none3(instance3, "fmi3GetIntervalDecimal (no clocks)");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return none3(instance3, "fmi3GetIntervalFraction (no clocks)");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return none3(instance3, "fmi3GetShiftDecimal (no clocks)");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return none3(instance3, "fmi3GetShiftFraction (no clocks)");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return none3(instance3, "fmi3SetIntervalDecimal (no clocks)");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return none3(instance3, "fmi3SetIntervalFraction (no clocks)");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return none3(instance3, "fmi3SetShiftDecimal (no clocks)");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return none3(instance3, "fmi3SetShiftFraction (no clocks)");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance3, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return none3(instance3, "fmi3ActivateModelPartition (no scheduled execution)");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance3, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return none3(instance3, "fmi3GetNumberOfVariableDependencies (the model description's ModelStructure has them)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance3, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return none3(instance3, "fmi3GetVariableDependencies (the model description's ModelStructure has them)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance3, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return none3(instance3, "fmi3GetDirectionalDerivative (providesDirectionalDerivatives=false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance3, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return none3(instance3, "fmi3GetAdjointDerivative (providesAdjointDerivatives=false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance3, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)orders, (void)values, (void)nValues;
    return nvr == 0 ? fmi3OK : none3(instance3, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder=0)");
}

/* ---- FMU state: the FMI 2.0 one ------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance3, fmi3FMUState *state) {
    return (fmi3Status)fmi2GetFMUstate(instance3, state);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance3, fmi3FMUState state) {
    return (fmi3Status)fmi2SetFMUstate(instance3, state);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance3, fmi3FMUState *state) {
    return (fmi3Status)fmi2FreeFMUstate(instance3, state);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance3, fmi3FMUState state, size_t *size) {
    return (fmi3Status)fmi2SerializedFMUstateSize(instance3, state, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance3, fmi3FMUState state, fmi3Byte serialized[], size_t size) {
    return (fmi3Status)fmi2SerializeFMUstate(instance3, state, (fmi2Byte *)serialized, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance3, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *state) {
    return (fmi3Status)fmi2DeSerializeFMUstate(instance3, (const fmi2Byte *)serialized, size, state);
}

/* ---- Co-Simulation: the FMI 2.0 step --------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance3) {
    instance *c = instance3;
    if (LEGAL3(c, fmi3EnterStepMode, MASK_fmi3EnterStepMode)) {
        report(c, fmi2Error, "fmi3EnterStepMode: only for Co-Simulation in event mode, which the native FMU has not");
    }
    return fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance3, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    instance *c = instance3;
    fmi3Status status;
    if (!LEGAL3(c, fmi3DoStep, MASK_fmi3DoStep)) {
        return fmi3Error;
    }
    status = (fmi3Status)fmi2DoStep(c, currentCommunicationPoint, communicationStepSize,
                                    noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (eventHandlingNeeded != NULL) {
        *eventHandlingNeeded = fmi3False;
    }
    if (terminateSimulation != NULL) {
        *terminateSimulation = fmi3False;
    }
    if (earlyReturn != NULL) {
        *earlyReturn = fmi3False;
    }
    if (lastSuccessfulTime != NULL) {
        *lastSuccessfulTime = c->time;
    }
    return status;
}

/* ---- Model Exchange: the FMI 2.0 instance's states, derivatives and indicators ------------------------------ */

fmi3Status fmi3EnterEventMode(fmi3Instance instance3) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3EnterEventMode, MASK_fmi3EnterEventMode)) {
        return fmi3Error;
    }
    c->mode = EVENT;
    return fmi3OK;
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance3) {
    instance *c = instance3;
    return LEGAL3(c, fmi3EvaluateDiscreteStates, MASK_fmi3EvaluateDiscreteStates) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance3, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    instance *c = instance3;
    fmi2EventInfo info;
    if (!LEGAL3(c, fmi3UpdateDiscreteStates, MASK_fmi3UpdateDiscreteStates)
        || fmi2NewDiscreteStates(c, &info) != fmi2OK) {
        return fmi3Error;
    }
    if (discreteStatesNeedUpdate != NULL) {
        *discreteStatesNeedUpdate = info.newDiscreteStatesNeeded != fmi2False;
    }
    if (terminateSimulation != NULL) {
        *terminateSimulation = info.terminateSimulation != fmi2False;
    }
    if (nominalsOfContinuousStatesChanged != NULL) {
        *nominalsOfContinuousStatesChanged = info.nominalsOfContinuousStatesChanged != fmi2False;
    }
    if (valuesOfContinuousStatesChanged != NULL) {
        *valuesOfContinuousStatesChanged = info.valuesOfContinuousStatesChanged != fmi2False;
    }
    if (nextEventTimeDefined != NULL) {
        *nextEventTimeDefined = info.nextEventTimeDefined != fmi2False;
    }
    if (nextEventTime != NULL) {
        *nextEventTime = info.nextEventTime;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance3) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3EnterContinuousTimeMode, MASK_fmi3EnterContinuousTimeMode)) {
        return fmi3Error;
    }
    c->mode = CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance3, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    instance *c = instance3;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!LEGAL3(c, fmi3CompletedIntegratorStep, MASK_fmi3CompletedIntegratorStep) || enterEventMode == NULL
        || terminateSimulation == NULL) {
        return fmi3Error;
    }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance3, fmi3Float64 time) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3SetTime, MASK_fmi3SetTime)) {
        return fmi3Error;
    }
    c->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance3, const fmi3Float64 x[], size_t nx) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3SetContinuousStates, MASK_fmi3SetContinuousStates)
        || !counted(c, "fmi3SetContinuousStates", nx, c->k->n_continuous) || (nx > 0 && x == NULL)) {
        return fmi3Error;
    }
    memcpy(c->state, x, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance3, fmi3Float64 x[], size_t nx) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetContinuousStates, MASK_fmi3GetContinuousStates)
        || !counted(c, "fmi3GetContinuousStates", nx, c->k->n_continuous) || (nx > 0 && x == NULL)) {
        return fmi3Error;
    }
    memcpy(x, c->state, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance3, fmi3Float64 nominals[], size_t nx) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetNominalsOfContinuousStates, MASK_fmi3GetNominalsOfContinuousStates)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2GetNominalsOfContinuousStates(c, nominals, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance3, fmi3Float64 derivatives[], size_t nx) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetContinuousStateDerivatives, MASK_fmi3GetContinuousStateDerivatives)
        || !counted(c, "fmi3GetContinuousStateDerivatives", nx, c->k->n_continuous) || (nx > 0 && derivatives == NULL)
        || !me_current(c)) {
        return fmi3Error;
    }
    memcpy(derivatives, c->dx, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance3, fmi3Float64 eventIndicators[], size_t ni) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetEventIndicators, MASK_fmi3GetEventIndicators)) {
        return fmi3Error;
    }
    return (fmi3Status)fmi2GetEventIndicators(c, eventIndicators, ni);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance3, size_t *n) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetNumberOfEventIndicators, ANY_STATE) || n == NULL) {
        return fmi3Error;
    }
    *n = c->k->n_indicators;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance3, size_t *n) {
    instance *c = instance3;
    if (!LEGAL3(c, fmi3GetNumberOfContinuousStates, ANY_STATE) || n == NULL) {
        return fmi3Error;
    }
    *n = c->k->n_continuous;
    return fmi3OK;
}
