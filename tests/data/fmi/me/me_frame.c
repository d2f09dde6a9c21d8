/* The FMI 2.0 Model Exchange functions over me_frame.h (see there). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "me_frame.h"

static const char *MODEL_GUID = GUID;

#define ANY (INSTANTIATED | INIT_MODE | EVENT_MODE | CONTINUOUS_MODE | TERMINATED | ERROR_STATE)
#define SET_ANY (INSTANTIATED | INIT_MODE | EVENT_MODE | CONTINUOUS_MODE)
#define GET_ANY (INIT_MODE | EVENT_MODE | CONTINUOUS_MODE | TERMINATED | ERROR_STATE)

void frame_log(Instance *m, int status, const char *message) {
    if (m->logging_on || status > fmi2Warning)
        m->callbacks->logger(m->callbacks->componentEnvironment, m->name, (fmi2Status)status, "logAll", "%s",
                             message);
}

static int allowed(fmi2Component c, const char *function, int mask) {
    Instance *m = (Instance *)c;
    char text[512];
    if (m == NULL) return 0;
    if (!(m->mode & mask)) {
        snprintf(text, sizeof text, "Illegal call sequence: %s in mode %d", function, (int)m->mode);
        frame_log(m, fmi2Error, text);
        m->mode = ERROR_STATE;
        return 0;
    }
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    if (!allowed(c, "fmi2SetDebugLogging", ANY)) return fmi2Error;
    ((Instance *)c)->logging_on = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging_on) {
    if (strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    snprintf(m->name, NCHARS, "%s", name);
    m->callbacks = callbacks;
    m->logging_on = logging_on;
    m->mode = INSTANTIATED;
    m->cosimulation = type == fmi2CoSimulation;
    model_start(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    if (!allowed(c, "fmi2SetupExperiment", INSTANTIATED)) return fmi2Error;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!allowed(c, "fmi2EnterInitializationMode", INSTANTIATED)) return fmi2Error;
    ((Instance *)c)->mode = INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2ExitInitializationMode", INIT_MODE)) return fmi2Error;
    model_initialize(m);
    model_derivatives(m);
    m->mode = m->cosimulation ? CONTINUOUS_MODE : EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!allowed(c, "fmi2Terminate", EVENT_MODE | CONTINUOUS_MODE)) return fmi2Error;
    ((Instance *)c)->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2Reset", ANY)) return fmi2Error;
    memset(m->real, 0, sizeof m->real);
    memset(m->integer, 0, sizeof m->integer);
    memset(m->boolean, 0, sizeof m->boolean);
    m->mode = INSTANTIATED;
    m->time = 0.0;
    m->next_event_defined = m->terminate = 0;
    model_start(m);
    return fmi2OK;
}

static int checked(Instance *m, const fmi2ValueReference vr[], size_t n) {
    for (size_t i = 0; i < n; i++)
        if (vr[i] >= NVARS) {
            frame_log(m, fmi2Error, "value reference out of range");
            return 0;
        }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetReal", GET_ANY) || !checked(m, vr, n)) return fmi2Error;
    model_derivatives(m);
    for (size_t i = 0; i < n; i++) value[i] = m->real[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetInteger", GET_ANY) || !checked(m, vr, n)) return fmi2Error;
    for (size_t i = 0; i < n; i++) value[i] = m->integer[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetBoolean", GET_ANY) || !checked(m, vr, n)) return fmi2Error;
    for (size_t i = 0; i < n; i++) value[i] = m->boolean[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetReal", SET_ANY) || !checked(m, vr, n)) return fmi2Error;
    for (size_t i = 0; i < n; i++) m->real[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetInteger", INSTANTIATED | INIT_MODE | EVENT_MODE) || !checked(m, vr, n))
        return fmi2Error;
    for (size_t i = 0; i < n; i++) m->integer[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetBoolean", INSTANTIATED | INIT_MODE | EVENT_MODE) || !checked(m, vr, n))
        return fmi2Error;
    for (size_t i = 0; i < n; i++) m->boolean[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!allowed(c, "fmi2GetFMUstate", GET_ANY)) return fmi2Error;
    Instance *copy = *state != NULL ? (Instance *)*state : malloc(sizeof(Instance));
    if (copy == NULL) return fmi2Error;
    *copy = *(Instance *)c;
    *state = copy;
    return fmi2OK;
}

/* The saved copy into the instance; its own callbacks kept. */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetFMUstate", GET_ANY | INSTANTIATED) || state == NULL) return fmi2Error;
    const fmi2CallbackFunctions *callbacks = m->callbacks;
    *m = *(Instance *)state;
    m->callbacks = callbacks;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    *size = sizeof(Instance);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte s[], size_t size) {
    if (size != sizeof(Instance)) return fmi2Error;
    memcpy(s, state, size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte s[], size_t size, fmi2FMUstate *state) {
    if (size != sizeof(Instance)) return fmi2Error;
    Instance *copy = malloc(sizeof(Instance));
    if (copy == NULL) return fmi2Error;
    memcpy(copy, s, size);
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                        fmi2Real dz[]) {
    return fmi2Error;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (!allowed(c, "fmi2EnterEventMode", EVENT_MODE | CONTINUOUS_MODE)) return fmi2Error;
    ((Instance *)c)->mode = EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2NewDiscreteStates", EVENT_MODE)) return fmi2Error;
    m->next_event_defined = m->needed = 0;
    model_event(m);
    model_derivatives(m);
    info->newDiscreteStatesNeeded = m->needed != 0;
    info->terminateSimulation = m->terminate;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2True;
    info->nextEventTimeDefined = m->next_event_defined;
    info->nextEventTime = m->next_event;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (!allowed(c, "fmi2EnterContinuousTimeMode", EVENT_MODE)) return fmi2Error;
    ((Instance *)c)->mode = CONTINUOUS_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior, fmi2Boolean *enter_event_mode,
                                       fmi2Boolean *terminate) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2CompletedIntegratorStep", CONTINUOUS_MODE)) return fmi2Error;
    *enter_event_mode = model_step_event(m);
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    if (!allowed(c, "fmi2SetTime", EVENT_MODE | CONTINUOUS_MODE)) return fmi2Error;
    ((Instance *)c)->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2SetContinuousStates", CONTINUOUS_MODE) || nx != (size_t)NX) return fmi2Error;
    for (int i = 0; i < NX; i++) m->real[X_VR[i]] = x[i];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetDerivatives", GET_ANY) || nx != (size_t)NX) return fmi2Error;
    model_derivatives(m);
    for (int i = 0; i < NX; i++) dx[i] = m->real[DX_VR[i]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetEventIndicators", GET_ANY) || nz != (size_t)NZ) return fmi2Error;
    model_indicators(m, z);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi2GetContinuousStates", GET_ANY) || nx != (size_t)NX) return fmi2Error;
    for (int i = 0; i < NX; i++) x[i] = m->real[X_VR[i]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominal[], size_t nx) {
    if (!allowed(c, "fmi2GetNominalsOfContinuousStates", GET_ANY) || nx != (size_t)NX) return fmi2Error;
    for (int i = 0; i < NX; i++) nominal[i] = NOMINALS[i];
    return fmi2OK;
}

/* Co-simulation: one explicit Euler step, then the event iteration if an event is due at its end. */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *m = (Instance *)c;
    double before[NVARS], after[NVARS];
    int crossed = 0;
    if (!allowed(c, "fmi2DoStep", CONTINUOUS_MODE) || !m->cosimulation || m->terminate) return fmi2Error;
    model_indicators(m, before);
    model_derivatives(m);
    for (int i = 0; i < NX; i++) m->real[X_VR[i]] += h * m->real[DX_VR[i]];
    m->time = t + h;
    model_indicators(m, after);
    for (int i = 0; i < NZ; i++) crossed |= (before[i] < 0 && after[i] >= 0) || (before[i] > 0 && after[i] <= 0);
    if (crossed || model_step_event(m) || (m->next_event_defined && m->time >= m->next_event - 1e-12)) {
        do {
            m->next_event_defined = m->needed = 0;
            model_event(m);
        } while (m->needed && !m->terminate);
    }
    model_derivatives(m);
    return m->terminate ? fmi2Discard : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Instance *)c)->terminate;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return fmi2Error;
}
