/*
 * dablib-fmi FMI 2.0 co-simulation shim around the pythonfmu 0.7.0 native wrapper.
 *
 * Built by dablib_fmi/fmu_build.py as binaries/linux64/<modelIdentifier>.so; the stock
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

extern char **environ;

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
    char error[12288];
    char python[12288]; /* how libpython was found (debug log) */
    char python3[4096]; /* the python3 whose libpython was loaded, for the pip hint */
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

/* ---- finding libpython (4. above) ---- */
static int python_is_global(void) { return dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL; }

static int exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* "3.11" from the loaded libpython's Py_GetVersion() ("3.11.7 (main, ...)") */
static int python_version(char *out, size_t n)
{
    const char *(*get)(void);
    *(void **)(&get) = dlsym(RTLD_DEFAULT, "Py_GetVersion");
    if (!get) return 0;
    const char *v = get();
    const char *dot = strchr(v, '.');
    if (!dot) return 0;
    size_t len = strspn(dot + 1, "0123456789") + (size_t)(dot + 1 - v);
    if (len + 1 > n) return 0;
    memcpy(out, v, len);
    out[len] = '\0';
    return 1;
}

/* PYTHONHOME for a libpython at `lib`: the nearest ancestor folder P of the library with
 * P/lib/pythonX.Y/os.py (e.g. /usr for /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0). */
static void set_home_from_library(const char *lib)
{
    char ver[32], dir[4096], probe[4200];
    const char *home = getenv("PYTHONHOME");
    if ((home && *home) || !python_version(ver, sizeof ver)) return;
    if (!realpath(lib, dir)) return;
    for (int up = 0; up < 5; ++up) {
        char *slash = strrchr(dir, '/');
        if (!slash) return;
        *slash = '\0';
        snprintf(probe, sizeof probe, "%s/lib/python%s/os.py", dir[0] ? dir : "", ver);
        if (exists(probe)) {
            setenv("PYTHONHOME", dir[0] ? dir : "/", 1);
            return;
        }
    }
}

static int load_global(const char *lib, const char *how)
{
    if (!dlopen(lib, RTLD_NOW | RTLD_GLOBAL)) return 0;
    set_home_from_library(lib);
    const char *home = getenv("PYTHONHOME");
    snprintf(in.python, sizeof in.python, "libpython %s (%s), PYTHONHOME=%s", lib, how,
             home ? home : "(unset)");
    return 1;
}

struct found { char name[4096]; };
static int find_private_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *base = strrchr(info->dlpi_name, '/');
    base = base ? base + 1 : info->dlpi_name;
    if (strncmp(base, "libpython3", 10) == 0) {
        snprintf(((struct found *)data)->name, sizeof ((struct found *)data)->name, "%s",
                 info->dlpi_name);
        return 1;
    }
    return 0;
}

