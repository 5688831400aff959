/*
 * dablib-fmi FMI 2.0 co-simulation shim around the pythonfmu 0.7.0 native wrapper.
 *
 * Built by dablib_fmi/fmu_build.py as binaries/linux64/<modelIdentifier>.so; the stock
 * pythonfmu wrapper is shipped beside it as libpythonfmu-export.so and loaded from here.
 * Every FMI call is forwarded to it, with these corrections:
 *
 * 1. Status: the Python slave cannot return fmi2Error through pythonfmu (only OK, Discard
 *    from a failed step, or Fatal from an exception).  The slave therefore logs its errors
 *    with status fmi2Error; the shim returns fmi2Error from a call during which an error was
 *    logged (so bad parameters give fmi2Error at fmi2ExitInitializationMode).  A message
 *    logged with status fmi2Warning (the compile notice, "numba is missing") is a notice: it
 *    reaches the host's logger, but the call's status stays what the call achieved (fmi2OK):
 *    hosts such as Reference-FMUs' fmusim stop on any status worse than fmi2OK.
 * 2. Logging: errors and warnings always reach the host's logger (pythonfmu drops all
 *    messages unless logging is on); '%' in messages is escaped for printf-style loggers;
 *    a Python exception becomes one line, a missing module names the pip command.
 * 3. Error semantics (FMI 2.0 §2.1.3, §4.2.4): a refused call (the slave logs it with the
 *    category "dablibRefused": a bad communication step, a bad value reference, ...) changes
 *    nothing and the instance stays usable.  A failed fmi2ExitInitializationMode or a failed
 *    fmi2DoStep puts the instance in error: every later call is refused with "in error since
 *    t = ...: <first error>; call fmi2Reset" until fmi2Reset or a successful fmi2SetFMUstate.
 *    fmi2DoStep is refused before initialisation and after fmi2Terminate.  After a Python
 *    exception (fmi2Fatal) pythonfmu has already released its instance: the shim refuses
 *    everything but fmi2FreeInstance and does not free it a second time.  An instance the
 *    host frees twice (or never had) is ignored, not freed again; a GUID that is not this
 *    FMU's is refused at fmi2Instantiate (pythonfmu never compares it).
 * 4. libpython: a native (non-Python) host has no Python; the wrapper needs it.  Found by the
 *    code both shims share (dablib_fmi_shim_common.h, 1.), before pythonfmu is loaded.
 * 5. Resource location: pythonfmu only replaces "%20" and strips "file://", so a folder with
 *    '%' or a non-ASCII letter gave it a path that does not exist, and its loader then called
 *    a NULL class (the segfault in fmi2Instantiate).  The shim decodes the file URI itself
 *    (dablib_fmi_shim_common.h, 2.) and passes a path pythonfmu cannot mangle.
 * 6. One wrapper per process: on Linux pythonfmu's library has STB_GNU_UNIQUE symbols, so
 *    dlclose never unmaps it, and every FMU unpacked to a new folder left one more copy
 *    mapped.  The shim reuses a copy already loaded in the process when its GNU build-id is
 *    the same (plat_open_wrapper).
 * 7. Shutdown order: at process exit pythonfmu destroys its static PyState (an exit handler)
 *    before its library destructor assigns to it again, a use-after-free that corrupts the
 *    heap (in a native host, whose embedded interpreter is finalised there, the process then
 *    aborts).  The shim that loads the wrapper registers an exit handler after it, which
 *    therefore runs first and releases the PyState through the wrapper's own
 *    finalizePythonInterpreter; that shim stays loaded (RTLD_NODELETE) so that the handler
 *    runs at process exit and not when the host unloads one FMU.
 * 8. Instances are reused: pythonfmu's loader runs the slave file again at every
 *    fmi2Instantiate (the slaves define no class there, so it keeps none: see
 *    dablib_fmi_boot.bind_slave; it still costs time).  fmi2FreeInstance therefore resets the
 *    instance (a fresh Python slave, pythonfmu's fmi2Reset) and keeps up to POOL_SIZE of
 *    them; fmi2Instantiate with the same GUID and resource location takes one back.  They are
 *    released when the host unloads the FMU.
 */
#include "dablib_fmi_shim_common.h" /* 4. and 5. above; the platform part */

#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>

#define REFUSED_CATEGORY "dablibRefused" /* the slave's category for a refused call */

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


