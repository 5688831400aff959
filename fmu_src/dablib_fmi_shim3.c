/*
 * dablib-fmi FMI 3.0 co-simulation shim in front of the pythonfmu3 0.3.4 native wrapper.
 *
 * Built by dablib_fmi/fmi/build3.py as binaries/x86_64-linux/<modelIdentifier>.so, in front
 * of the stock wrapper shipped beside it as libpythonfmu-export.so, which the shim loads by its
 * full path when it is loaded itself (not as a DT_NEEDED dependency: the dynamic loader would
 * match that by its soname against the FMI 2.0 wrapper of the same soname if the host process
 * had loaded one first).  Every fmi3 function the shim does not correct is a jump through a
 * slot filled from the wrapper at load time (TRAMPOLINE below, x86-64).
 *
 * 1. Status: pythonfmu3 passes a status on only from fmi3DoStep; every other call returns
 *    fmi3OK unless Python raised (fmi3Fatal).  The Python slave logs its errors with status
 *    fmi3Error; the shim watches the log of fmi3ExitInitializationMode, fmi3EnterInitialization
 *    Mode, the fmi3Set* calls and the FMU state calls (fmi3GetFMUState, fmi3SetFMUState,
 *    fmi3DeserializeFMUState) and returns the worst status logged, so a refused parameter
 *    gives fmi3Error at fmi3ExitInitializationMode, as the FMI 2.0 FMUs do.
 * 2. fmi3GetVersion, which the wrapper does not export, returns "3.0".
 * 3. Shutdown order (the defect pythonfmu 0.7.0 has too): at process exit the wrapper's static
 *    PyState is destroyed (an exit handler registered when the wrapper was loaded) before the
 *    wrapper's library destructor assigns to it again, a use-after-free that corrupts the heap
 *    ("corrupted double-linked list" at exit).  The shim registers an exit handler when it
 *    loads the wrapper, which therefore runs first and releases the PyState through the
 *    wrapper's own finalizePythonInterpreter; the later steps then find it empty.
 * 4. libpython and the resource path, with the code the FMI 2.0 shim uses
 *    (dablib_fmi_shim_common.h): when the shim is loaded it finds libpython (a Python
 *    already in the process, $DABLIB_FMI_LIBPYTHON, the python3 on PATH with PYTHONHOME to
 *    match; no path of the build machine) before it loads the wrapper, which needs its
 *    symbols; without one, fmi3InstantiateCoSimulation logs one error that names
 *    DABLIB_FMI_LIBPYTHON and returns NULL, and every forwarded call returns fmi3Error.
 *    pythonfmu3 replaces "%20" in resourcePath by a space and deletes "file://"; a path it
 *    would mangle, or one outside ASCII, is passed as /proc/self/fd/N of the open folder.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <pthread.h>
#include <spawn.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))

#include "dablib_fmi_shim_common.h" /* 4. above */

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef _Bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean *, fmi3Float64 *);

/* one record per instance: the host's callbacks and the worst status logged in a call */
typedef struct Rec {
    fmi3Instance inst;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    fmi3IntermediateUpdateCallback update;
    fmi3Status worst;
    int resources_fd; /* the resources folder passed as /proc/self/fd/N, or -1 */
    struct Rec *next;
} Rec;

static Rec *recs = NULL;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static void *inner = NULL;
static char load_error[16384]; /* why the wrapper could not be loaded */

static void release_python_state(void) {
    void (*f)(void) = (void (*)(void))dlsym(inner, "finalizePythonInterpreter");
    if (f != NULL) f();
}

