/*
 * dablib-fmi FMI 3.0 co-simulation shim in front of the pythonfmu3 0.3.4 native wrapper.
 *
 * Built by dablib_fmi/fmi/build3.py as binaries/x86_64-linux/<modelIdentifier>.so (and, with
 * mingw-w64, binaries/x86_64-windows/<modelIdentifier>.dll), in front of the stock wrapper
 * shipped beside it as libpythonfmu-export.so (pythonfmu-export.dll), which the shim loads by
 * its full path at the first fmi3InstantiateCoSimulation (not as a DT_NEEDED dependency: the
 * dynamic loader would match that by its soname against the FMI 2.0 wrapper of the same
 * soname if the host process had loaded one first).  Every fmi3 function the shim does not
 * correct is forwarded by a plain C function (FORWARD below; no assembly).
 *
 * 1. Status: pythonfmu3 passes a status on only from fmi3DoStep; every other call returns
 *    fmi3OK unless Python raised (fmi3Fatal).  The Python slave logs its errors with status
 *    fmi3Error; the shim returns fmi3Error from fmi3EnterInitializationMode,
 *    fmi3ExitInitializationMode, the fmi3Set* calls and the FMU state calls when an error
 *    was logged during the call, so a refused parameter gives fmi3Error at
 *    fmi3ExitInitializationMode, as the FMI 2.0 FMUs do.  A message logged with fmi3Warning
 *    (the compile notice, "numba is missing") is a notice: the host's logger gets it, the
 *    call's status stays fmi3OK (fmusim stops on any status worse than fmi3OK).
 * 2. fmi3GetVersion, which the wrapper does not export, returns "3.0".
 * 3. Shutdown order (the defect pythonfmu 0.7.0 has too): at process exit the wrapper's static
 *    PyState is destroyed (an exit handler registered when the wrapper was loaded) before the
 *    wrapper's library destructor assigns to it again, a use-after-free that corrupts the heap
 *    ("corrupted double-linked list" at exit).  The shim registers an exit handler when it
 *    loads the wrapper, which therefore runs first and releases the PyState through the
 *    wrapper's own finalizePythonInterpreter; the later steps then find it empty.  That shim
 *    stays loaded (plat_pin_self) so that the handler is valid at exit.
 * 4. libpython and the resource path: the code the FMI 2.0 shim uses
 *    (dablib_fmi_shim_common.h), so both versions find the same Python with the same
 *    packages.  Without one, fmi3InstantiateCoSimulation logs one error that names
 *    DABLIB_FMI_LIBPYTHON and returns NULL.  pythonfmu3 replaces "%20" in resourcePath by a
 *    space and deletes "file://"; the shim passes a path it cannot mangle.
 * 5. No growth under repeated use (as FMI 2.0, docs/fmu.md): pythonfmu3 inserts the resources
 *    folder at sys.path[0] at every fmi3InstantiateCoSimulation and never removes it, so 300
 *    fmpy runs made sys.path 300 entries longer; the shim takes that entry off again once the
 *    instance exists (drop_path_entry).  On Linux, the wrapper's STB_GNU_UNIQUE symbols kept
 *    every unpack's copy mapped: a copy already in the process with the same GNU build-id is
 *    reused (plat_open_wrapper).
 * 6. Misuse: fmi3FreeInstance of an instance freed already (or never made) is ignored; an
 *    instantiationToken that is not this FMU's is refused (pythonfmu3 never compares it).
 */
#include "dablib_fmi_shim_common.h" /* 4. above; the platform part */

#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete,
               fmi3Dependent } fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged,
               fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean *, fmi3Float64 *);

/* one record per instance: the host's callbacks and the worst error logged in a call */
typedef struct Rec {
    fmi3Instance inst;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    fmi3IntermediateUpdateCallback update;
    fmi3Status worst;
    plat_res res; /* what the resources path for the wrapper holds open */
    struct Rec *next;
} Rec;

