/* What a native wcfmi FMU needs to read its resources: the folder of fmuResourceLocation, and the little-endian
 * doubles of its table files (resources/<name>.wctable: wcfmi.native.recording). Included by the kernels and
 * FMUs that read a table (user.c, scenario.c). */
#ifndef WCFMI_RESOURCES_H
#define WCFMI_RESOURCES_H

#include <string.h>

/* The value of a hex digit, or -1. */
static int hex_digit(char c) {
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

/* The folder of fmuResourceLocation as a path ending in '/', into buf: a file URI (file:///p, file://localhost/p
 * or file:/p, %XX decoded, file:///C:/p as C:/p on Windows) or a plain path (taken as is). 0 for another scheme
 * or host, or a path longer than len. */
static int resource_folder(const char *uri, char *buf, size_t len) {
    const char *s = uri;
    const int is_uri = strncmp(s, "file:", 5) == 0;
    size_t n = 0;
    if (is_uri) {
        s += 5;
        if (strncmp(s, "//", 2) == 0) {
            s += 2;
            if (strncmp(s, "localhost", 9) == 0) {
                s += 9;
            }
            if (*s != '/') {
                return 0; /* a file on another host */
            }
        }
#ifdef _WIN32
        if (s[0] == '/' && s[1] != '\0' && s[2] == ':') {
            s++;
        }
#endif
    } else if (strstr(s, "://") != NULL) {
        return 0;
    }
    for (; *s != '\0' && n + 1 < len; ++s) {
        if (is_uri && s[0] == '%' && hex_digit(s[1]) >= 0 && hex_digit(s[2]) >= 0) {
            buf[n++] = (char)(hex_digit(s[1]) * 16 + hex_digit(s[2]));
            s += 2;
        } else {
            buf[n++] = *s;
        }
    }
    if (*s != '\0' || n + 2 > len) {
        return 0;
    }
    if (n == 0 || buf[n - 1] != '/') {
        buf[n++] = '/';
    }
    buf[n] = '\0';
    return 1;
}

/* A little-endian double of a table file (the byte order every target of the native build has in memory too,
 * decoded here so that the file means the same everywhere). */
static double le_double(const unsigned char *b) {
    unsigned long long bits = 0;
    double x;
    int i;
    for (i = 7; i >= 0; --i) {
        bits = bits << 8 | b[i];
    }
    memcpy(&x, &bits, sizeof x);
    return x;
}

#endif
