/* wcfmi._csvformat: a block of float64 rows as CSV lines, formatted with the GIL released.
 *
 * The writer thread of wcfmi.results formats the results in blocks; in Python (orjson, repr) the formatting
 * holds the GIL and competes with the stepping loop for it. Here a whole block is formatted between
 * Py_BEGIN_ALLOW_THREADS and Py_END_ALLOW_THREADS, so the loop runs on while the writer formats.
 *
 * Every value is written as Python's repr writes it: the shortest decimal that reads back to the same double,
 * the closest to it among those, the even one of two as close (Steele & White's, Gay's and Ryu's choice); the
 * exponent form past 1e16 and below 1e-4 ("0.003", "1e-05", "1.5e+16", "-0.0", "inf", "nan"). The columns
 * marked integral are written as int() writes their whole values ("7", not "7.0"). write_block also writes
 * the lines to the file with the GIL released: the writer thread takes the GIL only to start and end a block.
 *
 * The digits: R. Giulietti's Schubfach ("The Schubfach way to render doubles", 2020), written from the paper:
 * with k = floor(log10(2^q)) the decimals of scale 10^k are finer than the double's spacing 2^q, so the double's
 * rounding interval holds at most one multiple of 10^(k+1) (if any, that is the shortest decimal) and else one of
 * the two multiples of 10^k about v. The interval's bounds and v are scaled by 10^-k with a 126-bit
 * approximation g of 10^-k (table pow10.h, written by setup.py) and rounded to odd, which keeps every comparison
 * with a multiple of 10^k exact.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <string.h>
#ifdef _WIN32
#include <io.h>
#else
#include <unistd.h>
#endif

#include "wcfmi_pow10.h" /* G[k - K_MIN] = {g >> 63, g & (2^63 - 1)}, g = floor(10^-k 2^(125 - r)) + 1 */

#define CELL 32 /* at most 24 characters a value ("-2.2250738585072014e-308"), and its comma */
#define SLACK 64 /* written past the last value (fixed-size copies) */

static uint64_t mul_high(uint64_t a, uint64_t b) { /* (a b) >> 64 */
#if defined(__SIZEOF_INT128__)
    return (uint64_t)(((unsigned __int128)a * b) >> 64);
#else
    uint64_t a0 = (uint32_t)a, a1 = a >> 32, b0 = (uint32_t)b, b1 = b >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t middle = (p00 >> 32) + (uint32_t)p01 + (uint32_t)p10;
    return p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32);
#endif
}

/* g cp / 2^127, rounded to odd (its last bit set when inexact): g = g1 2^63 + g0, cp < 2^63. */
static uint64_t round_to_odd(uint64_t g1, uint64_t g0, uint64_t cp) {
    uint64_t x1 = mul_high(g0, cp);
    uint64_t y0 = g1 * cp, y1 = mul_high(g1, cp);
    uint64_t z = (y0 >> 1) + x1;
    uint64_t vbp = y1 + (z >> 63);
    const uint64_t mask = (UINT64_C(1) << 63) - 1;
    return vbp | (((z & mask) + mask) >> 63);
}

static int floor_log10_pow2(int q) { return (int)(((int64_t)q * INT64_C(661971961083)) >> 41); }
static int floor_log10_three_quarters_pow2(int q) {
    return (int)(((int64_t)q * INT64_C(661971961083) - INT64_C(274743187321)) >> 41);
}
static int floor_log2_pow10(int e) { return (int)(((int64_t)e * INT64_C(913124641741)) >> 38); }

