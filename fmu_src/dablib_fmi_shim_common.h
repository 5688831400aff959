/*
 * The C core that both dablib-fmi shims (dablib_fmi_shim.c, FMI 2.0, in front of pythonfmu
 * 0.7.0; dablib_fmi_shim3.c, FMI 3.0, in front of pythonfmu3 0.3.4) include: one copy, on
 * top of one platform part (dablib_fmi_shim_posix.h or dablib_fmi_shim_win32.h).
 *
 * 1. libpython: a native (non-Python) host has no Python; both wrappers need libpython.
 *    find_libpython() finds it, in this order (no path of the build machine):
 *      a. a Python already in the process (Windows: a python3X.dll already loaded);
 *      b. $DABLIB_FMI_LIBPYTHON;
 *      c. the python3 (Windows: python.exe) first on PATH, asked, within 20 s
 *         ($DABLIB_FMI_PYTHON_TIMEOUT), for its version, libpython, home and (for a venv) its
 *         sys.path;
 *      d. Windows only: the Pythons registered per PEP 514.
 *    Whatever the route, the Python must be >= 3.10 (checked before pythonfmu is given it:
 *    pythonfmu3 segfaulted and pythonfmu printed a SyntaxError under 3.9), and the embedded
 *    interpreter sees the same packages in both FMI versions: PYTHONHOME is set to match the
 *    library unless the host set it, and the sys.path entries of a venv whose python3 is on
 *    PATH (of the same X.Y as the library) are added to PYTHONPATH, for route b as for c.
 *    Otherwise libpy.error is one line that names DABLIB_FMI_LIBPYTHON.
 * 2. Resource location: both wrappers only replace "%20" and strip "file://", so a folder with
 *    '%' or a non-ASCII letter gave them a path that does not exist (pythonfmu then called a
 *    NULL class: a segfault).  wrapper_path() decodes a file URI itself (RFC 3986 / RFC 8089
 *    percent-decoding; file:///C:/..., UNC file://server/share/... on Windows; FMI 3.0 passes
 *    a plain path) and the platform part turns it into a path the wrapper cannot mangle.
 * 3. check_token(): pythonfmu and pythonfmu3 never compare the GUID / instantiationToken a
 *    host passes with the FMU's: a mismatch (a host that mixed up two FMUs) is refused.
 */
#ifndef DABLIB_FMI_SHIM_COMMON_H
#define DABLIB_FMI_SHIM_COMMON_H

