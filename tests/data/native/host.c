/* A plain C host for the native wcfmi FMUs (tests/test_native_fmu.py compiles it): no Python anywhere.
 *
 *   host STEPS SO GUID IN_VRS OUT_VRS [SO GUID IN_VRS OUT_VRS ...]
 *
 * IN_VRS and OUT_VRS are comma-separated value references of Real inputs and outputs ("-" for none). The host
 * loads every FMU at once, instantiates each twice, steps both instances STEPS steps of 1 ms with the same
 * inputs (and checks they agree), checks that a NaN input and a wrong reference are refused and logged, saves
 * the state of one, serializes it, restores it into the other and checks that both continue alike, frees
 * everything and unloads; then loads, steps, frees and unloads the first FMU again; and last checks that no
 * libpython is mapped in the process. Exit 0 when all went well. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_FMUS 16
#define MAX_VRS 64

typedef struct {
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    const char *guid;
    fmi2ValueReference in[MAX_VRS], out[MAX_VRS];
    size_t n_in, n_out;
} fmu;

/* Messages are counted by status, not printed: a clean run writes nothing (the sanitizer test reads stderr). */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    int *counts = env;
    char text[4096];
    va_list args;
    (void)name;
    (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args); /* formatted, as a host does */
    va_end(args);
    if (status >= fmi2OK && status <= fmi2Pending) {
        ++counts[status];
    }
}

static int logged[fmi2Pending + 1];

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, logged};

static int fail(const char *what, const char *detail) {
    fprintf(stderr, "host: %s %s\n", what, detail);
    return 0;
}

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

#define LOAD(field, name)                                                                                   \
    do {                                                                                                    \
        *(void **)&f->field = dlsym(f->lib, name);                                                          \
        if (f->field == NULL) {                                                                             \
            return fail("missing symbol", name);                                                            \
        }                                                                                                   \
    } while (0)

static int load(fmu *f, const char *path) {
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        return fail("cannot load", dlerror());
    }
    LOAD(instantiate, "fmi2Instantiate");
    LOAD(free_instance, "fmi2FreeInstance");
    LOAD(setup, "fmi2SetupExperiment");
    LOAD(enter, "fmi2EnterInitializationMode");
    LOAD(exit_init, "fmi2ExitInitializationMode");
    LOAD(set_real, "fmi2SetReal");
    LOAD(get_real, "fmi2GetReal");
    LOAD(do_step, "fmi2DoStep");
    LOAD(terminate, "fmi2Terminate");
    LOAD(get_state, "fmi2GetFMUstate");
    LOAD(set_state, "fmi2SetFMUstate");
    LOAD(free_state, "fmi2FreeFMUstate");
    LOAD(state_size, "fmi2SerializedFMUstateSize");
    LOAD(serialize, "fmi2SerializeFMUstate");
    LOAD(deserialize, "fmi2DeSerializeFMUstate");
    return 1;
}

static fmi2Component start(const fmu *f, const char *name) {
    fmi2Component c = f->instantiate(name, fmi2CoSimulation, f->guid, "", &callbacks, fmi2False, fmi2False);
    if (c == NULL || f->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || f->enter(c) != fmi2OK
        || f->exit_init(c) != fmi2OK) {
        fail("cannot instantiate and initialize", f->guid);
        return NULL;
    }
    return c;
}

/* One step of both instances with the same smooth inputs; their outputs must be finite and equal. */
static int step(const fmu *f, fmi2Component a, fmi2Component b, int k) {
    double u[MAX_VRS], ya[MAX_VRS], yb[MAX_VRS], t = 1e-3 * k;
    size_t i;
    for (i = 0; i < f->n_in; ++i) {
        u[i] = fabs(0.5 * sin(2.0 * t * (double)(i + 1))); /* >= 0: the plant's hand impedance inputs are */
    }
    if (f->set_real(a, f->in, f->n_in, u) != fmi2OK || f->set_real(b, f->in, f->n_in, u) != fmi2OK
        || f->do_step(a, t, 1e-3, fmi2True) != fmi2OK || f->do_step(b, t, 1e-3, fmi2True) != fmi2OK
        || f->get_real(a, f->out, f->n_out, ya) != fmi2OK || f->get_real(b, f->out, f->n_out, yb) != fmi2OK) {
        return fail("a step failed:", f->guid);
    }
    for (i = 0; i < f->n_out; ++i) {
        if (!isfinite(ya[i]) || ya[i] != yb[i]) {
            return fail("two instances disagree or an output is not finite:", f->guid);
        }
    }
    return 1;
}

/* The refusals, logged and survived: a NaN input is a Discard with the state kept, a reference that names no
 * variable an Error; the instance steps on afterwards. */
