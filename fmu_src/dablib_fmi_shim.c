/*
 * dablib-fmi FMI 2.0 co-simulation shim around the pythonfmu 0.7.0 native wrapper.
 *
 * Built by dablib_fmi/fmu_build.py as binaries/linux64/<modelIdentifier>.so; the stock
 * pythonfmu wrapper is shipped beside it as libpythonfmu-export.so and loaded from here.
 * Every FMI call is forwarded unchanged, with four corrections:
 *
 * 1. Status: the Python slave cannot return fmi2Error through pythonfmu (only OK, Discard
 *    from a failed step, or Fatal from an exception).  The slave therefore logs its errors
 *    with status fmi2Error; the shim watches the log of each call and returns the worst
 *    status logged (so bad parameters give fmi2Error at fmi2ExitInitializationMode).
 * 2. Logging: errors and warnings always reach the host's logger (pythonfmu drops all
 *    messages unless logging is on); '%' in messages is escaped for printf-style loggers.
 * 3. After a Python exception (fmi2Fatal) pythonfmu has already released its instance;
 *    the shim then refuses further calls and does not free it a second time.
 * 4. Native (non-Python) hosts: if the process has no Python, libpython is loaded with
 *    RTLD_GLOBAL first, from $DABLIB_FMI_LIBPYTHON or the build interpreter's library.
 * 5. Shutdown order: at process exit pythonfmu destroys its static PyState (an exit handler)
 *    before its library destructor assigns to it again, a use-after-free that corrupts the
 *    heap (in a native host, whose embedded interpreter is finalised there, the process then
 *    aborts).  The shim registers an exit handler after loading the wrapper, which therefore
 *    runs first and releases the PyState through the wrapper's own finalizePythonInterpreter;
 *    the later steps then find it empty.  (If the host unloads the FMU, the handler runs then.)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef DABLIB_LIBPYTHON
#define DABLIB_LIBPYTHON ""
#endif
#define INNER_NAME "libpythonfmu-export.so"

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* ---- the inner (stock pythonfmu) library ---- */
typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
static struct {
    void *lib;
    char error[1024];
    Instantiate_t Instantiate;
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*Reset)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t,
                            const fmi2String[]);
    fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
    fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
    void (*finalizePython)(void);
} in;
static pthread_once_t in_once = PTHREAD_ONCE_INIT;

#define BIND(name)                                                                     \
    do {                                                                               \
        *(void **)(&in.name) = dlsym(in.lib, "fmi2" #name);                           \
        if (!in.name) {                                                                \
            snprintf(in.error, sizeof in.error, "%s has no fmi2" #name, INNER_NAME);   \
            return;                                                                    \
        }                                                                              \
    } while (0)

static void release_python_state(void)
{
    if (in.finalizePython) in.finalizePython();
}

static void load_inner(void)
{
    Dl_info info;
    char path[4096];
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        /* a native host: the wrapper needs libpython's symbols in the global scope */
        const char *py = getenv("DABLIB_FMI_LIBPYTHON");
        if (!py || !*py) py = DABLIB_LIBPYTHON;
        if (*py && !dlopen(py, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(in.error, sizeof in.error,
                     "cannot load libpython '%s' (%s); set DABLIB_FMI_LIBPYTHON to the "
                     "libpython of a Python with dablib-fmi installed", py, dlerror());
            return;
        }
    }
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
        snprintf(in.error, sizeof in.error, "cannot locate the FMU's binary folder");
        return;
    }
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    if (slash) slash[1] = '\0'; else path[0] = '\0';
    strncat(path, INNER_NAME, sizeof path - strlen(path) - 1);
    in.lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!in.lib) {
        snprintf(in.error, sizeof in.error,
                 "cannot load %s (%s); a native host needs libpython (DABLIB_FMI_LIBPYTHON)",
                 path, dlerror());
        return;
    }
    BIND(Instantiate); BIND(FreeInstance); BIND(SetDebugLogging); BIND(SetupExperiment);
    BIND(EnterInitializationMode); BIND(ExitInitializationMode); BIND(Terminate); BIND(Reset);
    BIND(GetReal); BIND(GetInteger); BIND(GetBoolean); BIND(GetString);
    BIND(SetReal); BIND(SetInteger); BIND(SetBoolean); BIND(SetString);
    BIND(GetFMUstate); BIND(SetFMUstate); BIND(FreeFMUstate); BIND(SerializedFMUstateSize);
    BIND(SerializeFMUstate); BIND(DeSerializeFMUstate); BIND(DoStep);
    BIND(GetRealStatus); BIND(GetBooleanStatus);
    *(void **)(&in.finalizePython) = dlsym(in.lib, "finalizePythonInterpreter");
    if (in.finalizePython) atexit(release_python_state); /* see 5. above */
}

/* ---- one instance ---- */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host; /* the host's callbacks */
    fmi2CallbackFunctions mine; /* given to the inner wrapper: our logger */
    char *name;
    int logging;       /* the host asked for debug logging */
    fmi2Status worst;  /* worst status the inner wrapper logged during the current call */
    int dead;          /* the inner wrapper failed fatally: never call it again */
} Shim;

