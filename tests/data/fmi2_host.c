/*
 * A minimal native FMI 2.0 co-simulation host (no Python in the process), used by
 * tests/test_fmu.py to check that the dablib-fmi FMUs load libpython by themselves.
 *
 *   fmi2_host EXTRACTED_FMU_DIR MODEL_ID N_STEPS VR_OUT [VR_INT VALUE]
 *
 * Instantiates the FMU, optionally sets one Integer parameter, initialises, takes N_STEPS
 * steps of 1 s and prints the Real output VR_OUT after each.  Exit code: 0 on success,
 * 10 + the fmi2Status of the first failing call.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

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
}

#define LOAD(var, name) *(void **)(&var) = dlsym(lib, name); if (!var) { printf("no %s\n", name); return 2; }
#define CHECK(call) do { int st_ = (call); if (st_ > 1) { printf("%s -> status %d\n", #call, st_); return 10 + st_; } } while (0)

int main(int argc, char **argv)
{
    if (argc < 5) { fprintf(stderr, "usage: %s DIR ID N VR_OUT [VR_INT VALUE]\n", argv[0]); return 2; }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    Comp (*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    int (*setup)(Comp, int, double, double, int, double);
    int (*enter)(Comp), (*exitm)(Comp), (*term)(Comp);
    int (*step)(Comp, double, double, int);
    int (*getr)(Comp, const unsigned *, size_t, double *);
    int (*seti)(Comp, const unsigned *, size_t, const int *);
    void (*freei)(Comp);
    LOAD(inst, "fmi2Instantiate"); LOAD(setup, "fmi2SetupExperiment");
    LOAD(enter, "fmi2EnterInitializationMode"); LOAD(exitm, "fmi2ExitInitializationMode");
    LOAD(term, "fmi2Terminate"); LOAD(step, "fmi2DoStep"); LOAD(getr, "fmi2GetReal");
    LOAD(seti, "fmi2SetInteger"); LOAD(freei, "fmi2FreeInstance");
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Comp c = inst("native", 1, "", uri, &cb, 0, 0);
    if (!c) { printf("fmi2Instantiate failed\n"); return 14; }
    CHECK(setup(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(enter(c));
    if (argc >= 7) {
        unsigned vr = (unsigned)atoi(argv[5]);
        int value = atoi(argv[6]);
        CHECK(seti(c, &vr, 1, &value));
    }
    CHECK(exitm(c));
    unsigned out = (unsigned)atoi(argv[4]);
    for (int k = 0; k < atoi(argv[3]); ++k) {
        double y;
        CHECK(step(c, (double)k, 1.0, 1));
        CHECK(getr(c, &out, 1, &y));
        printf("%d %.17g\n", k + 1, y);
    }
    CHECK(term(c));
    freei(c);
    dlclose(lib);
    return 0;
}