/* ---- the inner (stock pythonfmu) library ---- */
typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
static struct {
    void *lib;
    char error[12288];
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
        *(void **)(&in.name) = plat_sym(in.lib, "fmi2" #name);                           \
        if (!in.name) {                                                                \
            snprintf(in.error, sizeof in.error, "%s has no fmi2" #name, PLAT_WRAPPER);   \
            return;                                                                    \
        }                                                                              \
    } while (0)

static void release_python_state(void)
{
    if (in.finalizePython) in.finalizePython();
}

static void load_inner(void)
{
    find_libpython();
    if (libpy.error[0]) {
        snprintf(in.error, sizeof in.error, "%s", libpy.error);
        return;
    }
    int reused = 0;
    in.lib = plat_open_wrapper(PLAT_WRAPPER, &reused, in.error, sizeof in.error);
    if (!in.lib) return;
    BIND(Instantiate); BIND(FreeInstance); BIND(SetDebugLogging); BIND(SetupExperiment);
    BIND(EnterInitializationMode); BIND(ExitInitializationMode); BIND(Terminate); BIND(Reset);
    BIND(GetReal); BIND(GetInteger); BIND(GetBoolean); BIND(GetString);
    BIND(SetReal); BIND(SetInteger); BIND(SetBoolean); BIND(SetString);
    BIND(GetFMUstate); BIND(SetFMUstate); BIND(FreeFMUstate); BIND(SerializedFMUstateSize);
    BIND(SerializeFMUstate); BIND(DeSerializeFMUstate); BIND(DoStep);
    BIND(GetRealStatus); BIND(GetBooleanStatus);
    *(void **)(&in.finalizePython) = plat_sym(in.lib, "finalizePythonInterpreter");
    if (PLAT_CALL_PYTHON_AT_UNLOAD && !reused && in.finalizePython) { /* see 7. above */
        plat_pin_self();
        atexit(release_python_state);
    }
}

/* ---- one instance ---- */
enum phase { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED };
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host; /* the host's callbacks */
    fmi2CallbackFunctions mine; /* given to the inner wrapper: our logger */
    char *name;
    int logging;       /* the host asked for debug logging */
    plat_res res;      /* what the resources path for the wrapper holds open */
    fmi2Status worst;  /* worst status the inner wrapper logged during the current call */
    int refused;       /* the slave refused the current call (state unchanged) */
    char *call_error;  /* first non-refusal error message of the current call */
    enum phase phase;
    double start, t;   /* start time, time reached by the last successful step [s] */
    char *error;       /* the instance is in error since error_t: its first error */
    double error_t;
    int dead;          /* the inner wrapper failed fatally: never call it again */
    char *key;         /* GUID and fmuResourceLocation it was instantiated with */
    int live;          /* handed to the host and not yet freed by it */
} Shim;

/* Freed instances kept for the next fmi2Instantiate of the same FMU (8. below). */
#define POOL_SIZE 4
static Shim *pool[POOL_SIZE];
static pthread_mutex_t pool_lock = PTHREAD_MUTEX_INITIALIZER;

/* The instances the host holds: a call with any other pointer (one it freed already, twice
 * freed, never had) is refused without touching it (3. above). */
#define MAX_LIVE 4096
static Shim *live[MAX_LIVE];
static size_t n_live;

static int set_live(Shim *s, int on)
{
    int ok = 0;
    pthread_mutex_lock(&pool_lock);
    size_t i = 0;
    while (i < n_live && live[i] != s) ++i;
    if (on && i == n_live && n_live < MAX_LIVE) {
        live[n_live++] = s;
        ok = 1;
    } else if (!on && i < n_live) {
        live[i] = live[--n_live];
        ok = 1;
    }
    pthread_mutex_unlock(&pool_lock);
    return ok;
}

static int is_live(const Shim *s)
{
    pthread_mutex_lock(&pool_lock);
    size_t i = 0;
    while (i < n_live && live[i] != s) ++i;
    int found = i < n_live;
    pthread_mutex_unlock(&pool_lock);
    return found;
}

static void forward(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status,
                    fmi2String category, const char *message)
{
    if (!cb || !cb->logger) return;
    size_t n = strlen(message);
    char *esc = malloc(2 * n + 1);
    if (!esc) return;
    char *o = esc;
    for (const char *p = message; *p; ++p) {
        if (*p == '\n' || *p == '\r') { /* one log line per message */
            if (o > esc && o[-1] != ' ') *o++ = ' ';
            continue;
        }
        *o++ = *p;
        if (*p == '%') *o++ = '%';
    }
    *o = '\0';
    cb->logger(cb->componentEnvironment, name, status, category ? category : "", esc);
    free(esc);
}

/* pythonfmu's text for a Python exception at instantiation, made into one clear line */
static char *explain_fatal(const char *message)
{
    const char *m = strstr(message, "No module named '");
    if (!m) return NULL;
    m += strlen("No module named '");
    size_t len = strcspn(m, "'.");
    char mod[128];
    if (len == 0 || len >= sizeof mod) return NULL;
    memcpy(mod, m, len);
    mod[len] = '\0';
    const char *pip = strcmp(mod, "dablib_fmi") == 0 ? "dablib-fmi" : mod;
    char cmd[4400];
    pip_command(cmd, sizeof cmd, pip);
    size_t n = strlen(mod) + strlen(cmd) + strlen(libpy.python) + strlen(libpy.note) + 256;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "the host's Python lacks the package %s (No module named '%s'): "
                 "install it with `%s` (Python used: %s)%s%s", pip, mod, cmd,
                 libpy.python[0] ? libpy.python : "unknown", libpy.note[0] ? "; " : "",
                 libpy.note);
    return out;
}

