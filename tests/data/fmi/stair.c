/* Model "Stair", as the Reference FMU: counter counts the whole seconds passed; at 9 s the FMU ends the run
 * (doStep returns Discard with fmi2Terminated true and fmi2LastSuccessfulTime 9 s). Its GUID is the one of
 * "Types": two FMUs sharing a GUID.
 */
#include "frame.h"

const char *MODEL_GUID = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";

enum { COUNTER };

void model_start(Instance *m) { m->integer[COUNTER] = 1; }

void model_calculate(Instance *m) {}

fmi2Status model_step(Instance *m, double t, double h) {
    double end = t + h;
    /* the next whole second after counter - 1 s, reached within 1e-9 s */
    while (m->integer[COUNTER] - end <= 1e-9) {
        m->integer[COUNTER]++;
        if (m->integer[COUNTER] >= 10) {
            m->terminated = 1;
            m->last_successful_time = 9.0;
            frame_log(m, fmi2OK, "counter reached 10: the simulation ends");
            return fmi2Discard;
        }
    }
    m->time = m->last_successful_time = end;
    return fmi2OK;
}
