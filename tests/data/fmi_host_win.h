/*
 * Windows build of the test hosts fmi2_host.c and fmi3_host.c (issue 18): the few POSIX
 * calls they make, on the wide-character Windows API, so that a folder with a space, '%' or a
 * non-ASCII letter works.  Cross-compiled on Linux by tests/test_windows_host.py:
 *
 *   x86_64-w64-mingw32-gcc -O1 -static -o fmi2_host.exe fmi2_host.c -lshell32
 *
 * The arguments are taken as UTF-8 (from GetCommandLineW), every path handed on is UTF-8 (as
 * FMI asks), the library is loaded with LoadLibraryExW.  Included only when _WIN32 is defined.
 */
#include <windows.h>
#include <shellapi.h>
#include <stdio.h>
#include <stdlib.h>

#define HOST_FMI2_PLATFORM "win64"
#define HOST_FMI3_PLATFORM "x86_64-windows"
#define HOST_LIB_EXT ".dll"
#define HOST_SEP '\\'
#define RTLD_NOW 0
#define RTLD_LOCAL 0

static DWORD host_error;

static void host_widen(const char *utf8, wchar_t *out, int n)
{
    if (!MultiByteToWideChar(CP_UTF8, 0, utf8, -1, out, n)) out[0] = L'\0';
}

/* a UTF-8 path with '/' made '\' (LoadLibraryExW wants backslashes) */
static void *dlopen(const char *utf8, int flags)
{
    (void)flags;
    wchar_t w[8400];
    host_widen(utf8, w, 8400);
    for (wchar_t *p = w; *p; ++p)
        if (*p == L'/') *p = L'\\';
    HMODULE lib = LoadLibraryExW(w, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    host_error = lib ? 0 : GetLastError();
    return (void *)lib;
}

static void *dlsym(void *lib, const char *name)
{
    return (void *)GetProcAddress((HMODULE)lib, name);
}

static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : 1; }

static const char *dlerror(void)
{
    static char text[64];
    snprintf(text, sizeof text, "LoadLibraryExW failed, error %lu", (unsigned long)host_error);
    return text;
}

/* the absolute UTF-8 path of a UTF-8 path (out: 8192 bytes) */
static char *realpath(const char *path, char *out)
{
    wchar_t w[8192], full[8192];
    host_widen(path, w, 8192);
    if (!_wfullpath(full, w, 8192)) return NULL;
    if (!WideCharToMultiByte(CP_UTF8, 0, full, -1, out, 8192, NULL, NULL)) return NULL;
    return out;
}

/* the command line's arguments as UTF-8 */
static char **host_utf8_argv(int *argc)
{
    wchar_t **w = CommandLineToArgvW(GetCommandLineW(), argc);
    char **a = calloc((size_t)*argc + 1, sizeof *a);
    for (int i = 0; w && a && i < *argc; ++i) {
        int n = WideCharToMultiByte(CP_UTF8, 0, w[i], -1, NULL, 0, NULL, NULL);
        a[i] = malloc((size_t)n);
        WideCharToMultiByte(CP_UTF8, 0, w[i], -1, a[i], n, NULL, NULL);
    }
    return a;
}

#define HOST_ARGS(argc, argv) (argv = host_utf8_argv(&argc))

/* fopen of a UTF-8 path (the C runtime's fopen takes the ANSI code page) */
static inline FILE *host_fopen(const char *utf8, const char *mode)
{
    wchar_t w[8400], m[8];
    host_widen(utf8, w, 8400);
    host_widen(mode, m, 8);
    return _wfopen(w, m);
}
#define fopen host_fopen
