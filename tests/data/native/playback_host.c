/* A plain C host that plays the native User FMU's recording (tests/test_native_fmu.py builds it with the
 * sanitizers): no Python anywhere.
 *
 *   playback_host SO GUID RESOURCES SOURCE_VR RECORDING_VR OUT_VR STEPS
 *
 * RESOURCES is the fmuResourceLocation to pass (a file URI); source and recording are set to their second item
 * (playback, the recording the FMU carries). The host steps STEPS steps of 1 ms, which must see the output
 * OUT_VR move and stay finite; then checks that a resources location without the table is an Error when
 * initialization ends, logged, and that both instances free cleanly. Exit 0 when all went well. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static int errors;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[4096];
    va_list args;
    (void)env;
    (void)name;
    (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    errors += status == fmi2Error;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static int fail(const char *what) {
    fprintf(stderr, "playback_host: %s\n", what);
    return 1;
}

int main(int argc, char **argv) {
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2ValueReference selectors[2], out;
    const fmi2Integer items[2] = {2, 2};
    fmi2Component c, bad;
    double y, lo = 0.0, hi = 0.0;
    int k, steps;
    if (argc != 8) {
        fprintf(stderr, "usage: playback_host SO GUID RESOURCES SOURCE_VR RECORDING_VR OUT_VR STEPS\n");
        return 2;
    }
    selectors[0] = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    selectors[1] = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    out = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    steps = atoi(argv[7]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        return fail(dlerror());
    }
    *(void **)&instantiate = dlsym(lib, "fmi2Instantiate");
    *(void **)&free_instance = dlsym(lib, "fmi2FreeInstance");
    *(void **)&enter = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)&exit_init = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)&set_integer = dlsym(lib, "fmi2SetInteger");
    *(void **)&get_real = dlsym(lib, "fmi2GetReal");
    *(void **)&do_step = dlsym(lib, "fmi2DoStep");
    c = instantiate("user", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
    if (c == NULL || enter(c) != fmi2OK || set_integer(c, selectors, 2, items) != fmi2OK || exit_init(c) != fmi2OK) {
        return fail("cannot initialize the playback");
    }
    for (k = 0; k < steps; ++k) {
        if (do_step(c, 1e-3 * k, 1e-3, fmi2True) != fmi2OK || get_real(c, &out, 1, &y) != fmi2OK || !isfinite(y)) {
            return fail("a step failed or an output is not finite");
        }
        lo = y < lo ? y : lo;
        hi = y > hi ? y : hi;
    }
    if (!(hi - lo > 1.0)) {
        return fail("the recording did not play");
    }
    bad = instantiate("bad", fmi2CoSimulation, argv[2], "file:///nonexistent/resources", &callbacks, fmi2False,
                      fmi2False);
    if (bad == NULL || enter(bad) != fmi2OK || set_integer(bad, selectors, 2, items) != fmi2OK
        || exit_init(bad) != fmi2Error || errors != 1) {
        return fail("resources without the table are not a logged Error");
    }
    free_instance(bad);
    free_instance(c);
    dlclose(lib);
    return 0;
}
