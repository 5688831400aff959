/*
 * The POSIX (Linux, glibc) part of the dablib-fmi shims: the few calls that differ from
 * Windows (dablib_fmi_shim_win32.h), behind one small interface that dablib_fmi_shim_common.h
 * uses.  Included by dablib_fmi_shim_common.h only.
 *
 *   plat_open(path, global)   load a shared library (global: its symbols for later ones)
 *   plat_sym(lib, name)       a symbol of it; plat_error() why the last load failed
 *   plat_python_in_process()  a libpython already in the process (promoted to global scope)
 *   plat_run_python(...)      run the python3 first on PATH with -E -c CODE, bounded in time
 *   plat_home_of_library()    PYTHONHOME for a libpython at a path
 *   plat_self_path()          the file of this shim
 *   plat_open_wrapper()       the pythonfmu wrapper beside it, one copy per process
 *   plat_resource_path()      a decoded resources folder as a path the wrapper cannot mangle
 *   plat_pin_self()           keep this shim loaded until the process ends
 */
#ifndef DABLIB_FMI_SHIM_POSIX_H
#define DABLIB_FMI_SHIM_POSIX_H

#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))
#define PLAT_PATHSEP ":"
#define PLAT_PYTHON "python3"           /* the name asked on PATH */
#define PLAT_LIBNAME "libpython3.X.so"  /* what DABLIB_FMI_LIBPYTHON names, for messages */
#define PLAT_WRAPPER "libpythonfmu-export.so"
/* the library destructor and the exit handler may call the wrapper (and so Python) */
#define PLAT_CALL_PYTHON_AT_UNLOAD 1

extern char **environ;
typedef void *lib_t;

static lib_t plat_open(const char *path, int global)
{
    return dlopen(path, RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL));
}
static void *plat_sym(lib_t lib, const char *name) { return dlsym(lib, name); } /* RTLD_DEFAULT is NULL */
/* a symbol of the libpython in the global scope */
static void *plat_py_sym(const char *name) { return dlsym(RTLD_DEFAULT, name); }
static const char *plat_error(void)
{
    const char *e = dlerror();
    return e ? e : "unknown error";
}
static void plat_setenv(const char *name, const char *value) { setenv(name, value, 1); }
static FILE *plat_fopen(const char *path) { return fopen(path, "rb"); }

static int plat_is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int plat_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

/* a libpython loaded privately (RTLD_LOCAL) in the process, e.g. by a host's plug-in */
struct plat_found { char name[4096]; };
static int plat_find_private(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *base = strrchr(info->dlpi_name, '/');
    base = base ? base + 1 : info->dlpi_name;
    if (strncmp(base, "libpython3", 10) == 0) {
        snprintf(((struct plat_found *)data)->name, sizeof ((struct plat_found *)data)->name,
                 "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

/* A libpython already in the process: *lib its handle (for Py_GetVersion), `how` says which */
static int plat_python_in_process(lib_t *lib, char *how, size_t n)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) {
        *lib = RTLD_DEFAULT;
        snprintf(how, n, "the host process's Python");
        return 1;
    }
    struct plat_found f = {{0}};
    if (dl_iterate_phdr(plat_find_private, &f) && f.name[0]) {
        void *h = dlopen(f.name, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
        if (h) {
            *lib = h;
            snprintf(how, n, "libpython %s (already in the process)", f.name);
            return 1;
        }
    }
    return 0;
}

static double plat_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Run `python3 -E -c CODE` (the first on PATH), its output into out (NUL-terminated); gives
 * up after timeout_s seconds (the child is killed).  0 with `why` set on failure. */
static int plat_run_python(const char *code, char *out, size_t n, double timeout_s, char *exe,
                           size_t nexe, char *why, size_t nwhy)
{
    snprintf(exe, nexe, "%s", PLAT_PYTHON);
    int fd[2];
    if (pipe(fd) != 0) {
        snprintf(why, nwhy, "pipe failed: %s", strerror(errno));
        return 0;
    }
    fcntl(fd[0], F_SETFD, FD_CLOEXEC);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    posix_spawn_file_actions_addclose(&fa, fd[1]);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    char *argv[] = {(char *)PLAT_PYTHON, "-E", "-c", (char *)code, NULL};
    pid_t pid;
    int rc = posix_spawnp(&pid, PLAT_PYTHON, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc != 0) {
        close(fd[0]);
        snprintf(why, nwhy, "no %s on PATH (%s)", PLAT_PYTHON, strerror(rc));
        return 0;
    }
    size_t got = 0;
    double deadline = plat_now() + timeout_s;
    int timed_out = 0;
    for (;;) {
        double left = deadline - plat_now();
        if (left <= 0) { timed_out = 1; break; }
        struct pollfd p = {fd[0], POLLIN, 0};
        int r = poll(&p, 1, (int)(left * 1000) + 1);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) { timed_out = r == 0; if (r < 0) break; continue; }
        ssize_t k = read(fd[0], out + got, n - 1 - got);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) break;
        got += (size_t)k;
        if (got + 1 >= n) break;
    }
    out[got] = '\0';
    close(fd[0]);
    if (timed_out) kill(pid, SIGKILL);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (timed_out) {
        snprintf(why, nwhy, "the %s on PATH did not answer within %g s (it was stopped)",
                 PLAT_PYTHON, timeout_s);
        return 0;
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        snprintf(why, nwhy, "the %s on PATH failed to report its libpython", PLAT_PYTHON);
        return 0;
    }
    return 1;
}

