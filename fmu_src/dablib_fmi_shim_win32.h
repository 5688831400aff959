/*
 * The Windows (x86-64, built with mingw-w64) part of the dablib-fmi shims: the interface of
 * dablib_fmi_shim_posix.h on Win32 calls.  Included by dablib_fmi_shim_common.h only.
 * Every path is UTF-8 inside the shim and goes to Windows through the wide-character APIs;
 * no POSIX-only call (no /proc, fcntl, dlopen, fork/spawn).
 *
 * - libraries: LoadLibraryExW (LOAD_WITH_ALTERED_SEARCH_PATH), GetProcAddress.  The wrappers
 *   (pythonfmu-export.dll of pythonfmu 0.7.0 and of pythonfmu3 0.3.4) import python3.dll, the
 *   stable-ABI forwarder: the python3.dll beside the chosen python3X.dll is loaded first, so
 *   that the wrapper binds to that Python and not to one found on the DLL search path.
 * - a Python already in the process: a python3X.dll among the loaded modules.
 * - the python.exe first on PATH (each PATH folder in order), run with CreateProcessW and a
 *   pipe, stopped after the time bound.
 * - the Pythons registered per PEP 514 (HKCU, then HKLM: Software\Python\PythonCore\3.X
 *   \InstallPath), the newest 3.X >= 3.10 first.
 * - environment: SetEnvironmentVariableW and the C runtimes' own copies (ucrtbase, which
 *   CPython reads, and msvcrt).
 * - one copy of the wrapper per process: a loaded module of the same name, PE time stamp,
 *   image size and checksum is reused (the PE counterpart of the GNU build-id).
 * - resource folders: file:///C:/..., UNC file://server/share/...; a path the wrappers would
 *   mangle (a literal "%20", "file://", a letter outside ASCII) is passed as its 8.3 short
 *   form when the volume has one.
 */
#ifndef DABLIB_FMI_SHIM_WIN32_H
#define DABLIB_FMI_SHIM_WIN32_H

#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#include <windows.h>
#include <ctype.h>
#include <psapi.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <wchar.h>

#define EXPORT __declspec(dllexport)
#define PLAT_PATHSEP ";"
#define PLAT_PYTHON "python.exe"
#define PLAT_LIBNAME "python3X.dll"
#define PLAT_WRAPPER "pythonfmu-export.dll"
/* at unload (under the loader lock) no Python is called; no exit handler calls it either */
#define PLAT_CALL_PYTHON_AT_UNLOAD 0

typedef HMODULE lib_t;

static char plat_err[1024];
static lib_t plat_pylib; /* the python3X.dll in use (for plat_py_sym) */

/* UTF-8 (as FMI asks) -> UTF-16; a string that is not UTF-8 is taken in the ANSI code page,
 * which some Windows hosts pass */
static wchar_t *plat_wide(const char *s)
{
    UINT cp = CP_UTF8;
    int n = MultiByteToWideChar(cp, MB_ERR_INVALID_CHARS, s, -1, NULL, 0);
    if (n <= 0) {
        cp = CP_ACP;
        n = MultiByteToWideChar(cp, 0, s, -1, NULL, 0);
    }
    if (n <= 0) return NULL;
    wchar_t *w = malloc((size_t)n * sizeof *w);
    if (w) MultiByteToWideChar(cp, cp == CP_UTF8 ? MB_ERR_INVALID_CHARS : 0, s, -1, w, n);
    return w;
}

static char *plat_narrow(const wchar_t *w)
{
    int n = WideCharToMultiByte(CP_UTF8, 0, w, -1, NULL, 0, NULL, NULL);
    if (n <= 0) return NULL;
    char *s = malloc((size_t)n);
    if (s) WideCharToMultiByte(CP_UTF8, 0, w, -1, s, n, NULL, NULL);
    return s;
}

