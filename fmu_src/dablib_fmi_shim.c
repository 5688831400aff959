/*
 * dablib-fmi FMI 2.0 co-simulation shim around the pythonfmu 0.7.0 native wrapper.
 *
 * Built by dablib_fmi/fmi/build.py as binaries/linux64/<modelIdentifier>.so; the stock
 * pythonfmu wrapper is shipped beside it as libpythonfmu-export.so and loaded from here.
 * Every FMI call is forwarded to it, with these corrections:
 *
 * 1. Status: the Python slave cannot return fmi2Error through pythonfmu (only OK, Discard
 *    from a failed step, or Fatal from an exception).  The slave therefore logs its errors
 *    with status fmi2Error; the shim watches the log of each call and returns the worst
 *    status logged (so bad parameters give fmi2Error at fmi2ExitInitializationMode).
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
 *    everything but fmi2FreeInstance and does not free it a second time.
 * 4. libpython: a native (non-Python) host has no Python; the wrapper needs libpython's
 *    symbols in the global scope.  Found, in this order (no path of the build machine): a
 *    Python already in the process; $DABLIB_FMI_LIBPYTHON; a libpython loaded privately in
 *    the process; the `python3` on PATH, asked for its libpython, home and (for a venv) its
 *    sys.path.  PYTHONHOME is set to match unless the host set it (an embedded interpreter
 *    otherwise takes the standard library of whichever python3 comes first on PATH).
 * 5. Resource location: pythonfmu only replaces "%20" and strips "file://", so a folder with
 *    '%' or a non-ASCII letter gave it a path that does not exist, and its loader then called
 *    a NULL class (the segfault in fmi2Instantiate).  The shim decodes the file URI itself
 *    (RFC 3986 / RFC 8089 percent-decoding) and passes a plain path; a path that pythonfmu or
 *    an embedded interpreter in the C locale would still mangle (a literal "%20", a byte
 *    outside ASCII such as a UTF-8 letter) is passed as /proc/self/fd/N of the open folder.
 * 6. One wrapper per process: pythonfmu's library has STB_GNU_UNIQUE symbols, so dlclose
 *    never unmaps it, and every FMU unpacked to a new folder left one more copy mapped.  The
 *    shim reuses a copy already loaded in the process when its GNU build-id is the same.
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
#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define INNER_NAME "libpythonfmu-export.so"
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

#define EXPORT __attribute__((visibility("default")))

#include "dablib_fmi_shim_common.h" /* 4. and 5. below */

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

/* ---- one copy of the wrapper per process (6. above) ---- */
static size_t build_id_of_phdrs(const ElfW(Phdr) *ph, size_t nph, uintptr_t base,
                                const unsigned char *file, size_t flen, unsigned char *out)
{
    for (size_t i = 0; i < nph; ++i) {
        if (ph[i].p_type != PT_NOTE) continue;
        const unsigned char *p, *end;
        if (file) {
            if (ph[i].p_offset + ph[i].p_filesz > flen) continue;
            p = file + ph[i].p_offset;
        } else {
            p = (const unsigned char *)(base + ph[i].p_vaddr);
        }
        end = p + ph[i].p_filesz;
        while (p + sizeof(ElfW(Nhdr)) <= end) {
            const ElfW(Nhdr) *nh = (const ElfW(Nhdr) *)p;
            const unsigned char *name = p + sizeof *nh;
            const unsigned char *desc = name + ((nh->n_namesz + 3) & ~3u);
            if (desc + nh->n_descsz > end) break;
            if (nh->n_type == NT_GNU_BUILD_ID && nh->n_namesz == 4 &&
                memcmp(name, "GNU", 4) == 0 && nh->n_descsz <= 64) {
                memcpy(out, desc, nh->n_descsz);
                return nh->n_descsz;
            }
            p = desc + ((nh->n_descsz + 3) & ~3u);
        }
    }
    return 0;
}

static size_t build_id_of_file(const char *path, unsigned char *out)
{
    FILE *fh = fopen(path, "rb");
    if (!fh) return 0;
    static unsigned char buf[65536]; /* headers and notes are at the start of the file */
    size_t n = fread(buf, 1, sizeof buf, fh);
    fclose(fh);
    const ElfW(Ehdr) *eh = (const ElfW(Ehdr) *)buf;
    if (n < sizeof *eh || memcmp(eh->e_ident, ELFMAG, SELFMAG) != 0 ||
        eh->e_phoff + (size_t)eh->e_phnum * sizeof(ElfW(Phdr)) > n)
        return 0;
    return build_id_of_phdrs((const ElfW(Phdr) *)(buf + eh->e_phoff), eh->e_phnum, 0, buf, n,
                             out);
}