/* The shortest decimal f 10^e of the positive finite double with fraction c and binary exponent q (v = c 2^q). */
static void shortest(uint64_t c, int q, int regular, uint64_t *f, int *e) {
    uint64_t out = c & 1, cb = c << 2, cbr = cb + 2, cbl;
    int k;
    if (regular) {
        cbl = cb - 2;
        k = floor_log10_pow2(q);
    } else { /* c = 2^52: the spacing below v is half the one above */
        cbl = cb - 1;
        k = floor_log10_three_quarters_pow2(q);
    }
    int h = q + floor_log2_pow10(-k) + 2;
    const uint64_t *g = G[k - K_MIN];
    uint64_t vb = round_to_odd(g[0], g[1], cb << h);
    uint64_t vbl = round_to_odd(g[0], g[1], cbl << h);
    uint64_t vbr = round_to_odd(g[0], g[1], cbr << h);
    uint64_t s = vb >> 2;
    uint64_t sp10 = s / 10 * 10, tp10 = sp10 + 10; /* the multiples of 10^(k+1) about v */
    int upin = vbl + out <= sp10 << 2, wpin = (tp10 << 2) + out <= vbr;
    if (upin != wpin) {
        *f = upin ? sp10 : tp10;
        *e = k;
        return;
    }
    uint64_t t = s + 1; /* those of 10^k */
    int uin = vbl + out <= s << 2, win = (t << 2) + out <= vbr;
    if (uin != win) {
        *f = uin ? s : t;
        *e = k;
        return;
    }
    int64_t cmp = (int64_t)(vb - ((s + t) << 1)); /* both in: the closer, the even one of a tie */
    *f = cmp < 0 || (cmp == 0 && (s & 1) == 0) ? s : t;
    *e = k;
}