static void plat_set_error(const char *what)
{
    DWORD e = GetLastError();
    char msg[512] = "";
    FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, e, 0, msg,
                   sizeof msg, NULL);
    size_t n = strlen(msg);
    while (n && (msg[n - 1] == '\n' || msg[n - 1] == '\r' || msg[n - 1] == ' ')) msg[--n] = 0;
    snprintf(plat_err, sizeof plat_err, "%s: Windows error %lu%s%s", what, (unsigned long)e,
             n ? ", " : "", msg);
}

static const char *plat_error(void) { return plat_err[0] ? plat_err : "unknown error"; }

static int plat_attr(const char *path, DWORD *attr)
{
    wchar_t *w = plat_wide(path);
    if (!w) return 0;
    *attr = GetFileAttributesW(w);
    free(w);
    return *attr != INVALID_FILE_ATTRIBUTES;
}
static int plat_is_dir(const char *path)
{
    DWORD a;
    return plat_attr(path, &a) && (a & FILE_ATTRIBUTE_DIRECTORY);
}
static int plat_exists(const char *path)
{
    DWORD a;
    return plat_attr(path, &a);
}

static FILE *plat_fopen(const char *path)
{
    wchar_t *w = plat_wide(path);
    FILE *fh = w ? _wfopen(w, L"rb") : NULL;
    free(w);
    return fh;
}

/* the folder part of `path` (both separators), with its last separator */
static size_t plat_dir_len(const char *path)
{
    const char *a = strrchr(path, '\\'), *b = strrchr(path, '/');
    const char *s = a > b ? a : b;
    return s ? (size_t)(s - path + 1) : 0;
}