/* a message that names a pip command: with the note on a python on PATH not used */
static char *with_note(const char *message)
{
    if (!libpy.note[0] || !strstr(message, "pip install")) return NULL;
    size_t n = strlen(message) + strlen(libpy.note) + 8;
    char *out = malloc(n);
    if (out) snprintf(out, n, "%s; %s", message, libpy.note);
    return out;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    /* pythonfmu passes finished text as the format (no arguments): do not format it */
    Shim *s = (Shim *)env;
    if (!s) return;
    if (!message) message = "";
    int refusal = category && strcmp(category, REFUSED_CATEGORY) == 0;
    if (refusal) {
        category = "logStatusError";
        s->refused = 1;
    }
    /* an error decides the call's status; a warning is a notice (1. above) */
    if (status >= fmi2Error && status != fmi2Pending && status > s->worst) s->worst = status;
    char *better = status == fmi2Fatal ? explain_fatal(message) : NULL;
    if (!better) better = with_note(message);
    if (better) message = better;
    if (!refusal && status >= fmi2Error && status != fmi2Pending && !s->call_error)
        s->call_error = strdup(message);
    (void)name; /* pythonfmu's copy of the name is that of the first use of a kept instance */
    if (s->logging || (status >= fmi2Warning && status != fmi2Pending))
        forward(&s->host, s->name, status, category, message);
    free(better);
}

static void shim_log(Shim *s, fmi2Status status, const char *message)
{
    forward(&s->host, s->name, status,
            status == fmi2Fatal ? "logStatusFatal" : "logStatusError", message);
}

static void enter_error(Shim *s, double t)
{
    if (s->error) return;
    s->error_t = t;
    s->error = s->call_error ? s->call_error : strdup("the call failed");
    s->call_error = NULL;
}

static fmi2Status refuse_in_error(Shim *s)
{
    char msg[4096];
    if (s->dead)
        snprintf(msg, sizeof msg, "in error since t = %.15g s: %s; the Python part of this "
                 "instance was released: call fmi2FreeInstance", s->error_t,
                 s->error ? s->error : "a Python exception");
    else
        snprintf(msg, sizeof msg, "in error since t = %.15g s: %s; call fmi2Reset",
                 s->error_t, s->error ? s->error : "an error");
    shim_log(s, s->dead ? fmi2Fatal : fmi2Error, msg);
    return s->dead ? fmi2Fatal : fmi2Error;
}

static void begin(Shim *s)
{
    s->worst = fmi2OK;
    s->refused = 0;
    free(s->call_error);
    s->call_error = NULL;
}

static fmi2Status finish(Shim *s, fmi2Status status)
{
    fmi2Status w = s->worst;
    if (status == fmi2Fatal) {
        double t = s->phase == STEPPING && !isnan(s->t) ? s->t : s->start;
        s->dead = 1;
        enter_error(s, t);
    }
    /* a step that failed with a logged error is an error, not a discard */
    if (w > status) status = w;
    if (s->refused && status < fmi2Error) status = fmi2Error;
    return status;
}

#define SHIM(c) Shim *s = (Shim *)(c); if (!s || !is_live(s)) return fmi2Error;         \
    if (s->dead || s->error) return refuse_in_error(s);                                  \
    begin(s)
#define FWD(call) return finish(s, in.call)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

