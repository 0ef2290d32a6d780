/*
 * Leak and invalid-access harness for MovableBridgePowertrain.fmu (issue 5,
 * item 6). Run under valgrind by scripts/leak_check.sh:
 *
 *   leak_harness <binary.so> <modelDescription.xml> [cycles]
 *
 * dlopens the FMU's shared library as an importer does and runs `cycles`
 * complete life cycles, each with the good paths (instantiate, set-up,
 * initialization, steps, inputs, outputs, FMU states got, set, reused,
 * serialized, deserialized, freed, terminate, reset) and the error paths
 * whose messages and refusals allocate (invalid parameters, wrong state,
 * unknown value references, NULL arguments, corrupt serialized states,
 * a wrong GUID, bad step sizes). The FMI types are declared here (FMI 2.0
 * fmi2TypesPlatform.h / fmi2FunctionTypes.h), so no header is needed.
 *
 * Exit status: 0 if every call answered as expected, 1 otherwise (valgrind's
 * --error-exitcode reports leaks and invalid accesses on top of that).
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
static void (*FreeInstance)(fmi2Component);
static fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
static fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
static fmi2Status (*EnterInitializationMode)(fmi2Component);
static fmi2Status (*ExitInitializationMode)(fmi2Component);
static fmi2Status (*Terminate)(fmi2Component);
static fmi2Status (*Reset)(fmi2Component);
static fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
static fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
static fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
static fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
static fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
static fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
static fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate *);
static fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
static fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate *);
static fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
static fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
static fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
static fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
static fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
static fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);

/* ------------------------------------------------------------------------- */

static int failures = 0;
static long messages = 0;
static int verbose = 0;

#define EXPECT(call, want)                                                                          \
    do {                                                                                            \
        int got_ = (int)(call);                                                                     \
        if (got_ != (int)(want)) {                                                                  \
            fprintf(stderr, "%s:%d: %s returned %d, expected %d\n", __FILE__, __LINE__, #call, got_, \
                    (int)(want));                                                                   \
            failures++;                                                                             \
        }                                                                                           \
    } while (0)

/* A real logger: a variadic function that formats its message. */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    messages++;
    (*(long *)env)++;
    if (verbose) fprintf(stderr, "[%s|%d|%s] %s\n", name ? name : "?", status, category ? category : "?", buf);
}

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "missing symbol %s: %s\n", name, dlerror());
        exit(2);
    }
    return p;
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        exit(2);
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = malloc((size_t)n + 1);
    if (!s || fread(s, 1, (size_t)n, f) != (size_t)n) exit(2);
    s[n] = 0;
    fclose(f);
    return s;
}

/* The value of attribute `attr` in the element that starts at `at`. */
static int attribute(const char *at, const char *attr, char *out, size_t size) {
    char key[64];
    snprintf(key, sizeof key, " %s=\"", attr);
    const char *end = strchr(at, '>');
    const char *p = strstr(at, key);
    if (!p || (end && p > end)) return 0;
    p += strlen(key);
    const char *q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) return 0;
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = 0;
    return 1;
}

static const char *xml;

static fmi2ValueReference vr(const char *name) {
    char key[128];
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s\"", name);
    const char *at = strstr(xml, key);
    char v[32];
    if (!at || !attribute(at, "valueReference", v, sizeof v)) {
        fprintf(stderr, "no variable %s in the model description\n", name);
        exit(2);
    }
    return (fmi2ValueReference)strtoul(v, NULL, 10);
}

static uint64_t rng = 0x9e3779b97f4a7c15ull;
static uint64_t next_random(void) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

/* ------------------------------------------------------------------------- */

static char guid[128];
static fmi2ValueReference VR_K, VR_J1, VR_LOAD_CASE, VR_DRIVE, VR_PRELOADED, VR_LOAD, VR_DRIVE_TORQUE, VR_ESTOP,
    VR_SPRING, VR_PEAK, VR_BRAKE_HELD, VR_OMEGA;