#if !defined(_WIN32) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE
#endif
#include <stdlib.h>
#include <string.h>

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* percent-decode [p, up to '?' or '#') into a malloc'ed string; NULL for an encoded NUL */
static char *percent_decode(const char *p)
{
    char *out = malloc(strlen(p) + 1), *o = out;
    if (!out) return NULL;
    for (; *p && *p != '?' && *p != '#'; ++p) {
        int hi, lo;
        if (*p == '%' && (hi = hexval(p[1])) >= 0 && (lo = hexval(p[2])) >= 0) {
            int c = hi * 16 + lo;
            if (c == 0) {
                free(out);
                return NULL;
            }
            *o++ = (char)c;
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = '\0';
    return out;
}

#if defined(_WIN32)
#include "dablib_fmi_shim_win32.h"
#else
#include "dablib_fmi_shim_posix.h"
#endif

#define PY_MIN_MINOR 10          /* CPython >= 3.10 */
#define PYTHON_TIMEOUT_S 20.0    /* the python3 on PATH must answer within this [s] */

/* the time bound of the query [s]: $DABLIB_FMI_PYTHON_TIMEOUT if it is a number in (0, 600] */
static double python_timeout(void)
{
    const char *v = getenv("DABLIB_FMI_PYTHON_TIMEOUT");
    char *end = NULL;
    double t = v && *v ? strtod(v, &end) : 0.0;
    return end && *end == '\0' && t > 0.0 && t <= 600.0 ? t : PYTHON_TIMEOUT_S;
}

/* how libpython was found (for the debug log), or why not; the python it came from */
static struct {
    char error[12288];
    char python[12288];
    char python3[4096]; /* the interpreter whose packages the FMU uses ("" unknown) */
    char version[32];   /* "3.11" of the libpython used */
    char note[9000];    /* a python on PATH whose packages are not used, and why */
} libpy;

/* "3.11" from a Py_GetVersion() text ("3.11.7 (main, ...)"); 0 if it is none */
static int version_of(const char *v, char *out, size_t n, int *minor)
{
    if (!v || v[0] != '3' || v[1] != '.') return 0;
    size_t len = 2 + strspn(v + 2, "0123456789");
    if (len == 2 || len + 1 > n) return 0;
    memcpy(out, v, len);
    out[len] = '\0';
    *minor = atoi(v + 2);
    return 1;
}

#if !defined(_WIN32)
/* PEP 540 for the embedded interpreter.  A python3 started in the C or POSIX locale (env -i,
 * a service, a minimal container) turns on its UTF-8 mode; the interpreter that pythonfmu's
 * Py_Initialize() starts does not (CPython's compat configuration), so it decodes every
 * non-ASCII path (HOME, the kernel cache, a venv) to surrogates, on which numba's compile
 * failed (UnicodeEncodeError) and pythonfmu's log crashed the host (a NULL from its UTF-8
 * encode).  Pre-initialised here with CPython's own rule instead (utf8_mode -1: on in the C or
 * POSIX locale; PYTHONUTF8 obeyed), without coercing the host's locale (PEP 538 off).  Not for
 * a Python already running, nor where the library's defaults do not read as PyPreConfig of
 * 3.8 ... 3.13 (the buffer is larger than the struct: a longer one is never overrun). */
static void preinit_utf8_mode(lib_t lib)
{
    /* PyPreConfig (POSIX): _config_init, parse_argv, isolated, use_environment,
     * configure_locale, coerce_c_locale, coerce_c_locale_warn, utf8_mode, dev_mode, allocator */
    enum { CONFIG_INIT, PARSE_ARGV, ISOLATED, USE_ENV, CONF_LOCALE, COERCE, COERCE_WARN, UTF8,
           DEV_MODE, ALLOCATOR };
    static const int python_defaults[] = {2, 1, 0, 1, 1, -1, -1, -1, -1, 0};
    struct status { int type; const char *func; const char *err_msg; int exitcode; };
    int (*is_init)(void);
    void (*init)(int *);
    struct status (*pre)(const int *);
    *(void **)(&is_init) = plat_sym(lib, "Py_IsInitialized");
    *(void **)(&init) = plat_sym(lib, "PyPreConfig_InitPythonConfig");
    *(void **)(&pre) = plat_sym(lib, "Py_PreInitialize");
    if (!is_init || !init || !pre || is_init()) return;
    int c[64];
    memset(c, 0, sizeof c);
    init(c);
    if (memcmp(c, python_defaults, sizeof python_defaults) != 0) return;
    c[PARSE_ARGV] = 0;
    c[COERCE] = 0;
    c[COERCE_WARN] = 0;
    pre(c);
}
#else
static void preinit_utf8_mode(lib_t lib) { (void)lib; } /* Windows: UTF-8 paths (PEP 529) */
#endif

/* The libpython `lib` (found `how`) is a CPython >= 3.10: else libpy.error says so.  A CPython
 * that is not running yet is pre-initialised (preinit_utf8_mode). */
static int check_libpython(lib_t lib, const char *how)
{
    const char *(*get)(void);
    *(void **)(&get) = plat_sym(lib, "Py_GetVersion");
    int minor = 0;
    if (!get) {
        snprintf(libpy.error, sizeof libpy.error,
                 "%s is not a libpython (it has no Py_GetVersion); set DABLIB_FMI_LIBPYTHON to "
                 "the %s of a Python >= 3.%d with numpy and numba", how, PLAT_LIBNAME,
                 PY_MIN_MINOR);
        return 0;
    }
    const char *v = get();
    if (!version_of(v, libpy.version, sizeof libpy.version, &minor) || minor < PY_MIN_MINOR) {
        snprintf(libpy.error, sizeof libpy.error,
                 "this FMU needs Python >= 3.%d, but %s is Python %.40s; set "
                 "DABLIB_FMI_LIBPYTHON to the %s of a Python >= 3.%d with numpy and numba (or "
                 "put that %s first on PATH)", PY_MIN_MINOR, how, v ? v : "(unknown)",
                 PLAT_LIBNAME, PY_MIN_MINOR, PLAT_PYTHON);
        return 0;
    }
    preinit_utf8_mode(lib);
    return 1;
}

/* Asked of the python on PATH; the answer in UTF-8 whatever the console's encoding */
static const char PY_ASK[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "lib = ''\n"
    "if os.name == 'nt':\n"
    "    for b in (sys.base_exec_prefix, sys.base_prefix):\n"
    "        p = os.path.join(b, 'python%d%d.dll' % sys.version_info[:2])\n"
    "        if not lib and os.path.exists(p):\n"
    "            lib = p\n"
    "    home = sys.base_prefix\n"
    "else:\n"
    "    d = v('LIBDIR') or ''\n"
    "    for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "        for b in (d, os.path.join(d, v('MULTIARCH') or '')):\n"
    "            if n and '.so' in n and not lib and os.path.exists(os.path.join(b, n)):\n"
    "                lib = os.path.join(b, n)\n"
    "    home = sys.base_prefix + ':' + sys.base_exec_prefix\n"
    "venv = sys.prefix != sys.base_prefix\n"
    "base = os.path.normcase(sys.base_prefix)\n"
    "extra = [p for p in sys.path if venv and p and not os.path.normcase(p).startswith(base)]\n"
    "out = ['%d.%d' % sys.version_info[:2], lib, home, os.pathsep.join(extra), sys.executable]\n"
    "sys.stdout.buffer.write(('\\n'.join(out) + '\\n').encode('utf-8', 'surrogateescape'))\n";

struct answer { char version[32], lib[4096], home[8192], extra[16384], exe[4096]; };

/* Ask the python on PATH (bounded in time); 0 with `why` set if it gives no answer */
static int ask_python(struct answer *a, char *why, size_t nwhy)
{
    static char buf[40000];
    char exe[4096];
    memset(a, 0, sizeof *a);
    if (!plat_run_python(PY_ASK, buf, sizeof buf, python_timeout(), exe, sizeof exe, why, nwhy))
        return 0;
    char *line[5] = {0}, *p = buf;
    for (int i = 0; i < 5 && p; ++i) {
        line[i] = p;
        p = strchr(p, '\n');
        if (p) {
            if (p > line[i] && p[-1] == '\r') p[-1] = '\0';
            *p++ = '\0';
        }
    }
    if (!line[4]) {
        snprintf(why, nwhy, "the %s on PATH gave no answer", PLAT_PYTHON);
        return 0;
    }
    snprintf(a->version, sizeof a->version, "%s", line[0]);
    snprintf(a->lib, sizeof a->lib, "%s", line[1]);
    snprintf(a->home, sizeof a->home, "%s", line[2]);
    snprintf(a->extra, sizeof a->extra, "%s", line[3]);
    snprintf(a->exe, sizeof a->exe, "%s", line[4]);
    return 1;
}

static void set_home(const char *home)
{
    const char *h = getenv("PYTHONHOME");
    if (!(h && *h) && home && *home) plat_setenv("PYTHONHOME", home);
}

/* the sys.path entries of a venv (PYTHONPATH before them stays first) */
static void add_pythonpath(const char *extra)
{
    if (!extra || !*extra) return;
    const char *pp = getenv("PYTHONPATH");
    static char joined[32768];
    snprintf(joined, sizeof joined, "%s%s%s", pp && *pp ? pp : "", pp && *pp ? PLAT_PATHSEP : "",
             extra);
    plat_setenv("PYTHONPATH", joined);
}

static void describe(const char *lib, const char *how)
{
    const char *home = getenv("PYTHONHOME");
    snprintf(libpy.python, sizeof libpy.python, "libpython %s %s (%s), PYTHONHOME=%s",
             libpy.version, lib, how, home ? home : "(unset)");
}

static void find_libpython(void)
{
    lib_t lib = NULL;
    char how[8400];
    /* a. a Python already in the process: it is set up already */
    if (plat_python_in_process(&lib, how, sizeof how)) {
        if (check_libpython(lib, how)) snprintf(libpy.python, sizeof libpy.python, "%s", how);
        return;
    }
    struct answer a;
    char why[9000] = "";
    /* b. the variable */
    const char *var = getenv("DABLIB_FMI_LIBPYTHON");
    if (var && *var) {
        snprintf(how, sizeof how, "'%s' (named by DABLIB_FMI_LIBPYTHON)", var);
        lib = plat_open(var, 1);
        if (!lib) {
            snprintf(libpy.error, sizeof libpy.error,
                     "cannot load libpython '%s' named by DABLIB_FMI_LIBPYTHON (%s)", var,
                     plat_error());
            return;
        }
        if (!check_libpython(lib, how)) return;
        char home[4096];
        if (plat_home_of_library(var, libpy.version, home, sizeof home)) set_home(home);
        /* the packages of a venv on PATH of the same Python, as route c gives them */
        if (ask_python(&a, why, sizeof why)) {
            if (strcmp(a.version, libpy.version) == 0) {
                add_pythonpath(a.extra);
                snprintf(libpy.python3, sizeof libpy.python3, "%s", a.exe);
            } else {
                snprintf(libpy.note, sizeof libpy.note,
                         "the %s on PATH (%s) is Python %s, not the Python %s of "
                         "DABLIB_FMI_LIBPYTHON: its packages are not used", PLAT_PYTHON, a.exe,
                         a.version, libpy.version);
            }
        }
        describe(var, "DABLIB_FMI_LIBPYTHON");
        return;
    }
    /* c. the python on PATH */
    if (ask_python(&a, why, sizeof why)) {
        int minor = 0;
        char ver[32];
        if (!version_of(a.version, ver, sizeof ver, &minor) || minor < PY_MIN_MINOR) {
            snprintf(libpy.error, sizeof libpy.error,
                     "this FMU needs Python >= 3.%d, but the %s on PATH (%s) is Python %s; set "
                     "DABLIB_FMI_LIBPYTHON to the %s of a Python >= 3.%d with numpy and numba "
                     "(or put that %s first on PATH)", PY_MIN_MINOR, PLAT_PYTHON, a.exe,
                     a.version, PLAT_LIBNAME, PY_MIN_MINOR, PLAT_PYTHON);
            return;
        }
        if (!*a.lib) {
            snprintf(why, sizeof why, "the %s on PATH (%s) has no shared libpython", PLAT_PYTHON,
                     a.exe);
        } else {
            set_home(a.home);
            add_pythonpath(a.extra);
            lib = plat_open(a.lib, 1);
            if (lib) {
                snprintf(how, sizeof how, "the libpython of %s, the %s on PATH", a.exe,
                         PLAT_PYTHON);
                if (!check_libpython(lib, how)) return;
                snprintf(libpy.python3, sizeof libpy.python3, "%s", a.exe);
                snprintf(how, sizeof how, "of %s, the %s on PATH", a.exe, PLAT_PYTHON);
                describe(a.lib, how);
                return;
            }
            snprintf(why, sizeof why, "cannot load %s, the libpython of the %s on PATH (%s)",
                     a.lib, PLAT_PYTHON, plat_error());
        }
    }
    /* d. the registered Pythons (Windows) */
    char reg[4096];
    if (plat_registered_python(reg, sizeof reg, how, sizeof how)) {
        lib = plat_open(reg, 1);
        if (lib && check_libpython(lib, how)) {
            char home[4096];
            if (plat_home_of_library(reg, libpy.version, home, sizeof home)) set_home(home);
            describe(reg, how);
            return;
        }
        if (libpy.error[0]) return;
    }
    snprintf(libpy.error, sizeof libpy.error,
             "no Python for this FMU: the host process has none and %s; set "
             "DABLIB_FMI_LIBPYTHON to the %s of a Python >= 3.%d with numpy and numba (or put "
             "that %s first on PATH)", why, PLAT_LIBNAME, PY_MIN_MINOR, PLAT_PYTHON);
}

/* the pip command for the Python whose packages the FMU uses */
static inline void pip_command(char *out, size_t n, const char *package)
{
    if (libpy.python3[0]) snprintf(out, n, "%s -m pip install %s", libpy.python3, package);
#if defined(_WIN32)
    else snprintf(out, n, "py -%s -m pip install %s", libpy.version[0] ? libpy.version : "3",
                  package);
#else
    else snprintf(out, n, "python%s -m pip install %s", libpy.version, package);
#endif
}

/* ---- the resource location ---- */
static void strip_trailing_slashes(char *path)
{
    size_t n = strlen(path);
    while (n > 1 && (path[n - 1] == '/' || path[n - 1] == '\\') &&
           !(n == 3 && path[1] == ':'))
        path[--n] = '\0';
}

/* fmuResourceLocation (file:///p, file://localhost/p, file:/p, file:///C:/p,
 * file://server/share/p, or a plain path) -> a malloc'ed file system path, or NULL with
 * `why` set. */
static char *uri_to_path(const char *uri, char *why, size_t nwhy)
{
    if (!uri || !*uri) {
        snprintf(why, nwhy, "no fmuResourceLocation given");
        return NULL;
    }
    const char *p = uri;
    char *out;
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            if (strncasecmp(p, "localhost/", 10) == 0) p += 9;
            else if (*p != '/') return plat_uri_host_path(p, uri, why, nwhy);
        }
    }
    out = percent_decode(p);
    if (!out) {
        snprintf(why, nwhy, "fmuResourceLocation '%s' contains %%00", uri);
        return NULL;
    }
#if defined(_WIN32)
    /* "/C:/dir" -> "C:/dir" */
    if (out[0] == '/' && isalpha((unsigned char)out[1]) && out[2] == ':')
        memmove(out, out + 1, strlen(out));
#endif
    if (!plat_absolute(out)) {
        snprintf(why, nwhy, "fmuResourceLocation '%s' is not an absolute file URI", uri);
        free(out);
        return NULL;
    }
    strip_trailing_slashes(out);
    return out;
}

/* fmi2Instantiate's fmuResourceLocation (a URI: is_uri) or fmi3Instantiate*'s resourcePath (a
 * plain path, or a file URI from a host that sends one) -> the decoded folder in *folder
 * (malloc'ed, for check_token) and a malloc'ed path for the wrapper (res: what the caller
 * releases with the instance, plat_res_close); NULL with `why` set if the folder does not
 * exist. */
static char *wrapper_path(const char *location, int is_uri, const char *what, plat_res *res,
                          char **folder, char *why, size_t nwhy)
{
    plat_res_init(res);
    *folder = NULL;
    char *path;
    if (is_uri || (location && strncasecmp(location, "file:", 5) == 0)) {
        path = uri_to_path(location, why, nwhy);
    } else if (!plat_absolute(location)) {
        snprintf(why, nwhy, "%s '%s' is not an absolute path", what, location ? location : "");
        return NULL;
    } else {
        path = strdup(location);
        if (path) strip_trailing_slashes(path);
    }
    if (!path) return NULL;
    if (!plat_is_dir(path)) {
        snprintf(why, nwhy, "the FMU's resources folder '%s' (from %s '%s') does not exist",
                 path, what, location);
        free(path);
        return NULL;
    }
    *folder = strdup(path);
    char *out = plat_resource_path(path, res, why, nwhy);
    if (!out) {
        free(*folder);
        *folder = NULL;
    }
    return out;
}

/* The FMU's own GUID / instantiationToken (attribute `attr` of modelDescription.xml beside
 * the resources folder) equals `token`: else 0 with `why` set.  Unknown (no readable
 * modelDescription.xml there) counts as equal: the host may have moved resources/. */
static int check_token(const char *folder, const char *attr, const char *token,
                       const char *what, char *why, size_t nwhy)
{
    char path[8300];
    snprintf(path, sizeof path, "%s/../modelDescription.xml", folder);
    FILE *fh = plat_fopen(path);
    if (!fh) return 1;
    char *buf = malloc(65537);
    if (!buf) { fclose(fh); return 1; }
    size_t n = fread(buf, 1, 65536, fh);
    fclose(fh);
    buf[n] = '\0';
    char key[64];
    snprintf(key, sizeof key, " %s=\"", attr);
    const char *start = strstr(buf, "<fmiModelDescription");
    const char *p = start ? strstr(start, key) : NULL;
    const char *gt = start ? strchr(start, '>') : NULL;
    int ok = 1;
    if (p && gt && p < gt) {
        p += strlen(key);
        size_t len = strcspn(p, "\"");
        if (!token || strlen(token) != len || memcmp(token, p, len) != 0) {
            snprintf(why, nwhy, "%s '%.200s' is not this FMU's (%.*s, modelDescription.xml): "
                     "the host passed another FMU's %s", what, token ? token : "(null)",
                     (int)(len < 200 ? len : 200), p, what);
            ok = 0;
        }
    }
    free(buf);
    return ok;
}

#endif
