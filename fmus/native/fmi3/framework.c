/* framework.c - the one generic FMI 3.0 co-simulation implementation of the
 * native cfmmr FMUs (KinematicController, DynamicController, SensorFusion and the
 * N-axle ones, KinematicController_Naxle with arrays),
 * beside the FMI 2.0 one (../fmi2/framework.c).
 *
 * Per FMU it is compiled with the same model mapping (fmus/native/models/<model>.c),
 * the same model interface (model.h) and the same variable table generated from
 * the contract (model_variables.h, fmus/cgen.py) as the FMI 2.0 build; only the
 * FMI API differs: this file is the FMI 3.0 API layer only, over the
 * version-neutral framework of framework_common.h (shared with the FMI 2.0
 * layer), and a cf_status becomes an fmi3Status here, at the API boundary.
 * Value reference = index in cf_variables[] (as in FMI 2.0);
 * the one extra variable FMI 3.0 requires, the independent variable `time`, has
 * value reference CF_N_VARIABLES (fmus/modeldescription3.py).
 *
 * What it guarantees (tests/fmus/test_fmi3_export.py):
 *   - co-simulation only: fmi3InstantiateModelExchange and
 *     fmi3InstantiateScheduledExecution return NULL with a message, and
 *     eventModeUsed is refused (hasEventMode is false); no clocks, no event
 *     mode; configuration mode only for an FMU with a structural parameter;
 *   - the state machine instantiated -> initialization mode -> step mode ->
 *     terminated; a call out of sequence is fmi3Error naming the call and the
 *     phase, and changes nothing;
 *   - the FMI 2.0 framework's argument checks: value references out of range or
 *     of the wrong type, nValues != the variables' elements (scalars but for the
 *     arrays of an FMU with CF_ARRAYS, tests/fmus/test_naxle_fmi3_arrays.py),
 *     outputs set, fixed parameters set after initialization, parameters outside
 *     their declared min/max (at initialization, named), fmi3DoStep with a
 *     non-positive or non-finite step, at a time that is not the FMU's, ending
 *     after a defined stopTime, or with a non-finite input (named; the step is
 *     not taken);
 *   - fmi3DoStep always completes the step: terminateSimulation, earlyReturn and
 *     eventHandlingNeeded are false, lastSuccessfulTime is the new time;
 *   - FMU state: the same versioned plain copy as the FMI 2.0 build, with the
 *     same checks on the way in (framework_common.h: magic, format and core
 *     version, sizes, instantiation token, checksum, phase, parameters); a blob
 *     is only ever copied.
 * A refused call leaves the instance as it was.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define CF_FRAMEWORK_IMPL /* the variable table and constants are compiled here */
#include "model.h"
#include "model_variables.h"
#include "framework_common.h"

typedef struct {
    cf_instance cf;         /* first: the neutral framework's instance */
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int configuring;        /* in configuration mode (an FMU with a structural parameter) */
} Instance;

/* FMI 3.0's message is plain text (no printf format, unlike FMI 2.0). */
static void emit(const cf_instance *cf, cf_status status, const char *category, const char *text)
{
    const Instance *inst = (const Instance *)cf;
    if (inst->logger != NULL)
        inst->logger(inst->env, (fmi3Status)status, category, text);
}

/* The independent variable `time` follows the model's variables. */
static const cf_api API = {
    {"Float64", "Int32", "Boolean", "String"}, "fmi3EnterInitializationMode", "fmi3ExitInitializationMode",
    "fmi3Reset", "fmi3SetFMUState", "fmi3EnterInitializationMode and fmi3ExitInitializationMode",
    "valueReferences or values", CF_N_VARIABLES, emit};

/* The instance's neutral part, or fmi3Error without a logger to tell (a NULL instance). */
#define CF(c)                                                                  \
    cf_instance *cf = (cf_instance *)(c);                                      \
    if (cf == NULL) return fmi3Error

#define CF_FAIL3(cf, ...)                                                      \
    do {                                                                       \
        cf_log((cf), CF_ERROR, __VA_ARGS__);                                   \
        return fmi3Error;                                                      \
    } while (0)

#define REFUSE(call, why) CF_FAIL3(cf, call ": " why)