/* Load the wrapper beside the shim (after libpython, 4. above); load_error says why not. */
static void load_inner(void) {
    find_libpython();
    if (libpy.error[0]) {
        snprintf(load_error, sizeof load_error, "%s", libpy.error);
        return;
    }
    Dl_info info;
    if (dladdr((void *)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "cannot locate the FMU's binary folder");
        return;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int n = slash ? (int)(slash - info.dli_fname + 1) : 0;
    char path[8192];
    snprintf(path, sizeof path, "%.*slibpythonfmu-export.so", n, info.dli_fname);
    inner = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (inner == NULL) {
        snprintf(load_error, sizeof load_error, "cannot load %s (%s)", path, dlerror());
        return;
    }
    atexit(release_python_state); /* see 3. above */
}

static void *sym(const char *name) { return inner != NULL ? dlsym(inner, name) : NULL; }

static Rec *find(fmi3Instance inst) {
    pthread_mutex_lock(&lock);
    Rec *r = recs;
    while (r != NULL && r->inst != inst) r = r->next;
    pthread_mutex_unlock(&lock);
    return r;
}

static void on_log(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    Rec *r = (Rec *)env;
    if (status > r->worst) r->worst = status;
    if (r->log != NULL) r->log(r->env, status, category, message);
}

static void on_update(fmi3InstanceEnvironment env, fmi3Float64 t, fmi3Boolean a, fmi3Boolean b,
                      fmi3Boolean c, fmi3Boolean d, fmi3Boolean *e, fmi3Float64 *f) {
    Rec *r = (Rec *)env;
    if (r->update != NULL) r->update(r->env, t, a, b, c, d, e, f);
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
    inst_fn f = (inst_fn)sym("fmi3InstantiateCoSimulation");
    if (f == NULL) {
        if (log != NULL) log(env, fmi3Fatal, "logStatusFatal",
                             load_error[0] ? load_error
                                           : "dablib-fmi shim: libpythonfmu-export.so has no "
                                             "fmi3InstantiateCoSimulation");
        return NULL;
    }
    char why[8800];
    int fd;
    char *path = wrapper_path(resources, 0, "resourcePath", &fd, why, sizeof why);
    if (path == NULL) {
        if (log != NULL) log(env, fmi3Error, "logStatusError", why);
        return NULL;
    }
    Rec *r = calloc(1, sizeof *r);
    if (r == NULL) {
        if (fd >= 0) close(fd);
        free(path);
        return NULL;
    }
    r->env = env;
    r->log = log;
    r->update = update;
    r->resources_fd = fd;
    if (loggingOn && log != NULL && libpy.python[0]) log(env, fmi3OK, "logAll", libpy.python);
    fmi3Instance inst = f(name, token, path, visible, loggingOn, eventModeUsed,
                          earlyReturnAllowed, required, nRequired, r, on_log,
                          update != NULL ? on_update : NULL);
    free(path);
    if (inst == NULL) {
        if (fd >= 0) close(fd);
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
    void (*f)(fmi3Instance) = (void (*)(fmi3Instance))sym("fmi3FreeInstance");
    if (f != NULL) f(inst);
    pthread_mutex_lock(&lock);
    for (Rec **p = &recs; *p != NULL; p = &(*p)->next) {
        if ((*p)->inst == inst) {
            Rec *r = *p;
            *p = r->next;
            if (r->resources_fd >= 0) close(r->resources_fd);
            free(r);
            break;
        }
    }
    pthread_mutex_unlock(&lock);
}

/* the call's status: the worse of the wrapper's and the worst status logged during it */
#define WATCH(rec, call)                                   \
    do {                                                   \
        if (rec != NULL) rec->worst = fmi3OK;              \
        fmi3Status s_ = (call);                            \
        if (rec != NULL && rec->worst > s_) s_ = rec->worst; \
        return s_;                                         \
    } while (0)

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance inst, fmi3Boolean tolDef,
                                              fmi3Float64 tol, fmi3Float64 start,
                                              fmi3Boolean stopDef, fmi3Float64 stop) {
    fmi3Status (*f)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean,
                    fmi3Float64) = (fmi3Status(*)(fmi3Instance, fmi3Boolean, fmi3Float64,
                                                  fmi3Float64, fmi3Boolean, fmi3Float64))
        sym("fmi3EnterInitializationMode");
    if (f == NULL) return fmi3Fatal;
    Rec *r = find(inst);
    WATCH(r, f(inst, tolDef, tol, start, stopDef, stop));
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance inst) {
    fmi3Status (*f)(fmi3Instance) = (fmi3Status(*)(fmi3Instance))sym("fmi3ExitInitializationMode");
    if (f == NULL) return fmi3Fatal;
    Rec *r = find(inst);
    WATCH(r, f(inst));
}

