/* Model "Pulses": x' = gain * rate, rate a table that switches at the time events 0.3, 0.65, 1.23 and 1.7 s;
 * count is the number of switches passed. Each event announces the next one (nextEventTime), in its second
 * iteration.
 */
#include "me_frame.h"

enum { X, DER_X, GAIN, RATE };
enum { COUNT };
enum { PENDING };
const int NX = 1, NZ = 0;
const int X_VR[] = {X}, DX_VR[] = {DER_X};
const double NOMINALS[] = NOMINALS_ONE;
static const double TIMES[] = {0.3, 0.65, 1.23, 1.7};
static const double RATES[] = {1.0, -2.0, 0.5, 3.0, -1.0};
#define NTIMES 4

static void announce(Instance *m) {
    int k = m->integer[COUNT];
    m->next_event_defined = k < NTIMES;
    m->next_event = k < NTIMES ? TIMES[k] : 0.0;
    m->real[RATE] = RATES[k];
}

void model_start(Instance *m) { m->real[X] = 0.0; m->real[GAIN] = 1.0; m->integer[COUNT] = 0; m->real[RATE] = 1.0; }
void model_initialize(Instance *m) { announce(m); }
void model_derivatives(Instance *m) { m->real[DER_X] = m->real[GAIN] * m->real[RATE]; }
void model_indicators(Instance *m, double z[]) {}
/* Two iterations per switch: the first counts it and asks for another, the second sets the rate and announces
 * the next switch (a master that does not iterate keeps the old rate). */
void model_event(Instance *m) {
    int k = m->integer[COUNT];
    if (!m->boolean[PENDING] && k < NTIMES && m->time >= TIMES[k] - 1e-12) {
        m->integer[COUNT] = k + 1;
        m->boolean[PENDING] = m->needed = 1;
        return;
    }
    m->boolean[PENDING] = 0;
    announce(m);
}
int model_step_event(Instance *m) { return 0; }
