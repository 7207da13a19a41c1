/*
 * A minimal FMI 2.0 co-simulation host in C (no Python in the process): dlopen the FMU's binary,
 * instantiate, initialise, step, read outputs, terminate, free. Used by tests/test_interop.py.
 *
 *   fmi2_host BINARY GUID RESOURCE_DIR STEPS STEP_SIZE [VR...]
 *
 * Prints "values v1 v2 ..." (the Real variables VR... after the last step) and exits 0, or
 * prints the failing call and exits 1. Every log message of the FMU goes to stderr, and at the end the
 * number of allocateMemory calls after fmi2Instantiate returned. Builds with gcc
 * (-ldl) and with mingw-w64 for Windows (LoadLibraryA).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#ifdef _WIN32 /* cross-compiled with mingw-w64 for the win64 binaries, run under Wine */
#include <windows.h>
#define RTLD_NOW 0
#define RTLD_LOCAL 0
static void *dlopen(const char *path, int flags) { (void)flags; return (void *)LoadLibraryA(path); }
static void *dlsym(void *lib, const char *name) { return (void *)(size_t)GetProcAddress((HMODULE)lib, name); }
static const char *dlerror(void) { return "LoadLibraryA failed"; }
#else
#include <dlfcn.h>
#endif

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] status %d %s: ", instance ? instance : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

/* The host's allocateMemory: calloc, counting the calls (reported on stderr after the run). */
static int allocations = 0;
static void *counting_calloc(size_t n, size_t size) {
    allocations++;
    return calloc(n, size);
}

#define LOAD(name)                                                                 \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                            \
    if (!name) { printf("missing %s\n", #name); return 1; }

#define CHECK(call)                                                                \
    if ((call) > fmi2Warning) { printf("failed %s\n", #call); return 1; }

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_DIR STEPS STEP_SIZE [VR...]\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    char uri[4200];
    snprintf(uri, sizeof uri, "file://%s", argv[3]);
    fmi2CallbackFunctions callbacks = {logger, counting_calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], uri, &callbacks, fmi2False, fmi2False);
    if (!c) {
        printf("failed fmi2Instantiate\n");
        return 1;
    }
    int at_instantiation = allocations;
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k < steps; k++) CHECK(fmi2DoStep(c, k * h, h, fmi2True))
    int n = argc - 6;
    fmi2ValueReference vr[64];
    fmi2Real value[64];
    for (int i = 0; i < n && i < 64; i++) vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);
    CHECK(fmi2GetReal(c, vr, n, value))
    printf("values");
    for (int i = 0; i < n; i++) printf(" %.17g", value[i]);
    printf("\n");
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    fprintf(stderr, "allocations after fmi2Instantiate: %d\n", allocations - at_instantiation);
    return 0;
}