/* ------------------------------------------------------------- arrays
 *
 * An FMU with arrays (model_variables.h defines CF_ARRAYS: KinematicController_Naxle)
 * has one structural parameter, CF_DIMENSION_VR (UInt64 in the modelDescription,
 * an int in ModelData), set in configuration mode only, and Float64 arrays whose
 * length it is. The variable table declares every array as its elements at
 * consecutive value references; an array's value reference is its element 1's
 * (cf_element_kind 1), and a get or set of it moves its first n elements. The
 * later elements (kind 2) are no value reference of the FMU. */
#ifdef CF_ARRAYS
#define CONFIGURING(cf) (((const Instance *)(cf))->configuring)

/* The arrays' length: the structural parameter, refused outside its declared range
 * (an FMU state may carry any int there: the table must not be overrun). */
static int array_length(const cf_instance *cf, const char *call, size_t *n)
{
    const cf_variable *v = &cf_variables[CF_DIMENSION_VR];
    double x = read_number(&cf->p.data, v);
    if (!(x >= v->min && x <= v->max)) {
        cf_log(cf, CF_ERROR, "%s: %s = %.17g is outside its declared range [%g, %g]", call, v->name, x, v->min,
               v->max);
        return 0;
    }
    *n = (size_t)x;
    return 1;
}

/* The element value references of vr[0 .. nvr) into a new array (*n of them, which
 * must be nValues), or NULL with the reason logged. */
static unsigned *elements(const cf_instance *cf, const char *call, const fmi3ValueReference vr[], size_t nvr,
                          size_t nValues, size_t *n)
{
    size_t i, k, len, total = 0;
    unsigned *out;
    if (nvr > 0 && vr == NULL) {
        cf_log(cf, CF_ERROR, "%s: valueReferences is NULL", call);
        return NULL;
    }
    if (!array_length(cf, call, &len))
        return NULL;
    for (i = 0; i < nvr; i++) {
        int kind = vr[i] < CF_N_VARIABLES ? cf_element_kind[vr[i]] : 0;
        if (kind == 2) {
            cf_log(cf, CF_ERROR, "%s: value reference %u is not a variable of %s", call, (unsigned)vr[i],
                   MODEL_IDENTIFIER);
            return NULL;
        }
        total += kind == 1 ? len : 1;
    }
    if (total != nValues) {
        cf_log(cf, CF_ERROR, "%s: %lu values for %lu value references, whose variables have %lu elements "
               "(arrays of %s = %lu)", call, (unsigned long)nValues, (unsigned long)nvr, (unsigned long)total,
               cf_variables[CF_DIMENSION_VR].name, (unsigned long)len);
        return NULL;
    }
    out = (unsigned *)malloc((total ? total : 1) * sizeof *out);
    if (out == NULL) {
        cf_log(cf, CF_ERROR, "%s: out of memory", call);
        return NULL;
    }
    for (i = 0, total = 0; i < nvr; i++)
        for (k = 0; k < ((vr[i] < CF_N_VARIABLES && cf_element_kind[vr[i]] == 1) ? len : 1); k++)
            out[total++] = vr[i] + (unsigned)k;
    *n = total;
    return out;
}

/* In configuration mode only the structural parameter is set; it is UInt64, never Int32. */
static int settable(const cf_instance *cf, const char *call, const fmi3ValueReference vr[], size_t nvr)
{
    size_t i;
    if (CONFIGURING(cf)) {
        cf_log(cf, CF_ERROR, "%s: in configuration mode only the structural parameter %s can be set", call,
               cf_variables[CF_DIMENSION_VR].name);
        return 0;
    }
    for (i = 0; vr != NULL && i < nvr; i++)
        if (vr[i] == CF_DIMENSION_VR) {
            cf_log(cf, CF_ERROR, "%s: %s is UInt64, not Int32", call, cf_variables[CF_DIMENSION_VR].name);
            return 0;
        }
    return 1;
}

