/* The FMI 3.0 co-simulation functions over frame3.h (see there); the rest in frame3_stubs.c. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame3.h"

#define MASK_SET (INSTANTIATED | INIT_MODE | STEP_MODE)
#define MASK_GET (INIT_MODE | STEP_MODE | TERMINATED | ERROR_STATE)
#define MASK_FREE (INSTANTIATED | INIT_MODE | STEP_MODE | TERMINATED | ERROR_STATE)

void frame_log(Instance *m, fmi3Status status, const char *message) {
    if (m->logger != NULL && (m->logging_on || status > fmi3Warning))
        m->logger(m->environment, status, "logAll", message);
}

void set_text(Instance *m, int slot, const char *text) {
    strncpy(m->text[slot], text, NCHARS - 1);
    m->text[slot][NCHARS - 1] = '\0';
}

void set_binary(Instance *m, int slot, const uint8_t *bytes, size_t size) {
    m->size[slot] = size < NCHARS ? size : NCHARS;
    memcpy(m->text[slot], bytes, m->size[slot]);
}

static int allowed(fmi3Instance c, const char *function, int mask) {
    Instance *m = (Instance *)c;
    char text[512];
    if (m == NULL) return 0;
    if (!(m->state & mask)) {
        snprintf(text, sizeof text, "Illegal call sequence: %s in state %d", function, (int)m->state);
        frame_log(m, fmi3Error, text);
        return 0;
    }
    return 1;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    if (!allowed(c, "fmi3SetDebugLogging", MASK_FREE)) return fmi3Error;
    ((Instance *)c)->logging_on = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging_on, fmi3Boolean event_mode_used,
                                         fmi3Boolean early_return_allowed, const fmi3ValueReference required[],
                                         size_t n_required, fmi3InstanceEnvironment environment,
                                         fmi3LogMessageCallback logger, fmi3IntermediateUpdateCallback update) {
    if (strcmp(token, MODEL_TOKEN) != 0) {
        if (logger != NULL) logger(environment, fmi3Error, "logAll", "wrong instantiation token");
        return NULL;
    }
    Instance *m = calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    strncpy(m->name, name, NCHARS - 1);
    m->environment = environment;
    m->logger = logger;
    m->logging_on = logging_on;
    m->state = INSTANTIATED;
    model_start(m);
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging_on,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger) {
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging_on,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger,
                                               fmi3ClockUpdateCallback clock, fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock) {
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (allowed(c, "fmi3FreeInstance", MASK_FREE)) free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    if (!allowed(c, "fmi3EnterInitializationMode", INSTANTIATED)) return fmi3Error;
    Instance *m = (Instance *)c;
    m->time = start;
    m->state = INIT_MODE;
    model_calculate(m);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    if (!allowed(c, "fmi3ExitInitializationMode", INIT_MODE)) return fmi3Error;
    ((Instance *)c)->state = STEP_MODE;
    model_calculate((Instance *)c);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    if (!allowed(c, "fmi3Terminate", STEP_MODE)) return fmi3Error;
    ((Instance *)c)->state = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    if (!allowed(c, "fmi3Reset", MASK_FREE)) return fmi3Error;
    Instance *m = (Instance *)c;
    m->state = INSTANTIATED;
    m->steps = m->terminated = 0;
    model_start(m);
    return fmi3OK;
}

static const Variable *lookup(Instance *m, fmi3ValueReference vr, Kind kind) {
    for (int i = 0; i < NVARIABLES; i++)
        if (VARIABLES[i].vr == vr) {
            if (VARIABLES[i].kind != kind) break;
            return &VARIABLES[i];
        }
    char text[128];
    snprintf(text, sizeof text, "value reference %u: no variable of this type (wrong type)", (unsigned)vr);
    frame_log(m, fmi3Error, text);
    return NULL;
}

static void put(Kind kind, void *values, size_t k, const Cell *cell) {
    switch (kind) {
    case F64: ((fmi3Float64 *)values)[k] = cell->f64; break;
    case F32: ((fmi3Float32 *)values)[k] = cell->f32; break;
    case I8: ((fmi3Int8 *)values)[k] = cell->i8; break;
    case U8: ((fmi3UInt8 *)values)[k] = cell->u8; break;
    case I16: ((fmi3Int16 *)values)[k] = cell->i16; break;
    case U16: ((fmi3UInt16 *)values)[k] = cell->u16; break;
    case I32: ((fmi3Int32 *)values)[k] = cell->i32; break;
    case U32: ((fmi3UInt32 *)values)[k] = cell->u32; break;
    case I64: ((fmi3Int64 *)values)[k] = cell->i64; break;
    case U64: ((fmi3UInt64 *)values)[k] = cell->u64; break;
    case BOOL: ((fmi3Boolean *)values)[k] = cell->b; break;
    default: break;
    }
}

static void take(Kind kind, const void *values, size_t k, Cell *cell) {
    switch (kind) {
    case F64: cell->f64 = ((const fmi3Float64 *)values)[k]; break;
    case F32: cell->f32 = ((const fmi3Float32 *)values)[k]; break;
    case I8: cell->i8 = ((const fmi3Int8 *)values)[k]; break;
    case U8: cell->u8 = ((const fmi3UInt8 *)values)[k]; break;
    case I16: cell->i16 = ((const fmi3Int16 *)values)[k]; break;
    case U16: cell->u16 = ((const fmi3UInt16 *)values)[k]; break;
    case I32: cell->i32 = ((const fmi3Int32 *)values)[k]; break;
    case U32: cell->u32 = ((const fmi3UInt32 *)values)[k]; break;
    case I64: cell->i64 = ((const fmi3Int64 *)values)[k]; break;
    case U64: cell->u64 = ((const fmi3UInt64 *)values)[k]; break;
    case BOOL: cell->b = ((const fmi3Boolean *)values)[k]; break;
    default: break;
    }
}

/* Get (set: !get) the values of n value references of one kind, every element of each in turn. */
static fmi3Status access(fmi3Instance c, const char *function, int get, Kind kind, const fmi3ValueReference vr[],
                         size_t n, void *values, size_t n_values, size_t sizes[]) {
    Instance *m = (Instance *)c;
    if (!allowed(c, function, get ? MASK_GET : MASK_SET)) return fmi3Error;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        if (get && vr[i] == 0 && kind == F64) {  /* time */
            if (k >= n_values) return fmi3Error;
            ((fmi3Float64 *)values)[k++] = m->time;
            continue;
        }
        const Variable *v = lookup(m, vr[i], kind);
        if (v == NULL || k + (size_t)v->count > n_values) return fmi3Error;
        for (int j = 0; j < v->count; j++, k++) {
            int slot = v->first + j;
            if (kind == STR) {
                if (get) ((fmi3String *)values)[k] = m->text[slot];
                else set_text(m, slot, ((const fmi3String *)values)[k]);
            } else if (kind == BIN) {
                if (get) { ((fmi3Binary *)values)[k] = (fmi3Binary)m->text[slot]; sizes[k] = m->size[slot]; }
                else set_binary(m, slot, ((const fmi3Binary *)values)[k], sizes[k]);
            } else if (get) {
                put(kind, values, k, &m->cell[slot]);
            } else {
                take(kind, values, k, &m->cell[slot]);
            }
        }
    }
    if (k != n_values) return fmi3Error;
    if (!get && m->state != INSTANTIATED) model_calculate(m);
    return fmi3OK;
}

