/* Model "Types3": every FMI 3.0 type in and out, arrays and Binary, with a step counter n (frame3.h).
 *
 * y_f64 = p_f64 u_f64 + t, y_f32 = 1.5 u_f32 + n (in Float32), y_i8 = u_i8 - n, y_u8 = u_u8 + n (wraps at 256),
 * y_i16 = 2 u_i16 + n, y_u16 = u_u16 + n, y_i32 = u_i32 + k n, y_u32 = u_u32 + n, y_i64 = 3 u_i64 + n,
 * y_u64 = u_u64 + n, y_b = u_b xor (n odd), y_e = 1 + (u_e + n) mod 3 (Colors: 1 red, 2 green, 3 blue),
 * y_a[i,j] = (n + 1) u_a[i,j] + 3 i + j (2 x 3, row-major), y_ia[j] = (j + 1) n, y_s = p_s u_s n,
 * y_bin = p_bin followed by each byte of u_bin plus n; t is the start of the last step.
 */
#include <stdio.h>
#include <string.h>

#include "frame3.h"

const char *MODEL_TOKEN = "{3c0b5f4e-2a6d-4c8e-9f10-7a3e5d2b1c30}";

enum { P_F64, U_F64, Y_F64, U_F32, Y_F32, U_I8, Y_I8, U_U8, Y_U8, U_I16, Y_I16, U_U16, Y_U16, U_I32, Y_I32,
       U_U32, Y_U32, U_I64, Y_I64, U_U64, Y_U64, U_B, Y_B, U_E, Y_E, P_K, U_A, Y_A = U_A + 6, Y_IA = Y_A + 6,
       P_S = Y_IA + 3, U_S, Y_S, P_BIN, U_BIN, Y_BIN, T_LAST };

const Variable VARIABLES[] = {
    {1, F64, P_F64, 1}, {2, F64, U_F64, 1}, {3, F64, Y_F64, 1}, {4, F32, U_F32, 1}, {5, F32, Y_F32, 1},
    {6, I8, U_I8, 1}, {7, I8, Y_I8, 1}, {8, U8, U_U8, 1}, {9, U8, Y_U8, 1}, {10, I16, U_I16, 1},
    {11, I16, Y_I16, 1}, {12, U16, U_U16, 1}, {13, U16, Y_U16, 1}, {14, I32, U_I32, 1}, {15, I32, Y_I32, 1},
    {16, U32, U_U32, 1}, {17, U32, Y_U32, 1}, {18, I64, U_I64, 1}, {19, I64, Y_I64, 1}, {20, U64, U_U64, 1},
    {21, U64, Y_U64, 1}, {22, BOOL, U_B, 1}, {23, BOOL, Y_B, 1}, {24, I64, U_E, 1}, {25, I64, Y_E, 1},
    {26, I32, P_K, 1}, {27, F64, U_A, 6}, {28, F64, Y_A, 6}, {29, I32, Y_IA, 3}, {30, STR, P_S, 1},
    {31, STR, U_S, 1}, {32, STR, Y_S, 1}, {33, BIN, P_BIN, 1}, {34, BIN, U_BIN, 1}, {35, BIN, Y_BIN, 1},
};
const int NVARIABLES = sizeof VARIABLES / sizeof VARIABLES[0];

void model_start(Instance *m) {
    static const uint8_t p_bin[] = {0xab}, u_bin[] = {0x01, 0x02};
    m->cell[P_F64].f64 = 2.0; m->cell[U_F64].f64 = 0.5; m->cell[U_F32].f32 = 0.1f;
    m->cell[U_I8].i8 = -7; m->cell[U_U8].u8 = 250; m->cell[U_I16].i16 = -300; m->cell[U_U16].u16 = 60000;
    m->cell[U_I32].i32 = -100000; m->cell[U_U32].u32 = 4000000000u; m->cell[U_I64].i64 = -1099511627776LL;
    m->cell[U_U64].u64 = 1125899906842624ULL; m->cell[U_B].b = fmi3True; m->cell[U_E].i64 = 1;
    m->cell[P_K].i32 = 1000;
    for (int i = 0; i < 6; i++) m->cell[U_A + i].f64 = i + 1;
    set_text(m, P_S, "p"); set_text(m, U_S, "u");
    set_binary(m, P_BIN, p_bin, sizeof p_bin); set_binary(m, U_BIN, u_bin, sizeof u_bin);
    m->cell[T_LAST].f64 = 0.0;
}

void model_calculate(Instance *m) {
    int n = m->steps;
    double t = n ? m->cell[T_LAST].f64 : m->time;
    Cell *c = m->cell;
    c[Y_F64].f64 = c[P_F64].f64 * c[U_F64].f64 + t;
    c[Y_F32].f32 = 1.5f * c[U_F32].f32 + (float)n;
    c[Y_I8].i8 = (int8_t)(c[U_I8].i8 - n);
    c[Y_U8].u8 = (uint8_t)(c[U_U8].u8 + n);
    c[Y_I16].i16 = (int16_t)(2 * c[U_I16].i16 + n);
    c[Y_U16].u16 = (uint16_t)(c[U_U16].u16 + n);
    c[Y_I32].i32 = c[U_I32].i32 + c[P_K].i32 * n;
    c[Y_U32].u32 = c[U_U32].u32 + (uint32_t)n;
    c[Y_I64].i64 = 3 * c[U_I64].i64 + n;
    c[Y_U64].u64 = c[U_U64].u64 + (uint64_t)n;
    c[Y_B].b = (fmi3Boolean)(c[U_B].b ^ (n & 1));
    c[Y_E].i64 = 1 + (c[U_E].i64 + n) % 3;
    for (int i = 0; i < 6; i++) c[Y_A + i].f64 = (n + 1) * c[U_A + i].f64 + 3 * (i / 3) + i % 3;
    for (int j = 0; j < 3; j++) c[Y_IA + j].i32 = (j + 1) * n;
    snprintf(m->text[Y_S], NCHARS, "%.60s%.60s%d", m->text[P_S], m->text[U_S], n);
    size_t np = m->size[P_BIN], nu = m->size[U_BIN];
    if (np + nu > NCHARS) nu = NCHARS - np;
    memcpy(m->text[Y_BIN], m->text[P_BIN], np);
    for (size_t j = 0; j < nu; j++) m->text[Y_BIN][np + j] = (char)((uint8_t)m->text[U_BIN][j] + n);
    m->size[Y_BIN] = np + nu;
}

fmi3Status model_step(Instance *m, double t, double h) {
    m->steps++;
    m->cell[T_LAST].f64 = t;
    m->time = t + h;
    model_calculate(m);
    return fmi3OK;
}