static lib_t plat_load(const char *path)
{
    wchar_t *w = plat_wide(path);
    if (!w) return NULL;
    HMODULE h = LoadLibraryExW(w, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    free(w);
    if (!h) plat_set_error(path);
    return h;
}

/* python3.dll beside a python3X.dll: the wrappers import it (stable ABI) */
static void plat_load_stable_abi(const char *pylib)
{
    char p[4200];
    snprintf(p, sizeof p, "%.*spython3.dll", (int)plat_dir_len(pylib), pylib);
    if (plat_exists(p)) plat_load(p);
}

static lib_t plat_open(const char *path, int global)
{
    lib_t h = plat_load(path);
    if (h && global) {
        plat_pylib = h;
        plat_load_stable_abi(path);
    }
    return h;
}

static void *plat_sym(lib_t lib, const char *name)
{
    return lib ? (void *)GetProcAddress(lib, name) : NULL;
}
static void *plat_py_sym(const char *name) { return plat_sym(plat_pylib, name); }

static void plat_setenv(const char *name, const char *value)
{
    wchar_t *n = plat_wide(name), *v = plat_wide(value);
    if (n && v) {
        SetEnvironmentVariableW(n, v);
        static const wchar_t *crts[] = {L"ucrtbase.dll", L"msvcrt.dll"};
        for (size_t i = 0; i < sizeof crts / sizeof crts[0]; ++i) {
            HMODULE crt = LoadLibraryW(crts[i]);
            int (*put)(const wchar_t *, const wchar_t *) = NULL;
            if (crt) put = (int (*)(const wchar_t *, const wchar_t *))(void (*)(void))GetProcAddress(crt, "_wputenv_s");
            if (put) put(n, v);
        }
    }
    free(n);
    free(v);
}

/* the file name of a loaded module, UTF-8 (malloc'ed) */
static char *plat_module_path(HMODULE h)
{
    wchar_t w[32768];
    DWORD n = GetModuleFileNameW(h, w, sizeof w / sizeof w[0]);
    if (n == 0 || n >= sizeof w / sizeof w[0]) return NULL;
    return plat_narrow(w);
}

/* python3X.dll (X: one or two digits), not python3.dll */
static int plat_is_python_dll(const char *path)
{
    const char *b = path + plat_dir_len(path);
    if (strncasecmp(b, "python3", 7) != 0) return 0;
    size_t d = strspn(b + 7, "0123456789");
    return d >= 1 && d <= 2 && strcasecmp(b + 7 + d, ".dll") == 0;
}

static int plat_python_in_process(lib_t *lib, char *how, size_t n)
{
    HMODULE mods[1024];
    DWORD need = 0;
    if (!EnumProcessModules(GetCurrentProcess(), mods, sizeof mods, &need)) return 0;
    size_t count = need / sizeof(HMODULE);
    if (count > sizeof mods / sizeof mods[0]) count = sizeof mods / sizeof mods[0];
    for (size_t i = 0; i < count; ++i) {
        char *p = plat_module_path(mods[i]);
        if (p && plat_is_python_dll(p)) {
            *lib = plat_pylib = mods[i];
            plat_load_stable_abi(p);
            snprintf(how, n, "%s (already in the host process)", p);
            free(p);
            return 1;
        }
        free(p);
    }
    return 0;
}

static double plat_now(void) { return (double)GetTickCount64() * 1e-3; }

/* the python.exe in the first PATH folder that has one (UTF-8 into exe) */
static int plat_python_on_path(char *exe, size_t n)
{
    DWORD len = GetEnvironmentVariableW(L"PATH", NULL, 0);
    if (len == 0) return 0;
    wchar_t *path = malloc(len * sizeof *path);
    if (!path) return 0;
    GetEnvironmentVariableW(L"PATH", path, len);
    int found = 0;
    for (wchar_t *dir = path, *next; dir && !found; dir = next) {
        next = wcschr(dir, L';');
        if (next) *next++ = L'\0';
        if (!*dir) continue;
        if (dir[0] == L'"') { /* a quoted PATH entry */
            ++dir;
            wchar_t *q = wcschr(dir, L'"');
            if (q) *q = L'\0';
        }
        size_t dl = wcslen(dir);
        wchar_t *cand = malloc((dl + 16) * sizeof *cand);
        if (!cand) break;
        swprintf(cand, dl + 16, L"%ls%ls%ls", dir,
                 dl && (dir[dl - 1] == L'\\' || dir[dl - 1] == L'/') ? L"" : L"\\", L"python.exe");
        DWORD a = GetFileAttributesW(cand);
        if (a != INVALID_FILE_ATTRIBUTES && !(a & FILE_ATTRIBUTE_DIRECTORY)) {
            char *u = plat_narrow(cand);
            if (u) {
                snprintf(exe, n, "%s", u);
                free(u);
                found = 1;
            }
        }
        free(cand);
    }
    free(path);
    return found;
}

/* Run `python.exe -E -c CODE` (the first on PATH), its output into out; stopped after
 * timeout_s seconds.  0 with `why` set on failure. */
static int plat_run_python(const char *code, char *out, size_t n, double timeout_s, char *exe,
                           size_t nexe, char *why, size_t nwhy)
{
    out[0] = '\0';
    if (!plat_python_on_path(exe, nexe)) {
        snprintf(exe, nexe, "%s", PLAT_PYTHON);
        snprintf(why, nwhy, "no %s on PATH", PLAT_PYTHON);
        return 0;
    }
    /* the command line: "EXE" -E -c "CODE" (CODE has no double quote; a backslash before
     * the closing quote is doubled) */
    size_t cl = strlen(exe) + 2 * strlen(code) + 32;
    char *cmd = malloc(cl), *o;
    if (!cmd) return 0;
    o = cmd + snprintf(cmd, cl, "\"%s\" -E -c \"", exe);
    for (const char *p = code; *p; ++p) {
        if (*p == '"') *o++ = '\\';
        *o++ = *p;
    }
    size_t bs = 0;
    while (o - bs > cmd && o[-1 - (ptrdiff_t)bs] == '\\') ++bs;
    for (size_t i = 0; i < bs; ++i) *o++ = '\\';
    *o++ = '"';
    *o = '\0';
    wchar_t *wcmd = plat_wide(cmd), *wexe = plat_wide(exe);
    free(cmd);
    SECURITY_ATTRIBUTES sa = {sizeof sa, NULL, TRUE};
    HANDLE rd = NULL, wr = NULL, nul = INVALID_HANDLE_VALUE;
    if (!wcmd || !wexe || !CreatePipe(&rd, &wr, &sa, 0)) {
        free(wcmd);
        free(wexe);
        snprintf(why, nwhy, "cannot run %s (no pipe)", exe);
        return 0;
    }
    SetHandleInformation(rd, HANDLE_FLAG_INHERIT, 0);
    nul = CreateFileW(L"NUL", GENERIC_READ | GENERIC_WRITE, FILE_SHARE_READ | FILE_SHARE_WRITE,
                      &sa, OPEN_EXISTING, 0, NULL);
    STARTUPINFOW si;
    memset(&si, 0, sizeof si);
    si.cb = sizeof si;
    si.dwFlags = STARTF_USESTDHANDLES;
    si.hStdInput = nul;
    si.hStdOutput = wr;
    si.hStdError = nul;
    PROCESS_INFORMATION pi;
    BOOL ok = CreateProcessW(wexe, wcmd, NULL, NULL, TRUE, CREATE_NO_WINDOW, NULL, NULL, &si,
                             &pi);
    free(wcmd);
    free(wexe);
    CloseHandle(wr);
    if (nul != INVALID_HANDLE_VALUE) CloseHandle(nul);
    if (!ok) {
        plat_set_error(exe);
        CloseHandle(rd);
        snprintf(why, nwhy, "cannot run the %s on PATH (%s)", PLAT_PYTHON, plat_error());
        return 0;
    }
    size_t got = 0;
    double deadline = plat_now() + timeout_s;
    int timed_out = 0;
    for (;;) {
        DWORD avail = 0, r = 0;
        if (!PeekNamedPipe(rd, NULL, 0, NULL, &avail, NULL)) break; /* closed: done */
        if (avail) {
            if (got + 1 >= n) break;
            DWORD want = (DWORD)(n - 1 - got);
            if (want > avail) want = avail;
            if (!ReadFile(rd, out + got, want, &r, NULL) || r == 0) break;
            got += r;
            continue;
        }
        if (plat_now() > deadline) {
            timed_out = 1;
            break;
        }
        WaitForSingleObject(pi.hProcess, 10);
    }
    out[got] = '\0';
    CloseHandle(rd);
    if (timed_out) TerminateProcess(pi.hProcess, 1);
    DWORD rc = 1;
    WaitForSingleObject(pi.hProcess, 5000);
    GetExitCodeProcess(pi.hProcess, &rc);
    CloseHandle(pi.hProcess);
    CloseHandle(pi.hThread);
    if (timed_out) {
        snprintf(why, nwhy, "the %s on PATH (%s) did not answer within %g s (it was stopped)",
                 PLAT_PYTHON, exe, timeout_s);
        return 0;
    }
    if (rc != 0) {
        snprintf(why, nwhy, "the %s on PATH (%s) failed to report its Python DLL", PLAT_PYTHON,
                 exe);
        return 0;
    }
    return 1;
}

/* PYTHONHOME for a python3X.dll: its folder, if that has Lib\os.py or python3X.zip */
static int plat_home_of_library(const char *lib, const char *ver, char *home, size_t n)
{
    char probe[4300], digits[8];
    size_t d = plat_dir_len(lib), k = 0;
    if (d == 0) return 0;
    for (const char *p = ver; *p && k + 1 < sizeof digits; ++p)
        if (*p != '.') digits[k++] = *p;
    digits[k] = '\0';
    snprintf(probe, sizeof probe, "%.*sLib\\os.py", (int)d, lib);
    int ok = plat_exists(probe);
    if (!ok) {
        snprintf(probe, sizeof probe, "%.*spython%s.zip", (int)d, lib, digits);
        ok = plat_exists(probe);
    }
    if (!ok) return 0;
    snprintf(home, n, "%.*s", (int)(d > 1 ? d - 1 : d), lib); /* without the last '\' */
    return 1;
}

static int plat_self_path(char *out, size_t n)
{
    HMODULE h = NULL;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                            GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)(void *)&plat_self_path, &h))
        return 0;
    char *p = plat_module_path(h);
    if (!p) return 0;
    snprintf(out, n, "%s", p);
    free(p);
    return 1;
}

