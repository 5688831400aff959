/*
 * A minimal native FMI 2.0 co-simulation host (no Python in the process), used by
 * tests/test_fmu.py and tests/test_fmu_native.py to check that the dablib-fmi FMUs find
 * libpython by themselves, run from any folder, and follow the FMI error semantics.
 *
 *   fmi2_host EXTRACTED_FMU_DIR MODEL_ID N_STEPS VR_OUT [VR_INT VALUE]
 *
 * Instantiates the FMU (fmuResourceLocation: the folder's resources/ as a file URI with
 * every byte outside [A-Za-z0-9/._~-] percent-encoded, as RFC 8089 asks), optionally sets
 * one Integer parameter, initialises, takes N_STEPS steps of 1 s and prints the Real output
 * VR_OUT after each.  Exit code: 0 on success, 10 + the fmi2Status of the first failing call.
 *
 * With FMI2_HOST_STEPS set (e.g. "1,0.001,1,T,1"), N_STEPS is ignored and the host runs that
 * script instead, going on after failures: a number is an fmi2DoStep of that size from the
 * current time (which advances only when the step returns fmi2OK), T is fmi2Terminate, R is
 * fmi2Reset followed by a new initialisation.  Each action prints "ACTION -> STATUS [y]"
 * (after "init -> STATUS" of fmi2ExitInitializationMode); the exit code is then 0.
 * FMI2_HOST_LOGGING=1 instantiates with loggingOn; FMI2_HOST_URI overrides the URI.
 * The GUID passed is that of DIR/modelDescription.xml unless FMI2_HOST_GUID overrides it.
 * HOST_STRICT=1 fails on any status other than fmi2OK, as Reference-FMUs' fmusim does
 * (otherwise fmi2Warning passes); HOST_FREE_TWICE=1 calls fmi2FreeInstance twice at the end.
 */
#include "host_platform.h" /* dlopen or LoadLibraryExW */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Comp;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*stepFinished)(void *, int);
    void *env;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    (void)env; (void)cat;
    va_list ap;
    va_start(ap, msg);
    printf("log [%s] status=%d: ", name, status);
    vprintf(msg, ap);
    printf("\n");
    va_end(ap);
    fflush(stdout);
}

#define LOAD(var, name) *(void **)(&var) = dlsym(lib, name); if (!var) { printf("no %s\n", name); return 2; }
static int worst_ok = 1; /* the worst status that passes: fmi2Warning, or fmi2OK (strict) */
#define CHECK(call) do { int st_ = (call); if (st_ > worst_ok) { printf("%s -> status %d\n", #call, st_); return 10 + st_; } } while (0)

