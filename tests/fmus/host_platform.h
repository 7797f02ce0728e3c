/*
 * The one platform difference of the C hosts of tests/fmus (host_checks.c,
 * host_parse.c): how a native FMU's binary is loaded, where it lies in the
 * extracted FMU and what it is called. Linux: dlopen; Windows (built with
 * x86_64-w64-mingw32-gcc, run under wine): LoadLibrary.
 */
#ifndef HOST_PLATFORM_H
#define HOST_PLATFORM_H

#ifdef _WIN32
#include <windows.h>
typedef HMODULE lib_t;
#define LIB_OPEN(path) LoadLibraryA(path)
#define LIB_SYM(lib, name) ((void *)GetProcAddress((lib), (name)))
#define PLATFORM_DIR "win64"
#define LIB_SUFFIX ".dll"
#else
#include <dlfcn.h>
typedef void *lib_t;
#define LIB_OPEN(path) dlopen((path), RTLD_NOW | RTLD_LOCAL)
#define LIB_SYM(lib, name) dlsym((lib), (name))
#define PLATFORM_DIR "linux64"
#define LIB_SUFFIX ".so"
#endif

#endif /* HOST_PLATFORM_H */
