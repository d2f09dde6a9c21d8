/* A plain C host that steps native wcfmi FMUs and prints their outputs bit for bit, on Linux (dlopen) and on
 * Windows (LoadLibrary) alike: tests/test_native_portable.py compiles it for every platform it can run (here, under
 * wine, under qemu-user) and compares the platforms' binaries of the same FMU.
 *
 *   portable_host STEPS LIB GUID IN_VRS OUT_VRS [LIB GUID IN_VRS OUT_VRS ...]
 *
 * IN_VRS and OUT_VRS are comma-separated value references of Real inputs and outputs ("-" for none). Each FMU is
 * instantiated, initialized and stepped STEPS steps of 1 ms; input i at step k is a triangle wave between 0 and 0.5
 * of period 400 / (i + 1) steps, made with integer arithmetic and one exact division (no libm: every platform
 * feeds the same bits). After every step one line "FMU STEP BITS..." is printed, BITS the 16 hex digits of each
 * output's IEEE 754 double. Exit 0 when every call returned fmi2OK. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
#define OPEN(path) LoadLibraryA(path)
#define SYMBOL(lib, name) ((void *)GetProcAddress(lib, name))
#else
#include <dlfcn.h>
typedef void *library;
#define OPEN(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

#define MAX_FMUS 16
#define MAX_VRS 64

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2Component c;
    fmi2ValueReference in[MAX_VRS], out[MAX_VRS];
    size_t n_in, n_out;
} fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    (void)category;
    if (status != fmi2OK) {
        fprintf(stderr, "portable_host: %s: %s\n", name, message);
    }
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static size_t parse_vrs(const char *text, fmi2ValueReference *vrs) {
    size_t n = 0;
    char *end;
    if (strcmp(text, "-") == 0) {
        return 0;
    }
    while (*text != '\0' && n < MAX_VRS) {
        vrs[n++] = (fmi2ValueReference)strtoul(text, &end, 10);
        text = *end == ',' ? end + 1 : end;
    }
    return n;
}

static int fail(const char *what, const char *detail) {
    fprintf(stderr, "portable_host: %s %s\n", what, detail);
    return 0;
}

static int start(fmu *f, const char *path, const char *guid) {
    library lib = OPEN(path);
    if (lib == NULL) {
        return fail("cannot load", path);
    }
#define LOAD(field, name)                                                                                   \
    if ((*(void **)&f->field = SYMBOL(lib, name)) == NULL) {                                                \
        return fail("missing symbol", name);                                                                \
    }
    LOAD(instantiate, "fmi2Instantiate")
    LOAD(setup, "fmi2SetupExperiment")
    LOAD(enter, "fmi2EnterInitializationMode")
    LOAD(exit_init, "fmi2ExitInitializationMode")
    LOAD(set_real, "fmi2SetReal")
    LOAD(get_real, "fmi2GetReal")
    LOAD(do_step, "fmi2DoStep")
    f->c = f->instantiate("portable", fmi2CoSimulation, guid, "", &callbacks, fmi2False, fmi2False);
    if (f->c == NULL || f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || f->enter(f->c) != fmi2OK
        || f->exit_init(f->c) != fmi2OK) {
        return fail("cannot instantiate and initialize", path);
    }
    return 1;
}

static int step(fmu *f, int index, int k) {
    double u[MAX_VRS], y[MAX_VRS];
    size_t i;
    for (i = 0; i < f->n_in; ++i) {
        int phase = (int)((k * (int)(i + 1)) % 400);
        u[i] = (phase < 200 ? phase : 400 - phase) / 400.0;
    }
    if (f->set_real(f->c, f->in, f->n_in, u) != fmi2OK || f->do_step(f->c, 1e-3 * k, 1e-3, fmi2True) != fmi2OK
        || f->get_real(f->c, f->out, f->n_out, y) != fmi2OK) {
        return fail("a step failed", "");
    }
    printf("%d %d", index, k);
    for (i = 0; i < f->n_out; ++i) {
        unsigned long long bits;
        memcpy(&bits, &y[i], sizeof bits);
        printf(" %016llx", bits);
    }
    printf("\n");
    return 1;
}

int main(int argc, char **argv) {
    static fmu fmus[MAX_FMUS];
    int steps, n = 0, i, k;
    if (argc < 6 || (argc - 2) % 4 != 0 || (argc - 2) / 4 > MAX_FMUS) {
        fprintf(stderr, "usage: portable_host STEPS LIB GUID IN_VRS OUT_VRS [LIB GUID IN_VRS OUT_VRS ...]\n");
        return 2;
    }
    steps = atoi(argv[1]);
    for (i = 2; i + 3 < argc; i += 4, ++n) {
        fmus[n].n_in = parse_vrs(argv[i + 2], fmus[n].in);
        fmus[n].n_out = parse_vrs(argv[i + 3], fmus[n].out);
        if (!start(&fmus[n], argv[i], argv[i + 1])) {
            return 1;
        }
    }
    for (k = 0; k < steps; ++k) {
        for (i = 0; i < n; ++i) {
            if (!step(&fmus[i], i, k)) {
                return 1;
            }
        }
    }
    return 0;
}