static int refusals(const fmu *f, fmi2Component a, int k) {
    double nan_input = NAN, y;
    fmi2ValueReference nowhere = 1000000;
    int discards = logged[fmi2Discard], errors = logged[fmi2Error];
    if (f->n_in == 0) {
        return 1;
    }
    if (f->set_real(a, f->in, 1, &nan_input) != fmi2OK || f->do_step(a, 1e-3 * k, 1e-3, fmi2True) != fmi2Discard
        || logged[fmi2Discard] != discards + 1) {
        return fail("a NaN input is not a logged Discard:", f->guid);
    }
    if (f->get_real(a, &nowhere, 1, &y) != fmi2Error || logged[fmi2Error] != errors + 1) {
        return fail("a reference to no variable is not a logged Error:", f->guid);
    }
    return 1;
}

/* Save a's state, serialize it, restore it into b through a deserialized copy. */
static int copy_state(const fmu *f, fmi2Component a, fmi2Component b) {
    fmi2FMUstate saved = NULL, restored = NULL;
    size_t size = 0;
    fmi2Byte *bytes;
    int ok;
    if (f->get_state(a, &saved) != fmi2OK || f->state_size(a, saved, &size) != fmi2OK) {
        return fail("cannot save the state of", f->guid);
    }
    bytes = malloc(size);
    ok = bytes != NULL && f->serialize(a, saved, bytes, size) == fmi2OK
         && f->deserialize(b, bytes, size, &restored) == fmi2OK && f->set_state(b, restored) == fmi2OK;
    free(bytes);
    f->free_state(a, &saved);
    f->free_state(b, &restored);
    return ok ? 1 : fail("cannot serialize and restore the state of", f->guid);
}

static int no_libpython(void) {
    char line[4096];
    FILE *maps = fopen("/proc/self/maps", "r");
    int clean = 1;
    if (maps == NULL) {
        return fail("cannot read", "/proc/self/maps");
    }
    while (fgets(line, sizeof line, maps) != NULL) {
        if (strstr(line, "libpython") != NULL) {
            clean = fail("libpython is mapped:", line);
        }
    }
    fclose(maps);
    return clean;
}

int main(int argc, char **argv) {
    static fmu fmus[MAX_FMUS];
    fmi2Component a[MAX_FMUS], b[MAX_FMUS];
    int steps, n = 0, i, k;
    if (argc < 6 || (argc - 2) % 4 != 0 || (argc - 2) / 4 > MAX_FMUS) {
        fprintf(stderr, "usage: host STEPS SO GUID IN_VRS OUT_VRS [SO GUID IN_VRS OUT_VRS ...]\n");
        return 2;
    }
    steps = atoi(argv[1]);
    for (i = 2; i + 3 < argc; i += 4, ++n) {
        fmus[n].guid = argv[i + 1];
        fmus[n].n_in = parse_vrs(argv[i + 2], fmus[n].in);
        fmus[n].n_out = parse_vrs(argv[i + 3], fmus[n].out);
        if (!load(&fmus[n], argv[i])) {
            return 1;
        }
    }
    for (i = 0; i < n; ++i) { /* every FMU loaded, two instances of each alive at once */
        a[i] = start(&fmus[i], "a");
        b[i] = start(&fmus[i], "b");
        if (a[i] == NULL || b[i] == NULL) {
            return 1;
        }
    }
    for (k = 0; k < steps; ++k) {
        for (i = 0; i < n; ++i) {
            if (!step(&fmus[i], a[i], b[i], k)) {
                return 1;
            }
        }
    }
    for (i = 0; i < n; ++i) {
        if (!refusals(&fmus[i], a[i], steps)) {
            return 1;
        }
        for (k = 0; k < 10; ++k) { /* b diverges, then gets a's state back: both continue alike */
            if (fmus[i].set_real(b[i], fmus[i].in, fmus[i].n_in, (double[MAX_VRS]){1.0}) != fmi2OK
                || fmus[i].do_step(b[i], 1e-3 * (steps + k), 1e-3, fmi2True) != fmi2OK) {
                fail("a step failed:", fmus[i].guid);
                return 1;
            }
        }
        if (!copy_state(&fmus[i], a[i], b[i])) {
            return 1;
        }
        for (k = steps; k < steps + 10; ++k) {
            if (!step(&fmus[i], a[i], b[i], k)) {
                return 1;
            }
        }
        fmus[i].terminate(a[i]);
        fmus[i].terminate(b[i]);
        fmus[i].free_instance(a[i]);
        fmus[i].free_instance(b[i]);
    }
    for (i = 0; i < n; ++i) {
        dlclose(fmus[i].lib);
    }
    if (!load(&fmus[0], argv[2])) { /* reload after unloading */
        return 1;
    }
    a[0] = start(&fmus[0], "again");
    b[0] = start(&fmus[0], "again too");
    if (a[0] == NULL || b[0] == NULL) {
        return 1;
    }
    for (k = 0; k < 100; ++k) {
        if (!step(&fmus[0], a[0], b[0], k)) {
            return 1;
        }
    }
    fmus[0].free_instance(a[0]);
    fmus[0].free_instance(b[0]);
    dlclose(fmus[0].lib);
    return no_libpython() ? 0 : 3;
}