static void forward(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status,
                    fmi2String category, const char *message)
{
    if (!cb || !cb->logger) return;
    size_t n = strlen(message);
    char *esc = malloc(2 * n + 1);
    if (!esc) return;
    char *o = esc;
    for (const char *p = message; *p; ++p) {
        *o++ = *p;
        if (*p == '%') *o++ = '%';
    }
    *o = '\0';
    cb->logger(cb->componentEnvironment, name, status, category ? category : "", esc);
    free(esc);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    /* pythonfmu passes finished text as the format (no arguments): do not format it */
    Shim *s = (Shim *)env;
    if (!s) return;
    if (status > s->worst && status != fmi2Pending) s->worst = status;
    if (s->logging || (status >= fmi2Warning && status != fmi2Pending))
        forward(&s->host, name, status, category, message ? message : "");
}

static void shim_log(Shim *s, fmi2Status status, const char *message)
{
    forward(&s->host, s->name, status, "logStatusError", message);
}

static fmi2Status finish(Shim *s, fmi2Status status)
{
    fmi2Status w = s->worst;
    if (status == fmi2Fatal) s->dead = 1;
    /* a step that failed with a logged error is an error, not a discard */
    if (w > status) status = w;
    return status;
}

#define SHIM(c) Shim *s = (Shim *)(c); if (!s) return fmi2Error;                         \
    if (s->dead) { shim_log(s, fmi2Fatal, "the FMU failed fatally before"); return fmi2Fatal; } \
    s->worst = fmi2OK
#define FWD(call) return finish(s, in.call)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pthread_once(&in_once, load_inner);
    Shim tmp = {0};
    if (cb) tmp.host = *cb;
    if (in.error[0] || !in.lib) {
        forward(&tmp.host, name, fmi2Fatal, "logStatusFatal", in.error);
        return NULL;
    }
    if (type != fmi2CoSimulation) {
        forward(&tmp.host, name, fmi2Error, "logStatusError",
                "this FMU supports co-simulation only");
        return NULL;
    }
    Shim *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    if (cb) s->host = *cb;
    s->name = strdup(name ? name : "");
    s->logging = loggingOn;
    s->mine = s->host;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    /* the inner wrapper always logs to us; we decide what reaches the host */
    s->inner = in.Instantiate(name, type, guid, resources, &s->mine, visible, 1);
    if (!s->inner) {
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (!s) return;
    if (!s->dead) in.FreeInstance(s->inner); /* a dead one was already released by pythonfmu */
    free(s->name);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories;
    Shim *s = (Shim *)c;
    if (!s) return fmi2Error;
    s->logging = on;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop)
{ SHIM(c); FWD(SetupExperiment(s->inner, tolDef, tol, start, stopDef, stop)); }

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{ SHIM(c); FWD(EnterInitializationMode(s->inner)); }

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{ SHIM(c); FWD(ExitInitializationMode(s->inner)); }

EXPORT fmi2Status fmi2Terminate(fmi2Component c) { SHIM(c); FWD(Terminate(s->inner)); }

EXPORT fmi2Status fmi2Reset(fmi2Component c) { SHIM(c); FWD(Reset(s->inner)); }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[])
{ SHIM(c); FWD(GetReal(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[])
{ SHIM(c); FWD(GetInteger(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[])
{ SHIM(c); FWD(GetBoolean(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[])
{ SHIM(c); FWD(GetString(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[])
{ SHIM(c); FWD(SetReal(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[])
{ SHIM(c); FWD(SetInteger(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[])
{ SHIM(c); FWD(SetBoolean(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[])
{ SHIM(c); FWD(SetString(s->inner, vr, n, v)); }

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st)
{ SHIM(c); FWD(GetFMUstate(s->inner, st)); }

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st)
{ SHIM(c); FWD(SetFMUstate(s->inner, st)); }

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st)
{ SHIM(c); FWD(FreeFMUstate(s->inner, st)); }

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n)
{ SHIM(c); FWD(SerializedFMUstateSize(s->inner, st, n)); }

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n)
{ SHIM(c); FWD(SerializeFMUstate(s->inner, st, b, n)); }

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *st)
{ SHIM(c); FWD(DeSerializeFMUstate(s->inner, b, n, st)); }

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{ SHIM(c); FWD(DoStep(s->inner, t, h, noPrior)); }

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{ SHIM(c); FWD(GetRealStatus(s->inner, k, v)); }

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{ SHIM(c); FWD(GetBooleanStatus(s->inner, k, v)); }

static fmi2Status unsupported(fmi2Component c, const char *what)
{
    Shim *s = (Shim *)c;
    if (s) shim_log(s, fmi2Error, what);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{ (void)k; (void)v; return unsupported(c, "fmi2GetStatus is not supported"); }

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{ (void)k; (void)v; return unsupported(c, "fmi2GetIntegerStatus is not supported"); }

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{ (void)k; (void)v; return unsupported(c, "fmi2GetStringStatus is not supported"); }

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{ return unsupported(c, "fmi2CancelStep is not supported (steps are synchronous)"); }

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real dv[], fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative is not supported");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer order[],
                                              const fmi2Real v[])
{
    (void)vr; (void)n; (void)order; (void)v;
    return unsupported(c, "fmi2SetRealInputDerivatives is not supported");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer order[],
                                               fmi2Real v[])
{
    (void)vr; (void)n; (void)order; (void)v;
    return unsupported(c, "fmi2GetRealOutputDerivatives is not supported");
}