/* A get (set = 0) or a set of Float64 values: the elements of vr[] in order. */
static fmi3Status float64_elements(cf_instance *cf, const char *call, int set, const fmi3ValueReference vr[],
                                   size_t nvr, void *values, size_t nValues)
{
    size_t n;
    cf_status st;
    unsigned *e;
    if (set && !settable(cf, call, vr, nvr))
        return fmi3Error;
    e = elements(cf, call, vr, nvr, nValues, &n);
    if (e == NULL)
        return fmi3Error;
    st = set ? cf_set_real(cf, call, e, n, (const double *)values, n) : cf_get_real(cf, call, e, n, (double *)values, n);
    free(e);
    return (fmi3Status)st;
}
#endif

/* ------------------------------------------------------------- the values */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    return float64_elements(cf, "fmi3GetFloat64", 0, vr, nvr, values, nValues);
#else
    return (fmi3Status)cf_get_real(cf, "fmi3GetFloat64", vr, nvr, values, nValues);
#endif
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    {
        size_t i;
        for (i = 0; vr != NULL && i < nvr; i++)
            if (vr[i] == CF_DIMENSION_VR)
                CF_FAIL3(cf, "fmi3GetInt32: %s is UInt64, not Int32", cf_variables[CF_DIMENSION_VR].name);
    }
