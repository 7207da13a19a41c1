/*
 * Loader shim of the project's FMUs: makes them load in a host that has no Python in its process.
 *
 * pythonfmu's binary leaves every Python C-API symbol undefined (it expects to be loaded into a
 * Python process), so dlopen in a C host fails. `pendubot build` compiles this file with gcc and
 * puts it into the FMU as binaries/linux64/<id>.so; pythonfmu's binary becomes
 * binaries/linux64/<id>.pythonfmu.so. At the first fmi2Instantiate the shim
 *
 *   1. looks for the Python C API in the process (dlsym(RTLD_DEFAULT, "Py_IsInitialized"));
 *      a Python host (fmpy) has it, and nothing else happens;
 *   2. otherwise loads libpython with RTLD_GLOBAL: the path in $PENDUBOT_FMU_LIBPYTHON, else
 *      "libpython" of resources/pendubot_python.cfg (the library of the Python that built the
 *      FMU, the version the modelDescription declares), else that file's "soname" through the
 *      dynamic linker's search path; then initialises the interpreter with the program name
 *      $PENDUBOT_FMU_PYTHON or "executable" of the same file (so that a virtual environment's
 *      site-packages are found), and releases the GIL;
 *   3. loads pythonfmu's binary and forwards every FMI 2.0 function to it.
 *
 * The host's fmi2Component is a small wrapper: pythonfmu 0.7 drops every log message, errors
 * included, when the host instantiates with loggingOn = false, so the shim instantiates it with
 * logging on and passes to the host's logger every message whose status is not fmi2OK (and the
 * fmi2OK ones only when the host asked for logging), as the FMI 2.0 standard intends.
 *
 * A failure in 2 or 3 is reported through the host's logger callback at fmi2Error, and
 * fmi2Instantiate returns NULL. The interpreter is never finalised (numpy cannot be
 * re-initialised in a process). See docs/interop.md.
 *
 * pythonfmu 0.7 releases its interpreter state twice at process exit: the C++ destructor of its
 * static std::shared_ptr runs among exit()'s handlers, and its __attribute__((destructor)) function
 * finalizePythonInterpreter, run later by the dynamic linker, then assigns nullptr to that destroyed
 * pointer and so touches the freed control block (valgrind: "Invalid read of size 4 at
 * finalizePythonInterpreter ... inside a block free'd by __run_exit_handlers"): heap corruption in
 * every process that still has the FMU loaded at exit, seen as "corrupted double-linked list" in
 * whatever frees memory next. The shim calls finalizePythonInterpreter itself, from a handler
 * registered after pythonfmu's static constructors ran, so it runs before their destructors (or when
 * the shim is unloaded, which needs every instance of it freed): both later calls then find an empty
 * pointer. See docs/fmus.md.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "fmi2Functions.h"

#define FMI_FUNCTIONS(X)                                                                        \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment)        \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal)          \
    X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate)  \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate)                  \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives)   \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus)            \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

#define DECLARE(name) static name##TYPE *real_##name;
FMI_FUNCTIONS(DECLARE)

extern void *__dso_handle;
extern int __cxa_atexit(void (*function)(void *), void *argument, void *dso);

static pthread_once_t once = PTHREAD_ONCE_INIT;
static void (*release_python_state)(void);      /* pythonfmu's finalizePythonInterpreter */
static char problem[4 * PATH_MAX + 512];         /* empty when loading succeeded */

static void dirname_of(const char *path, char *out, size_t size) {
    snprintf(out, size, "%s", path);
    char *slash = strrchr(out, '/');
    if (slash) *slash = '\0'; else snprintf(out, size, ".");
}

/* Value of "key=" in the shim's configuration file, or "" (out has size PATH_MAX). */
static void config_value(const char *config, const char *key, char *out) {
    out[0] = '\0';
    FILE *f = fopen(config, "r");
    if (!f) return;
    char line[PATH_MAX + 64];
    size_t n = strlen(key);
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, key, n) == 0 && line[n] == '=') {
            line[strcspn(line, "\r\n")] = '\0';
            snprintf(out, PATH_MAX, "%s", line + n + 1);
            break;
        }
    }
    fclose(f);
}