static void plat_pin_self(void)
{
    HMODULE h = NULL;
    GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_PIN,
                       (LPCWSTR)(void *)&plat_pin_self, &h);
}

/* PE file header fields that identify a build: time stamp, image size, checksum */
struct plat_pe_id { DWORD stamp, size, sum; };
static int plat_pe_id_of(const unsigned char *base, size_t len, struct plat_pe_id *id)
{
    if (len < sizeof(IMAGE_DOS_HEADER)) return 0;
    const IMAGE_DOS_HEADER *dos = (const IMAGE_DOS_HEADER *)base;
    if (dos->e_magic != IMAGE_DOS_SIGNATURE || dos->e_lfanew <= 0 ||
        (size_t)dos->e_lfanew + sizeof(IMAGE_NT_HEADERS64) > len)
        return 0;
    const IMAGE_NT_HEADERS64 *nt = (const IMAGE_NT_HEADERS64 *)(base + dos->e_lfanew);
    if (nt->Signature != IMAGE_NT_SIGNATURE) return 0;
    id->stamp = nt->FileHeader.TimeDateStamp;
    id->size = nt->OptionalHeader.SizeOfImage;
    id->sum = nt->OptionalHeader.CheckSum;
    return 1;
}

static lib_t plat_open_wrapper(const char *name, int *reused, char *why, size_t nwhy)
{
    char path[4200];
    *reused = 0;
    if (!plat_self_path(path, sizeof path)) {
        snprintf(why, nwhy, "cannot locate the FMU's binary folder");
        return NULL;
    }
    snprintf(path + plat_dir_len(path), sizeof path - plat_dir_len(path), "%s", name);
    struct plat_pe_id want, have;
    unsigned char head[4096];
    size_t got = 0;
    FILE *fh = plat_fopen(path);
    if (fh) {
        got = fread(head, 1, sizeof head, fh);
        fclose(fh);
    }
    if (got && plat_pe_id_of(head, got, &want)) {
        HMODULE mods[1024];
        DWORD need = 0;
        if (EnumProcessModules(GetCurrentProcess(), mods, sizeof mods, &need)) {
            size_t count = need / sizeof(HMODULE);
            if (count > sizeof mods / sizeof mods[0]) count = sizeof mods / sizeof mods[0];
            for (size_t i = 0; i < count; ++i) {
                char *p = plat_module_path(mods[i]);
                int same = p && strcasecmp(p + plat_dir_len(p), name) == 0 &&
                           plat_pe_id_of((const unsigned char *)mods[i], 4096, &have) &&
                           have.stamp == want.stamp && have.size == want.size &&
                           have.sum == want.sum;
                free(p);
                if (same) {
                    *reused = 1;
                    return mods[i];
                }
            }
        }
    }
    lib_t lib = plat_load(path);
    if (!lib) snprintf(why, nwhy, "cannot load %s (%s)", path, plat_error());
    return lib;
}