#define SETTER(NAME, T)                                                                   \
    EXPORT fmi3Status NAME(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,  \
                           const T values[], size_t nvalues) {                           \
        fmi3Status (*f)(fmi3Instance, const fmi3ValueReference[], size_t, const T[],      \
                        size_t) = (fmi3Status(*)(fmi3Instance, const fmi3ValueReference[], \
                                                 size_t, const T[], size_t))sym(#NAME);   \
        if (f == NULL) return fmi3Fatal;                                                  \
        Rec *r = find(inst);                                                              \
        WATCH(r, f(inst, vr, nvr, values, nvalues));                                      \
    }

SETTER(fmi3SetFloat64, fmi3Float64)
SETTER(fmi3SetInt32, fmi3Int32)
SETTER(fmi3SetBoolean, fmi3Boolean)

/* the FMU state calls: a state the Python slave refuses (another FMU's, garbage, a wrong
 * version; fmi/logic.py) is logged with status fmi3Error, which pythonfmu3 does not return */
typedef void *fmi3FMUState;

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance inst, fmi3FMUState *state) {
    fmi3Status (*f)(fmi3Instance, fmi3FMUState *) =
        (fmi3Status(*)(fmi3Instance, fmi3FMUState *))sym("fmi3GetFMUState");
    if (f == NULL) return fmi3Fatal;
    Rec *r = find(inst);
    WATCH(r, f(inst, state));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance inst, fmi3FMUState state) {
    fmi3Status (*f)(fmi3Instance, fmi3FMUState) =
        (fmi3Status(*)(fmi3Instance, fmi3FMUState))sym("fmi3SetFMUState");
    if (f == NULL) return fmi3Fatal;
    Rec *r = find(inst);
    WATCH(r, f(inst, state));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance inst, const uint8_t bytes[], size_t size,
                                          fmi3FMUState *state) {
    fmi3Status (*f)(fmi3Instance, const uint8_t[], size_t, fmi3FMUState *) =
        (fmi3Status(*)(fmi3Instance, const uint8_t[], size_t, fmi3FMUState *))sym(
            "fmi3DeserializeFMUState");
    if (f == NULL) return fmi3Fatal;
    Rec *r = find(inst);
    WATCH(r, f(inst, bytes, size, state));
}

