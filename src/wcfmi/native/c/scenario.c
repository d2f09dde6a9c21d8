/* The Scenario FMU: a scenario's inputs over time (wcfmi run --scenario), played by the system itself, so that
 * another tool runs a packed system with its scenario (wcfmi pack --scenario: wcfmi.native.scenario).
 *
 * An FMI 2.0 co-simulation FMU with no inputs and n Real outputs, one per input the scenario drives, read when it
 * is instantiated from resources/scenario.wctable (the layout of wcfmi.native.recording: "WCTABLE1", rows and
 * columns as little-endian 64-bit integers, then the rows of little-endian doubles: time [s], then one value per
 * output). Its outputs at time t are the last row at or before t + 1e-9 s, held to the next (zero-order hold):
 * the values wcfmi.master.manipulators.Table gives the inputs of the step from t. The first row, at time -inf,
 * holds the inputs' start values, what they are before the scenario's first time. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "wcfmi_resources.h"

#define SCENARIO_MAGIC "WCTABLE1"
#define SCENARIO_FILE "scenario.wctable"
/* How far a communication point may fall short of a row's time and still take it (Table.values' 1e-9 s). */
#define SCENARIO_TOLERANCE 1e-9

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    size_t rows;
    size_t outputs;
    double *table; /* rows x (1 + outputs), row-major */
    double *values; /* the outputs at time t */
    double time;
} scenario;

static void say(const scenario *s, fmi2Status status, const char *message) {
    if (s->cb.logger != NULL) {
        s->cb.logger(s->cb.componentEnvironment, s->name, status, "logError", "%s", message);
    }
}

/* The outputs at t: the last row at or before t + SCENARIO_TOLERANCE (rows 1.. are in non-decreasing time). */
static void sample(scenario *s, double t) {
    size_t lo = 0, hi = s->rows, j;
    const size_t width = 1 + s->outputs;
    while (hi - lo > 1) { /* row lo is at or before t + tolerance (row 0 is at -inf); row hi is after it */
        const size_t mid = lo + (hi - lo) / 2;
        if (s->table[mid * width] <= t + SCENARIO_TOLERANCE) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    for (j = 0; j < s->outputs; ++j) {
        s->values[j] = s->table[lo * width + 1 + j];
    }
    s->time = t;
}

/* Read resources/scenario.wctable into s (its table allocated); 0 with a message naming the file. */
static int read_scenario(scenario *s, const char *resources, char *msg, size_t len) {
    char file[4096];
    unsigned char head[24], cell[8];
    unsigned long long rows = 0, columns = 0;
    size_t i;
    int k;
    FILE *f;
    const size_t room = sizeof file - strlen(SCENARIO_FILE);
    if (resources == NULL || !resource_folder(resources, file, room)) {
        snprintf(msg, len, "Scenario: fmuResourceLocation %s is not a local folder: the table %s the FMU carries "
                 "cannot be read", resources != NULL ? resources : "(none)", SCENARIO_FILE);
        return 0;
    }
    strcat(file, SCENARIO_FILE);
    f = fopen(file, "rb");
    if (f == NULL) {
        snprintf(msg, len, "Scenario: %s: cannot open the scenario's table the FMU carries", file);
        return 0;
    }
    if (fread(head, 1, sizeof head, f) == sizeof head && memcmp(head, SCENARIO_MAGIC, 8) == 0) {
        for (k = 7; k >= 0; --k) {
            rows = rows << 8 | head[8 + k];
            columns = columns << 8 | head[16 + k];
        }
    }
    if (rows < 1 || rows > 100000000ULL || columns < 1 || columns > 100000ULL) {
        fclose(f);
        snprintf(msg, len, "Scenario: %s: not a scenario table (corrupt FMU: pack it again)", file);
        return 0;
    }
    s->rows = (size_t)rows;
    s->outputs = (size_t)columns - 1;
    s->table = (double *)s->cb.allocateMemory(s->rows * (size_t)columns, sizeof(double));
    s->values = (double *)s->cb.allocateMemory(s->outputs + 1, sizeof(double));
    if (s->table == NULL || s->values == NULL) {
        fclose(f);
        snprintf(msg, len, "Scenario: %s: no memory for its %llu rows", file, rows);
        return 0;
    }
    for (i = 0; i < s->rows * (size_t)columns; ++i) {
        const int read = fread(cell, 1, sizeof cell, f) == sizeof cell;
        const double x = read ? le_double(cell) : NAN;
        const int at_time = i % (size_t)columns == 0;
        const int ordered = !at_time || (i == 0 ? x == -INFINITY : isfinite(x) && x >= s->table[i - columns]);
        if (!read || !ordered || (!at_time && !isfinite(x))) {
            fclose(f);
            snprintf(msg, len, "Scenario: %s: row %lu of %llu is cut short, not finite or earlier than the one "
                     "before (corrupt FMU: pack it again)", file, (unsigned long)(i / columns) + 1, rows);
            return 0;
        }
        s->table[i] = x;
    }
    k = fgetc(f);
    fclose(f);
    if (k != EOF) {
        snprintf(msg, len, "Scenario: %s: bytes after its %llu rows (corrupt FMU: pack it again)", file, rows);
        return 0;
    }
    return 1;
}

static void release(scenario *s) {
    if (s->table != NULL) {
        s->cb.freeMemory(s->table);
    }
    if (s->values != NULL) {
        s->cb.freeMemory(s->values);
    }
    if (s->name != NULL) {
        s->cb.freeMemory(s->name);
    }
    s->cb.freeMemory(s);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)c;
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    scenario *s;
    char msg[4400];
    (void)fmuGUID;
    (void)visible;
    (void)loggingOn;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    s = (scenario *)functions->allocateMemory(1, sizeof(scenario));
    if (s == NULL) {
        return NULL;
    }
    s->cb = *functions;
    s->name = (char *)functions->allocateMemory(strlen(instanceName != NULL ? instanceName : "") + 1, 1);
    if (s->name != NULL) {
        strcpy(s->name, instanceName != NULL ? instanceName : "");
    }
    if (fmuType != fmi2CoSimulation) {
        say(s, fmi2Error, "Scenario: a co-simulation FMU only (fmuType is not fmi2CoSimulation)");
        release(s);
        return NULL;
    }
    if (s->name == NULL || !read_scenario(s, fmuResourceLocation, msg, sizeof msg)) {
        say(s, fmi2Error, s->name == NULL ? "Scenario: no memory" : msg);
        release(s);
        return NULL;
    }
    sample(s, 0.0);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c != NULL) {
        release((scenario *)c);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    sample((scenario *)c, startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    sample((scenario *)c, 0.0);
    return fmi2OK;
}

/* Whether every value reference is one of the n outputs' (else an error logged). */
static int outputs_named(scenario *s, const fmi2ValueReference vr[], size_t nvr) {
    size_t i;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= s->outputs) {
            say(s, fmi2Error, "Scenario: a value reference that is none of its Real outputs");
            return 0;
        }
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    scenario *s = (scenario *)c;
    size_t i;
    if (!outputs_named(s, vr, nvr)) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = s->values[vr[i]];
    }
    return fmi2OK;
}