/* FMU states: got, set, reused, serialized, deserialized (good and corrupt), freed. */
static void exercise_states(fmi2Component c, int cycle) {
    fmi2FMUstate s = NULL, copy = NULL, bad = NULL;
    size_t size = 0;
    EXPECT(GetFMUstate(c, &s), fmi2OK);
    EXPECT(GetFMUstate(c, &s), fmi2OK); /* reused in place */
    EXPECT(SerializedFMUstateSize(c, s, &size), fmi2OK);
    fmi2Byte *bytes = malloc(size + 64);
    EXPECT(SerializeFMUstate(c, s, bytes, size - 1), fmi2Error); /* too small */
    EXPECT(SerializeFMUstate(c, s, bytes, size), fmi2OK);
    EXPECT(DeSerializeFMUstate(c, bytes, size, &copy), fmi2OK);
    EXPECT(SetFMUstate(c, copy), fmi2OK);
    /* Corruptions: each refused, nothing handed out. */
    for (int i = 0; i < 8; i++) {
        fmi2Byte *b = malloc(size);
        memcpy(b, bytes, size);
        b[next_random() % size] ^= (fmi2Byte)(1 + next_random() % 255);
        EXPECT(DeSerializeFMUstate(c, b, size, &bad), fmi2Error);
        EXPECT(DeSerializeFMUstate(c, b, (size_t)(next_random() % size), &bad), fmi2Error); /* truncated */
        free(b);
    }
    fmi2Byte noise[97];
    for (size_t i = 0; i < sizeof noise; i++) noise[i] = (fmi2Byte)next_random();
    EXPECT(DeSerializeFMUstate(c, noise, sizeof noise, &bad), fmi2Error);
    EXPECT(DeSerializeFMUstate(c, bytes, 0, &bad), fmi2Error);
    EXPECT(DeSerializeFMUstate(c, NULL, 0, &bad), fmi2Error);
    EXPECT(DeSerializeFMUstate(c, NULL, size, &bad), fmi2Error);
    EXPECT(DeSerializeFMUstate(c, bytes, (size_t)-1, &bad), fmi2Error);
    /* A size far beyond the buffer: the header's length disagrees, so only
       the header is read (valgrind would see any read past the buffer). */
    EXPECT(DeSerializeFMUstate(c, bytes, (size_t)1 << 40, &bad), fmi2Error);
    EXPECT(DeSerializeFMUstate(c, bytes, size, NULL), fmi2Error);
    if (bad) {
        fprintf(stderr, "a refused state was handed out\n");
        failures++;
    }
    free(bytes);
    EXPECT(FreeFMUstate(c, &copy), fmi2OK);
    if (cycle % 3 == 0) EXPECT(SetFMUstate(c, s), fmi2OK);
    EXPECT(FreeFMUstate(c, &s), fmi2OK);
    EXPECT(FreeFMUstate(c, &s), fmi2OK); /* NULL: fine */
}

