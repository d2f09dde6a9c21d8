/* The FMI 3.0 Model Exchange functions over me_frame.h (compiled with -DFMI3; see there). Value references:
 * 0-99 Float64 (real[]), 100-199 Int32 (integer[]), 200-299 Boolean (boolean[]), 300-399 Binary (binary[]);
 * a Float64 or Int32 array holds model_size(vr) consecutive slots from its own. The independent variable, time,
 * is Float64 TIME_VR.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "me_frame.h"

#define ANY (INSTANTIATED | INIT_MODE | EVENT_MODE | CONTINUOUS_MODE | TERMINATED | ERROR_STATE)
#define SET_ANY (INSTANTIATED | INIT_MODE | EVENT_MODE | CONTINUOUS_MODE)
#define GET_ANY (INIT_MODE | EVENT_MODE | CONTINUOUS_MODE | TERMINATED | ERROR_STATE)

static const char *MODEL_GUID = GUID;
#define TIME_VR (NVARS - 1)

void frame_log(Instance *m, int status, const char *message) {
    if (m->log != NULL && (m->logging_on || status > fmi3Warning))
        m->log(m->environment, (fmi3Status)status, "logAll", message);
}

static int allowed(fmi3Instance c, const char *function, int mask) {
    Instance *m = (Instance *)c;
    char text[512];
    if (m == NULL) return 0;
    if (!(m->mode & mask)) {
        snprintf(text, sizeof text, "Illegal call sequence: %s in mode %d", function, (int)m->mode);
        frame_log(m, fmi3Error, text);
        m->mode = ERROR_STATE;
        return 0;
    }
    return 1;
}

/* The index in the array of the type starting at value reference base, or -1 (logged). */
static int slot(Instance *m, fmi3ValueReference vr, unsigned base) {
    if (vr < base || vr >= base + NVARS) {
        frame_log(m, fmi3Error, "value reference out of range for the type");
        return -1;
    }
    return (int)(vr - base);
}

__attribute__((weak)) int model_size(unsigned vr) { return 1; }

/* The slots of the n value references vr[] (arrays spread over theirs) into at[]; -1 (logged) if a value
 * reference is out of range or the values are not nv. */
