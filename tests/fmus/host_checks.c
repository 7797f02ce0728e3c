/*
 * A C FMI 2.0 co-simulation host (no Python) that runs one scripted session on
 * an extracted native FMU and reports every call's status and the messages the
 * FMU logged for it. The same source builds for Linux (dlopen) and, with
 * x86_64-w64-mingw32-gcc, for Windows (LoadLibrary; run under wine).
 *
 *   host_checks <fmu dir> <modelIdentifier> <guid> <steps> [args]
 *     in<vr>=<x>     a Real input, set before every step
 *     par<vr>=<x>    a Real parameter, set in initialization mode
 *     ipar<vr>=<n>   an Integer parameter, set in initialization mode
 *     out<vr>        a Real output printed after the run ("out <vr> %.17g")
 *     nan<vr>        the Real input made NaN for the non-finite-input check
 *     bad<vr>=<x>    a Real parameter value initialization must refuse
 *     ibad<vr>=<n>   an Integer parameter value initialization must refuse
 *
 * Each check prints the messages logged during it ("msg <status> <text>") and
 * then "check <label> <status>" (status of the call under test); the caller
 * (tests/fmus/test_native_hosts.py) asserts on them. Exit 0 when the script ran
 * to its end, 2 on a load or usage problem, 4 when a call that must succeed
 * failed ("fail <call> <status>").
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_platform.h"

#include "fmi2Functions.h"

#define MAXV 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    char text[8192];
    va_list ap;
    (void)env;
    (void)name;
    (void)category;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("msg %d %s\n", (int)status, text);
    fflush(stdout);
}

static void check(const char *label, fmi2Status st)
{
    printf("check %s %d\n", label, (int)st);
    fflush(stdout);
}

static fmi2InstantiateTYPE *Instantiate;
static fmi2SetupExperimentTYPE *SetupExperiment;
static fmi2EnterInitializationModeTYPE *EnterInit;
static fmi2ExitInitializationModeTYPE *ExitInit;
static fmi2DoStepTYPE *DoStep;
static fmi2TerminateTYPE *Terminate;
static fmi2FreeInstanceTYPE *FreeInstance;
static fmi2SetRealTYPE *SetReal;
static fmi2GetRealTYPE *GetReal;
static fmi2SetIntegerTYPE *SetInteger;
static fmi2GetFMUstateTYPE *GetFMUstate;
static fmi2SetFMUstateTYPE *SetFMUstate;
static fmi2FreeFMUstateTYPE *FreeFMUstate;
static fmi2SerializedFMUstateSizeTYPE *SerializedSize;
static fmi2SerializeFMUstateTYPE *Serialize;
static fmi2DeSerializeFMUstateTYPE *DeSerialize;

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2ValueReference in_vr[MAXV], par_vr[MAXV], ipar_vr[MAXV], out_vr[MAXV];
static double in_val[MAXV], par_val[MAXV];
static int ipar_val[MAXV];
static size_t n_in, n_par, n_ipar, n_out;

#define MUST(call)                                                           \
    do {                                                                     \
        fmi2Status st_ = (call);                                             \
        if (st_ > fmi2Warning) {                                             \
            printf("fail %s %d\n", #call, (int)st_);                         \
            exit(4);                                                         \
        }                                                                    \
    } while (0)

static fmi2Component start(const char *guid, const char *uri, int set_params)
{
    fmi2Component c = Instantiate("checks", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        printf("fail fmi2Instantiate NULL\n");
        exit(4);
    }
    MUST(SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    MUST(EnterInit(c));
    if (set_params) {
        if (n_par) MUST(SetReal(c, par_vr, n_par, par_val));
        if (n_ipar) MUST(SetInteger(c, ipar_vr, n_ipar, ipar_val));
    }
    return c;
}

static void run(fmi2Component c, double *t, int steps, double h)
{
    int k;
    for (k = 0; k < steps; k++) {
        if (n_in) MUST(SetReal(c, in_vr, n_in, in_val));
        MUST(DoStep(c, *t, h, fmi2True));
        *t += h;
    }
}

static void outputs(fmi2Component c, double *v) { MUST(GetReal(c, out_vr, n_out, v)); }

int main(int argc, char **argv)
{
    char path[4096], uri[4200];
    const char *dir, *id, *guid;
    int steps, i;
    double h = 0.01, t = 0.0, a[MAXV], b[MAXV], before[MAXV];
    fmi2ValueReference nan_vr = 0, bad_vr = 0, ibad_vr = 0;
    int has_nan = 0, has_bad = 0, has_ibad = 0, ibad_val = 0;
    double bad_val = 0.0;
    lib_t lib;
    fmi2Component c, d;
    fmi2FMUstate s = NULL, s2 = NULL;
    size_t size;
    fmi2Byte *blob;
    fmi2Status st;

    if (argc < 5) {
        fprintf(stderr, "usage: %s <fmu dir> <modelIdentifier> <guid> <steps> [args]\n", argv[0]);
        return 2;
    }
    dir = argv[1];
    id = argv[2];
    guid = argv[3];
    steps = atoi(argv[4]);
    for (i = 5; i < argc; i++) {
        const char *arg = argv[i], *eq = strchr(arg, '=');
        if (strncmp(arg, "in", 2) == 0 && eq) {
            in_vr[n_in] = (fmi2ValueReference)strtoul(arg + 2, NULL, 10);
            in_val[n_in++] = strtod(eq + 1, NULL);
        } else if (strncmp(arg, "par", 3) == 0 && eq) {
            par_vr[n_par] = (fmi2ValueReference)strtoul(arg + 3, NULL, 10);
            par_val[n_par++] = strtod(eq + 1, NULL);
        } else if (strncmp(arg, "ipar", 4) == 0 && eq) {
            ipar_vr[n_ipar] = (fmi2ValueReference)strtoul(arg + 4, NULL, 10);
            ipar_val[n_ipar++] = atoi(eq + 1);
        } else if (strncmp(arg, "out", 3) == 0) {
            out_vr[n_out++] = (fmi2ValueReference)strtoul(arg + 3, NULL, 10);
        } else if (strncmp(arg, "nan", 3) == 0) {
            nan_vr = (fmi2ValueReference)strtoul(arg + 3, NULL, 10);
            has_nan = 1;
        } else if (strncmp(arg, "bad", 3) == 0 && eq) {
            bad_vr = (fmi2ValueReference)strtoul(arg + 3, NULL, 10);
            bad_val = strtod(eq + 1, NULL);
            has_bad = 1;
        } else if (strncmp(arg, "ibad", 4) == 0 && eq) {
            ibad_vr = (fmi2ValueReference)strtoul(arg + 4, NULL, 10);
            ibad_val = atoi(eq + 1);
            has_ibad = 1;
        } else {
            fprintf(stderr, "bad argument %s\n", arg);
            return 2;
        }
        if (n_in >= MAXV || n_par >= MAXV || n_ipar >= MAXV || n_out >= MAXV) return 2;
    }
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_DIR "/%s" LIB_SUFFIX, dir, id);
    snprintf(uri, sizeof uri, "file:///%s/resources", dir);
    lib = LIB_OPEN(path);
    if (lib == NULL) {
        printf("load failed: %s\n", path);
        return 2;
    }
#define LOAD(var, name)                                                      \
    var = (name##TYPE *)LIB_SYM(lib, #name);                                 \
    if (var == NULL) {                                                       \
        printf("missing %s\n", #name);                                       \
        return 2;                                                            \
    }
    LOAD(Instantiate, fmi2Instantiate) LOAD(SetupExperiment, fmi2SetupExperiment)
    LOAD(EnterInit, fmi2EnterInitializationMode) LOAD(ExitInit, fmi2ExitInitializationMode)
    LOAD(DoStep, fmi2DoStep) LOAD(Terminate, fmi2Terminate) LOAD(FreeInstance, fmi2FreeInstance)
    LOAD(SetReal, fmi2SetReal) LOAD(GetReal, fmi2GetReal) LOAD(SetInteger, fmi2SetInteger)
    LOAD(GetFMUstate, fmi2GetFMUstate) LOAD(SetFMUstate, fmi2SetFMUstate)
    LOAD(FreeFMUstate, fmi2FreeFMUstate) LOAD(SerializedSize, fmi2SerializedFMUstateSize)
    LOAD(Serialize, fmi2SerializeFMUstate) LOAD(DeSerialize, fmi2DeSerializeFMUstate)

    /* a wrong GUID: no instance, and a message */
    c = Instantiate("checks", fmi2CoSimulation, "{not-this-fmu}", uri, &callbacks, fmi2False, fmi2False);
    check("wrong_guid", c == NULL ? fmi2Error : fmi2OK);

    c = Instantiate("checks", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        printf("fail fmi2Instantiate NULL\n");
        return 4;
    }
    check("step_before_init", DoStep(c, 0.0, h, fmi2True));
    if (n_out) check("output_before_init", GetReal(c, out_vr, 1, a));
    FreeInstance(c);

    /* a parameter out of range: initialization refuses it, naming it */
    if (has_bad || has_ibad) {
        c = start(guid, uri, 1);
        if (has_bad) MUST(SetReal(c, &bad_vr, 1, &bad_val));
        if (has_ibad) MUST(SetInteger(c, &ibad_vr, 1, &ibad_val));
        check("bad_parameter", ExitInit(c));
        FreeInstance(c);
    }

    c = start(guid, uri, 1);
    MUST(ExitInit(c));
    check("output_is_not_settable", n_out ? SetReal(c, out_vr, 1, in_val) : fmi2Error);
    if (n_par) check("fixed_parameter_after_init", SetReal(c, par_vr, 1, par_val));
    run(c, &t, steps, h);
    check("zero_step", DoStep(c, t, 0.0, fmi2True));
    check("negative_step", DoStep(c, t, -h, fmi2True));
    check("wrong_time", DoStep(c, t + 1.0, h, fmi2True));
    if (has_nan) {
        double x = NAN, restore = 0.0;
        for (i = 0; i < (int)n_in; i++)
            if (in_vr[i] == nan_vr) restore = in_val[i];
        outputs(c, before);
        MUST(SetReal(c, &nan_vr, 1, &x));
        check("nan_input", DoStep(c, t, h, fmi2True));
        outputs(c, a);
        check("nan_step_not_taken", memcmp(a, before, n_out * sizeof(double)) == 0 ? fmi2OK : fmi2Error);
        MUST(SetReal(c, &nan_vr, 1, &restore));
    }

    /* get, step, set, step: bit for bit */
    MUST(GetFMUstate(c, &s));
    run(c, &t, 5, h);
    outputs(c, a);
    t -= 5 * h;
    MUST(SetFMUstate(c, s));
    run(c, &t, 5, h);
    outputs(c, b);
    check("state_bit_identical", memcmp(a, b, n_out * sizeof(double)) == 0 ? fmi2OK : fmi2Error);

    /* serialized: restores in a new instance */
    t -= 5 * h;
    MUST(SetFMUstate(c, s));
    MUST(SerializedSize(c, s, &size));
    blob = (fmi2Byte *)malloc(size);
    MUST(Serialize(c, s, blob, size));
    d = Instantiate("restored", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    MUST(DeSerialize(d, blob, size, &s2));
    MUST(SetFMUstate(d, s2));
    {
        double td = t;
        run(d, &td, 5, h);
    }
    MUST(GetReal(d, out_vr, n_out, b));
    check("serialized_state_restores", memcmp(a, b, n_out * sizeof(double)) == 0 ? fmi2OK : fmi2Error);
    MUST(FreeFMUstate(d, &s2));

    /* crafted blobs: refused with a message, never used */
    blob[0] ^= 0x5a;
    check("blob_bad_magic", DeSerialize(d, blob, size, &s2));
    blob[0] ^= 0x5a;
    check("blob_truncated", DeSerialize(d, blob, size / 2, &s2));
    blob[size - 1] ^= 0x01;
    check("blob_corrupt", DeSerialize(d, blob, size, &s2));
    blob[size - 1] ^= 0x01;
    st = DeSerialize(d, blob, size, &s2);
    check("blob_intact", st);
    if (st == fmi2OK) MUST(FreeFMUstate(d, &s2));
    free(blob);
    MUST(FreeFMUstate(c, &s));

    for (i = 0; i < (int)n_out; i++)
        printf("out %u %.17g\n", (unsigned)out_vr[i], a[i]);
    MUST(Terminate(c));
    MUST(Terminate(d));
    FreeInstance(c);
    FreeInstance(d);
    printf("done\n");
    return 0;
}
