/* Model "Ball3": a bouncing ball in FMI 3.0 co-simulation (frame3.h), integrated inside each step.
 *
 * h' = v, v' = -g by explicit Euler at the fixed internal step dt (round(h / dt) of them in a communication
 * step h); when h falls below 0 moving down, h = 0 and v = -e v (a bounce, counted in bounces). With
 * max_bounces > 0, the step of that bounce asks the importer to end the run (terminateSimulation). protest 1:
 * the step of each bounce answers eventHandlingNeeded; 2: it returns early (both against what the importer asked).
 */
#include <math.h>

#include "frame3.h"

const char *MODEL_TOKEN = "{1f7d3c2a-5b4e-4d6f-8a9b-0c1d2e3f4a5b}";

enum { H, V, G, E, DT, BOUNCES, MAX_BOUNCES, PROTEST };

const Variable VARIABLES[] = {
    {1, F64, H, 1}, {2, F64, V, 1}, {3, F64, G, 1}, {4, F64, E, 1}, {5, F64, DT, 1}, {6, I32, BOUNCES, 1},
    {7, I32, MAX_BOUNCES, 1}, {8, I32, PROTEST, 1},
};
const int NVARIABLES = sizeof VARIABLES / sizeof VARIABLES[0];

void model_start(Instance *m) {
    m->cell[H].f64 = 1.0; m->cell[V].f64 = 0.0; m->cell[G].f64 = 9.81; m->cell[E].f64 = 0.7;
    m->cell[DT].f64 = 1e-3; m->cell[BOUNCES].i32 = 0; m->cell[MAX_BOUNCES].i32 = 0;
    m->cell[PROTEST].i32 = 0;
}

void model_calculate(Instance *m) {}

fmi3Status model_step(Instance *m, double t, double h) {
    Cell *c = m->cell;
    int before = c[BOUNCES].i32;
    long n = lround(h / c[DT].f64);
    double dt = n > 0 ? c[DT].f64 : h;  /* dt itself, not h / n: the same whatever the last bits of h */
    for (long k = 0; k < (n > 0 ? n : 1); k++) {
        c[H].f64 += dt * c[V].f64;
        c[V].f64 -= dt * c[G].f64;
        if (c[H].f64 < 0.0 && c[V].f64 < 0.0) {
            c[H].f64 = 0.0;
            c[V].f64 = -c[E].f64 * c[V].f64;
            c[BOUNCES].i32++;
        }
    }
    m->steps++;
    m->time = t + h;
    m->terminated = c[MAX_BOUNCES].i32 > 0 && c[BOUNCES].i32 >= c[MAX_BOUNCES].i32;
    m->event_needed = c[PROTEST].i32 == 1 && c[BOUNCES].i32 > before;
    m->early_return = c[PROTEST].i32 == 2 && c[BOUNCES].i32 > before;
    return fmi3OK;
}
