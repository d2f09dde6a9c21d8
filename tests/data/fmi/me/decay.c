/* Model "Decay" (FMI 3.0 only: arrays and Binary): two states x[2], der(x)[i] = -rate[i] x[i] + u, their outer
 * product xx[i,j] = x[i] x[j] (2 x 2, row-major); a time event every 0.5 s counts up count, and the Binary output
 * echo is the Binary parameter tag with count added to each byte (mod 256).
 */
#include <string.h>

#include "me_frame.h"

enum { X, DER_X = X + 2, RATE = DER_X + 2, U = RATE + 2, XX };
enum { COUNT };
enum { TAG, ECHO };
const int NX = 2, NZ = 0;
const int X_VR[] = {X, X + 1}, DX_VR[] = {DER_X, DER_X + 1};
const double NOMINALS[] = NOMINALS_ONE;
#define PERIOD 0.5

int model_size(unsigned vr) {
    switch (vr) {
        case X: case DER_X: case RATE: return 2;
        case XX: return 4;
        default: return 1;
    }
}

static void echo(Instance *m) {
    size_t n = m->binary_size[TAG];
    for (size_t j = 0; j < n; j++) m->binary[ECHO][j] = (unsigned char)(m->binary[TAG][j] + m->integer[COUNT]);
    m->binary_size[ECHO] = n;
}

void model_start(Instance *m) {
    static const unsigned char tag[] = {0xab, 0x01};
    m->real[X] = 1.0; m->real[X + 1] = 2.0; m->real[RATE] = 1.0; m->real[RATE + 1] = 0.5; m->real[U] = 0.0;
    m->integer[COUNT] = 0;
    memcpy(m->binary[TAG], tag, sizeof tag);
    m->binary_size[TAG] = sizeof tag;
}
void model_initialize(Instance *m) {
    m->next_event_defined = 1;
    m->next_event = PERIOD;
}
void model_derivatives(Instance *m) {
    for (int i = 0; i < 2; i++) m->real[DER_X + i] = -m->real[RATE + i] * m->real[X + i] + m->real[U];
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) m->real[XX + 2 * i + j] = m->real[X + i] * m->real[X + j];
    echo(m);
}
void model_indicators(Instance *m, double z[]) {}
void model_event(Instance *m) {
    int k = m->integer[COUNT];
    if (m->time >= (k + 1) * PERIOD - 1e-12) m->integer[COUNT] = k + 1;
    m->next_event_defined = 1;
    m->next_event = (m->integer[COUNT] + 1) * PERIOD;
}
int model_step_event(Instance *m) { return 0; }