static void file_uri(char *out, size_t n, const char *dir)
{
    static const char keep[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789/._~-"
                               HOST_URI_KEEP;
    size_t o = (size_t)snprintf(out, n, HOST_URI_PREFIX);
    char path[8300], abs[8192];
    snprintf(path, sizeof path, "%s/resources", realpath(dir, abs) ? abs : dir);
    for (const unsigned char *p = (const unsigned char *)path; *p && o + 4 < n; ++p) {
        if (*p == '\\') out[o++] = '/';
        else if (strchr(keep, *p)) out[o++] = (char)*p;
        else o += (size_t)snprintf(out + o, n - o, "%%%02X", *p);
    }
    out[o] = '\0';
}

/* the attribute ATTR="..." of DIR/modelDescription.xml ("" if not found) */
static void read_attr(const char *dir, const char *attr, char *out, size_t n)
{
    char path[8300], buf[65536], key[64];
    out[0] = '\0';
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    snprintf(key, sizeof key, " %s=\"", attr);
    FILE *fh = fopen(path, "rb");
    if (!fh) return;
    size_t got = fread(buf, 1, sizeof buf - 1, fh);
    fclose(fh);
    buf[got] = '\0';
    const char *p = strstr(buf, key);
    if (!p) return;
    p += strlen(key);
    size_t len = strcspn(p, "\"");
    if (len >= n) return;
    memcpy(out, p, len);
    out[len] = '\0';
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IONBF, 0); /* a host that dies still shows how far it got */
    if (argc < 5) { fprintf(stderr, "usage: %s DIR ID N VR_OUT [VR_INT VALUE]\n", argv[0]); return 2; }
    argv = host_argv(argc, argv);
    char path[8192], uri[30000];
    snprintf(path, sizeof path, "%s/binaries/" HOST_BIN2 "/%s" HOST_EXT, argv[1], argv[2]);
    file_uri(uri, sizeof uri, argv[1]);
    if (getenv("FMI2_HOST_URI")) snprintf(uri, sizeof uri, "%s", getenv("FMI2_HOST_URI"));
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    Comp (*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    int (*setup)(Comp, int, double, double, int, double);
    int (*enter)(Comp), (*exitm)(Comp), (*term)(Comp), (*reset)(Comp);
    int (*step)(Comp, double, double, int);
    int (*getr)(Comp, const unsigned *, size_t, double *);
    int (*seti)(Comp, const unsigned *, size_t, const int *);
    void (*freei)(Comp);
    LOAD(inst, "fmi2Instantiate"); LOAD(setup, "fmi2SetupExperiment");
    LOAD(enter, "fmi2EnterInitializationMode"); LOAD(exitm, "fmi2ExitInitializationMode");
    LOAD(term, "fmi2Terminate"); LOAD(step, "fmi2DoStep"); LOAD(getr, "fmi2GetReal");
    LOAD(seti, "fmi2SetInteger"); LOAD(freei, "fmi2FreeInstance"); LOAD(reset, "fmi2Reset");
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    const char *logging = getenv("FMI2_HOST_LOGGING");
    char guid[256];
    read_attr(argv[1], "guid", guid, sizeof guid);
    if (getenv("FMI2_HOST_GUID")) snprintf(guid, sizeof guid, "%s", getenv("FMI2_HOST_GUID"));
    const char *strict = getenv("HOST_STRICT");
    if (strict && *strict == '1') worst_ok = 0;
    Comp c = inst("native", 1, guid, uri, &cb, 0, logging && *logging == '1');
    if (!c) { printf("fmi2Instantiate failed\n"); return 14; }
    CHECK(setup(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(enter(c));
    if (argc >= 7) {
        unsigned vr = (unsigned)atoi(argv[5]);
        int value = atoi(argv[6]);
        CHECK(seti(c, &vr, 1, &value));
    }
    unsigned out = (unsigned)atoi(argv[4]);
    const char *script = getenv("FMI2_HOST_STEPS");
    if (!script) CHECK(exitm(c));
    else printf("init -> %d\n", exitm(c));
    if (script) {
        char buf[4096];
        snprintf(buf, sizeof buf, "%s", script);
        double t = 0.0;
        for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
            if (strcmp(tok, "T") == 0) {
                printf("T -> %d\n", term(c));
            } else if (strcmp(tok, "R") == 0) {
                int st = reset(c);
                if (st <= 1) st = setup(c, 0, 0.0, 0.0, 0, 0.0);
                if (st <= 1) st = enter(c);
                if (st <= 1) st = exitm(c);
                t = 0.0;
                printf("R -> %d\n", st);
            } else {
                double h = strtod(tok, NULL), y = -1.0;
                int st = step(c, t, h, 1);
                int sg = getr(c, &out, 1, &y);
                if (st == 0) t += h;
                printf("%s -> %d %.17g %d\n", tok, st, y, sg);
            }
            fflush(stdout);
        }
        freei(c);
        dlclose(lib);
        return 0;
    }
    for (int k = 0; k < atoi(argv[3]); ++k) {
        double y;
        CHECK(step(c, (double)k, 1.0, 1));
        CHECK(getr(c, &out, 1, &y));
        printf("%d %.17g\n", k + 1, y);
    }
    CHECK(term(c));
    freei(c);
    const char *twice = getenv("HOST_FREE_TWICE");
    if (twice && *twice == '1') { freei(c); printf("freed twice\n"); fflush(stdout); }
    dlclose(lib);
    return 0;
}
