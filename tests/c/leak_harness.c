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
 * a wrong GUID, bad step sizes), and as many Model Exchange life cycles
 * (an explicit-Euler importer with event handling, an emergency stop at an
 * event, FMU states got, set and serialized, NaN states, wrong lengths and states, NULL arguments).
 * The FMI types and the loading of the binary are in fmi2_import.h.
 *
 * Exit status: 0 if every call answered as expected, 1 otherwise (valgrind's
 * --error-exitcode reports leaks and invalid accesses on top of that).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_import.h"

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

static const char *xml;

static fmi2ValueReference vr(const char *name) { return model_vr(xml, name); }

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
    if (Instantiate(name, (fmi2Type)2, guid, NULL, &cb, 0, 0)) failures++; /* neither ME nor CS */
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


/* ---- Model Exchange ------------------------------------------------------ */

enum { NX = 4, NZ = 9 };

/* The event iteration, as an importer does it. */
static void event_iteration(fmi2Component c) {
    fmi2EventInfo info;
    int n = 0;
    do {
        EXPECT(NewDiscreteStates(c, &info), fmi2OK);
    } while (info.newDiscreteStatesNeeded && ++n < 100);
}

/* One ME life cycle: explicit Euler with sign-change detection (no
   location: the harness checks memory, not accuracy), an emergency stop at
   the first event after 1 s, the error paths of every ME function. */
static void me_cycle_once(int cycle) {
    long log_count = 0;
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, &log_count};
    char name[32];
    snprintf(name, sizeof name, "me%d", cycle);
    fmi2Component c = Instantiate(name, fmi2ModelExchange, guid, NULL, &cb, 0, cycle % 2);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate (ME) failed in cycle %d\n", cycle);
        failures++;
        return;
    }
    const fmi2String cats[] = {"logAll"};
    EXPECT(SetDebugLogging(c, 1, 1, cats), fmi2OK);
    fmi2Real x[NX], dx[NX], z[NZ], z_prev[NZ], nominal[NX];
    EXPECT(GetNominalsOfContinuousStates(c, nominal, NX), fmi2OK);
    EXPECT(GetDerivatives(c, dx, NX), fmi2Error); /* no run yet */
    fmi2Integer lc = 1 + cycle % 3, drive = 1 + cycle % 3;
    EXPECT(SetInteger(c, &VR_LOAD_CASE, 1, &lc), fmi2OK);
    EXPECT(SetInteger(c, &VR_DRIVE, 1, &drive), fmi2OK);
    fmi2Boolean preloaded = cycle % 4 != 0;
    EXPECT(SetBoolean(c, &VR_PRELOADED, 1, &preloaded), fmi2OK);
    EXPECT(SetupExperiment(c, 1, 1e-8, 0.0, 0, 0), fmi2OK);
    EXPECT(EnterInitializationMode(c), fmi2OK);
    EXPECT(ExitInitializationMode(c), fmi2OK);
    event_iteration(c);
    EXPECT(EnterContinuousTimeMode(c), fmi2OK);
    EXPECT(NewDiscreteStates(c, NULL), fmi2Error); /* wrong state and NULL */
    EXPECT(GetContinuousStates(c, x, NX), fmi2OK);
    EXPECT(GetEventIndicators(c, z_prev, NZ), fmi2OK);
    EXPECT(GetDerivatives(c, dx, 3), fmi2Error);
    EXPECT(GetDerivatives(c, NULL, NX), fmi2Error);
    EXPECT(GetEventIndicators(c, z, NZ + 1), fmi2Error);
    fmi2Real nan_x[NX] = {x[0], NAN, x[2], x[3]};
    EXPECT(SetContinuousStates(c, nan_x, NX), fmi2Error);
    EXPECT(SetTime(c, NAN), fmi2Error);
    const double h = 1e-3;
    int stopped = 0;
    for (int i = 1; i <= 2000; i++) {
        double t = i * h;
        EXPECT(GetDerivatives(c, dx, NX), fmi2OK);
        for (int k = 0; k < NX; k++) x[k] += h * dx[k];
        EXPECT(SetTime(c, t), fmi2OK);
        EXPECT(SetContinuousStates(c, x, NX), fmi2OK);
        EXPECT(GetEventIndicators(c, z, NZ), fmi2OK);
        fmi2Boolean enter = 1, terminate = 1;
        EXPECT(CompletedIntegratorStep(c, 1, &enter, &terminate), fmi2OK);
        if (enter || terminate) failures++;
        int crossed = 0;
        for (int k = 0; k < NZ; k++) crossed |= (z_prev[k] > 0) != (z[k] > 0);
        if (crossed || (t > 1.0 && !stopped)) {
            EXPECT(EnterEventMode(c), fmi2OK);
            if (t > 1.0 && !stopped) {
                fmi2Boolean on = 1;
                EXPECT(SetBoolean(c, &VR_ESTOP, 1, &on), fmi2OK);
                stopped = 1;
            }
            event_iteration(c);
            EXPECT(EnterContinuousTimeMode(c), fmi2OK);
            EXPECT(GetContinuousStates(c, x, NX), fmi2OK);
            EXPECT(GetEventIndicators(c, z, NZ), fmi2OK);
        }
        memcpy(z_prev, z, sizeof z);
        if (i == 1000) {
            fmi2FMUstate s = NULL;
            EXPECT(GetFMUstate(c, &s), fmi2OK);
            size_t size = 0;
            EXPECT(SerializedFMUstateSize(c, s, &size), fmi2OK);
            fmi2Byte *bytes = malloc(size);
            EXPECT(SerializeFMUstate(c, s, bytes, size), fmi2OK);
            fmi2FMUstate copy = NULL;
            EXPECT(DeSerializeFMUstate(c, bytes, size, &copy), fmi2OK);
            bytes[size / 2] ^= 0x10;
            EXPECT(DeSerializeFMUstate(c, bytes, size, &copy), fmi2Error); /* corrupt */
            EXPECT(SetFMUstate(c, copy), fmi2OK);
            EXPECT(SetFMUstate(c, s), fmi2OK);
            EXPECT(FreeFMUstate(c, &copy), fmi2OK);
            EXPECT(FreeFMUstate(c, &s), fmi2OK);
            free(bytes);
        }
    }
    fmi2Real peak = 0;
    EXPECT(GetReal(c, &VR_PEAK, 1, &peak), fmi2OK);
    if (!(peak > 0)) failures++;
    EXPECT(DoStep(c, 2.0, 0.1, 0), fmi2Error); /* a CS call */
    EXPECT(Terminate(c), fmi2OK);
    EXPECT(GetDerivatives(c, dx, NX), fmi2OK);
    if (cycle % 2) {
        EXPECT(Reset(c), fmi2OK);
    }
    FreeInstance(c);
    if (log_count == 0) {
        fprintf(stderr, "ME cycle %d: the refusals logged nothing\n", cycle);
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
    void *lib = fmu_library_open(argv[1]);
    fmu_load_functions(lib);
    xml = read_file(argv[2]);
    model_guid(xml, guid, sizeof guid);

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

    for (int i = 0; i < cycles; i++) {
        cycle_once(i);
        me_cycle_once(i);
    }

    free((void *)xml);
    fmu_library_close(lib);
    printf("leak_harness: %d cycles, %ld log messages, %d unexpected answers\n", cycles, messages, failures);
    return failures ? 1 : 0;
}