/* The variables the FMU has not: none of these types, and nothing to set. */
static fmi2Status none(fmi2Component c, size_t nvr, const char *what) {
    if (nvr == 0) {
        return fmi2OK;
    }
    say((scenario *)c, fmi2Error, what);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no Integer variable");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no Boolean variable");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no String variable");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: its variables are outputs: nothing to set");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no Integer variable");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no Boolean variable");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return none(c, nvr, "Scenario: no String variable");
}

/* canGetAndSetFMUstate is false: the state calls, the derivatives and the asynchronous status are refused. */
static fmi2Status unsupported(fmi2Component c, const char *what) {
    say((scenario *)c, fmi2Error, what);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return unsupported(c, "Scenario: fmi2GetFMUstate is not supported");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    (void)state;
    return unsupported(c, "Scenario: fmi2SetFMUstate is not supported");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return unsupported(c, "Scenario: fmi2FreeFMUstate is not supported");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    (void)size;
    return unsupported(c, "Scenario: fmi2SerializedFMUstateSize is not supported");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state;
    (void)bytes;
    (void)size;
    return unsupported(c, "Scenario: fmi2SerializeFMUstate is not supported");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes;
    (void)size;
    (void)state;
    return unsupported(c, "Scenario: fmi2DeSerializeFMUstate is not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)unknown;
    (void)nUnknown;
    (void)known;
    (void)nKnown;
    (void)dv;
    (void)dz;
    return unsupported(c, "Scenario: no directional derivatives");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    return none(c, nvr, "Scenario: no inputs");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    size_t i;
    (void)order;
    if (!outputs_named((scenario *)c, vr, nvr)) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = 0.0; /* piecewise constant */
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    scenario *s = (scenario *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(communicationStepSize > 0.0) || !isfinite(currentCommunicationPoint + communicationStepSize)) {
        say(s, fmi2Discard, "Scenario: the step h must be finite and > 0 s");
        return fmi2Discard;
    }
    sample(s, currentCommunicationPoint + communicationStepSize);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "Scenario: its steps are never asynchronous: nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return unsupported(c, "Scenario: its steps are never asynchronous: no status");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s == fmi2LastSuccessfulTime) {
        *value = ((scenario *)c)->time;
        return fmi2OK;
    }
    return unsupported(c, "Scenario: only fmi2LastSuccessfulTime is a Real status");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return unsupported(c, "Scenario: no Integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    (void)c;
    return unsupported(c, "Scenario: only fmi2Terminated is a Boolean status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return unsupported(c, "Scenario: no String status");
}
