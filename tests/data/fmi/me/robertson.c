/* Model "Robertson": the stiff chemical kinetics of Robertson (1966), from (1, 0, 0):
 *   y1' = -0.04 y1 + 1e4 y2 y3,  y2' = 0.04 y1 - 1e4 y2 y3 - 3e7 y2^2,  y3' = 3e7 y2^2,
 * rate constants ten orders of magnitude apart, no events; y2 stays below 4e-5, so its nominal is 1e-4 (the
 * integrators' absolute tolerance scales with it).
 */
#include "me_frame.h"

enum { Y1, DER_Y1, Y2, DER_Y2, Y3, DER_Y3 };
const int NX = 3, NZ = 0;
const int X_VR[] = {Y1, Y2, Y3}, DX_VR[] = {DER_Y1, DER_Y2, DER_Y3};
const double NOMINALS[] = {1.0, 1e-4, 1.0};

void model_start(Instance *m) { m->real[Y1] = 1.0; m->real[Y2] = 0.0; m->real[Y3] = 0.0; }
void model_initialize(Instance *m) {}
void model_derivatives(Instance *m) {
    double y1 = m->real[Y1], y2 = m->real[Y2], y3 = m->real[Y3];
    m->real[DER_Y1] = -0.04 * y1 + 1e4 * y2 * y3;
    m->real[DER_Y2] = 0.04 * y1 - 1e4 * y2 * y3 - 3e7 * y2 * y2;
    m->real[DER_Y3] = 3e7 * y2 * y2;
}
void model_indicators(Instance *m, double z[]) {}
void model_event(Instance *m) {}
int model_step_event(Instance *m) { return 0; }
