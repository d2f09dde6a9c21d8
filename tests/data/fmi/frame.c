/* The FMI 2.0 co-simulation functions over frame.h (see there). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"

#define ANY_INITIALIZED (STEP_COMPLETE | STEP_FAILED)
#define MASK_SET (INSTANTIATED | INIT_MODE | STEP_COMPLETE)
#define MASK_GET (INIT_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
#define MASK_FREE (INSTANTIATED | INIT_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)

static void trace(const char *instance, const char *text) {
    const char *path = getenv("TINYFMU_TRACE");
    if (path == NULL) return;
    FILE *file = fopen(path, "a");
    if (file == NULL) return;
    fprintf(file, "%s %s\n", instance, text);
    fclose(file);
}

void frame_log(Instance *m, fmi2Status status, const char *message) {
    if (m->logging_on || status > fmi2Warning)
        m->callbacks->logger(m->callbacks->componentEnvironment, m->name, status, "logAll", "%s", message);
}

/* Whether the call is legal in the instance's state; logs and traces it either way. */
static int allowed(fmi2Component c, const char *function, int mask) {
    Instance *m = (Instance *)c;
    char text[512];
    if (m == NULL) return 0;
    if (!(m->state & mask)) {
        snprintf(text, sizeof text, "Illegal call sequence: %s in state %d", function, (int)m->state);
        trace(m->name, text);
        if (m->state != FATAL_STATE) frame_log(m, fmi2Error, text);
        return 0;
    }
    trace(m->name, function);
    return 1;
}

static fmi2Status failed(Instance *m, fmi2Status status) {
    if (status == fmi2Error) m->state = ERROR_STATE;
    if (status == fmi2Fatal) m->state = FATAL_STATE;
    return status;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    if (!allowed(c, "fmi2SetDebugLogging", MASK_FREE)) return fmi2Error;
    ((Instance *)c)->logging_on = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging_on) {
    if (type != fmi2CoSimulation || strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    strncpy(m->name, name, NCHARS - 1);
    m->callbacks = callbacks;
    m->logging_on = logging_on;
    m->state = INSTANTIATED;
    model_start(m);
    trace(m->name, "fmi2Instantiate");
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    if (allowed(c, "fmi2FreeInstance", MASK_FREE)) free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    if (!allowed(c, "fmi2SetupExperiment", INSTANTIATED)) return fmi2Error;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!allowed(c, "fmi2EnterInitializationMode", INSTANTIATED)) return fmi2Error;
    ((Instance *)c)->state = INIT_MODE;
    model_calculate((Instance *)c);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (!allowed(c, "fmi2ExitInitializationMode", INIT_MODE)) return fmi2Error;
    ((Instance *)c)->state = STEP_COMPLETE;
    model_calculate((Instance *)c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!allowed(c, "fmi2Terminate", ANY_INITIALIZED)) return fmi2Error;
    ((Instance *)c)->state = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!allowed(c, "fmi2Reset", MASK_FREE)) return fmi2Error;
    Instance *m = (Instance *)c;
    m->state = INSTANTIATED;
    m->steps = m->terminated = 0;
    model_start(m);
    return fmi2OK;
}

#define BOUNDS(n) for (size_t k = 0; k < n; k++) if (vr[k] >= NVARS) return failed(m, fmi2Error)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetReal", MASK_GET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) value[k] = m->real[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetInteger", MASK_GET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) value[k] = m->integer[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetBoolean", MASK_GET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) value[k] = m->boolean[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetString", MASK_GET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) value[k] = m->string[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetReal", MASK_SET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) m->real[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetInteger", MASK_SET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) m->integer[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetBoolean", MASK_SET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) m->boolean[vr[k]] = value[k] != fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetString", MASK_SET)) return fmi2Error;
    BOUNDS(n);
    for (size_t k = 0; k < n; k++) {
        strncpy(m->string[vr[k]], value[k], NCHARS - 1);
        m->string[vr[k]][NCHARS - 1] = '\0';
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2DoStep", STEP_COMPLETE)) return fmi2Error;
    fmi2Status status = model_step(m, t, h);
    if (status == fmi2Discard) m->state = STEP_FAILED;
    return failed(m, status);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    if (!allowed(c, "fmi2GetStatus", MASK_GET)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!allowed(c, "fmi2GetRealStatus", STEP_COMPLETE | STEP_FAILED)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    if (!allowed(c, "fmi2GetIntegerStatus", MASK_GET)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!allowed(c, "fmi2GetBooleanStatus", STEP_COMPLETE | STEP_FAILED)) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Instance *)c)->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    if (!allowed(c, "fmi2GetStringStatus", MASK_GET)) return fmi2Error;
    return fmi2Discard;
}

/* Not supported (the model descriptions say so): an error without a change of state. */
static fmi2Status unsupported(fmi2Component c, const char *function) {
    if (c != NULL) frame_log((Instance *)c, fmi2Error, function);
    return fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