/* PYTHONHOME for a libpython at `lib` of version `ver` ("3.11"): the nearest ancestor folder
 * P of the library with P/lib/pythonX.Y/os.py (e.g. /usr for
 * /usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0); 0 if none. */
static int plat_home_of_library(const char *lib, const char *ver, char *home, size_t n)
{
    char dir[4096], probe[4200];
    if (!realpath(lib, dir)) return 0;
    for (int up = 0; up < 5; ++up) {
        char *slash = strrchr(dir, '/');
        if (!slash) return 0;
        *slash = '\0';
        snprintf(probe, sizeof probe, "%s/lib/python%s/os.py", dir[0] ? dir : "", ver);
        if (plat_exists(probe)) {
            snprintf(home, n, "%s", dir[0] ? dir : "/");
            return 1;
        }
    }
    return 0;
}

static int plat_self_path(char *out, size_t n)
{
    Dl_info info;
    if (!dladdr((void *)&plat_self_path, &info) || !info.dli_fname) return 0;
    snprintf(out, n, "%s", info.dli_fname);
    return 1;
}

/* keep this shim loaded until the process ends (its exit handler must stay valid) */
static void plat_pin_self(void)
{
    char self[4096];
    if (plat_self_path(self, sizeof self)) dlopen(self, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}

/* ---- one copy of the wrapper per process ----
 * pythonfmu's libraries have STB_GNU_UNIQUE symbols, so dlclose never unmaps them, and every
 * FMU unpacked to a new folder left one more copy mapped.  A copy already loaded in the
 * process with the same GNU build-id is reused. */
static size_t plat_build_id_of_phdrs(const ElfW(Phdr) *ph, size_t nph, uintptr_t base,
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

static size_t plat_build_id_of_file(const char *path, unsigned char *out)
{
    FILE *fh = fopen(path, "rb");
    if (!fh) return 0;
    unsigned char *buf = malloc(65536); /* headers and notes are at the start of the file */
    if (!buf) { fclose(fh); return 0; }
    size_t n = fread(buf, 1, 65536, fh), len = 0;
    fclose(fh);
    const ElfW(Ehdr) *eh = (const ElfW(Ehdr) *)buf;
    if (n >= sizeof *eh && memcmp(eh->e_ident, ELFMAG, SELFMAG) == 0 &&
        eh->e_phoff + (size_t)eh->e_phnum * sizeof(ElfW(Phdr)) <= n)
        len = plat_build_id_of_phdrs((const ElfW(Phdr) *)(buf + eh->e_phoff), eh->e_phnum, 0,
                                     buf, n, out);
    free(buf);
    return len;
}

struct plat_same { unsigned char id[64]; size_t len; const char *base; char name[4096]; };
static int plat_find_same(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    struct plat_same *w = data;
    size_t ln = strlen(info->dlpi_name), lb = strlen(w->base);
    if (ln <= lb || info->dlpi_name[ln - lb - 1] != '/' ||
        strcmp(info->dlpi_name + ln - lb, w->base) != 0)
        return 0;
    unsigned char id[64];
    size_t len = plat_build_id_of_phdrs(info->dlpi_phdr, info->dlpi_phnum, info->dlpi_addr,
                                        NULL, 0, id);
    if (len == w->len && memcmp(id, w->id, len) == 0) {
        snprintf(w->name, sizeof w->name, "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

/* The wrapper `name` beside this shim (not a DT_NEEDED dependency: the loader would match
 * that by soname against the other FMI version's wrapper); *reused: a copy was in the process */
static lib_t plat_open_wrapper(const char *name, int *reused, char *why, size_t nwhy)
{
    char path[4096];
    *reused = 0;
    if (!plat_self_path(path, sizeof path)) {
        snprintf(why, nwhy, "cannot locate the FMU's binary folder");
        return NULL;
    }
    char *slash = strrchr(path, '/');
    if (slash) slash[1] = '\0'; else path[0] = '\0';
    strncat(path, name, sizeof path - strlen(path) - 1);
    struct plat_same w = {{0}, 0, name, {0}};
    w.len = plat_build_id_of_file(path, w.id);
    lib_t lib = NULL;
    if (w.len && dl_iterate_phdr(plat_find_same, &w) && w.name[0]) {
        lib = dlopen(w.name, RTLD_NOW | RTLD_NOLOAD);
        *reused = lib != NULL;
    }
    if (!lib) lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) snprintf(why, nwhy, "cannot load %s (%s)", path, plat_error());
    return lib;
}

/* ---- the resource folder ---- */
typedef struct { int fd; } plat_res; /* an open folder passed as /proc/self/fd/N, or -1 */
static void plat_res_init(plat_res *r) { r->fd = -1; }
static void plat_res_close(plat_res *r)
{
    if (r->fd >= 0) close(r->fd);
    r->fd = -1;
}

static int plat_absolute(const char *p) { return p && p[0] == '/'; }

static int plat_ascii(const unsigned char *s)
{
    for (; *s; ++s)
        if (*s >= 0x80) return 0;
    return 1;
}

/* `path` (decoded, existing) -> a malloc'ed path the wrapper cannot mangle: one with a
 * literal "%20", "file://" or a byte outside ASCII (an embedded interpreter in the C locale
 * has an ASCII file system encoding) is passed as /proc/self/fd/N of the open folder. */
static char *plat_resource_path(char *path, plat_res *res, char *why, size_t nwhy)
{
    if (!(strstr(path, "%20") || strstr(path, "file://") || !plat_ascii((unsigned char *)path)))
        return path;
    res->fd = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (res->fd < 0) {
        snprintf(why, nwhy, "cannot open the resources folder '%s': %s", path, strerror(errno));
        free(path);
        return NULL;
    }
    free(path);
    path = malloc(64);
    if (!path) {
        plat_res_close(res);
        return NULL;
    }
    snprintf(path, 64, "/proc/self/fd/%d", res->fd);
    return path;
}

/* a file URI's authority other than localhost: POSIX has no UNC paths */
static char *plat_uri_host_path(const char *authority_and_path, const char *uri, char *why,
                                size_t nwhy)
{
    (void)authority_and_path;
    snprintf(why, nwhy, "fmuResourceLocation '%s' names another host", uri);
    return NULL;
}

/* PEP 514 registered Pythons: Windows only */
static int plat_registered_python(char *lib, size_t n, char *how, size_t nhow)
{
    (void)lib; (void)n; (void)how; (void)nhow;
    return 0;
}

#endif
