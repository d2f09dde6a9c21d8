/* Model "Types": every FMI 2.0 type in and out, as the Reference FMU Feedthrough, with a step counter n.
 *
 * y_r = p_r * u_r + t, y_i = u_i + p_i * n, y_b = u_b xor p_b xor (n odd), y_e = 1 + (u_e + p_e + n) mod 3
 * (u_e, p_e, y_e are the enumeration Colors: 1 red, 2 green, 3 blue), y_s = p_s u_s n; t is the start of the
 * last step (the value both masters pass alike). The step that would pass fail_at returns fail_with
 * (2 Discard, 3 Error, 4 Fatal).
 */
#include <stdio.h>

#include "frame.h"

const char *MODEL_GUID = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}";

enum { P_R, U_R, Y_R, FAIL_AT, T_LAST = NVARS - 1 };  /* T_LAST: internal, the last step's start */
enum { P_I, U_I, Y_I, P_E, U_E, Y_E, FAIL_WITH };
enum { P_B, U_B, Y_B };
enum { P_S, U_S, Y_S };

void model_start(Instance *m) {
    m->real[P_R] = 2.0; m->real[U_R] = 0.5; m->real[FAIL_AT] = 1e300;
    m->integer[P_I] = 3; m->integer[U_I] = 7; m->integer[P_E] = 2; m->integer[U_E] = 1; m->integer[FAIL_WITH] = 3;
    m->boolean[P_B] = 0; m->boolean[U_B] = 1;
    snprintf(m->string[P_S], NCHARS, "p"); snprintf(m->string[U_S], NCHARS, "u");
}

void model_calculate(Instance *m) {
    int n = m->steps;
    double t = n ? m->real[T_LAST] : m->time;
    m->real[Y_R] = m->real[P_R] * m->real[U_R] + t;
    m->integer[Y_I] = m->integer[U_I] + m->integer[P_I] * n;
    m->boolean[Y_B] = m->boolean[U_B] ^ m->boolean[P_B] ^ (n & 1);
    m->integer[Y_E] = 1 + (m->integer[U_E] + m->integer[P_E] + n) % 3;
    snprintf(m->string[Y_S], NCHARS, "%s%s%d", m->string[P_S], m->string[U_S], n);
}

fmi2Status model_step(Instance *m, double t, double h) {
    if (t + h > m->real[FAIL_AT]) {
        char text[128];
        snprintf(text, sizeof text, "failing on purpose in the step from t = %g s", t);
        frame_log(m, (fmi2Status)m->integer[FAIL_WITH], text);
        return (fmi2Status)m->integer[FAIL_WITH];
    }
    m->steps++;
    m->real[T_LAST] = t;
    m->time = m->last_successful_time = t + h;
    model_calculate(m);
    return fmi2OK;
}