static Rec *recs = NULL;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_once_t once = PTHREAD_ONCE_INIT;
static lib_t inner = NULL;
static char load_error[16384]; /* why the wrapper could not be loaded */

static void *sym(const char *name) { return inner != NULL ? plat_sym(inner, name) : NULL; }

static void release_python_state(void) {
    void (*f)(void);
    *(void **)(&f) = sym("finalizePythonInterpreter");
    if (f != NULL) f();
}

static void fill_slots(void);

/* Find libpython, then load the wrapper beside the shim; load_error says why not. */
static void load_inner(void) {
    find_libpython();
    if (libpy.error[0]) {
        snprintf(load_error, sizeof load_error, "%s", libpy.error);
        return;
    }
    int reused = 0;
    inner = plat_open_wrapper(PLAT_WRAPPER, &reused, load_error, sizeof load_error);
    if (inner == NULL) return;
    fill_slots();
    if (PLAT_CALL_PYTHON_AT_UNLOAD && !reused) { /* see 3. above */
        plat_pin_self();
        atexit(release_python_state);
    }
}

static Rec *find(fmi3Instance inst) {
    pthread_mutex_lock(&lock);
    Rec *r = recs;
    while (r != NULL && r->inst != inst) r = r->next;
    pthread_mutex_unlock(&lock);
    return r;
}

/* a message that names a pip command: with the note on a python on PATH not used */
static void on_log(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    Rec *r = (Rec *)env;
    if (status >= fmi3Error && status > r->worst) r->worst = status; /* 1. above */
    if (r->log == NULL) return;
    if (message && libpy.note[0] && strstr(message, "pip install")) {
        size_t n = strlen(message) + strlen(libpy.note) + 8;
        char *m = malloc(n);
        if (m) {
            snprintf(m, n, "%s; %s", message, libpy.note);
            r->log(r->env, status, category, m);
            free(m);
            return;
        }
    }
    r->log(r->env, status, category, message);
}

static void on_update(fmi3InstanceEnvironment env, fmi3Float64 t, fmi3Boolean a, fmi3Boolean b,
                      fmi3Boolean c, fmi3Boolean d, fmi3Boolean *e, fmi3Float64 *f) {
    Rec *r = (Rec *)env;
    if (r->update != NULL) r->update(r->env, t, a, b, c, d, e, f);
}

/* Take pythonfmu3's sys.path[0] entry `path` off again (5. above), through the Python C API
 * of the libpython in use (stable ABI: python3.dll on Windows). */