/* Run `python3 -E -c CODE` (the first on PATH) and read its answer. */
static const char PY_ASK[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "d = v('LIBDIR') or ''\n"
    "lib = ''\n"
    "for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "    for b in (d, os.path.join(d, v('MULTIARCH') or '')):\n"
    "        if n and '.so' in n and not lib and os.path.exists(os.path.join(b, n)):\n"
    "            lib = os.path.join(b, n)\n"
    "venv = sys.prefix != sys.base_prefix\n"
    "extra = [p for p in sys.path if venv and p and not p.startswith(sys.base_prefix)]\n"
    "print(lib)\n"
    "print(sys.base_prefix + ':' + sys.base_exec_prefix)\n"
    "print(os.pathsep.join(extra))\n"
    "print(sys.executable)\n";

static int ask_python3(char *lib, char *home, char *extra, char *exe, size_t n, char *why,
                       size_t nwhy)
{
    int fd[2];
    if (pipe(fd) != 0) {
        snprintf(why, nwhy, "pipe failed: %s", strerror(errno));
        return 0;
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    char *argv[] = {"python3", "-E", "-c", (char *)PY_ASK, NULL};
    pid_t pid;
    int rc = posix_spawnp(&pid, "python3", &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc != 0) {
        close(fd[0]);
        snprintf(why, nwhy, "no python3 on PATH (%s)", strerror(rc));
        return 0;
    }
    char buf[16384];
    size_t got = 0;
    ssize_t r;
    while (got + 1 < sizeof buf && ((r = read(fd[0], buf + got, sizeof buf - 1 - got)) > 0 ||
                                    (r < 0 && errno == EINTR)))
        if (r > 0) got += (size_t)r;
    buf[got] = '\0';
    close(fd[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        snprintf(why, nwhy, "python3 on PATH failed to report its libpython");
        return 0;
    }
    char *line[4] = {0};
    char *p = buf;
    for (int i = 0; i < 4 && p; ++i) {
        line[i] = p;
        p = strchr(p, '\n');
        if (p) *p++ = '\0';
    }
    if (!line[3]) {
        snprintf(why, nwhy, "python3 on PATH gave no answer");
        return 0;
    }
    snprintf(lib, n, "%s", line[0]);
    snprintf(home, n, "%s", line[1]);
    snprintf(extra, n, "%s", line[2]);
    snprintf(exe, n, "%s", line[3]);
    if (!*lib) {
        snprintf(why, nwhy, "python3 on PATH (%s) has no shared libpython", exe);
        return 0;
    }
    return 1;
}

static void find_libpython(void)
{
    if (python_is_global()) {
        snprintf(in.python, sizeof in.python, "the host process's Python");
        return;
    }
    const char *var = getenv("DABLIB_FMI_LIBPYTHON");
    if (var && *var) {
        if (!load_global(var, "DABLIB_FMI_LIBPYTHON"))
            snprintf(in.error, sizeof in.error,
                     "cannot load libpython '%s' named by DABLIB_FMI_LIBPYTHON (%s)", var,
                     dlerror());
        return;
    }
    struct found f = {{0}};
    if (dl_iterate_phdr(find_private_libpython, &f) && f.name[0]) {
        if (dlopen(f.name, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL)) {
            snprintf(in.python, sizeof in.python, "libpython %s (already in the process)",
                     f.name);
            return;
        }
    }
    static char lib[4096], home[4096], extra[8192], exe[4096];
    char why[9000];
    if (ask_python3(lib, home, extra, exe, sizeof lib, why, sizeof why)) {
        const char *h = getenv("PYTHONHOME");
        if (!(h && *h)) setenv("PYTHONHOME", home, 1);
        if (*extra) { /* a venv: its site-packages (and what its .pth files add) */
            const char *pp = getenv("PYTHONPATH");
            static char joined[16384];
            snprintf(joined, sizeof joined, "%s%s%s", pp && *pp ? pp : "", pp && *pp ? ":" : "",
                     extra);
            setenv("PYTHONPATH", joined, 1);
        }
        if (dlopen(lib, RTLD_NOW | RTLD_GLOBAL)) {
            snprintf(in.python, sizeof in.python, "libpython %s (of %s, the python3 on PATH), "
                     "PYTHONHOME=%s", lib, exe, getenv("PYTHONHOME"));
            snprintf(in.python3, sizeof in.python3, "%s", exe);
            return;
        }
        snprintf(why, sizeof why, "cannot load %s, the libpython of python3 on PATH (%s)", lib,
                 dlerror());
    }
    snprintf(in.error, sizeof in.error,
             "no Python for this FMU: the host process has none and %s; set "
             "DABLIB_FMI_LIBPYTHON to the libpython3.X.so of a Python >= 3.10 with numpy and "
             "numba (or put that python3 first on PATH)", why);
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
    if (in.error[0]) return;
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

/* ---- the resource location (5. above) ---- */
static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int ascii(const unsigned char *s)
{
    for (; *s; ++s)
        if (*s >= 0x80) return 0;
    return 1;
}

/* fmuResourceLocation (file:///p, file://localhost/p, file:/p, or a plain path) -> a
 * malloc'ed file system path, or NULL with `why` set. */
static char *uri_to_path(const char *uri, char *why, size_t nwhy)
{
    if (!uri || !*uri) {
        snprintf(why, nwhy, "no fmuResourceLocation given");
        return NULL;
    }
    const char *p = uri;
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            if (strncasecmp(p, "localhost/", 10) == 0) p += 9;
            else if (*p != '/') {
                snprintf(why, nwhy, "fmuResourceLocation '%s' names another host", uri);
                return NULL;
            }
        }
    }
    if (*p != '/') {
        snprintf(why, nwhy, "fmuResourceLocation '%s' is not an absolute file URI", uri);
        return NULL;
    }
    char *out = malloc(strlen(p) + 1), *o = out;
    if (!out) return NULL;
    for (; *p && *p != '?' && *p != '#'; ++p) {
        int hi, lo;
        if (*p == '%' && (hi = hexval(p[1])) >= 0 && (lo = hexval(p[2])) >= 0) {
            *o++ = (char)(hi * 16 + lo);
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    while (o > out + 1 && o[-1] == '/') --o;
    *o = '\0';
    if (memchr(out, '\0', (size_t)(o - out)) != NULL) { /* an encoded NUL */
        free(out);
        snprintf(why, nwhy, "fmuResourceLocation '%s' contains %%00", uri);
        return NULL;
    }
    return out;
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
    const char *py = in.python3[0] ? in.python3 : "python3";
    size_t n = strlen(mod) + strlen(pip) + strlen(py) + strlen(in.python) + 256;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "the host's Python lacks the package %s (No module named '%s'): "
                 "install it with `%s -m pip install %s` (Python used: %s)", pip, mod, py, pip,
                 in.python[0] ? in.python : "unknown");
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
        if (loggingOn && in.python[0]) forward(&s->host, name, fmi2OK, "logAll", in.python);
        return s;
    }
    char why[4400];
    char *path = uri_to_path(resources, why, sizeof why);
    if (!path) {
        forward(&tmp.host, name, fmi2Error, "logStatusError", why);
        free(key);
        return NULL;
    }
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(why, sizeof why, "the FMU's resources folder '%s' (from fmuResourceLocation "
                 "'%s') does not exist", path, resources);
        forward(&tmp.host, name, fmi2Error, "logStatusError", why);
        free(path);
        free(key);
        return NULL;
    }
    s = calloc(1, sizeof *s);
    if (!s) { free(path); free(key); return NULL; }
    s->resources_fd = -1;
    s->key = key;
    /* pythonfmu turns "%20" into a space and deletes "file://"; an embedded interpreter in
     * the C locale (a native host) has an ASCII file system encoding */
    if (strstr(path, "%20") || strstr(path, "file://") || !ascii((unsigned char *)path)) {
        s->resources_fd = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        if (s->resources_fd < 0) {
            snprintf(why, sizeof why, "cannot open the resources folder '%s': %s", path,
                     strerror(errno));
            forward(&tmp.host, name, fmi2Error, "logStatusError", why);
            free(path);
            free_shim(s);
            return NULL;
        }
        free(path);
        path = malloc(64);
        if (!path) { free_shim(s); return NULL; }
        snprintf(path, 64, "/proc/self/fd/%d", s->resources_fd);
    }
    if (cb) s->host = *cb;
    s->name = strdup(name);
    s->logging = loggingOn;
    s->mine = s->host;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    if (loggingOn && in.python[0]) forward(&s->host, name, fmi2OK, "logAll", in.python);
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