#endif
    return (fmi3Status)cf_get_int(cf, "fmi3GetInt32", CF_INTEGER, vr, nvr, values, sizeof *values, nValues);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    CF(c);
    return (fmi3Status)cf_get_int(cf, "fmi3GetBoolean", CF_BOOLEAN, vr, nvr, values, sizeof *values, nValues);
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues)
{
    CF(c);
    return (fmi3Status)cf_get_string(cf, "fmi3GetString", vr, nvr, values, nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    return float64_elements(cf, "fmi3SetFloat64", 1, vr, nvr, (void *)values, nValues);
#else
    return (fmi3Status)cf_set_real(cf, "fmi3SetFloat64", vr, nvr, values, nValues);
#endif
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    if (!settable(cf, "fmi3SetInt32", vr, nvr))
        return fmi3Error;
#endif
    return (fmi3Status)cf_set_int(cf, "fmi3SetInt32", CF_INTEGER, vr, nvr, values, sizeof *values, nValues);
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    if (!settable(cf, "fmi3SetBoolean", vr, nvr))
        return fmi3Error;
#endif
    return (fmi3Status)cf_set_int(cf, "fmi3SetBoolean", CF_BOOLEAN, vr, nvr, values, sizeof *values, nValues);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues)
{
    CF(c);
#ifdef CF_ARRAYS
    if (!settable(cf, "fmi3SetString", vr, nvr))
        return fmi3Error;
#endif
    return (fmi3Status)cf_set_string(cf, "fmi3SetString", vr, nvr, values, nValues);
}

/* The types no variable of these FMUs has: any value reference is the wrong type. */
#define NO_SUCH_TYPE(fname, ctype, tname)                                                 \
    fmi3Status fname(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,           \
                     ctype values[], size_t nValues)                                      \
    {                                                                                     \
        CF(c);                                                            \
        (void)values; (void)nValues;                                                      \
        if (nvr == 0) return fmi3OK;                                                      \
        if (vr == NULL) CF_FAIL3(cf, "%s: valueReferences is NULL", #fname);        \
        CF_FAIL3(cf, "%s: value reference %u: %s has no " tname " variables", #fname, \
                     (unsigned)vr[0], MODEL_IDENTIFIER);                                  \
    }

NO_SUCH_TYPE(fmi3GetFloat32, fmi3Float32, "Float32")
NO_SUCH_TYPE(fmi3GetInt8, fmi3Int8, "Int8")
NO_SUCH_TYPE(fmi3GetUInt8, fmi3UInt8, "UInt8")
NO_SUCH_TYPE(fmi3GetInt16, fmi3Int16, "Int16")
NO_SUCH_TYPE(fmi3GetUInt16, fmi3UInt16, "UInt16")
NO_SUCH_TYPE(fmi3GetUInt32, fmi3UInt32, "UInt32")
NO_SUCH_TYPE(fmi3GetInt64, fmi3Int64, "Int64")
#ifndef CF_ARRAYS
NO_SUCH_TYPE(fmi3GetUInt64, fmi3UInt64, "UInt64")
#endif
NO_SUCH_TYPE(fmi3SetFloat32, const fmi3Float32, "Float32")
NO_SUCH_TYPE(fmi3SetInt8, const fmi3Int8, "Int8")
NO_SUCH_TYPE(fmi3SetUInt8, const fmi3UInt8, "UInt8")
NO_SUCH_TYPE(fmi3SetInt16, const fmi3Int16, "Int16")
NO_SUCH_TYPE(fmi3SetUInt16, const fmi3UInt16, "UInt16")
NO_SUCH_TYPE(fmi3SetUInt32, const fmi3UInt32, "UInt32")
NO_SUCH_TYPE(fmi3SetInt64, const fmi3Int64, "Int64")
#ifndef CF_ARRAYS
NO_SUCH_TYPE(fmi3SetUInt64, const fmi3UInt64, "UInt64")
#else
/* The structural parameter, the one UInt64 variable: an int in ModelData. */
static int only_the_dimension(const cf_instance *cf, const char *call, const fmi3ValueReference vr[], size_t nvr,
                              const void *values, size_t nValues)
{
    size_t i;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        cf_log(cf, CF_ERROR, "%s: valueReferences or values is NULL", call);
        return 0;
    }
    if (nValues != nvr) {
        cf_log(cf, CF_ERROR, "%s: %lu values for %lu value references (%s is a scalar)", call,
               (unsigned long)nValues, (unsigned long)nvr, cf_variables[CF_DIMENSION_VR].name);
        return 0;
    }
    for (i = 0; i < nvr; i++)
        if (vr[i] != CF_DIMENSION_VR) {
            cf_log(cf, CF_ERROR, "%s: value reference %u: the one UInt64 variable of %s is %s (%u)", call,
                   (unsigned)vr[i], MODEL_IDENTIFIER, cf_variables[CF_DIMENSION_VR].name, (unsigned)CF_DIMENSION_VR);
            return 0;
        }
    return 1;
}

fmi3Status fmi3GetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 values[],
                         size_t nValues)
{
    size_t i;
    CF(c);
    if (!only_the_dimension(cf, "fmi3GetUInt64", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        int x;
        if (cf_get_int(cf, "fmi3GetUInt64", CF_INTEGER, &vr[i], 1, &x, sizeof x, 1) != CF_OK)
            return fmi3Error;
        values[i] = (fmi3UInt64)(x < 0 ? 0 : x);
    }
    return fmi3OK;
}

/* Only in configuration mode, and within the declared range (the arrays' length). */
fmi3Status fmi3SetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 values[],
                         size_t nValues)
{
    size_t i;
    const cf_variable *v = &cf_variables[CF_DIMENSION_VR];
    CF(c);
    if (!only_the_dimension(cf, "fmi3SetUInt64", vr, nvr, values, nValues))
        return fmi3Error;
    if (!CONFIGURING(cf))
        CF_FAIL3(cf, "fmi3SetUInt64: %s is a structural parameter: set it in configuration mode "
                 "(fmi3EnterConfigurationMode)", v->name);
    for (i = 0; i < nvr; i++)
        if ((double)values[i] < v->min || (double)values[i] > v->max)
            CF_FAIL3(cf, "fmi3SetUInt64: %s = %llu is outside its declared range [%g, %g]", v->name,
                     (unsigned long long)values[i], v->min, v->max);
    for (i = 0; i < nvr; i++) {
        int x = (int)values[i];
        if (cf_set_int(cf, "fmi3SetUInt64", CF_INTEGER, &vr[i], 1, &x, sizeof x, 1) != CF_OK)
            return fmi3Error;
    }
    return fmi3OK;
}
#endif

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    CF(c);
    (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    CF_FAIL3(cf, "fmi3GetBinary: %s has no Binary variables", MODEL_IDENTIFIER);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    CF(c);
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    CF_FAIL3(cf, "fmi3SetBinary: %s has no Binary variables", MODEL_IDENTIFIER);
}

