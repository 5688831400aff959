/*
 * What the C test hosts (fmi2_host.c, fmi3_host.c) need from the platform: loading the FMU's
 * binary, its folder name, absolute paths and UTF-8 arguments.  Linux: dlopen.  Windows
 * (cross-compiled with mingw-w64, `x86_64-w64-mingw32-gcc -O1 -o fmi2_host.exe fmi2_host.c
 * -lshell32`, run under wine): LoadLibraryExW, the UTF-16 command line and _wfopen, so that a
 * folder with a non-ASCII letter reaches the FMU as UTF-8.
 */
#ifndef HOST_PLATFORM_H
#define HOST_PLATFORM_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#include <shellapi.h>

#define HOST_BIN2 "win64"
#define HOST_BIN3 "x86_64-windows"
#define HOST_EXT ".dll"
#define RTLD_NOW 0
#define RTLD_LOCAL 0

static wchar_t *host_wide(const char *s)
{
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, NULL, 0);
    UINT cp = n > 0 ? CP_UTF8 : CP_ACP;
    if (n <= 0) n = MultiByteToWideChar(cp, 0, s, -1, NULL, 0);
    wchar_t *w = calloc((size_t)n + 1, sizeof *w);
    if (w) MultiByteToWideChar(cp, 0, s, -1, w, n);
    return w;
}

static void *host_dlopen(const char *path)
{
    wchar_t *w = host_wide(path);
    for (wchar_t *p = w; p && *p; ++p)
        if (*p == L'/') *p = L'\\';
    void *h = w ? (void *)LoadLibraryExW(w, NULL, LOAD_WITH_ALTERED_SEARCH_PATH) : NULL;
    free(w);
    return h;
}
#define dlopen(p, f) host_dlopen(p)
#define dlsym(l, n) ((void *)GetProcAddress((HMODULE)(l), (n)))
#define dlclose(l) FreeLibrary((HMODULE)(l))
static const char *dlerror(void)
{
    static char b[64];
    snprintf(b, sizeof b, "Windows error %lu", (unsigned long)GetLastError());
    return b;
}

static FILE *host_fopen(const char *path, const char *mode)
{
    wchar_t *w = host_wide(path), *m = host_wide(mode);
    FILE *fh = w && m ? _wfopen(w, m) : NULL;
    free(w);
    free(m);
    return fh;
}
#define fopen host_fopen

static char *realpath(const char *path, char *out)
{
    wchar_t *w = host_wide(path), full[8192];
    DWORD n = w ? GetFullPathNameW(w, 8192, full, NULL) : 0;
    free(w);
    if (n == 0 || n >= 8192) return NULL;
    WideCharToMultiByte(CP_UTF8, 0, full, -1, out, 8192, NULL, NULL);
    return out;
}

/* the arguments as UTF-8 (argv itself is in the ANSI code page) */
static char **host_argv(int argc, char **argv)
{
    int n = 0;
    wchar_t **w = CommandLineToArgvW(GetCommandLineW(), &n);
    if (!w || n != argc) return argv;
    char **a = calloc((size_t)n + 1, sizeof *a);
    for (int i = 0; a && i < n; ++i) {
        int len = WideCharToMultiByte(CP_UTF8, 0, w[i], -1, NULL, 0, NULL, NULL);
        a[i] = malloc((size_t)len);
        if (a[i]) WideCharToMultiByte(CP_UTF8, 0, w[i], -1, a[i], len, NULL, NULL);
    }
    return a ? a : argv;
}

/* file:///C:/dir/... from C:\dir\... */
#define HOST_URI_PREFIX "file:///"
#define HOST_URI_KEEP ":"
#else
#include <dlfcn.h>

#define HOST_BIN2 "linux64"
#define HOST_BIN3 "x86_64-linux"
#define HOST_EXT ".so"
#define host_argv(argc, argv) (argv)
#define HOST_URI_PREFIX "file://"
#define HOST_URI_KEEP ""
#endif

#endif