static void free_shim(Shim *s)
{
    plat_res_close(&s->res);
    free(s->key);
    free(s->call_error);
    free(s->error);
    free(s->name);
    free(s);
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pthread_once(&in_once, load_inner);
    Shim tmp = {0};
    if (cb) tmp.host = *cb;
    if (!name) name = "";
    if (in.error[0] || !in.lib) {
        forward(&tmp.host, name, fmi2Fatal, "logStatusFatal", in.error);
        return NULL;
    }
    if (type != fmi2CoSimulation) {
        forward(&tmp.host, name, fmi2Error, "logStatusError",
                "this FMU supports co-simulation only");
        return NULL;
    }
    size_t klen = strlen(guid ? guid : "") + strlen(resources ? resources : "") + 2;
    char *key = malloc(klen);
    if (!key) return NULL;
    snprintf(key, klen, "%s\n%s", guid ? guid : "", resources ? resources : "");
    Shim *s = NULL;
    pthread_mutex_lock(&pool_lock);
    for (int i = 0; i < POOL_SIZE && !s; ++i)
        if (pool[i] && strcmp(pool[i]->key, key) == 0) {
            s = pool[i];
            pool[i] = NULL;
        }
    pthread_mutex_unlock(&pool_lock);
    if (s) { /* a freed instance of this FMU, reset when it was freed: a fresh slave */
        free(key);
        free(s->name);
        s->name = strdup(name);
        s->host = tmp.host;
        s->mine = s->host;
        s->mine.logger = shim_logger;
        s->mine.componentEnvironment = s;
        s->logging = loggingOn;
        s->phase = INSTANTIATED;
        s->start = s->t = 0.0;
        if (loggingOn && libpy.python[0]) forward(&s->host, name, fmi2OK, "logAll", libpy.python);
        set_live(s, 1);
        return s;
    }
    char why[8800];
    plat_res res;
    char *folder;
    char *path = wrapper_path(resources, 1, "fmuResourceLocation", &res, &folder, why,
                              sizeof why);
    if (path && !check_token(folder, "guid", guid, "GUID", why, sizeof why)) {
        free(path);
        path = NULL;
        plat_res_close(&res);
    }
    free(folder);
    if (!path) {
        forward(&tmp.host, name, fmi2Error, "logStatusError", why);
        free(key);
        return NULL;
    }
    s = calloc(1, sizeof *s);
    if (!s) { plat_res_close(&res); free(path); free(key); return NULL; }
    s->res = res;
    s->key = key;
    if (cb) s->host = *cb;
    s->name = strdup(name);
    s->logging = loggingOn;
    s->mine = s->host;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    if (loggingOn && libpy.python[0]) forward(&s->host, name, fmi2OK, "logAll", libpy.python);
    /* the inner wrapper always logs to us; we decide what reaches the host */
    s->inner = in.Instantiate(name, type, guid, path, &s->mine, visible, 1);
    free(path);
    if (!s->inner) {
        free_shim(s);
        return NULL;
    }
    set_live(s, 1);
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (!s || !set_live(s, 0)) return; /* freed already, or never ours: 3. above */
    if (s->dead) { /* a dead one was already released by pythonfmu */
        free_shim(s);
        return;
    }
    /* keep it for the next fmi2Instantiate of this FMU (8. above), as a fresh slave */
    free(s->error);
    s->error = NULL;
    begin(s);
    s->logging = 0;
    s->host.logger = NULL; /* the host's logger may be gone: reset messages are dropped */
    if (finish(s, in.Reset(s->inner)) < fmi2Error && !s->dead) {
        pthread_mutex_lock(&pool_lock);
        for (int i = 0; i < POOL_SIZE && s; ++i)
            if (!pool[i]) {
                pool[i] = s;
                s = NULL;
            }
        pthread_mutex_unlock(&pool_lock);
    }
    if (!s) return;
    if (!s->dead) in.FreeInstance(s->inner);
    free_shim(s);
}

/* The host unloads this FMU: release the kept instances (not at process exit, where the
 * interpreter is already finalised and pythonfmu must not be called any more). */