struct same_inner { unsigned char id[64]; size_t len; char name[4096]; };
static int find_same_inner(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    struct same_inner *w = data;
    size_t ln = strlen(info->dlpi_name), lb = strlen("/" INNER_NAME);
    if (ln < lb || strcmp(info->dlpi_name + ln - lb, "/" INNER_NAME) != 0) return 0;
    unsigned char id[64];
    size_t len = build_id_of_phdrs(info->dlpi_phdr, info->dlpi_phnum, info->dlpi_addr, NULL, 0,
                                   id);
    if (len == w->len && memcmp(id, w->id, len) == 0) {
        snprintf(w->name, sizeof w->name, "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

static void load_inner(void)
{
    Dl_info info;
    char path[4096];
    find_libpython();
    if (libpy.error[0]) {
        snprintf(in.error, sizeof in.error, "%s", libpy.error);
        return;
    }
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
        snprintf(in.error, sizeof in.error, "cannot locate the FMU's binary folder");
        return;
    }
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    if (slash) slash[1] = '\0'; else path[0] = '\0';
    strncat(path, INNER_NAME, sizeof path - strlen(path) - 1);
    struct same_inner w = {{0}, 0, {0}};
    w.len = build_id_of_file(path, w.id);
    int reused = 0;
    if (w.len && dl_iterate_phdr(find_same_inner, &w) && w.name[0]) {
        in.lib = dlopen(w.name, RTLD_NOW | RTLD_NOLOAD);
        reused = in.lib != NULL;
    }
    if (!in.lib) in.lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!in.lib) {
        snprintf(in.error, sizeof in.error, "cannot load %s (%s)", path, dlerror());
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
    if (!reused && in.finalizePython) { /* see 7. above */
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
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
    int resources_fd;  /* an open resources folder passed as /proc/self/fd/N, or -1 */
    fmi2Status worst;  /* worst status the inner wrapper logged during the current call */
    int refused;       /* the slave refused the current call (state unchanged) */
    char *call_error;  /* first non-refusal error message of the current call */
    enum phase phase;
    double start, t;   /* start time, time reached by the last successful step [s] */
    char *error;       /* the instance is in error since error_t: its first error */
    double error_t;
    int dead;          /* the inner wrapper failed fatally: never call it again */
    char *key;         /* GUID and fmuResourceLocation it was instantiated with */
} Shim;

/* Freed instances kept for the next fmi2Instantiate of the same FMU (8. below). */
#define POOL_SIZE 4
static Shim *pool[POOL_SIZE];
static pthread_mutex_t pool_lock = PTHREAD_MUTEX_INITIALIZER;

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
    const char *py = libpy.python3[0] ? libpy.python3 : "python3";
    size_t n = strlen(mod) + strlen(pip) + strlen(py) + strlen(libpy.python) + 256;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "the host's Python lacks the package %s (No module named '%s'): "
                 "install it with `%s -m pip install %s` (Python used: %s)", pip, mod, py, pip,
                 libpy.python[0] ? libpy.python : "unknown");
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
    if (status > s->worst && status != fmi2Pending) s->worst = status;
    char *better = status == fmi2Fatal ? explain_fatal(message) : NULL;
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

#define SHIM(c) Shim *s = (Shim *)(c); if (!s) return fmi2Error;                         \
    if (s->dead || s->error) return refuse_in_error(s);                                  \
    begin(s)
#define FWD(call) return finish(s, in.call)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

static void free_shim(Shim *s)
{
    if (s->resources_fd >= 0) close(s->resources_fd);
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
        return s;
    }
    char why[8800];
    int fd;
    char *path = wrapper_path(resources, 1, "fmuResourceLocation", &fd, why, sizeof why);
    if (!path) {
        forward(&tmp.host, name, fmi2Error, "logStatusError", why);
        free(key);
        return NULL;
    }
    s = calloc(1, sizeof *s);
    if (!s) { if (fd >= 0) close(fd); free(path); free(key); return NULL; }
    s->resources_fd = fd;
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
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (!s) return;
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
    *(void **)(&running) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    for (int i = 0; i < POOL_SIZE; ++i) {
        Shim *s = pool[i];
        pool[i] = NULL;
        if (!s) continue;
        if (running && running() && in.FreeInstance) in.FreeInstance(s->inner);
        free_shim(s);
    }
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
    if (!s) return fmi2Error;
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
    if (!s) return fmi2Error;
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
    if (!s) return fmi2Error;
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