static const char PAIRS[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

static const uint64_t POW10[20] = {
    UINT64_C(1), UINT64_C(10), UINT64_C(100), UINT64_C(1000), UINT64_C(10000), UINT64_C(100000),
    UINT64_C(1000000), UINT64_C(10000000), UINT64_C(100000000), UINT64_C(1000000000), UINT64_C(10000000000),
    UINT64_C(100000000000), UINT64_C(1000000000000), UINT64_C(10000000000000), UINT64_C(100000000000000),
    UINT64_C(1000000000000000), UINT64_C(10000000000000000), UINT64_C(100000000000000000),
    UINT64_C(1000000000000000000), UINT64_C(10000000000000000000),
};

/* How many decimal digits x > 0 has. */
static int digit_count(uint64_t x) {
#if defined(__GNUC__)
    int bits = 64 - __builtin_clzll(x);
#else
    int bits = 64;
    for (uint64_t y = x; !(y >> 63); y <<= 1) --bits;
#endif
    int n = (bits * 1233) >> 12; /* floor(bits log10(2)): n or n - 1 digits */
    return n + (n < 20 && x >= POW10[n]);
}

/* The 8 decimal digits of x < 10^8 at out. */
static void put8(char *out, uint32_t x) {
    uint32_t hi = x / 10000, lo = x % 10000;
    memcpy(out, PAIRS + 2 * (hi / 100), 2);
    memcpy(out + 2, PAIRS + 2 * (hi % 100), 2);
    memcpy(out + 4, PAIRS + 2 * (lo / 100), 2);
    memcpy(out + 6, PAIRS + 2 * (lo % 100), 2);
}

/* The decimal digits of x > 0 at digits (room for 24, no leading zero): how many. */
static int put_digits(char *digits, uint64_t x) {
    char all[48]; /* the 24 digits, then room for the fixed-size copy below */
    uint64_t top = x / 100000000;
    put8(all + 16, (uint32_t)(x % 100000000));
    put8(all + 8, (uint32_t)(top % 100000000));
    put8(all, (uint32_t)(top / 100000000)); /* x < 2^64 < 10^20: the first 4 of these 24 are zeros */
    int n = digit_count(x);
    memcpy(digits, all + 24 - n, 24);
    return n;
}

/* One double as repr writes it, at out (room for 64 characters, some written past the value); the end. */
static char *put_double(char *out, double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    uint64_t fraction = bits & ((UINT64_C(1) << 52) - 1);
    int biased = (int)(bits >> 52 & 0x7ff);
    if (biased == 0x7ff) {
        if (fraction) {
            memcpy(out, "nan", 3);
            return out + 3;
        }
        if (bits >> 63) *out++ = '-';
        memcpy(out, "inf", 3);
        return out + 3;
    }
    if (bits >> 63) *out++ = '-';
    if (biased == 0 && fraction == 0) {
        memcpy(out, "0.0", 3);
        return out + 3;
    }
    uint64_t f;
    int e;
    if (biased) {
        shortest(fraction | UINT64_C(1) << 52, biased - 1075, fraction != 0 || biased == 1, &f, &e);
    } else {
        shortest(fraction, -1074, 1, &f, &e);
    }
    char digits[48];
    int n = put_digits(digits, f);
    int point = e + n; /* value = 0.digits x 10^point, repr's decpt */
    while (digits[n - 1] == '0') --n;
    if (point <= -4 || point > 16) { /* repr's exponent form: "1e-05", "1.5e+16" */
        out[0] = digits[0];
        out[1] = '.';
        memcpy(out + 2, digits + 1, 24);
        out += n > 1 ? n + 1 : 1;
        int exponent = point - 1;
        *out++ = 'e';
        *out++ = exponent < 0 ? '-' : '+';
        if (exponent < 0) exponent = -exponent;
        if (exponent >= 100) *out++ = (char)('0' + exponent / 100);
        memcpy(out, PAIRS + 2 * (exponent % 100), 2);
        return out + 2;
    }
    if (point <= 0) { /* "0.000ddd": at most 3 zeros */
        memcpy(out, "0.000", 5);
        out += 2 - point;
        memcpy(out, digits, 24);
        return out + n;
    }
    if (point < n) { /* "ddd.ddd" */
        memcpy(out, digits, 24);
        out += point;
        *out++ = '.';
        memcpy(out, digits + point, 24);
        return out + n - point;
    }
    memcpy(out, digits, 24); /* "ddd000.0": at most 16 zeros */
    out += n;
    memcpy(out, "0000000000000000", 16);
    out += point - n;
    memcpy(out, ".0", 2);
    return out + 2;
}

#define INT_LIMIT 9223372036854775808.0 /* 2^63: whole values below it are written through int64 */

/* The block's CSV lines into out (room for CELL a value); the end, or NULL when an integral column holds a
 * whole number of 2^63 or more (int() of it: left to Python). */
static char *put_block(char *out, const double *rows, Py_ssize_t n, Py_ssize_t m, const unsigned char *integral) {
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double *row = rows + i * m;
        for (Py_ssize_t j = 0; j < m; ++j) {
            double value = row[j];
            if (integral != NULL && integral[j] && isfinite(value) && value == trunc(value)) {
                if (fabs(value) >= INT_LIMIT) return NULL;
                int64_t whole = (int64_t)value;
                if (whole < 0) *out++ = '-';
                uint64_t magnitude = whole < 0 ? (uint64_t)0 - (uint64_t)whole : (uint64_t)whole;
                if (magnitude == 0) {
                    *out++ = '0';
                } else {
                    out += put_digits(out, magnitude);
                }
            } else {
                out = put_double(out, value);
            }
            *out++ = j + 1 < m ? ',' : '\n';
        }
    }
    return out;
}

/* Write all of text to fd; 0, or the errno of the failed write. */
static int write_all(int fd, const char *text, size_t size) {
    while (size > 0) {
#ifdef _WIN32
        int chunk = _write(fd, text, size > 1u << 30 ? 1u << 30 : (unsigned)size);
#else
        ssize_t chunk = write(fd, text, size);
#endif
        if (chunk < 0) {
            if (errno == EINTR) continue;
            return errno;
        }
        text += chunk;
        size -= (size_t)chunk;
    }
    return 0;
}

/* format_block's and write_block's work: the block's lines, as bytes (fd < 0) or written to fd (then True);
 * None where an integral column holds a whole number of 2^63 or more. */