/* ------------------------------------------------------------- lifecycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* A message before there is an instance to return. */
static void refuse_instantiation(fmi3String instanceName, fmi3InstanceEnvironment env,
                                 fmi3LogMessageCallback logger, const char *what)
{
    Instance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.cf.api = &API;
    tmp.cf.name = (char *)(instanceName && instanceName[0] ? instanceName : "?");
    tmp.logger = logger;
    tmp.env = env;
    cf_log(&tmp.cf, CF_ERROR, "%s", what);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *inst;
    char msg[512];
    (void)resourcePath;  /* the native FMUs need no resources */
    (void)visible;
    (void)earlyReturnAllowed;  /* allowed or not, a step never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;  /* no intermediate updates: the step is one core step */
    if (instanceName == NULL || instanceName[0] == '\0') {
        refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID) != 0) {
        snprintf(msg, sizeof msg, "fmi3InstantiateCoSimulation: instantiationToken %s does not match this "
                 "%s FMU's %s", instantiationToken ? instantiationToken : "(null)", MODEL_IDENTIFIER, MODEL_GUID);
        refuse_instantiation(instanceName, instanceEnvironment, logMessage, msg);
        return NULL;
    }
    if (eventModeUsed) {
        refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: eventModeUsed is true but " MODEL_IDENTIFIER
                             " has no event mode (hasEventMode=\"false\")");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: " MODEL_IDENTIFIER
                             " provides no intermediate variables");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL)
        return NULL;
    inst->logger = logMessage;
    inst->env = instanceEnvironment;
    if (cf_init_instance(&inst->cf, &API, instanceName, loggingOn) == NULL) {
        free(inst);
        return NULL;
    }
    cf_log(&inst->cf, CF_OK, "%s instantiated (native FMI 3.0, framework state format %u)", MODEL_IDENTIFIER,
           CF_STATE_FORMAT);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                         "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER " supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    refuse_instantiation(instanceName, instanceEnvironment, logMessage,
                         "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER " supports co-simulation only");
    return NULL;
}

#ifndef CF_ARRAYS
CF_DEFINE_COMMON_CALLS(fmi3Status, fmi3Instance, fmi3Boolean, fmi3String, fmi3FreeInstance, fmi3SetDebugLogging,
                       fmi3ExitInitializationMode, fmi3Terminate, fmi3Reset)
#else
CF_DEFINE_COMMON_CALLS(fmi3Status, fmi3Instance, fmi3Boolean, fmi3String, fmi3FreeInstance, fmi3SetDebugLogging,
                       fmi3ExitInitializationMode, fmi3Terminate, cf_reset_instance)

/* A reset also leaves configuration mode (back to instantiated). */
fmi3Status fmi3Reset(fmi3Instance c)
{
    if (c != NULL)
        ((Instance *)c)->configuring = 0;
    return cf_reset_instance(c);
}
#endif

/* FMI 3.0 has no setupExperiment: the experiment comes with initialization mode. */
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    CF(c);
    (void)toleranceDefined;
    (void)tolerance;
#ifdef CF_ARRAYS
    if (CONFIGURING(cf))
        REFUSE("fmi3EnterInitializationMode", "the FMU is in configuration mode: call fmi3ExitConfigurationMode first");
#endif
    if (cf_setup_experiment(cf, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime) != CF_OK)
        return fmi3Error;
    return (fmi3Status)cf_enter_initialization(cf, "fmi3EnterInitializationMode");
}

/* ------------------------------------------------------------- stepping */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    cf_status st;
    CF(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL)
        REFUSE("fmi3DoStep", "eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime is NULL");
    /* the controllers never end a simulation, need an event or return early */
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    st = cf_do_step(cf, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *lastSuccessfulTime = cf->p.time;
    return (fmi3Status)st;
}

/* ------------------------------------- what a co-simulation-only FMU refuses */


fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3EnterEventMode", "hasEventMode is false");
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3EnterStepMode", "hasEventMode is false: fmi3ExitInitializationMode enters step mode");
}

