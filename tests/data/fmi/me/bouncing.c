/* Model "Bouncing": a ball dropped from h = 1 m (as the Reference FMU BouncingBall). A state event at h = 0
 * (indicator h, falling) reinitializes v = -e v; once the rebound speed is below v_min the ball lies still.
 */
#include "me_frame.h"

enum { H, DER_H, V, DER_V, G, E, V_MIN };
enum { RESTING };
const int NX = 2, NZ = 1;
const int X_VR[] = {H, V}, DX_VR[] = {DER_H, DER_V};
const double NOMINALS[] = NOMINALS_ONE;

void model_start(Instance *m) {
    m->real[H] = 1.0; m->real[V] = 0.0; m->real[G] = -9.81; m->real[E] = 0.7; m->real[V_MIN] = 0.1;
    m->boolean[RESTING] = 0;
}
void model_initialize(Instance *m) {}
void model_derivatives(Instance *m) {
    m->real[DER_H] = m->real[V];
    m->real[DER_V] = m->boolean[RESTING] ? 0.0 : m->real[G];
}
void model_indicators(Instance *m, double z[]) { z[0] = (m->real[H] == 0.0 && m->real[V] == 0.0) ? 1.0 : m->real[H]; }
void model_event(Instance *m) {
    if (m->real[H] <= 0.0 && m->real[V] < 0.0) {
        m->real[H] = 0.0;
        m->real[V] = -m->real[V] * m->real[E];
        if (m->real[V] < m->real[V_MIN]) { m->real[V] = 0.0; m->boolean[RESTING] = 1; }
    }
}
int model_step_event(Instance *m) { return 0; }