__attribute__((destructor)) static void drain_pool(void)
{
    int (*running)(void);
    *(void **)(&running) = in.lib ? plat_py_sym("Py_IsInitialized") : NULL;
    for (int i = 0; i < POOL_SIZE; ++i) {
        Shim *s = pool[i];
        pool[i] = NULL;
        if (!s) continue;
        if (PLAT_CALL_PYTHON_AT_UNLOAD && running && running() && in.FreeInstance)
            in.FreeInstance(s->inner);
        free_shim(s);
    }
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories;
    Shim *s = (Shim *)c;
    if (!s || !is_live(s)) return fmi2Error;
    s->logging = on;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop)
{
    SHIM(c);
    fmi2Status st = finish(s, in.SetupExperiment(s->inner, tolDef, tol, start, stopDef, stop));
    if (st < fmi2Error) s->start = s->t = start;
    return st;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    SHIM(c);
    if (s->phase != INSTANTIATED) {
        shim_log(s, fmi2Error, s->phase == TERMINATED
                 ? "fmi2EnterInitializationMode after fmi2Terminate: call fmi2Reset first"
                 : "fmi2EnterInitializationMode called twice");
        return fmi2Error;
    }
    fmi2Status st = finish(s, in.EnterInitializationMode(s->inner));
    if (st < fmi2Error) s->phase = INITIALIZING;
    return st;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    SHIM(c);
    if (s->phase != INITIALIZING) {
        shim_log(s, fmi2Error, "fmi2ExitInitializationMode without fmi2EnterInitializationMode");
        return fmi2Error;
    }
    fmi2Status st = finish(s, in.ExitInitializationMode(s->inner));
    if (st >= fmi2Error) {
        enter_error(s, s->start); /* no model: the instance stays in error until reset */
        return st;
    }
    s->phase = STEPPING;
    s->t = s->start;
    return st;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    SHIM(c);
    fmi2Status st = finish(s, in.Terminate(s->inner));
    if (st < fmi2Error) s->phase = TERMINATED;
    return st;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (!s || !is_live(s)) return fmi2Error;
    if (s->dead) return refuse_in_error(s);
    begin(s);
    fmi2Status st = finish(s, in.Reset(s->inner));
    if (st < fmi2Error && !s->dead) {
        free(s->error);
        s->error = NULL;
        s->phase = INSTANTIATED;
        s->start = s->t = 0.0;
    }
    return st;
}

/* the variable getters and setters: forwarded, with the shim's status and error state */
#define ACCESS(NAME, T)                                                                   \
    EXPORT fmi2Status fmi2##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, \
                                 T v[])                                                  \
    { SHIM(c); FWD(NAME(s->inner, vr, n, v)); }
ACCESS(GetReal, fmi2Real)
ACCESS(GetInteger, fmi2Integer)
ACCESS(GetBoolean, fmi2Boolean)
ACCESS(GetString, fmi2String)
ACCESS(SetReal, const fmi2Real)
ACCESS(SetInteger, const fmi2Integer)
ACCESS(SetBoolean, const fmi2Boolean)
ACCESS(SetString, const fmi2String)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st)
{ SHIM(c); FWD(GetFMUstate(s->inner, st)); }

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st)
{
    Shim *s = (Shim *)c;
    if (!s || !is_live(s)) return fmi2Error;
    if (s->dead) return refuse_in_error(s);
    begin(s);
    fmi2Status r = finish(s, in.SetFMUstate(s->inner, st));
    if (r < fmi2Error && !s->dead) { /* restored: the error is left behind */
        free(s->error);
        s->error = NULL;
        if (s->phase != INSTANTIATED && s->phase != INITIALIZING) s->phase = STEPPING;
        s->t = NAN;
    }
    return r;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st)
{
    Shim *s = (Shim *)c;
    if (!s || !is_live(s)) return fmi2Error;
    if (s->dead) return refuse_in_error(s);
    begin(s);
    FWD(FreeFMUstate(s->inner, st));
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n)
{ SHIM(c); FWD(SerializedFMUstateSize(s->inner, st, n)); }

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n)
{ SHIM(c); FWD(SerializeFMUstate(s->inner, st, b, n)); }

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *st)
{ SHIM(c); FWD(DeSerializeFMUstate(s->inner, b, n, st)); }

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    SHIM(c);
    if (s->phase != STEPPING) {
        shim_log(s, fmi2Error, s->phase == TERMINATED
                 ? "fmi2DoStep after fmi2Terminate: the simulation has ended (call fmi2Reset "
                   "to start again)"
                 : "fmi2DoStep before fmi2ExitInitializationMode");
        return fmi2Error;
    }
    fmi2Status st = finish(s, in.DoStep(s->inner, t, h, noPrior));
    if (s->dead) return st;
    if (s->refused && !s->call_error) return fmi2Error; /* refused: nothing happened */
    if (st >= fmi2Discard) {
        enter_error(s, t);
        return st < fmi2Error ? fmi2Error : st;
    }
    s->t = t + h;
    return st;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    SHIM(c);
    if (k == fmi2LastSuccessfulTime && v && !isnan(s->t)) {
        *v = s->t;
        return fmi2OK;
    }
    FWD(GetRealStatus(s->inner, k, v));
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    SHIM(c);
    if (k == fmi2Terminated && v) { /* the slave never asks to end the simulation */
        *v = 0;
        return fmi2OK;
    }
    FWD(GetBooleanStatus(s->inner, k, v));
}

static fmi2Status unsupported(fmi2Component c, const char *what)
{
    Shim *s = (Shim *)c;
    if (s && is_live(s)) shim_log(s, fmi2Error, what);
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
