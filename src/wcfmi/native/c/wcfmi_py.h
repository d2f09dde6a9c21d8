/* Python's float semantics, where a kernel must reproduce them to give the Python model's numbers and messages.
 * Header-only (static inline), shared by the kernels and the FMI wrapper. */
#ifndef WCFMI_PY_H
#define WCFMI_PY_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Enough for any double as Python's repr writes it. */
#define WC_REPR_LEN 40

/* Python's x ** y: libm's pow at run time. The exponent goes through a volatile so that the compiler does not
 * fold pow(x, 2.0) into x * x, which rounds differently in the last bit for about 0.08 % of values. */
static inline double wc_py_pow(double x, double y) {
    volatile double e = y;
    return pow(x, e);
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond it. */
static inline double wc_py_max(double a, double b) { return b > a ? b : a; }
static inline double wc_py_min(double a, double b) { return b < a ? b : a; }

/* Python's repr of a float (the shortest digits that read back, exponent form below 1e-4 and from 1e16, ".0" on
 * an integral value), so that messages read as the Python model's; returns out. */
static inline const char *wc_py_repr(double x, char *out, size_t len) {
    char buf[WC_REPR_LEN];
    int p = 1, e;
    if (!isfinite(x)) {
        snprintf(out, len, "%s", isnan(x) ? "nan" : (x > 0.0 ? "inf" : "-inf"));
        return out;
    }
    for (; p < 17; ++p) {
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        if (strtod(buf, NULL) == x) {
            break;
        }
    }
    snprintf(buf, sizeof buf, "%.*e", p - 1, x);
    e = atoi(strchr(buf, 'e') + 1);
    if (e < -4 || e >= 16) { /* as it is, cut to len (callers' buffers may be shorter than WC_REPR_LEN) */
        size_t n = strlen(buf) < len ? strlen(buf) : len - 1;
        memcpy(out, buf, n);
        out[n] = '\0';
    } else {
        int decimals = p - 1 - e > 0 ? p - 1 - e : 0;
        snprintf(out, len, decimals ? "%.*f" : "%.*f.0", decimals, x);
    }
    return out;
}

#endif