static void drop_path_entry(const char *path) {
    int (*ensure)(void);
    void (*release)(int);
    void *(*getobj)(const char *);
    ptrdiff_t (*size)(void *);
    void *(*item)(void *, ptrdiff_t);
    const char *(*utf8)(void *);
    int (*del)(void *, ptrdiff_t);
    void (*clear)(void);
    *(void **)(&ensure) = plat_py_sym("PyGILState_Ensure");
    *(void **)(&release) = plat_py_sym("PyGILState_Release");
    *(void **)(&getobj) = plat_py_sym("PySys_GetObject");
    *(void **)(&size) = plat_py_sym("PyList_Size");
    *(void **)(&item) = plat_py_sym("PyList_GetItem");
    *(void **)(&utf8) = plat_py_sym("PyUnicode_AsUTF8");
    *(void **)(&del) = plat_py_sym("PySequence_DelItem");
    *(void **)(&clear) = plat_py_sym("PyErr_Clear");
    if (!ensure || !release || !getobj || !size || !item || !utf8 || !del || !clear) return;
    int gil = ensure();
    void *list = getobj("path");
    if (list && size(list) > 0) {
        void *first = item(list, 0);
        const char *text = first ? utf8(first) : NULL;
        if (text && strcmp(text, path) == 0) del(list, 0);
    }
    clear();
    release(gil);
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

typedef fmi3Instance (*inst_fn)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                fmi3Boolean, fmi3Boolean, const fmi3ValueReference[], size_t,
                                fmi3InstanceEnvironment, fmi3LogMessageCallback,
                                fmi3IntermediateUpdateCallback);

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    pthread_once(&once, load_inner);
    inst_fn f;
    *(void **)(&f) = sym("fmi3InstantiateCoSimulation");
    if (f == NULL) {
        if (log != NULL) log(env, fmi3Fatal, "logStatusFatal",
                             load_error[0] ? load_error
                                           : "dablib-fmi shim: the pythonfmu3 wrapper has no "
                                             "fmi3InstantiateCoSimulation");
        return NULL;
    }
    char why[8800];
    plat_res res;
    char *folder;
    char *path = wrapper_path(resources, 0, "resourcePath", &res, &folder, why, sizeof why);
    if (path != NULL &&
        !check_token(folder, "instantiationToken", token, "instantiationToken", why,
                     sizeof why)) {
        free(path);
        path = NULL;
        plat_res_close(&res);
    }
    free(folder);
    if (path == NULL) {
        if (log != NULL) log(env, fmi3Error, "logStatusError", why);
        return NULL;
    }
    Rec *r = calloc(1, sizeof *r);
    if (r == NULL) {
        plat_res_close(&res);
        free(path);
        return NULL;
    }
    r->env = env;
    r->log = log;
    r->update = update;
    r->res = res;
    if (loggingOn && log != NULL && libpy.python[0]) log(env, fmi3OK, "logAll", libpy.python);
    fmi3Instance inst = f(name, token, path, visible, loggingOn, eventModeUsed,
                          earlyReturnAllowed, required, nRequired, r, on_log,
                          update != NULL ? on_update : NULL);
    drop_path_entry(path);
    free(path);
    if (inst == NULL) {
        plat_res_close(&r->res);
        free(r);
        return NULL;
    }
    r->inst = inst;
    pthread_mutex_lock(&lock);
    r->next = recs;
    recs = r;
    pthread_mutex_unlock(&lock);
    return inst;
}

/* FMI 3.0 model exchange and scheduled execution: not these FMUs (co-simulation only) */
EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                                 fmi3String resources, fmi3Boolean visible,
                                                 fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment env,
                                                 fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn;
    if (log != NULL) log(env, fmi3Error, "logStatusError", "this FMU supports co-simulation only");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    void *clockUpdate, void *lockPreemption, void *unlockPreemption) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (log != NULL) log(env, fmi3Error, "logStatusError", "this FMU supports co-simulation only");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance inst) {
    Rec *r = NULL;
    pthread_mutex_lock(&lock);
    for (Rec **p = &recs; *p != NULL; p = &(*p)->next) {
        if ((*p)->inst == inst) {
            r = *p;
            *p = r->next;
            break;
        }
    }
    pthread_mutex_unlock(&lock);
    if (r == NULL) return; /* freed already, or never ours: 6. above */
    void (*f)(fmi3Instance);
    *(void **)(&f) = sym("fmi3FreeInstance");
    if (f != NULL) f(inst);
    plat_res_close(&r->res);
    free(r);
}

/* the call's status: the worse of the wrapper's and the worst error logged during it; an
 * instance the shim does not hold is refused */
#define WATCH(inst, call)                                     \
    do {                                                      \
        Rec *rec_ = find(inst);                               \
        if (rec_ == NULL) return fmi3Error;                   \
        rec_->worst = fmi3OK;                                 \
        fmi3Status s_ = (call);                               \
        if (rec_->worst > s_) s_ = rec_->worst;               \
        return s_;                                            \
    } while (0)

#define GET(type, name) type f_; *(void **)(&f_) = sym(name); if (f_ == NULL) return fmi3Error

typedef fmi3Status (*enter_fn)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean,
                               fmi3Float64);
EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance inst, fmi3Boolean tolDef,
                                              fmi3Float64 tol, fmi3Float64 start,
                                              fmi3Boolean stopDef, fmi3Float64 stop) {
    GET(enter_fn, "fmi3EnterInitializationMode");
    WATCH(inst, f_(inst, tolDef, tol, start, stopDef, stop));
}

typedef fmi3Status (*inst_only_fn)(fmi3Instance);
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance inst) {
    GET(inst_only_fn, "fmi3ExitInitializationMode");
    WATCH(inst, f_(inst));
}

#define SETTER(NAME, T)                                                                   \
    typedef fmi3Status (*NAME##_fn)(fmi3Instance, const fmi3ValueReference[], size_t,     \
                                    const T[], size_t);                                   \
    EXPORT fmi3Status NAME(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,  \
                           const T values[], size_t nvalues) {                           \
        GET(NAME##_fn, #NAME);                                                            \
        WATCH(inst, f_(inst, vr, nvr, values, nvalues));                                  \
    }

SETTER(fmi3SetFloat64, fmi3Float64)
SETTER(fmi3SetInt32, fmi3Int32)
SETTER(fmi3SetBoolean, fmi3Boolean)

/* the FMU state calls: a state the Python slave refuses (another FMU's, garbage, a wrong
 * version; fmi/logic.py) is logged with status fmi3Error, which pythonfmu3 does not return */
typedef fmi3Status (*get_state_fn)(fmi3Instance, fmi3FMUState *);
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance inst, fmi3FMUState *state) {
    GET(get_state_fn, "fmi3GetFMUState");
    WATCH(inst, f_(inst, state));
}

typedef fmi3Status (*set_state_fn)(fmi3Instance, fmi3FMUState);
EXPORT fmi3Status fmi3SetFMUState(fmi3Instance inst, fmi3FMUState state) {
    GET(set_state_fn, "fmi3SetFMUState");
    WATCH(inst, f_(inst, state));
}

typedef fmi3Status (*deserialize_fn)(fmi3Instance, const fmi3Byte[], size_t, fmi3FMUState *);
EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance inst, const fmi3Byte bytes[],
                                          size_t size, fmi3FMUState *state) {
    GET(deserialize_fn, "fmi3DeserializeFMUState");
    WATCH(inst, f_(inst, bytes, size, state));
}

/* The fmi3 functions forwarded unchanged: each a C function through a slot filled from the
 * wrapper when it is loaded (fmi3Error before that, or if the wrapper lacks it). */
#define FORWARD(NAME, PARAMS, ARGS)                                                        \
    typedef fmi3Status(*NAME##_fn) PARAMS;                                                \
    static NAME##_fn slot_##NAME;                                                         \
    EXPORT fmi3Status NAME PARAMS {                                                       \
        NAME##_fn f_ = slot_##NAME;                                                       \
        return f_ != NULL ? f_ ARGS : fmi3Error;                                          \
    }
FORWARD(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime), (instance, clockReference, activationTime))
FORWARD(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation), (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation))
FORWARD(fmi3DoStep, (fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime), (instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime))
FORWARD(fmi3EnterConfigurationMode, (fmi3Instance instance), (instance))
FORWARD(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance))
FORWARD(fmi3EnterEventMode, (fmi3Instance instance), (instance))
FORWARD(fmi3EnterStepMode, (fmi3Instance instance), (instance))
FORWARD(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance))
FORWARD(fmi3ExitConfigurationMode, (fmi3Instance instance), (instance))
FORWARD(fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState* FMUState), (instance, FMUState))
FORWARD(fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity))
FORWARD(fmi3GetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues))
FORWARD(fmi3GetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]), (instance, valueReferences, nValueReferences, values))
FORWARD(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates), (instance, derivatives, nContinuousStates))
FORWARD(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates))
FORWARD(fmi3GetDirectionalDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity))
FORWARD(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators), (instance, eventIndicators, nEventIndicators))
FORWARD(fmi3GetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, intervals, qualifiers))
FORWARD(fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers))
FORWARD(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates), (instance, nominals, nContinuousStates))
FORWARD(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates), (instance, nContinuousStates))
FORWARD(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators), (instance, nEventIndicators))
FORWARD(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies), (instance, valueReference, nDependencies))
FORWARD(fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, orders, values, nValues))
FORWARD(fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts))
FORWARD(fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3GetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies), (instance, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds, nDependencies))
FORWARD(fmi3Reset, (fmi3Instance instance), (instance))
FORWARD(fmi3SerializeFMUState, (fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size), (instance, FMUState, serializedState, size))
FORWARD(fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState FMUState, size_t* size), (instance, FMUState, size))
FORWARD(fmi3SetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues))
FORWARD(fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]), (instance, valueReferences, nValueReferences, values))
FORWARD(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates))
FORWARD(fmi3SetDebugLogging, (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]), (instance, loggingOn, nCategories, categories))
FORWARD(fmi3SetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]), (instance, valueReferences, nValueReferences, intervals))
FORWARD(fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts))
FORWARD(fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3SetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (instance, time))
FORWARD(fmi3SetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3Terminate, (fmi3Instance instance), (instance))
FORWARD(fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime), (instance, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime))

