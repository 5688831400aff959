/*
 * The C code that both dablib-fmi shims (dablib_fmi_shim.c, FMI 2.0, in front of pythonfmu
 * 0.7.0; dablib_fmi_shim3.c, FMI 3.0, in front of pythonfmu3 0.3.4) include: one copy.
 *
 * 1. libpython: a native (non-Python) host has no Python; both wrappers need libpython's
 *    symbols in the global scope.  find_libpython() finds it, in this order (no path of the
 *    build machine): a Python already in the process; $DABLIB_FMI_LIBPYTHON; a libpython
 *    loaded privately in the process; the `python3` on PATH, asked for its libpython, home and
 *    (for a venv) its sys.path.  PYTHONHOME is set to match unless the host set it (an
 *    embedded interpreter otherwise takes the standard library of whichever python3 comes
 *    first on PATH).  Otherwise libpy.error names DABLIB_FMI_LIBPYTHON.
 * 2. Resource location: both wrappers only replace "%20" and strip "file://", so a folder with
 *    '%' or a non-ASCII letter gave them a path that does not exist (pythonfmu then called a
 *    NULL class: a segfault).  wrapper_path() decodes a file URI itself (RFC 3986 / RFC 8089
 *    percent-decoding; FMI 3.0 passes a plain path) and returns a path the wrapper cannot
 *    mangle: a path with a literal "%20", "file://" or a byte outside ASCII (an embedded
 *    interpreter in the C locale has an ASCII file system encoding) is passed as
 *    /proc/self/fd/N of the open folder.
 *
 * Needs _GNU_SOURCE and <dlfcn.h>, <errno.h>, <fcntl.h>, <link.h>, <spawn.h>, <stdio.h>,
 * <stdlib.h>, <string.h>, <sys/stat.h>, <sys/wait.h>, <unistd.h> before it.
 */
#ifndef DABLIB_FMI_SHIM_COMMON_H
#define DABLIB_FMI_SHIM_COMMON_H

extern char **environ;

/* how libpython was found (for the debug log), or why not; the python3 it came from */
static struct {
    char error[12288];
    char python[12288];
    char python3[4096];
} libpy;

/* ---- finding libpython ---- */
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
    snprintf(libpy.python, sizeof libpy.python, "libpython %s (%s), PYTHONHOME=%s", lib, how,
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
        snprintf(libpy.python, sizeof libpy.python, "the host process's Python");
        return;
    }
    const char *var = getenv("DABLIB_FMI_LIBPYTHON");
    if (var && *var) {
        if (!load_global(var, "DABLIB_FMI_LIBPYTHON"))
            snprintf(libpy.error, sizeof libpy.error,
                     "cannot load libpython '%s' named by DABLIB_FMI_LIBPYTHON (%s)", var,
                     dlerror());
        return;
    }
    struct found f = {{0}};
    if (dl_iterate_phdr(find_private_libpython, &f) && f.name[0]) {
        if (dlopen(f.name, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL)) {
            snprintf(libpy.python, sizeof libpy.python, "libpython %s (already in the process)",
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
            snprintf(libpy.python, sizeof libpy.python, "libpython %s (of %s, the python3 on PATH), "
                     "PYTHONHOME=%s", lib, exe, getenv("PYTHONHOME"));
            snprintf(libpy.python3, sizeof libpy.python3, "%s", exe);
            return;
        }
        snprintf(why, sizeof why, "cannot load %s, the libpython of python3 on PATH (%s)", lib,
                 dlerror());
    }
    snprintf(libpy.error, sizeof libpy.error,
             "no Python for this FMU: the host process has none and %s; set "
             "DABLIB_FMI_LIBPYTHON to the libpython3.X.so of a Python >= 3.10 with numpy and "
             "numba (or put that python3 first on PATH)", why);
}

/* ---- the resource location ---- */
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

/* fmi2Instantiate's fmuResourceLocation (a URI: is_uri) or fmi3Instantiate*'s resourcePath (a
 * plain path, or a file URI from a host that sends one) -> a malloc'ed path for the wrapper,
 * *fd the folder opened for it (or -1; the caller closes it with the instance); NULL with
 * `why` set if the folder does not exist. */
static char *wrapper_path(const char *location, int is_uri, const char *what, int *fd,
                          char *why, size_t nwhy)
{
    *fd = -1;
    char *path;
    if (is_uri || (location && strncasecmp(location, "file:", 5) == 0)) {
        path = uri_to_path(location, why, nwhy);
    } else if (!location || *location != '/') {
        snprintf(why, nwhy, "%s '%s' is not an absolute path", what, location ? location : "");
        return NULL;
    } else {
        path = strdup(location);
        size_t n = path ? strlen(path) : 0;
        while (n > 1 && path[n - 1] == '/') path[--n] = '\0';
    }
    if (!path) return NULL;
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(why, nwhy, "the FMU's resources folder '%s' (from %s '%s') does not exist",
                 path, what, location);
        free(path);
        return NULL;
    }
    if (strstr(path, "%20") || strstr(path, "file://") || !ascii((unsigned char *)path)) {
        *fd = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        if (*fd < 0) {
            snprintf(why, nwhy, "cannot open the resources folder '%s': %s", path,
                     strerror(errno));
            free(path);
            return NULL;
        }
        free(path);
        path = malloc(64);
        if (!path) {
            close(*fd);
            *fd = -1;
            return NULL;
        }
        snprintf(path, 64, "/proc/self/fd/%d", *fd);
    }
    return path;
}

#endif