static int slots(Instance *m, const fmi3ValueReference vr[], size_t n, unsigned base, size_t nv, int at[]) {
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        int k = slot(m, vr[i], base), size = model_size(vr[i]);
        if (k < 0) return -1;
        for (int e = 0; e < size; e++, j++) {
            if (j >= nv || j >= NVARS || k + e >= NVARS) break;
            at[j] = k + e;
        }
    }
    if (j != nv || nv > NVARS) {
        frame_log(m, fmi3Error, "the number of values is not that of the value references' variables");
        return -1;
    }
    return 0;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    if (!allowed(c, "fmi3SetDebugLogging", ANY)) return fmi3Error;
    ((Instance *)c)->logging_on = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging_on,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    if (strcmp(token, MODEL_GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    snprintf(m->name, NCHARS, "%s", name);
    m->log = log;
    m->environment = environment;
    m->logging_on = logging_on;
    m->mode = INSTANTIATED;
    model_start(m);
    return m;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3EnterInitializationMode", INSTANTIATED)) return fmi3Error;
    m->time = start;
    m->mode = INIT_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3ExitInitializationMode", INIT_MODE)) return fmi3Error;
    model_initialize(m);
    model_derivatives(m);
    m->mode = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    if (!allowed(c, "fmi3EnterEventMode", EVENT_MODE | CONTINUOUS_MODE)) return fmi3Error;
    ((Instance *)c)->mode = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    if (!allowed(c, "fmi3Terminate", EVENT_MODE | CONTINUOUS_MODE)) return fmi3Error;
    ((Instance *)c)->mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3Reset", ANY)) return fmi3Error;
    memset(m->real, 0, sizeof m->real);
    memset(m->integer, 0, sizeof m->integer);
    memset(m->boolean, 0, sizeof m->boolean);
    memset(m->binary_size, 0, sizeof m->binary_size);
    m->mode = INSTANTIATED;
    m->time = 0.0;
    m->next_event_defined = m->terminate = 0;
    model_start(m);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 value[],
                          size_t nv) {
    Instance *m = (Instance *)c;
    int at[NVARS];
    if (!allowed(c, "fmi3GetFloat64", GET_ANY) || slots(m, vr, n, 0, nv, at) < 0) return fmi3Error;
    model_derivatives(m);
    for (size_t j = 0; j < nv; j++) value[j] = at[j] == TIME_VR ? m->time : m->real[at[j]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 value[],
                          size_t nv) {
    Instance *m = (Instance *)c;
    int at[NVARS];
    if (!allowed(c, "fmi3SetFloat64", SET_ANY) || slots(m, vr, n, 0, nv, at) < 0) return fmi3Error;
    for (size_t j = 0; j < nv; j++) m->real[at[j]] = value[j];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 value[], size_t nv) {
    Instance *m = (Instance *)c;
    int at[NVARS];
    if (!allowed(c, "fmi3GetInt32", GET_ANY) || slots(m, vr, n, 100, nv, at) < 0) return fmi3Error;
    for (size_t j = 0; j < nv; j++) value[j] = m->integer[at[j]];
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 value[],
                        size_t nv) {
    Instance *m = (Instance *)c;
    int at[NVARS];
    if (!allowed(c, "fmi3SetInt32", INSTANTIATED | INIT_MODE | EVENT_MODE) || slots(m, vr, n, 100, nv, at) < 0)
        return fmi3Error;
    for (size_t j = 0; j < nv; j++) m->integer[at[j]] = value[j];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Boolean value[],
                          size_t nv) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3GetBoolean", GET_ANY) || nv != n) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        int k = slot(m, vr[i], 200);
        if (k < 0) return fmi3Error;
        value[i] = m->boolean[k] != 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Boolean value[],
                          size_t nv) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3SetBoolean", INSTANTIATED | INIT_MODE | EVENT_MODE) || nv != n) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        int k = slot(m, vr[i], 200);
        if (k < 0) return fmi3Error;
        m->boolean[k] = value[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, size_t sizes[],
                         fmi3Binary value[], size_t nv) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3GetBinary", GET_ANY) || nv != n) return fmi3Error;
    model_derivatives(m);
    for (size_t i = 0; i < n; i++) {
        int k = slot(m, vr[i], 300);
        if (k < 0) return fmi3Error;
        value[i] = m->binary[k];
        sizes[i] = m->binary_size[k];
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary value[], size_t nv) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3SetBinary", INSTANTIATED | INIT_MODE | EVENT_MODE) || nv != n) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        int k = slot(m, vr[i], 300);
        if (k < 0) return fmi3Error;
        if (sizes[i] > NCHARS) {
            frame_log(m, fmi3Error, "a Binary value longer than the frame holds");
            return fmi3Error;
        }
        memcpy(m->binary[k], value[i], sizes[i]);
        m->binary_size[k] = sizes[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (!allowed(c, "fmi3GetFMUState", GET_ANY)) return fmi3Error;
    Instance *copy = *state != NULL ? (Instance *)*state : malloc(sizeof(Instance));
    if (copy == NULL) return fmi3Error;
    *copy = *(Instance *)c;
    *state = copy;
    return fmi3OK;
}

/* The saved copy into the instance; its own logger and environment kept. */
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3SetFMUState", GET_ANY | INSTANTIATED) || state == NULL) return fmi3Error;
    fmi3LogMessageCallback log = m->log;
    fmi3InstanceEnvironment environment = m->environment;
    *m = *(Instance *)state;
    m->log = log;
    m->environment = environment;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    *size = sizeof(Instance);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    if (size != sizeof(Instance)) return fmi3Error;
    memcpy(bytes, state, size);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(Instance)) return fmi3Error;
    Instance *copy = malloc(sizeof(Instance));
    if (copy == NULL) return fmi3Error;
    memcpy(copy, bytes, size);
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_defined, fmi3Float64 *next_time) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3UpdateDiscreteStates", EVENT_MODE)) return fmi3Error;
    m->next_event_defined = m->needed = 0;
    model_event(m);
    model_derivatives(m);
    *needed = m->needed != 0;
    *terminate = m->terminate != 0;
    *nominals_changed = fmi3False;
    *values_changed = fmi3True;
    *next_defined = m->next_event_defined != 0;
    *next_time = m->next_event;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    if (!allowed(c, "fmi3EnterContinuousTimeMode", EVENT_MODE)) return fmi3Error;
    ((Instance *)c)->mode = CONTINUOUS_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean no_set_prior, fmi3Boolean *enter_event_mode,
                                       fmi3Boolean *terminate) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3CompletedIntegratorStep", CONTINUOUS_MODE)) return fmi3Error;
    *enter_event_mode = model_step_event(m) != 0;
    *terminate = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    if (!allowed(c, "fmi3SetTime", EVENT_MODE | CONTINUOUS_MODE)) return fmi3Error;
    ((Instance *)c)->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3SetContinuousStates", CONTINUOUS_MODE) || nx != (size_t)NX) return fmi3Error;
    for (int i = 0; i < NX; i++) m->real[X_VR[i]] = x[i];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3GetContinuousStateDerivatives", GET_ANY) || nx != (size_t)NX) return fmi3Error;
    model_derivatives(m);
    for (int i = 0; i < NX; i++) dx[i] = m->real[DX_VR[i]];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3GetEventIndicators", GET_ANY) || nz != (size_t)NZ) return fmi3Error;
    model_indicators(m, z);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3GetContinuousStates", GET_ANY) || nx != (size_t)NX) return fmi3Error;
    for (int i = 0; i < NX; i++) x[i] = m->real[X_VR[i]];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominal[], size_t nx) {
    if (!allowed(c, "fmi3GetNominalsOfContinuousStates", GET_ANY) || nx != (size_t)NX) return fmi3Error;
    for (int i = 0; i < NX; i++) nominal[i] = NOMINALS[i];
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nz) {
    *nz = (size_t)NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nx) {
    *nx = (size_t)NX;
    return fmi3OK;
}
