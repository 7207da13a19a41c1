/*
 * A minimal FMI 2.0 co-simulation host in C (no Python in the process): dlopen the FMU's binary,
 * instantiate, initialise, step, read outputs, terminate, free. Used by tests/test_interop.py and
 * tests/test_cfmu.py.
 *
 *   fmi2_host BINARY GUID RESOURCE_DIR STEPS STEP_SIZE [VR...]
 *
 * Prints "values v1 v2 ..." (the Real variables VR... after the last step, %.17g) and exits 0, or
 * prints the failing call and exits 1. Every log message of the FMU goes to stderr, and at the end the
 * number of allocateMemory calls after fmi2Instantiate returned.
 *
 *   fmi2_host --jobs FILE
 *
 * Runs every job of FILE in this one process, one line each, fields separated by blanks (so no blank
 * in a path):  TAG BINARY GUID RESOURCE_DIR STEPS STEP_SIZE INPUT_VRS OUTPUT_VRS  where the VR lists are
 * comma-separated Real value references ("-" for none). Before step k (k = 0 .. STEPS-1) the job sets
 * input number i to drive(k, i) below (plain IEEE arithmetic, no libm: every host computes the same
 * inputs). Prints for each job one line per row, after initialisation and after each step:
 * "row TAG k b1 b2 ..." with the 64 bits of each output as 16 hex digits (exact, and independent of
 * the C library's printf), then "allocations TAG N" (allocateMemory calls after fmi2Instantiate).
 * Exits 0 when every job ran, else 1 after the failing call's line.
 *
 * Builds with gcc (-ldl) and with mingw-w64 for Windows (LoadLibraryA); compile with -ffp-contract=off.
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

#define MAX_VR 64

/* Input number i before step k: a sawtooth in [-0.5, 0.475] of period 40 steps, shifted by 7 steps per input. */
static double drive(int k, int i) { return 0.5 * (double)((k + 7 * i) % 40 - 20) / 20.0; }

/* "12,3,4" -> {12, 3, 4}; "-" -> none. Returns the count, or -1 when the list is malformed or too long. */
static int parse_vrs(const char *text, fmi2ValueReference *vr) {
    if (strcmp(text, "-") == 0) return 0;
    int n = 0;
    const char *p = text;
    while (*p) {
        char *end;
        unsigned long v = strtoul(p, &end, 10);
        if (end == p || n == MAX_VR) return -1;
        vr[n++] = (fmi2ValueReference)v;
        p = *end == ',' ? end + 1 : end;
        if (*end && *end != ',') return -1;
    }
    return n;
}

/* One FMU from instantiation to fmi2FreeInstance. rows: print every row as hex bits (tagged), else the
 * values after the last step (%.17g). */
static int run_fmu(const char *tag, const char *binary, const char *guid, const char *resources, int steps, double h,
                   int n_in, const fmi2ValueReference *in_vr, int n_out, const fmi2ValueReference *out_vr, int rows) {
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)
    char uri[4200];
    snprintf(uri, sizeof uri, "file://%s", resources);
    fmi2CallbackFunctions callbacks = {logger, counting_calloc, free, NULL, NULL};
    allocations = 0;
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (!c) {
        printf("failed fmi2Instantiate\n");
        return 1;
    }
    int at_instantiation = allocations;
    fmi2Real value[MAX_VR], input[MAX_VR];
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k <= steps; k++) {
        if (rows) {
            CHECK(fmi2GetReal(c, out_vr, (size_t)n_out, value))
            printf("row %s %d", tag, k);
            for (int i = 0; i < n_out; i++) {
                uint64_t bits;
                memcpy(&bits, &value[i], sizeof bits);
                printf(" %016" PRIx64, bits);
            }
            printf("\n");
        }
        if (k == steps) break;
        for (int i = 0; i < n_in; i++) input[i] = drive(k, i);
        if (n_in > 0) CHECK(fmi2SetReal(c, in_vr, (size_t)n_in, input))
        CHECK(fmi2DoStep(c, k * h, h, fmi2True))
    }
    if (!rows) {
        CHECK(fmi2GetReal(c, out_vr, (size_t)n_out, value))
        printf("values");
        for (int i = 0; i < n_out; i++) printf(" %.17g", value[i]);
        printf("\n");
    }
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    if (rows)
        printf("allocations %s %d\n", tag, allocations - at_instantiation);
    else
        fprintf(stderr, "allocations after fmi2Instantiate: %d\n", allocations - at_instantiation);
    return 0;
}

static int run_jobs(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) {
        printf("cannot open %s\n", path);
        return 1;
    }
    char tag[256], binary[4096], guid[256], resources[4096], inputs[1024], outputs[1024];
    int steps;
    double h;
    int fields;
    while ((fields = fscanf(f, "%255s %4095s %255s %4095s %d %lf %1023s %1023s", tag, binary, guid, resources, &steps, &h,
                            inputs, outputs)) == 8) {
        fmi2ValueReference in_vr[MAX_VR], out_vr[MAX_VR];
        int n_in = parse_vrs(inputs, in_vr), n_out = parse_vrs(outputs, out_vr);
        if (n_in < 0 || n_out < 0) {
            printf("bad value reference list in job %s\n", tag);
            fclose(f);
            return 1;
        }
        if (run_fmu(tag, binary, guid, resources, steps, h, n_in, in_vr, n_out, out_vr, 1) != 0) {
            printf("job %s failed\n", tag);
            fclose(f);
            return 1;
        }
        fflush(stdout);
    }
    fclose(f);
    if (fields != EOF) {
        printf("malformed job line in %s\n", path);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 3 && strcmp(argv[1], "--jobs") == 0) return run_jobs(argv[2]);
    if (argc < 6) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_DIR STEPS STEP_SIZE [VR...]\n       %s --jobs FILE\n", argv[0], argv[0]);
        return 2;
    }
    int n = argc - 6;
    if (n > MAX_VR) {
        fprintf(stderr, "at most %d value references\n", MAX_VR);
        return 2;
    }
    fmi2ValueReference vr[MAX_VR];
    for (int i = 0; i < n; i++) vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);
    return run_fmu("", argv[1], argv[2], argv[3], atoi(argv[4]), atof(argv[5]), 0, NULL, n, vr, 0);
}
