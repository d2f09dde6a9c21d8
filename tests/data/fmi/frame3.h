/* A minimal FMI 3.0 co-simulation frame for the test FMUs (frame3.c): typed value cells, arrays, the states.
 *
 * A model gives its variables as a table (value reference, type, first cell, number of cells): a scalar has
 * one cell, an array as many as its elements, row-major. Numbers live in the union cells, Strings and
 * Binaries in the text slots of the same index. A call that the instance's state does not allow, or a value
 * reference of another type, returns fmi3Error and logs "Illegal call sequence" or "wrong type".
 */
#ifndef FRAME3_H
#define FRAME3_H

#include <stddef.h>
#include <stdint.h>

#include "fmi3Functions.h"

#define NCELLS 64
#define NCHARS 256

typedef enum { F64, F32, I8, U8, I16, U16, I32, U32, I64, U64, BOOL, STR, BIN } Kind;

typedef struct {
    fmi3ValueReference vr;
    Kind kind;
    int first, count;
} Variable;

typedef union {
    double f64; float f32; int8_t i8; uint8_t u8; int16_t i16; uint16_t u16; int32_t i32; uint32_t u32;
    int64_t i64; uint64_t u64; fmi3Boolean b;
} Cell;

typedef enum { INSTANTIATED = 1, INIT_MODE = 2, STEP_MODE = 4, TERMINATED = 8, ERROR_STATE = 16 } State;

typedef struct {
    char name[NCHARS];
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    fmi3Boolean logging_on;
    State state;
    double time;
    int steps, terminated;  /* terminated: the model asks the importer to end the run (terminateSimulation) */
    int event_needed, early_return;  /* what the model's last step returned in those flags */
    Cell cell[NCELLS];
    char text[NCELLS][NCHARS];   /* String: NUL-terminated; Binary: size[] bytes */
    size_t size[NCELLS];
} Instance;

/* Given by each model. */
extern const char *MODEL_TOKEN;
extern const Variable VARIABLES[];
extern const int NVARIABLES;
void model_start(Instance *m);                               /* start values */
void model_calculate(Instance *m);                           /* outputs from inputs, parameters, time */
fmi3Status model_step(Instance *m, double t, double h);      /* advance from t by h */

void frame_log(Instance *m, fmi3Status status, const char *message);
void set_text(Instance *m, int slot, const char *text);
void set_binary(Instance *m, int slot, const uint8_t *bytes, size_t size);

#endif