static void cycle_once(int cycle) {
    long log_count = 0;
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, &log_count};
    char name[32];
    snprintf(name, sizeof name, "leak%d", cycle);

    /* Refused instantiations: nothing may be left behind. */
    if (Instantiate(name, fmi2CoSimulation, "{wrong-guid}", NULL, &cb, 0, 0)) failures++;
    if (Instantiate(name, fmi2ModelExchange, guid, NULL, &cb, 0, 0)) failures++;
    if (Instantiate(name, fmi2CoSimulation, guid, NULL, NULL, 0, 0)) failures++;
    if (Instantiate("", fmi2CoSimulation, guid, NULL, &cb, 0, 0)) failures++;

    fmi2Component c = Instantiate(name, fmi2CoSimulation, guid, NULL, &cb, 0, cycle % 2);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed in cycle %d\n", cycle);
        failures++;
        return;
    }
    const fmi2String cats[] = {"logEvents", "logStatusError"};
    EXPECT(SetDebugLogging(c, 1, 2, cats), fmi2OK);
    const fmi2String bogus[] = {"noSuchCategory"};
    EXPECT(SetDebugLogging(c, 1, 1, bogus), fmi2Error);

    /* Error paths before initialization. */
    EXPECT(DoStep(c, 0.0, 0.1, 0), fmi2Error);
    fmi2ValueReference unknown = 999999;
    fmi2Real x = 0;
    EXPECT(SetReal(c, &unknown, 1, &x), fmi2Error);
    EXPECT(SetReal(c, NULL, 1, &x), fmi2Error);
    fmi2Real nan = NAN;
    EXPECT(SetReal(c, &VR_K, 1, &nan), fmi2Error);
    fmi2Integer bad_case = 9;
    EXPECT(SetInteger(c, &VR_LOAD_CASE, 1, &bad_case), fmi2Error);

    /* Every fifth cycle: a parameter set refused at exit, then reset. */
    if (cycle % 5 == 0) {
        fmi2Real k = -1.0;
        EXPECT(SetReal(c, &VR_K, 1, &k), fmi2OK);
        EXPECT(SetupExperiment(c, 0, 0, 0, 0, 0), fmi2OK);
        EXPECT(EnterInitializationMode(c), fmi2OK);
        EXPECT(ExitInitializationMode(c), fmi2Error);
        EXPECT(Reset(c), fmi2OK);
    }

    fmi2Integer load_case = 1 + cycle % 3, drive = 1 + cycle % 4;
    fmi2Boolean preloaded = cycle % 2;
    EXPECT(SetInteger(c, &VR_LOAD_CASE, 1, &load_case), fmi2OK);
    EXPECT(SetInteger(c, &VR_DRIVE, 1, &drive), fmi2OK);
    EXPECT(SetBoolean(c, &VR_PRELOADED, 1, &preloaded), fmi2OK);
    fmi2Real torque = 12.0;
    EXPECT(SetReal(c, &VR_DRIVE_TORQUE, 1, &torque), fmi2OK);
    EXPECT(SetupExperiment(c, 1, cycle % 2 ? 1e-6 : 1e-9, 0.0, 0, 0.0), fmi2OK);
    EXPECT(EnterInitializationMode(c), fmi2OK);
    fmi2Real out[2];
    fmi2ValueReference outs[2] = {VR_SPRING, VR_OMEGA};
    EXPECT(GetReal(c, outs, 2, out), fmi2OK); /* the preview of the outputs */
    EXPECT(ExitInitializationMode(c), fmi2OK);
    EXPECT(SetReal(c, &VR_K, 1, &x), fmi2Error); /* fixed parameter after initialization */

    double t = 0.0, h = 0.01;
    for (int i = 0; i < 60; i++) {
        if (i == 20) {
            fmi2Real load = 2.0;
            EXPECT(SetReal(c, &VR_LOAD, 1, &load), fmi2OK);
            EXPECT(SetReal(c, &VR_LOAD, 1, &nan), fmi2Error);
        }
        if (i == 30) exercise_states(c, cycle);
        if (i == 40 && cycle % 2) {
            fmi2Boolean on = 1;
            EXPECT(SetBoolean(c, &VR_ESTOP, 1, &on), fmi2OK);
        }
        EXPECT(DoStep(c, t, h, 0), fmi2OK);
        t += h;
        fmi2Real peak[2];
        fmi2ValueReference vrs[2] = {VR_SPRING, VR_PEAK};
        EXPECT(GetReal(c, vrs, 2, peak), fmi2OK);
        fmi2Boolean held;
        EXPECT(GetBoolean(c, &VR_BRAKE_HELD, 1, &held), fmi2OK);
    }
    EXPECT(DoStep(c, t + 1.0, h, 0), fmi2Error); /* off the FMU's time */
    EXPECT(DoStep(c, t, -1.0, 0), fmi2Error);
    EXPECT(DoStep(c, t, 0.0, 0), fmi2Error);
    fmi2Integer wrong;
    EXPECT(GetInteger(c, &VR_SPRING, 1, &wrong), fmi2Error); /* a Real through the Integer getter */
    fmi2Real last;
    EXPECT(GetRealStatus(c, fmi2LastSuccessfulTime, &last), fmi2OK);
    if (last != t) {
        fprintf(stderr, "fmi2LastSuccessfulTime %.17g, importer's time %.17g\n", last, t);
        failures++;
    }
    fmi2Boolean terminated;
    EXPECT(GetBooleanStatus(c, fmi2Terminated, &terminated), fmi2OK);

    /* Half the cycles end with terminate and reset and a short second run. */
    if (cycle % 2 == 0) {
        EXPECT(Terminate(c), fmi2OK);
        EXPECT(Reset(c), fmi2OK);
        EXPECT(SetupExperiment(c, 0, 0, 0, 0, 0), fmi2OK);
        EXPECT(EnterInitializationMode(c), fmi2OK);
        EXPECT(ExitInitializationMode(c), fmi2OK);
        EXPECT(DoStep(c, 0.0, 0.5, 0), fmi2OK);
    }
    /* A state left unfreed at fmi2FreeInstance belongs to the importer:
       free it first, as FMI 2.0 requires. */
    fmi2FMUstate s = NULL;
    EXPECT(GetFMUstate(c, &s), fmi2OK);
    EXPECT(FreeFMUstate(c, &s), fmi2OK);
    FreeInstance(c);
    if (log_count == 0) {
        fprintf(stderr, "cycle %d: the refusals logged nothing\n", cycle);
        failures++;
    }
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s <binary.so> <modelDescription.xml> [cycles]\n", argv[0]);
        return 2;
    }
    int cycles = argc > 3 ? atoi(argv[3]) : 50;
    verbose = getenv("LEAK_HARNESS_VERBOSE") != NULL;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s: %s\n", argv[1], dlerror());
        return 2;
    }
    xml = read_file(argv[2]);
    const char *root = strstr(xml, "<fmiModelDescription");
    if (!root || !attribute(root, "guid", guid, sizeof guid)) {
        fprintf(stderr, "no guid in %s\n", argv[2]);
        return 2;
    }
    *(void **)&Instantiate = sym(lib, "fmi2Instantiate");
    *(void **)&FreeInstance = sym(lib, "fmi2FreeInstance");
    *(void **)&SetDebugLogging = sym(lib, "fmi2SetDebugLogging");
    *(void **)&SetupExperiment = sym(lib, "fmi2SetupExperiment");
    *(void **)&EnterInitializationMode = sym(lib, "fmi2EnterInitializationMode");
    *(void **)&ExitInitializationMode = sym(lib, "fmi2ExitInitializationMode");
    *(void **)&Terminate = sym(lib, "fmi2Terminate");
    *(void **)&Reset = sym(lib, "fmi2Reset");
    *(void **)&GetReal = sym(lib, "fmi2GetReal");
    *(void **)&GetInteger = sym(lib, "fmi2GetInteger");
    *(void **)&GetBoolean = sym(lib, "fmi2GetBoolean");
    *(void **)&SetReal = sym(lib, "fmi2SetReal");
    *(void **)&SetInteger = sym(lib, "fmi2SetInteger");
    *(void **)&SetBoolean = sym(lib, "fmi2SetBoolean");
    *(void **)&GetFMUstate = sym(lib, "fmi2GetFMUstate");
    *(void **)&SetFMUstate = sym(lib, "fmi2SetFMUstate");
    *(void **)&FreeFMUstate = sym(lib, "fmi2FreeFMUstate");
    *(void **)&SerializedFMUstateSize = sym(lib, "fmi2SerializedFMUstateSize");
    *(void **)&SerializeFMUstate = sym(lib, "fmi2SerializeFMUstate");
    *(void **)&DeSerializeFMUstate = sym(lib, "fmi2DeSerializeFMUstate");
    *(void **)&DoStep = sym(lib, "fmi2DoStep");
    *(void **)&GetRealStatus = sym(lib, "fmi2GetRealStatus");
    *(void **)&GetBooleanStatus = sym(lib, "fmi2GetBooleanStatus");

    VR_K = vr("k");
    VR_J1 = vr("J1");
    VR_LOAD_CASE = vr("loadCase");
    VR_DRIVE = vr("drive");
    VR_PRELOADED = vr("preloaded");
    VR_LOAD = vr("loadTorque");
    VR_DRIVE_TORQUE = vr("driveTorque");
    VR_ESTOP = vr("emergencyStop");
    VR_SPRING = vr("springTorque");
    VR_PEAK = vr("peakSpringTorque");
    VR_BRAKE_HELD = vr("brakeHeld");
    VR_OMEGA = vr("omega");

    for (int i = 0; i < cycles; i++) cycle_once(i);

    free((void *)xml);
    dlclose(lib);
    printf("leak_harness: %d cycles, %ld log messages, %d unexpected answers\n", cycles, messages, failures);
    return failures ? 1 : 0;
}