/* ---- the resource folder ---- */
typedef struct { int unused; } plat_res; /* nothing is held open on Windows */
static void plat_res_init(plat_res *r) { r->unused = 0; }
static void plat_res_close(plat_res *r) { (void)r; }

static int plat_absolute(const char *p)
{
    if (!p) return 0;
    if (isalpha((unsigned char)p[0]) && p[1] == ':' && (p[2] == '/' || p[2] == '\\')) return 1;
    return (p[0] == '\\' || p[0] == '/') && (p[1] == '\\' || p[1] == '/');
}

static int plat_ascii(const unsigned char *s)
{
    for (; *s; ++s)
        if (*s >= 0x80) return 0;
    return 1;
}

/* `path` (decoded, existing) -> a malloc'ed path with backslashes that the wrapper cannot
 * mangle: its 8.3 short form if it has a literal "%20", "file://" or a letter outside
 * ASCII (and the volume has short names), else itself. */
static char *plat_resource_path(char *path, plat_res *res, char *why, size_t nwhy)
{
    (void)res; (void)why; (void)nwhy;
    wchar_t *wp = plat_wide(path); /* the wrappers take UTF-8 */
    char *utf8 = wp ? plat_narrow(wp) : NULL;
    free(wp);
    if (utf8) {
        free(path);
        path = utf8;
    }
    for (char *p = path; *p; ++p)
        if (*p == '/') *p = '\\';
    if (!(strstr(path, "%20") || strstr(path, "file:") || !plat_ascii((unsigned char *)path)))
        return path;
    wchar_t *w = plat_wide(path);
    if (!w) return path;
    wchar_t shortp[32768];
    DWORD n = GetShortPathNameW(w, shortp, sizeof shortp / sizeof shortp[0]);
    free(w);
    if (n == 0 || n >= sizeof shortp / sizeof shortp[0]) return path;
    char *s = plat_narrow(shortp);
    if (!s || !plat_ascii((unsigned char *)s) || strstr(s, "%20")) {
        free(s);
        return path;
    }
    free(path);
    return s;
}