static PyObject *format_or_write(PyObject *rows_object, PyObject *integral_object, int fd) {
    Py_buffer rows, integral;
    if (PyObject_GetBuffer(rows_object, &rows, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    if (rows.ndim != 2 || rows.itemsize != 8 || rows.format == NULL || strcmp(rows.format, "d") != 0) {
        PyErr_Format(PyExc_ValueError, "_csvformat: rows must be a C-contiguous 2-D float64 array, got %d-D '%s'",
                     rows.ndim, rows.format == NULL ? "B" : rows.format);
        PyBuffer_Release(&rows);
        return NULL;
    }
    Py_ssize_t n = rows.shape[0], m = rows.shape[1];
    int has_integral = integral_object != Py_None;
    if (has_integral) {
        if (PyObject_GetBuffer(integral_object, &integral, PyBUF_C_CONTIGUOUS) < 0) {
            PyBuffer_Release(&rows);
            return NULL;
        }
        if (integral.len != m) {
            PyErr_Format(PyExc_ValueError, "_csvformat: integral holds %zd flags for %zd columns", integral.len, m);
            PyBuffer_Release(&integral);
            PyBuffer_Release(&rows);
            return NULL;
        }
    }
    PyObject *result = NULL;
    char *text = PyMem_RawMalloc((size_t)(n * m * CELL + SLACK));
    if (text == NULL) {
        PyErr_NoMemory();
    } else {
        const double *values = rows.buf;
        const unsigned char *flags = has_integral ? integral.buf : NULL;
        char *end;
        int failed = 0;
        Py_BEGIN_ALLOW_THREADS
        end = put_block(text, values, n, m, flags);
        if (end != NULL && fd >= 0) failed = write_all(fd, text, (size_t)(end - text));
        Py_END_ALLOW_THREADS
        if (end == NULL) {
            result = Py_None;
            Py_INCREF(result);
        } else if (failed) {
            errno = failed;
            PyErr_SetFromErrno(PyExc_OSError);
        } else if (fd >= 0) {
            result = Py_True;
            Py_INCREF(result);
        } else {
            result = PyBytes_FromStringAndSize(text, end - text);
        }
        PyMem_RawFree(text);
    }
    if (has_integral) PyBuffer_Release(&integral);
    PyBuffer_Release(&rows);
    return result;
}

static PyObject *format_block(PyObject *module, PyObject *args) {
    (void)module;
    PyObject *rows, *integral = Py_None;
    if (!PyArg_ParseTuple(args, "O|O:format_block", &rows, &integral)) return NULL;
    return format_or_write(rows, integral, -1);
}

static PyObject *write_block(PyObject *module, PyObject *args) {
    (void)module;
    int fd;
    PyObject *rows, *integral = Py_None;
    if (!PyArg_ParseTuple(args, "iO|O:write_block", &fd, &rows, &integral)) return NULL;
    if (fd < 0) {
        PyErr_Format(PyExc_ValueError, "write_block: file descriptor %d", fd);
        return NULL;
    }
    return format_or_write(rows, integral, fd);
}

static PyMethodDef METHODS[] = {
    {"format_block", format_block, METH_VARARGS,
     "format_block(rows, integral=None, /) -> bytes | None\n\n"
     "CSV lines of a C-contiguous 2-D float64 array, each value as repr writes it, the columns where integral\n"
     "(one byte a column) is true as integers where whole; None when such a value is 2**63 or more.\n"
     "Formats with the GIL released."},
    {"write_block", write_block, METH_VARARGS,
     "write_block(fd, rows, integral=None, /) -> bool | None\n\n"
     "format_block's lines written to the file descriptor fd (True), formatted and written with the GIL released;\n"
     "None (nothing written) when an integral value is 2**63 or more."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef MODULE = {
    PyModuleDef_HEAD_INIT, "_csvformat", "CSV lines of float64 blocks, formatted with the GIL released.", -1,
    METHODS, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__csvformat(void) { return PyModule_Create(&MODULE); }
