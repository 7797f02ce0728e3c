/*
 * A minimal FMI 2.0 co-simulation host that is not Python: it dlopens an
 * extracted FMU's binaries/linux64/<modelIdentifier>.so (RTLD_NOW|RTLD_LOCAL,
 * no LD_PRELOAD), instantiates, initialises, runs N steps and terminates.
 *
 *   host <fmu dir> <modelIdentifier> <guid> <steps> <h> [r<vr>=<value> ...] [o<vr> ...]
 *
 * r<vr>=<value> sets a Real before initialisation; o<vr> prints that Real after
 * the last step as "out <vr> <value>" (%.17g). Logger messages are printed as
 * "log <status> <category> <message>". Exit status: 0 ok, 2 bad usage or load
 * failure, 3 fmi2Instantiate returned NULL, 4 an FMI call failed.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)name;
    char text[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("log %d %s %s\n", (int)status, category ? category : "-", text);
    fflush(stdout);
}

#define LOAD(name)                                                           \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                      \
    if (name == NULL) {                                                      \
        fprintf(stderr, "missing %s\n", #name);                              \
        return 2;                                                            \
    }

#define CHECK(call)                                                          \
    do {                                                                     \
        fmi2Status st_ = (call);                                             \
        if (st_ > fmi2Warning) {                                             \
            printf("fail %s %d\n", #call, (int)st_);                         \
            return 4;                                                        \
        }                                                                    \
    } while (0)

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s <fmu dir> <modelIdentifier> <guid> <steps> <h> [r<vr>=<v>] [o<vr>]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);

    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        return 2;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance) LOAD(fmi2SetReal) LOAD(fmi2GetReal)

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2True);
    if (c == NULL) {
        printf("instantiate returned NULL\n");
        return 3;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    for (int i = 6; i < argc; i++) {
        if (argv[i][0] == 'r') {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i] + 1, NULL, 10);
            fmi2Real v = atof(strchr(argv[i], '=') + 1);
            CHECK(fmi2SetReal(c, &vr, 1, &v));
        }
    }
    CHECK(fmi2ExitInitializationMode(c));
    for (int k = 0; k < steps; k++) CHECK(fmi2DoStep(c, k * h, h, fmi2True));
    for (int i = 6; i < argc; i++) {
        if (argv[i][0] == 'o') {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i] + 1, NULL, 10);
            fmi2Real v;
            CHECK(fmi2GetReal(c, &vr, 1, &v));
            printf("out %u %.17g\n", vr, v);
        }
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    printf("done %d steps\n", steps);
    return 0;
}
