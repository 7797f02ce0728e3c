/*
 * A C FMI 2.0 host (no Python) that shows which doubles an FMU made of a String
 * parameter: for each line of stdin, one instance gets the line as the String
 * parameter <vr>, is initialized, and its serialized FMU state (the FMU's whole
 * ModelData, which holds the parsed doubles) is printed. The same source builds
 * for Linux (dlopen) and, with x86_64-w64-mingw32-gcc, for Windows (LoadLibrary;
 * run under wine).
 *
 *   host_parse <fmu dir> <modelIdentifier> <guid> <vr>  < lines
 *
 * Prints per line "state <hex of the serialized state>", or "refused <status>"
 * when initialization refused the value. The caller (tests/fmus/test_decimal.py)
 * finds the expected doubles in the state. Exit 0 when every line was run, 2 on
 * a load or usage problem, 4 when a call that must succeed failed.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_platform.h"

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;   /* a refused value is reported by its status */
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

#define SYM(var, type, name)                                        \
    do {                                                            \
        var = (type *)LIB_SYM(lib, name);                           \
        if (var == NULL) {                                          \
            fprintf(stderr, "symbol %s not found\n", name);         \
            return 2;                                               \
        }                                                           \
    } while (0)

#define MUST(call)                                                  \
    do {                                                            \
        fmi2Status st_ = (call);                                    \
        if (st_ != fmi2OK) {                                        \
            printf("fail %s %d\n", #call, (int)st_);                \
            return 4;                                               \
        }                                                           \
    } while (0)

static char line[65536];

int main(int argc, char **argv)
{
    char path[4096], uri[4200];
    lib_t lib;
    fmi2InstantiateTYPE *Instantiate;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInit;
    fmi2ExitInitializationModeTYPE *ExitInit;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *StateSize;
    fmi2SerializeFMUstateTYPE *Serialize;
    fmi2ValueReference vr;

    if (argc != 5) {
        fprintf(stderr, "usage: %s <fmu dir> <modelIdentifier> <guid> <vr> < lines\n", argv[0]);
        return 2;
    }
    vr = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_DIR "/%s" LIB_SUFFIX, argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file:///%s/resources", argv[1]);
    lib = LIB_OPEN(path);
    if (lib == NULL) {
        fprintf(stderr, "cannot load %s\n", path);
        return 2;
    }
    SYM(Instantiate, fmi2InstantiateTYPE, "fmi2Instantiate");
    SYM(SetupExperiment, fmi2SetupExperimentTYPE, "fmi2SetupExperiment");
    SYM(EnterInit, fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode");
    SYM(ExitInit, fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode");
    SYM(FreeInstance, fmi2FreeInstanceTYPE, "fmi2FreeInstance");
    SYM(SetString, fmi2SetStringTYPE, "fmi2SetString");
    SYM(GetFMUstate, fmi2GetFMUstateTYPE, "fmi2GetFMUstate");
    SYM(FreeFMUstate, fmi2FreeFMUstateTYPE, "fmi2FreeFMUstate");
    SYM(StateSize, fmi2SerializedFMUstateSizeTYPE, "fmi2SerializedFMUstateSize");
    SYM(Serialize, fmi2SerializeFMUstateTYPE, "fmi2SerializeFMUstate");

    while (fgets(line, sizeof line, stdin) != NULL) {
        fmi2String value = line;
        fmi2Component c;
        fmi2FMUstate s = NULL;
        fmi2Status st;
        size_t size, i;
        fmi2Byte *blob;
        line[strcspn(line, "\r\n")] = '\0';
        c = Instantiate("parse", fmi2CoSimulation, argv[3], uri, &callbacks, fmi2False, fmi2False);
        if (c == NULL) {
            printf("fail fmi2Instantiate\n");
            return 4;
        }
        MUST(SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        MUST(EnterInit(c));
        MUST(SetString(c, &vr, 1, &value));
        st = ExitInit(c);
        if (st != fmi2OK) {
            printf("refused %d\n", (int)st);
            FreeInstance(c);
            continue;
        }
        MUST(GetFMUstate(c, &s));
        MUST(StateSize(c, s, &size));
        blob = (fmi2Byte *)malloc(size);
        if (blob == NULL) {
            printf("fail malloc\n");
            return 4;
        }
        MUST(Serialize(c, s, blob, size));
        fputs("state ", stdout);
        for (i = 0; i < size; ++i)
            printf("%02x", (unsigned)(unsigned char)blob[i]);
        putchar('\n');
        free(blob);
        MUST(FreeFMUstate(c, &s));
        FreeInstance(c);
    }
    return 0;
}
