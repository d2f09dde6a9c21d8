/* A minimal Model Exchange frame for the ME test FMUs: value storage, the ME state machine, the calls; FMI 2.0
 * (me_frame.c) or, compiled with -DFMI3, FMI 3.0 (me3_frame.c: value references 0-99 Float64, 100-199 Int32,
 * 200-299 Boolean, 300-399 Binary; a Float64 or Int32 array of n values at value reference k holds the slots k to
 * k + n - 1, n given by the model's model_size).
 * An FMU whose description also declares co-simulation is stepped by fmi2DoStep with one explicit Euler step
 * and an event iteration at the step's end (when a time, state or step event is due there).
 *
 * Each model gives its continuous states (value references of x and of dx/dt in real[]), its event indicators,
 * its event update (fmi2NewDiscreteStates) and, if it asks for them, its step events. A call the standard does not
 * allow in the instance's mode returns fmi2Error and logs "Illegal call sequence", so tests see a master's mistake.
 * The FMU state (get, set, serialize) is a copy of the whole Instance, restored into the instance it came from.
 */
#ifndef ME_FRAME_H
#define ME_FRAME_H

#ifdef FMI3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

#define NVARS 16
#define NCHARS 256

typedef enum { INSTANTIATED = 1, INIT_MODE = 2, EVENT_MODE = 4, CONTINUOUS_MODE = 8, TERMINATED = 16,
               ERROR_STATE = 32 } Mode;

typedef struct {
    char name[NCHARS];
#ifdef FMI3
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
#else
    const fmi2CallbackFunctions *callbacks;
#endif
    int logging_on;
    Mode mode;
    double time;
    double real[NVARS];
    int integer[NVARS], boolean[NVARS];
    int next_event_defined, terminate, cosimulation, needed;  /* needed: another event iteration */
    double next_event;
#ifdef FMI3
    unsigned char binary[NVARS][NCHARS];
    size_t binary_size[NVARS];
#endif
} Instance;

/* Given by each model (the GUID by the build, -DGUID="..."). */
extern const int NX, NZ;
extern const int X_VR[], DX_VR[];                   /* x[i] is real[X_VR[i]], its derivative real[DX_VR[i]] */
extern const double NOMINALS[];                     /* the states' nominal values */
#define NOMINALS_ONE {1.0, 1.0, 1.0, 1.0}
void model_start(Instance *m);                      /* start values */
void model_initialize(Instance *m);                 /* at the exit of initialization: the first next event */
void model_derivatives(Instance *m);                /* real[DX_VR] (and outputs) from states, inputs, time */
void model_indicators(Instance *m, double z[]);     /* the NZ event indicators */
void model_event(Instance *m);                      /* one event iteration: may set needed, terminate, next_event */
int model_step_event(Instance *m);                  /* after an integrator step: whether to enter event mode */
#ifdef FMI3
int model_size(unsigned vr);                        /* FMI 3.0: the values of a Float64 or Int32 (1 unless an array;
                                                       me3_frame.c gives the default, a model may define its own) */
#endif

void frame_log(Instance *m, int status, const char *message);  /* status: 0 OK ... 4 Fatal, as both versions */

#endif