#define ACCESSORS(TYPE, KIND)                                                                                    \
    fmi3Status fmi3Get##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3##TYPE values[],    \
                             size_t n_values) {                                                              \
        return access(c, "fmi3Get" #TYPE, 1, KIND, vr, n, values, n_values, NULL);                          \
    }                                                                                                        \
    fmi3Status fmi3Set##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3##TYPE values[], \
                             size_t n_values) {                                                              \
        return access(c, "fmi3Set" #TYPE, 0, KIND, vr, n, (void *)values, n_values, NULL);                  \
    }

ACCESSORS(Float64, F64)
ACCESSORS(Float32, F32)
ACCESSORS(Int8, I8)
ACCESSORS(UInt8, U8)
ACCESSORS(Int16, I16)
ACCESSORS(UInt16, U16)
ACCESSORS(Int32, I32)
ACCESSORS(UInt32, U32)
ACCESSORS(Int64, I64)
ACCESSORS(UInt64, U64)
ACCESSORS(Boolean, BOOL)
ACCESSORS(String, STR)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, size_t sizes[],
                         fmi3Binary values[], size_t n_values) {
    return access(c, "fmi3GetBinary", 1, BIN, vr, n, values, n_values, sizes);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary values[], size_t n_values) {
    return access(c, "fmi3SetBinary", 0, BIN, vr, n, (void *)values, n_values, (size_t *)sizes);
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior,
                      fmi3Boolean *event_needed, fmi3Boolean *terminate, fmi3Boolean *early_return,
                      fmi3Float64 *last_successful_time) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3DoStep", STEP_MODE)) return fmi3Error;
    fmi3Status status = model_step(m, t, h);
    *event_needed = m->event_needed ? fmi3True : fmi3False;
    *terminate = m->terminated ? fmi3True : fmi3False;
    *early_return = m->early_return ? fmi3True : fmi3False;
    *last_successful_time = m->time;
    if (status == fmi3Error) m->state = ERROR_STATE;
    return status;
}

/* The FMU state: a copy of the whole Instance, restored into the instance it came from (its logger kept). */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (!allowed(c, "fmi3GetFMUState", MASK_FREE)) return fmi3Error;
    Instance *copy = *state != NULL ? (Instance *)*state : malloc(sizeof(Instance));
    if (copy == NULL) return fmi3Error;
    *copy = *(Instance *)c;
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    Instance *m = (Instance *)c;
    if (!allowed(c, "fmi3SetFMUState", MASK_FREE) || state == NULL) return fmi3Error;
    fmi3LogMessageCallback logger = m->logger;
    fmi3InstanceEnvironment environment = m->environment;
    *m = *(Instance *)state;
    m->logger = logger;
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
