/*
 * A minimal native FMI 3.0 co-simulation host (no Python in the process), used by
 * tests/test_fmi3_portable.py to check that the dablib-fmi FMI 3.0 FMUs find libpython by
 * themselves and run from any folder: the FMI 3.0 counterpart of fmi2_host.c.
 *
 *   fmi3_host EXTRACTED_FMU_DIR MODEL_ID N_STEPS VR_OUT [VR_INT32 VALUE]
 *
 * Instantiates the FMU with fmi3InstantiateCoSimulation (resourcePath: the folder's resources/
 * as an absolute path with a trailing '/', as FMI 3.0 asks; instantiationToken: the one in
 * its modelDescription.xml), optionally sets one Int32 parameter, initialises, takes N_STEPS
 * steps of 1 s and prints the Float64 output VR_OUT after each as "k value" (%.17g).  Log
 * messages are printed as "log status=S: message".  Exit code: 0 on success, 10 + the
 * fmi3Status of the first failing call, 14 if fmi3InstantiateCoSimulation returned NULL.
 * FMI3_HOST_LOGGING=1 instantiates with loggingOn; FMI3_HOST_TOKEN overrides the token.
 * HOST_STRICT=1 fails on any status other than fmi3OK, as Reference-FMUs' fmusim does
 * (otherwise fmi3Warning passes); HOST_FREE_TWICE=1 calls fmi3FreeInstance twice at the end.
 */
#include "host_platform.h" /* dlopen or LoadLibraryExW */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Inst;
typedef void (*LogFn)(void *, int, const char *, const char *);

static void logger(void *env, int status, const char *category, const char *message)
{
    (void)env; (void)category;
    printf("log status=%d: %s\n", status, message ? message : "");
    fflush(stdout);
}

#define LOAD(var, name) *(void **)(&var) = dlsym(lib, name); if (!var) { printf("no %s\n", name); return 2; }
static int worst_ok = 1; /* the worst status that passes: fmi3Warning, or fmi3OK (strict) */
#define CHECK(call) do { int st_ = (call); if (st_ > worst_ok) { printf("%s -> status %d\n", #call, st_); return 10 + st_; } } while (0)

/* the instantiationToken="..." of DIR/modelDescription.xml ("" if not found) */
static void read_token(const char *dir, char *out, size_t n)
{
    char path[8300], buf[65536];
    out[0] = '\0';
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *fh = fopen(path, "rb");
    if (!fh) return;
    size_t got = fread(buf, 1, sizeof buf - 1, fh);
    fclose(fh);
    buf[got] = '\0';
    const char *p = strstr(buf, "instantiationToken=\"");
    if (!p) return;
    p += strlen("instantiationToken=\"");
    size_t len = strcspn(p, "\"");
    if (len >= n) return;
    memcpy(out, p, len);
    out[len] = '\0';
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IONBF, 0); /* a host that dies still shows how far it got */
    if (argc < 5) { fprintf(stderr, "usage: %s DIR ID N VR_OUT [VR_INT32 VALUE]\n", argv[0]); return 2; }
    argv = host_argv(argc, argv);
    char path[8300], abs[8192], resources[8300], token[256];
    const char *dir = realpath(argv[1], abs) ? abs : argv[1];
    snprintf(path, sizeof path, "%s/binaries/" HOST_BIN3 "/%s" HOST_EXT, dir, argv[2]);
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    read_token(dir, token, sizeof token);
    if (getenv("FMI3_HOST_TOKEN")) snprintf(token, sizeof token, "%s", getenv("FMI3_HOST_TOKEN"));
    const char *strict = getenv("HOST_STRICT");
    if (strict && *strict == '1') worst_ok = 0;
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    Inst (*inst)(const char *, const char *, const char *, bool, bool, bool, bool,
                 const uint32_t *, size_t, void *, LogFn, void *);
    int (*enter)(Inst, bool, double, double, bool, double), (*exitm)(Inst), (*term)(Inst);
    int (*step)(Inst, double, double, bool, bool *, bool *, bool *, double *);
    int (*getf)(Inst, const uint32_t *, size_t, double *, size_t);
    int (*seti)(Inst, const uint32_t *, size_t, const int32_t *, size_t);
    void (*freei)(Inst);
    LOAD(inst, "fmi3InstantiateCoSimulation"); LOAD(enter, "fmi3EnterInitializationMode");
    LOAD(exitm, "fmi3ExitInitializationMode"); LOAD(term, "fmi3Terminate");
    LOAD(step, "fmi3DoStep"); LOAD(getf, "fmi3GetFloat64"); LOAD(seti, "fmi3SetInt32");
    LOAD(freei, "fmi3FreeInstance");
    const char *logging = getenv("FMI3_HOST_LOGGING");
    Inst c = inst("native", token, resources, false, logging && *logging == '1', false, false,
                  NULL, 0, NULL, logger, NULL);
    if (!c) { printf("fmi3InstantiateCoSimulation failed\n"); return 14; }
    CHECK(enter(c, false, 0.0, 0.0, false, 0.0));
    if (argc >= 7) {
        uint32_t vr = (uint32_t)atoi(argv[5]);
        int32_t value = (int32_t)atoi(argv[6]);
        CHECK(seti(c, &vr, 1, &value, 1));
    }
    CHECK(exitm(c));
    uint32_t out = (uint32_t)atoi(argv[4]);
    for (int k = 0; k < atoi(argv[3]); ++k) {
        bool event = false, terminate = false, early = false;
        double last = 0.0, y = 0.0;
        CHECK(step(c, (double)k, 1.0, true, &event, &terminate, &early, &last));
        CHECK(getf(c, &out, 1, &y, 1));
        printf("%d %.17g\n", k + 1, y);
    }
    CHECK(term(c));
    freei(c);
    const char *twice = getenv("HOST_FREE_TWICE");
    if (twice && *twice == '1') { freei(c); printf("freed twice\n"); fflush(stdout); }
    dlclose(lib);
    return 0;
}