/* the fmi3 functions forwarded unchanged: an exported symbol that jumps through its slot */
#define TRAMPOLINE(name)                                                                   \
    __attribute__((used)) void *slot_##name = NULL;                                       \
    __asm__(".globl " #name "\n.type " #name ", @function\n" #name ":\n"                 \
            "    jmp *slot_" #name "(%rip)\n.size " #name ", .-" #name "\n");
TRAMPOLINE(fmi3ActivateModelPartition)
TRAMPOLINE(fmi3CompletedIntegratorStep)
TRAMPOLINE(fmi3DoStep)
TRAMPOLINE(fmi3EnterConfigurationMode)
TRAMPOLINE(fmi3EnterContinuousTimeMode)
TRAMPOLINE(fmi3EnterEventMode)
TRAMPOLINE(fmi3EnterStepMode)
TRAMPOLINE(fmi3EvaluateDiscreteStates)
TRAMPOLINE(fmi3ExitConfigurationMode)
TRAMPOLINE(fmi3FreeFMUState)
TRAMPOLINE(fmi3GetAdjointDerivative)
TRAMPOLINE(fmi3GetBinary)
TRAMPOLINE(fmi3GetBoolean)
TRAMPOLINE(fmi3GetClock)
TRAMPOLINE(fmi3GetContinuousStateDerivatives)
TRAMPOLINE(fmi3GetContinuousStates)
TRAMPOLINE(fmi3GetDirectionalDerivative)
TRAMPOLINE(fmi3GetEventIndicators)
TRAMPOLINE(fmi3GetFloat32)
TRAMPOLINE(fmi3GetFloat64)
TRAMPOLINE(fmi3GetInt16)
TRAMPOLINE(fmi3GetInt32)
TRAMPOLINE(fmi3GetInt64)
TRAMPOLINE(fmi3GetInt8)
TRAMPOLINE(fmi3GetIntervalDecimal)
TRAMPOLINE(fmi3GetIntervalFraction)
TRAMPOLINE(fmi3GetNominalsOfContinuousStates)
TRAMPOLINE(fmi3GetNumberOfContinuousStates)
TRAMPOLINE(fmi3GetNumberOfEventIndicators)
TRAMPOLINE(fmi3GetNumberOfVariableDependencies)
TRAMPOLINE(fmi3GetOutputDerivatives)
TRAMPOLINE(fmi3GetShiftDecimal)
TRAMPOLINE(fmi3GetShiftFraction)
TRAMPOLINE(fmi3GetString)
TRAMPOLINE(fmi3GetUInt16)
TRAMPOLINE(fmi3GetUInt32)
TRAMPOLINE(fmi3GetUInt64)
TRAMPOLINE(fmi3GetUInt8)
TRAMPOLINE(fmi3GetVariableDependencies)
TRAMPOLINE(fmi3Reset)
TRAMPOLINE(fmi3SerializeFMUState)
TRAMPOLINE(fmi3SerializedFMUStateSize)
TRAMPOLINE(fmi3SetBinary)
TRAMPOLINE(fmi3SetClock)
TRAMPOLINE(fmi3SetContinuousStates)
TRAMPOLINE(fmi3SetDebugLogging)
TRAMPOLINE(fmi3SetFloat32)
TRAMPOLINE(fmi3SetInt16)
TRAMPOLINE(fmi3SetInt64)
TRAMPOLINE(fmi3SetInt8)
TRAMPOLINE(fmi3SetIntervalDecimal)
TRAMPOLINE(fmi3SetIntervalFraction)
TRAMPOLINE(fmi3SetShiftDecimal)
TRAMPOLINE(fmi3SetShiftFraction)
TRAMPOLINE(fmi3SetString)
TRAMPOLINE(fmi3SetTime)
TRAMPOLINE(fmi3SetUInt16)
TRAMPOLINE(fmi3SetUInt32)
TRAMPOLINE(fmi3SetUInt64)
TRAMPOLINE(fmi3SetUInt8)
TRAMPOLINE(fmi3Terminate)
TRAMPOLINE(fmi3UpdateDiscreteStates)

static const struct {
    const char *name;
    void **slot;
} forwarded[] = {
    {"fmi3ActivateModelPartition", &slot_fmi3ActivateModelPartition},
    {"fmi3CompletedIntegratorStep", &slot_fmi3CompletedIntegratorStep},
    {"fmi3DoStep", &slot_fmi3DoStep},
    {"fmi3EnterConfigurationMode", &slot_fmi3EnterConfigurationMode},
    {"fmi3EnterContinuousTimeMode", &slot_fmi3EnterContinuousTimeMode},
    {"fmi3EnterEventMode", &slot_fmi3EnterEventMode},
    {"fmi3EnterStepMode", &slot_fmi3EnterStepMode},
    {"fmi3EvaluateDiscreteStates", &slot_fmi3EvaluateDiscreteStates},
    {"fmi3ExitConfigurationMode", &slot_fmi3ExitConfigurationMode},
    {"fmi3FreeFMUState", &slot_fmi3FreeFMUState},
    {"fmi3GetAdjointDerivative", &slot_fmi3GetAdjointDerivative},
    {"fmi3GetBinary", &slot_fmi3GetBinary},
    {"fmi3GetBoolean", &slot_fmi3GetBoolean},
    {"fmi3GetClock", &slot_fmi3GetClock},
    {"fmi3GetContinuousStateDerivatives", &slot_fmi3GetContinuousStateDerivatives},
    {"fmi3GetContinuousStates", &slot_fmi3GetContinuousStates},
    {"fmi3GetDirectionalDerivative", &slot_fmi3GetDirectionalDerivative},
    {"fmi3GetEventIndicators", &slot_fmi3GetEventIndicators},
    {"fmi3GetFloat32", &slot_fmi3GetFloat32},
    {"fmi3GetFloat64", &slot_fmi3GetFloat64},
    {"fmi3GetInt16", &slot_fmi3GetInt16},
    {"fmi3GetInt32", &slot_fmi3GetInt32},
    {"fmi3GetInt64", &slot_fmi3GetInt64},
    {"fmi3GetInt8", &slot_fmi3GetInt8},
    {"fmi3GetIntervalDecimal", &slot_fmi3GetIntervalDecimal},
    {"fmi3GetIntervalFraction", &slot_fmi3GetIntervalFraction},
    {"fmi3GetNominalsOfContinuousStates", &slot_fmi3GetNominalsOfContinuousStates},
    {"fmi3GetNumberOfContinuousStates", &slot_fmi3GetNumberOfContinuousStates},
    {"fmi3GetNumberOfEventIndicators", &slot_fmi3GetNumberOfEventIndicators},
    {"fmi3GetNumberOfVariableDependencies", &slot_fmi3GetNumberOfVariableDependencies},
    {"fmi3GetOutputDerivatives", &slot_fmi3GetOutputDerivatives},
    {"fmi3GetShiftDecimal", &slot_fmi3GetShiftDecimal},
    {"fmi3GetShiftFraction", &slot_fmi3GetShiftFraction},
    {"fmi3GetString", &slot_fmi3GetString},
    {"fmi3GetUInt16", &slot_fmi3GetUInt16},
    {"fmi3GetUInt32", &slot_fmi3GetUInt32},
    {"fmi3GetUInt64", &slot_fmi3GetUInt64},
    {"fmi3GetUInt8", &slot_fmi3GetUInt8},
    {"fmi3GetVariableDependencies", &slot_fmi3GetVariableDependencies},
    {"fmi3Reset", &slot_fmi3Reset},
    {"fmi3SerializeFMUState", &slot_fmi3SerializeFMUState},
    {"fmi3SerializedFMUStateSize", &slot_fmi3SerializedFMUStateSize},
    {"fmi3SetBinary", &slot_fmi3SetBinary},
    {"fmi3SetClock", &slot_fmi3SetClock},
    {"fmi3SetContinuousStates", &slot_fmi3SetContinuousStates},
    {"fmi3SetDebugLogging", &slot_fmi3SetDebugLogging},
    {"fmi3SetFloat32", &slot_fmi3SetFloat32},
    {"fmi3SetInt16", &slot_fmi3SetInt16},
    {"fmi3SetInt64", &slot_fmi3SetInt64},
    {"fmi3SetInt8", &slot_fmi3SetInt8},
    {"fmi3SetIntervalDecimal", &slot_fmi3SetIntervalDecimal},
    {"fmi3SetIntervalFraction", &slot_fmi3SetIntervalFraction},
    {"fmi3SetShiftDecimal", &slot_fmi3SetShiftDecimal},
    {"fmi3SetShiftFraction", &slot_fmi3SetShiftFraction},
    {"fmi3SetString", &slot_fmi3SetString},
    {"fmi3SetTime", &slot_fmi3SetTime},
    {"fmi3SetUInt16", &slot_fmi3SetUInt16},
    {"fmi3SetUInt32", &slot_fmi3SetUInt32},
    {"fmi3SetUInt64", &slot_fmi3SetUInt64},
    {"fmi3SetUInt8", &slot_fmi3SetUInt8},
    {"fmi3Terminate", &slot_fmi3Terminate},
    {"fmi3UpdateDiscreteStates", &slot_fmi3UpdateDiscreteStates}
};

/* a forwarded call without the wrapper (no libpython, 4. above): there is no instance */
static fmi3Status unavailable(void) { return fmi3Error; }

__attribute__((constructor)) static void load_wrapper(void) {
    load_inner();
    for (size_t i = 0; i < sizeof forwarded / sizeof forwarded[0]; i++) {
        void *f = sym(forwarded[i].name);
        *forwarded[i].slot = f != NULL ? f : (void *)unavailable;
    }
}