/* file://server/share/p -> \\server\share\p */
static char *plat_uri_host_path(const char *authority_and_path, const char *uri, char *why,
                                size_t nwhy)
{
    size_t n = strlen(authority_and_path);
    char *raw = malloc(n + 3);
    if (!raw) return NULL;
    snprintf(raw, n + 3, "//%s", authority_and_path);
    char *out = percent_decode(raw); /* dablib_fmi_shim_common.h */
    free(raw);
    if (!out) {
        snprintf(why, nwhy, "fmuResourceLocation '%s' contains %%00", uri);
        return NULL;
    }
    for (char *p = out; *p; ++p)
        if (*p == '/') *p = '\\';
    size_t len = strlen(out);
    while (len > 2 && out[len - 1] == '\\') out[--len] = '\0';
    return out;
}

/* PEP 514: the newest registered CPython 3.X >= 3.10 (HKCU first, then HKLM) */
static int plat_registered_python(char *lib, size_t n, char *how, size_t nhow)
{
    static const HKEY roots[] = {HKEY_CURRENT_USER, HKEY_LOCAL_MACHINE};
    static const char *root_names[] = {"HKEY_CURRENT_USER", "HKEY_LOCAL_MACHINE"};
    for (int r = 0; r < 2; ++r) {
        HKEY core;
        if (RegOpenKeyExW(roots[r], L"Software\\Python\\PythonCore", 0,
                          KEY_READ | KEY_WOW64_64KEY, &core) != ERROR_SUCCESS)
            continue;
        int best = -1;
        wchar_t best_tag[64] = L"";
        wchar_t tag[64];
        for (DWORD i = 0;; ++i) {
            DWORD len = sizeof tag / sizeof tag[0];
            if (RegEnumKeyExW(core, i, tag, &len, NULL, NULL, NULL, NULL) != ERROR_SUCCESS)
                break;
            if (tag[0] != L'3' || tag[1] != L'.') continue;
            wchar_t *end;
            long minor = wcstol(tag + 2, &end, 10);
            if (*end != L'\0' || minor < 10) continue; /* 3.X only: not 3.X-32 */
            if (minor > best) {
                best = (int)minor;
                wcscpy(best_tag, tag);
            }
        }
        if (best >= 0) {
            wchar_t sub[128], dir[4096];
            DWORD len = sizeof dir;
            swprintf(sub, 128, L"%ls\\InstallPath", best_tag);
            if (RegGetValueW(core, sub, NULL, RRF_RT_REG_SZ, NULL, dir, &len) == ERROR_SUCCESS) {
                char *u = plat_narrow(dir);
                if (u) {
                    size_t ul = strlen(u);
                    snprintf(lib, n, "%s%spython3%d.dll", u,
                             ul && (u[ul - 1] == '\\' || u[ul - 1] == '/') ? "" : "\\", best);
                    snprintf(how, nhow, "%s, registered (PEP 514) in %s", lib, root_names[r]);
                    free(u);
                    RegCloseKey(core);
                    return plat_exists(lib);
                }
            }
        }
        RegCloseKey(core);
    }
    return 0;
}

#endif