static int start_python(const char *config) {
    char library[PATH_MAX], soname[PATH_MAX], executable[PATH_MAX];
    const char *env = getenv("PENDUBOT_FMU_LIBPYTHON");
    if (env && *env) snprintf(library, sizeof library, "%s", env); else config_value(config, "libpython", library);
    config_value(config, "soname", soname);
    void *python = library[0] ? dlopen(library, RTLD_NOW | RTLD_GLOBAL) : NULL;
    if (!python && soname[0]) python = dlopen(soname, RTLD_NOW | RTLD_GLOBAL);
    if (!python) {
        snprintf(problem, sizeof problem, "no Python in this process and libpython cannot be loaded ('%s', '%s' from %s"
                 "; set PENDUBOT_FMU_LIBPYTHON): %s", library, soname, config, dlerror());
        return -1;
    }
    int (*is_initialized)(void) = (int (*)(void))dlsym(python, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(python, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(python, "PyEval_SaveThread");
    void (*set_program_name)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(python, "Py_SetProgramName");
    if (!is_initialized || !initialize || !save_thread) {
        snprintf(problem, sizeof problem, "%s is not a Python 3 library", library[0] ? library : soname);
        return -1;
    }
    if (is_initialized()) return 0;
    env = getenv("PENDUBOT_FMU_PYTHON");
    if (env && *env) snprintf(executable, sizeof executable, "%s", env); else config_value(config, "executable", executable);
    if (executable[0] && set_program_name) {
        static wchar_t program[PATH_MAX];           /* must outlive the interpreter */
        if (mbstowcs(program, executable, PATH_MAX - 1) != (size_t)-1) set_program_name(program);
    }
    initialize(0);                                  /* 0: leave the host's signal handlers alone */
    save_thread();                                  /* pythonfmu takes the GIL per call */
    return 0;
}

static void release_pythonfmu(void *unused) {
    (void)unused;
    release_python_state();
}

static void load(void) {
    Dl_info self;
    if (!dladdr((void *)&load, &self) || !self.dli_fname) {
        snprintf(problem, sizeof problem, "cannot locate the FMU binary (dladdr failed)");
        return;
    }
    char dir[PATH_MAX], config[PATH_MAX + 64], target[PATH_MAX + 64];
    dirname_of(self.dli_fname, dir, sizeof dir);
    snprintf(config, sizeof config, "%s/../../resources/pendubot_python.cfg", dir);
    const char *base = strrchr(self.dli_fname, '/');
    base = base ? base + 1 : self.dli_fname;
    size_t stem = strlen(base) > 3 ? strlen(base) - 3 : strlen(base);      /* drop ".so" */
    snprintf(target, sizeof target, "%s/%.*s.pythonfmu.so", dir, (int)stem, base);
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized") && start_python(config) != 0) return;
    void *fmu = dlopen(target, RTLD_NOW | RTLD_LOCAL);
    if (!fmu) {
        snprintf(problem, sizeof problem, "cannot load pythonfmu's binary: %s", dlerror());
        return;
    }
#define RESOLVE(name)                                                                           \
    if (!(real_##name = (name##TYPE *)dlsym(fmu, #name))) {                                    \
        snprintf(problem, sizeof problem, "%s has no %s", target, #name);                      \
        return;                                                                                 \
    }
    FMI_FUNCTIONS(RESOLVE)
    release_python_state = (void (*)(void))dlsym(fmu, "finalizePythonInterpreter");
    if (release_python_state) __cxa_atexit(release_pythonfmu, NULL, &__dso_handle);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* What the host gets as fmi2Component: pythonfmu's instance and the host's callbacks. */
typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions ours;
    fmi2Boolean logging;
} Instance;

#define REAL(c) (((Instance *)(c))->real)

/* pythonfmu drops every message, errors included, when logging is off; it runs with logging on and
 * this logger passes on every message that is not fmi2OK, and fmi2OK ones when the host asked for them. */
static void filter_log(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                       fmi2String category, fmi2String message, ...) {
    Instance *inst = env;
    if (!inst->host.logger || (status == fmi2OK && !inst->logging)) return;
    char text[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    inst->host.logger(inst->host.componentEnvironment, instanceName, status, category, "%s", text);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    pthread_once(&once, load);
    if (problem[0]) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", problem);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    if (functions) inst->host = *functions;
    inst->ours = inst->host;
    inst->ours.logger = filter_log;
    inst->ours.componentEnvironment = inst;
    inst->logging = loggingOn;
    inst->real = real_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &inst->ours, visible,
                                      fmi2True);
    if (!inst->real) {
        free(inst);
        return NULL;
    }
    return inst;
}

/* Every other function is called with a component from fmi2Instantiate: the binary is loaded. */
void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    real_fmi2FreeInstance(REAL(c));
    free(c);
}
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    ((Instance *)c)->logging = on;                  /* pythonfmu keeps logging on; the shim filters */
    return real_fmi2SetDebugLogging(REAL(c), fmi2True, n, categories);
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    return real_fmi2SetupExperiment(REAL(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return real_fmi2EnterInitializationMode(REAL(c)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return real_fmi2ExitInitializationMode(REAL(c)); }
fmi2Status fmi2Terminate(fmi2Component c) { return real_fmi2Terminate(REAL(c)); }
fmi2Status fmi2Reset(fmi2Component c) { return real_fmi2Reset(REAL(c)); }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    return real_fmi2GetReal(REAL(c), vr, n, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    return real_fmi2GetInteger(REAL(c), vr, n, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    return real_fmi2GetBoolean(REAL(c), vr, n, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    return real_fmi2GetString(REAL(c), vr, n, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    return real_fmi2SetReal(REAL(c), vr, n, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    return real_fmi2SetInteger(REAL(c), vr, n, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    return real_fmi2SetBoolean(REAL(c), vr, n, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    return real_fmi2SetString(REAL(c), vr, n, value);
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { return real_fmi2GetFMUstate(REAL(c), state); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { return real_fmi2SetFMUstate(REAL(c), state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { return real_fmi2FreeFMUstate(REAL(c), state); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    return real_fmi2SerializedFMUstateSize(REAL(c), state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return real_fmi2SerializeFMUstate(REAL(c), state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    return real_fmi2DeSerializeFMUstate(REAL(c), bytes, size, state);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    return real_fmi2GetDirectionalDerivative(REAL(c), unknown, nUnknown, known, nKnown, dvKnown, dvUnknown);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return real_fmi2SetRealInputDerivatives(REAL(c), vr, n, order, value);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return real_fmi2GetRealOutputDerivatives(REAL(c), vr, n, order, value);
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    return real_fmi2DoStep(REAL(c), t, h, noSetFMUStatePriorToCurrentPoint);
}
fmi2Status fmi2CancelStep(fmi2Component c) { return real_fmi2CancelStep(REAL(c)); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    return real_fmi2GetStatus(REAL(c), s, value);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    return real_fmi2GetRealStatus(REAL(c), s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    return real_fmi2GetIntegerStatus(REAL(c), s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    return real_fmi2GetBooleanStatus(REAL(c), s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    return real_fmi2GetStringStatus(REAL(c), s, value);
}
