/* A minimal FMI 2.0 co-simulation frame for the test FMUs: value storage, the call-sequence state machine.
 *
 * Every function checks that the standard allows it in the instance's state; an illegal call returns
 * fmi2Error and logs "Illegal call sequence" (and writes it to the trace file), so tests can assert that the
 * master never makes one. With TINYFMU_TRACE set, each call is appended to that file as "instance function".
 */
#ifndef FRAME_H
#define FRAME_H

#include "fmi2Functions.h"

#define NVARS 16
#define NCHARS 256

typedef enum { INSTANTIATED = 1, INIT_MODE = 2, STEP_COMPLETE = 4, STEP_FAILED = 8, TERMINATED = 16,
               ERROR_STATE = 32, FATAL_STATE = 64 } State;

typedef struct {
    char name[NCHARS];
    const fmi2CallbackFunctions *callbacks;
    fmi2Boolean logging_on;
    State state;
    double time, last_successful_time;
    int steps, terminated;
    double real[NVARS];
    int integer[NVARS], boolean[NVARS];
    char string[NVARS][NCHARS];
} Instance;

/* Given by each model. */
extern const char *MODEL_GUID;
void model_start(Instance *m);                              /* start values */
void model_calculate(Instance *m);                          /* outputs from inputs, parameters, time */
fmi2Status model_step(Instance *m, double t, double h);     /* advance; may set terminated */

void frame_log(Instance *m, fmi2Status status, const char *message);

#endif