#ifdef CF_ARRAYS
/* Configuration mode (FMI 3.0 5.2.2): from the instantiated phase, where the
 * structural parameter can be set; nothing else can be set while in it. */
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    CF(c);
    if (cf->p.phase != CF_INSTANTIATED || CONFIGURING(cf))
        CF_FAIL3(cf, "fmi3EnterConfigurationMode called in the %s phase%s", phase_name(cf->p.phase),
                 CONFIGURING(cf) ? " (already in configuration mode)" : "");
    ((Instance *)c)->configuring = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    CF(c);
    if (!CONFIGURING(cf))
        REFUSE("fmi3ExitConfigurationMode", "the FMU is not in configuration mode");
    ((Instance *)c)->configuring = 0;
    return fmi3OK;
}
#else
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}
#endif

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    CF(c);
    (void)vr; (void)nvr; (void)values;
    REFUSE("fmi3GetClock", "the FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    CF(c);
    (void)vr; (void)nvr; (void)values;
    REFUSE("fmi3SetClock", "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    CF(c);
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    REFUSE("fmi3GetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    CF(c);
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    REFUSE("fmi3GetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    CF(c);
    (void)vr; (void)nvr; (void)shifts;
    REFUSE("fmi3GetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    CF(c);
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE("fmi3GetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    CF(c);
    (void)vr; (void)nvr; (void)intervals;
    REFUSE("fmi3SetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    CF(c);
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE("fmi3SetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    CF(c);
    (void)vr; (void)nvr; (void)shifts;
    REFUSE("fmi3SetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    CF(c);
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE("fmi3SetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3EvaluateDiscreteStates", "the FMU has no clocks");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    CF(c);
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    REFUSE("fmi3UpdateDiscreteStates", "hasEventMode is false");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    CF(c);
    (void)clockReference; (void)activationTime;
    REFUSE("fmi3ActivateModelPartition", "the FMU supports co-simulation only");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    CF(c);
    REFUSE("fmi3EnterContinuousTimeMode", "the FMU supports co-simulation only");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    CF(c);
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    REFUSE("fmi3CompletedIntegratorStep", "the FMU supports co-simulation only");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    CF(c);
    (void)time;
    REFUSE("fmi3SetTime", "the FMU supports co-simulation only");
}

#define ME_ARRAY_CALL(fname, ctype)                                                       \
    fmi3Status fname(fmi3Instance c, ctype x[], size_t n)                                 \
    {                                                                                     \
        CF(c);                                                            \
        (void)x; (void)n;                                                                 \
        REFUSE(#fname, "the FMU supports co-simulation only");                            \
    }

ME_ARRAY_CALL(fmi3SetContinuousStates, const fmi3Float64)
ME_ARRAY_CALL(fmi3GetContinuousStateDerivatives, fmi3Float64)
ME_ARRAY_CALL(fmi3GetEventIndicators, fmi3Float64)
ME_ARRAY_CALL(fmi3GetContinuousStates, fmi3Float64)
ME_ARRAY_CALL(fmi3GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    CF(c);
    (void)nEventIndicators;
    REFUSE("fmi3GetNumberOfEventIndicators", "the FMU supports co-simulation only");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    CF(c);
    (void)nContinuousStates;
    REFUSE("fmi3GetNumberOfContinuousStates", "the FMU supports co-simulation only");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    CF(c);
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    REFUSE("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    CF(c);
    (void)valueReference; (void)nDependencies;
    REFUSE("fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies is false "
                                                  "(the dependencies are in the modelDescription)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    CF(c);
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    REFUSE("fmi3GetVariableDependencies", "providesPerElementDependencies is false "
                                          "(the dependencies are in the modelDescription)");
}

#define DERIVATIVE_CALL(fname)                                                            \
    fmi3Status fname(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns, \
                     const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], \
                     size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)        \
    {                                                                                     \
        CF(c);                                                            \
        (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed;         \
        (void)nSeed; (void)sensitivity; (void)nSensitivity;                               \
        REFUSE(#fname, "the FMU provides no partial derivatives");                        \
    }

DERIVATIVE_CALL(fmi3GetDirectionalDerivative)
DERIVATIVE_CALL(fmi3GetAdjointDerivative)

/* ------------------------------------------------------------- FMU state */

CF_DEFINE_STATE_CALLS(fmi3Status, fmi3Instance, fmi3FMUState, fmi3Byte, fmi3GetFMUState, fmi3SetFMUState,
                      fmi3FreeFMUState, fmi3SerializedFMUStateSize, fmi3SerializeFMUState, fmi3DeserializeFMUState)
