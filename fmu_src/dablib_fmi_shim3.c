/*
 * dablib-fmi FMI 3.0 co-simulation shim in front of the pythonfmu3 0.3.4 native wrapper.
 *
 * Built by dablib_fmi/fmi/build3.py as binaries/x86_64-linux/<modelIdentifier>.so, linked
 * against the stock wrapper shipped beside it as libpythonfmu-export.so (DT_NEEDED, rpath
 * $ORIGIN).  The shim defines only the functions it corrects; a host's dlsym on the shim finds
 * every other fmi3 function in the wrapper (a library's dependencies are searched after it).
 *
 * 1. Status: pythonfmu3 passes a status on only from fmi3DoStep; every other call returns
 *    fmi3OK unless Python raised (fmi3Fatal).  The Python slave logs its errors with status
 *    fmi3Error; the shim watches the log of fmi3ExitInitializationMode, fmi3EnterInitialization
 *    Mode and the fmi3Set* calls and returns the worst status logged, so a refused parameter
 *    gives fmi3Error at fmi3ExitInitializationMode, as the FMI 2.0 FMUs do.
 * 2. fmi3GetVersion, which the wrapper does not export, returns "3.0".
 * 3. Shutdown order (the defect pythonfmu 0.7.0 has too): at process exit the wrapper's static
 *    PyState is destroyed (an exit handler registered when the wrapper was loaded) before the
 *    wrapper's library destructor assigns to it again, a use-after-free that corrupts the heap
 *    ("corrupted double-linked list" at exit).  The shim registers an exit handler when it
 *    first uses the wrapper, which therefore runs first and releases the PyState through the
 *    wrapper's own finalizePythonInterpreter; the later steps then find it empty.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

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
    struct Rec *next;
} Rec;

static Rec *recs = NULL;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static void *inner = NULL;

static void release_python_state(void) {
    void (*f)(void) = (void (*)(void))dlsym(inner, "finalizePythonInterpreter");
    if (f != NULL) f();
}

static void *sym(const char *name) {
    if (inner == NULL) {
        Dl_info info;
        if (dladdr((void *)&sym, &info) == 0 || info.dli_fname == NULL) return NULL;
        const char *slash = strrchr(info.dli_fname, '/');
        size_t n = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
        char *path = malloc(n + sizeof "libpythonfmu-export.so");
        if (path == NULL) return NULL;
        memcpy(path, info.dli_fname, n);
        strcpy(path + n, "libpythonfmu-export.so");
        inner = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        free(path);
        if (inner == NULL) return NULL;
        atexit(release_python_state); /* see 3. above */
    }
    return dlsym(inner, name);
}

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
                             "dablib-fmi shim: cannot load libpythonfmu-export.so");
        return NULL;
    }
    Rec *r = calloc(1, sizeof *r);
    if (r == NULL) return NULL;
    r->env = env;
    r->log = log;
    r->update = update;
    fmi3Instance inst = f(name, token, resources, visible, loggingOn, eventModeUsed,
                          earlyReturnAllowed, required, nRequired, r, on_log,
                          update != NULL ? on_update : NULL);
    if (inst == NULL) {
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

EXPORT void fmi3FreeInstance(fmi3Instance inst) {
    void (*f)(fmi3Instance) = (void (*)(fmi3Instance))sym("fmi3FreeInstance");
    if (f != NULL) f(inst);
    pthread_mutex_lock(&lock);
    for (Rec **p = &recs; *p != NULL; p = &(*p)->next) {
        if ((*p)->inst == inst) {
            Rec *r = *p;
            *p = r->next;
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
