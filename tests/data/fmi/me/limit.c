/* Model "Limit": x' = x from x = 1; after each completed integrator step it asks for an event (a step event)
 * once x > x_max = 2, and that event ends the run (terminateSimulation).
 */
#include "me_frame.h"

enum { X, DER_X, X_MAX };
const int NX = 1, NZ = 0;
const int X_VR[] = {X}, DX_VR[] = {DER_X};
const double NOMINALS[] = NOMINALS_ONE;

void model_start(Instance *m) { m->real[X] = 1.0; m->real[X_MAX] = 2.0; }
void model_initialize(Instance *m) {}
void model_derivatives(Instance *m) { m->real[DER_X] = m->real[X]; }
void model_indicators(Instance *m, double z[]) {}
void model_event(Instance *m) {
    if (m->real[X] > m->real[X_MAX]) {
        m->terminate = 1;
        frame_log(m, 0, "x passed x_max: the simulation ends");
    }
}
int model_step_event(Instance *m) { return m->real[X] > m->real[X_MAX]; }