static void fill_slots(void) {
    *(void **)(&slot_fmi3ActivateModelPartition) = sym("fmi3ActivateModelPartition");
    *(void **)(&slot_fmi3CompletedIntegratorStep) = sym("fmi3CompletedIntegratorStep");
    *(void **)(&slot_fmi3DoStep) = sym("fmi3DoStep");
    *(void **)(&slot_fmi3EnterConfigurationMode) = sym("fmi3EnterConfigurationMode");
    *(void **)(&slot_fmi3EnterContinuousTimeMode) = sym("fmi3EnterContinuousTimeMode");
    *(void **)(&slot_fmi3EnterEventMode) = sym("fmi3EnterEventMode");
    *(void **)(&slot_fmi3EnterStepMode) = sym("fmi3EnterStepMode");
    *(void **)(&slot_fmi3EvaluateDiscreteStates) = sym("fmi3EvaluateDiscreteStates");
    *(void **)(&slot_fmi3ExitConfigurationMode) = sym("fmi3ExitConfigurationMode");
    *(void **)(&slot_fmi3FreeFMUState) = sym("fmi3FreeFMUState");
    *(void **)(&slot_fmi3GetAdjointDerivative) = sym("fmi3GetAdjointDerivative");
    *(void **)(&slot_fmi3GetBinary) = sym("fmi3GetBinary");
    *(void **)(&slot_fmi3GetBoolean) = sym("fmi3GetBoolean");
    *(void **)(&slot_fmi3GetClock) = sym("fmi3GetClock");
    *(void **)(&slot_fmi3GetContinuousStateDerivatives) = sym("fmi3GetContinuousStateDerivatives");
    *(void **)(&slot_fmi3GetContinuousStates) = sym("fmi3GetContinuousStates");
    *(void **)(&slot_fmi3GetDirectionalDerivative) = sym("fmi3GetDirectionalDerivative");
    *(void **)(&slot_fmi3GetEventIndicators) = sym("fmi3GetEventIndicators");
    *(void **)(&slot_fmi3GetFloat32) = sym("fmi3GetFloat32");
    *(void **)(&slot_fmi3GetFloat64) = sym("fmi3GetFloat64");
    *(void **)(&slot_fmi3GetInt16) = sym("fmi3GetInt16");
    *(void **)(&slot_fmi3GetInt32) = sym("fmi3GetInt32");
    *(void **)(&slot_fmi3GetInt64) = sym("fmi3GetInt64");
    *(void **)(&slot_fmi3GetInt8) = sym("fmi3GetInt8");
    *(void **)(&slot_fmi3GetIntervalDecimal) = sym("fmi3GetIntervalDecimal");
    *(void **)(&slot_fmi3GetIntervalFraction) = sym("fmi3GetIntervalFraction");
    *(void **)(&slot_fmi3GetNominalsOfContinuousStates) = sym("fmi3GetNominalsOfContinuousStates");
    *(void **)(&slot_fmi3GetNumberOfContinuousStates) = sym("fmi3GetNumberOfContinuousStates");
    *(void **)(&slot_fmi3GetNumberOfEventIndicators) = sym("fmi3GetNumberOfEventIndicators");
    *(void **)(&slot_fmi3GetNumberOfVariableDependencies) = sym("fmi3GetNumberOfVariableDependencies");
    *(void **)(&slot_fmi3GetOutputDerivatives) = sym("fmi3GetOutputDerivatives");
    *(void **)(&slot_fmi3GetShiftDecimal) = sym("fmi3GetShiftDecimal");
    *(void **)(&slot_fmi3GetShiftFraction) = sym("fmi3GetShiftFraction");
    *(void **)(&slot_fmi3GetString) = sym("fmi3GetString");
    *(void **)(&slot_fmi3GetUInt16) = sym("fmi3GetUInt16");
    *(void **)(&slot_fmi3GetUInt32) = sym("fmi3GetUInt32");
    *(void **)(&slot_fmi3GetUInt64) = sym("fmi3GetUInt64");
    *(void **)(&slot_fmi3GetUInt8) = sym("fmi3GetUInt8");
    *(void **)(&slot_fmi3GetVariableDependencies) = sym("fmi3GetVariableDependencies");
    *(void **)(&slot_fmi3Reset) = sym("fmi3Reset");
    *(void **)(&slot_fmi3SerializeFMUState) = sym("fmi3SerializeFMUState");
    *(void **)(&slot_fmi3SerializedFMUStateSize) = sym("fmi3SerializedFMUStateSize");
    *(void **)(&slot_fmi3SetBinary) = sym("fmi3SetBinary");
    *(void **)(&slot_fmi3SetClock) = sym("fmi3SetClock");
    *(void **)(&slot_fmi3SetContinuousStates) = sym("fmi3SetContinuousStates");
    *(void **)(&slot_fmi3SetDebugLogging) = sym("fmi3SetDebugLogging");
    *(void **)(&slot_fmi3SetFloat32) = sym("fmi3SetFloat32");
    *(void **)(&slot_fmi3SetInt16) = sym("fmi3SetInt16");
    *(void **)(&slot_fmi3SetInt64) = sym("fmi3SetInt64");
    *(void **)(&slot_fmi3SetInt8) = sym("fmi3SetInt8");
    *(void **)(&slot_fmi3SetIntervalDecimal) = sym("fmi3SetIntervalDecimal");
    *(void **)(&slot_fmi3SetIntervalFraction) = sym("fmi3SetIntervalFraction");
    *(void **)(&slot_fmi3SetShiftDecimal) = sym("fmi3SetShiftDecimal");
    *(void **)(&slot_fmi3SetShiftFraction) = sym("fmi3SetShiftFraction");
    *(void **)(&slot_fmi3SetString) = sym("fmi3SetString");
    *(void **)(&slot_fmi3SetTime) = sym("fmi3SetTime");
    *(void **)(&slot_fmi3SetUInt16) = sym("fmi3SetUInt16");
    *(void **)(&slot_fmi3SetUInt32) = sym("fmi3SetUInt32");
    *(void **)(&slot_fmi3SetUInt64) = sym("fmi3SetUInt64");
    *(void **)(&slot_fmi3SetUInt8) = sym("fmi3SetUInt8");
    *(void **)(&slot_fmi3Terminate) = sym("fmi3Terminate");
    *(void **)(&slot_fmi3UpdateDiscreteStates) = sym("fmi3UpdateDiscreteStates");
}
