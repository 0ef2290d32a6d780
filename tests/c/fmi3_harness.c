/*
 * A portable FMI 3.0 Co-Simulation importer for tests: loads an FMU's
 * shared library (dlopen, or LoadLibrary on Windows), runs one experiment the
 * way a PLC-coupled master does and prints what it saw, so that the same run
 * can be compared across platforms (x86_64-linux, aarch64-linux under qemu,
 * x86_64-windows under wine) and checked under valgrind.
 *
 *   fmi3_harness LIBRARY TOKEN [option]...
 *     --stop T --step H --tolerance TOL   experiment (defaults 5, 0.01, none)
 *     --early-return --event-mode         earlyReturnAllowed, eventModeUsed
 *     --set K:VR=X                        start value before initialization
 *     --input-at T K:VR=X                 input set at communication point T
 *                                         (in Event Mode with --event-mode)
 *     --output NAME=K:VR                  printed at each early return and at the end
 *     --cycles N                          repeat the life cycle N times
 *     --misuse                            also run the error paths that a
 *                                         careful FMU refuses with fmi3Error
 *     --model-exchange                    instantiate for Model Exchange and
 *                                         integrate here: classical RK4 with
 *                                         steps of 5e-4 s, events located by
 *                                         bisection to 1e-12 s
 *   K is f64, i32, i64 (also enumerations) or bool. The caller takes value
 *   references and types from the model description; nothing here knows a
 *   model.
 *
 * Output lines: "early_return T", "event T", "final NAME VALUE" (%.17g), and
 * "harness: ok" or "harness: FAILED". Exit status 0 only if every call
 * answered as expected.
 *
 * The FMI 3.0 types are declared here (fmi3PlatformTypes.h,
 * fmi3FunctionTypes.h of the standard), so no header is needed. FMI 3.0's
 * logMessage callback takes a finished string (no variadic arguments), so
 * the logger works the same on every platform's calling convention.
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library_t;
static library_t open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library_t lib, const char *name) { return (void *)(uintptr_t)GetProcAddress(lib, name); }
static void close_library(library_t lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *library_t;
static library_t open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library_t lib, const char *name) { return dlsym(lib, name); }
static void close_library(library_t lib) { dlclose(lib); }
#endif

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef int64_t fmi3Int64;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef uint8_t fmi3Byte;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;

typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean *, fmi3Float64 *);

static struct {
    fmi3Instance (*InstantiateCoSimulation)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                            fmi3Boolean, fmi3Boolean, const fmi3ValueReference[], size_t,
                                            fmi3InstanceEnvironment, fmi3LogMessageCallback,
                                            fmi3IntermediateUpdateCallback);
    void (*FreeInstance)(fmi3Instance);
    fmi3Status (*EnterInitializationMode)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean,
                                          fmi3Float64);
    fmi3Status (*ExitInitializationMode)(fmi3Instance);
    fmi3Status (*EnterEventMode)(fmi3Instance);
    fmi3Status (*EnterStepMode)(fmi3Instance);
    fmi3Status (*UpdateDiscreteStates)(fmi3Instance, fmi3Boolean *, fmi3Boolean *, fmi3Boolean *, fmi3Boolean *,
                                       fmi3Boolean *, fmi3Float64 *);
    fmi3Status (*DoStep)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *, fmi3Boolean *,
                         fmi3Boolean *, fmi3Float64 *);
    fmi3Status (*Terminate)(fmi3Instance);
    fmi3Status (*Reset)(fmi3Instance);
    fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Float64[], size_t);
    fmi3Status (*GetInt32)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Int32[], size_t);
    fmi3Status (*GetInt64)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Int64[], size_t);
    fmi3Status (*GetBoolean)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Boolean[], size_t);
    fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Float64[], size_t);
    fmi3Status (*SetInt32)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Int32[], size_t);
    fmi3Status (*SetInt64)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Int64[], size_t);
    fmi3Status (*SetBoolean)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Boolean[], size_t);
    fmi3Status (*GetFMUState)(fmi3Instance, fmi3FMUState *);
    fmi3Status (*SetFMUState)(fmi3Instance, fmi3FMUState);
    fmi3Status (*FreeFMUState)(fmi3Instance, fmi3FMUState *);
    fmi3Status (*SerializedFMUStateSize)(fmi3Instance, fmi3FMUState, size_t *);
    fmi3Status (*SerializeFMUState)(fmi3Instance, fmi3FMUState, fmi3Byte[], size_t);
    fmi3Status (*DeserializeFMUState)(fmi3Instance, const fmi3Byte[], size_t, fmi3FMUState *);
    /* Model Exchange (looked up only with --model-exchange) */
    fmi3Instance (*InstantiateModelExchange)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                             fmi3InstanceEnvironment, fmi3LogMessageCallback);
    fmi3Status (*EnterContinuousTimeMode)(fmi3Instance);
    fmi3Status (*CompletedIntegratorStep)(fmi3Instance, fmi3Boolean, fmi3Boolean *, fmi3Boolean *);
    fmi3Status (*SetTime)(fmi3Instance, fmi3Float64);
    fmi3Status (*SetContinuousStates)(fmi3Instance, const fmi3Float64[], size_t);
    fmi3Status (*GetContinuousStateDerivatives)(fmi3Instance, fmi3Float64[], size_t);
    fmi3Status (*GetEventIndicators)(fmi3Instance, fmi3Float64[], size_t);
    fmi3Status (*GetContinuousStates)(fmi3Instance, fmi3Float64[], size_t);
    fmi3Status (*GetNumberOfEventIndicators)(fmi3Instance, size_t *);
    fmi3Status (*GetNumberOfContinuousStates)(fmi3Instance, size_t *);
} fmi;

static int failures = 0;
static long messages = 0, error_messages = 0;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    messages++;
    if (status >= fmi3Error) error_messages++;
    if (getenv("FMI3_HARNESS_VERBOSE"))
        fprintf(stderr, "[%d] %s: %s\n", (int)status, category ? category : "(null)", message ? message : "(null)");
}

static void expect(fmi3Status got, fmi3Status want, const char *what) {
    if (got != want) {
        fprintf(stderr, "harness: %s returned %d, expected %d\n", what, (int)got, (int)want);
        failures++;
    }
}

#define OK(call) expect((call), fmi3OK, #call)

/* A typed value of one variable: "K:VR=X" or, for outputs, "K:VR". */
typedef enum { KIND_F64, KIND_I32, KIND_I64, KIND_BOOL } kind_t;
typedef struct {
    const char *name;
    kind_t kind;
    fmi3ValueReference vr;
    double value;
    double at; /* --input-at time; -1 for start values */
} item_t;

static int parse_item(const char *s, item_t *it) {
    const char *colon = strchr(s, ':');
    if (!colon) return 0;
    size_t n = (size_t)(colon - s);
    if (n == 3 && !strncmp(s, "f64", 3)) it->kind = KIND_F64;
    else if (n == 3 && !strncmp(s, "i32", 3)) it->kind = KIND_I32;
    else if (n == 3 && !strncmp(s, "i64", 3)) it->kind = KIND_I64;
    else if (n == 4 && !strncmp(s, "bool", 4)) it->kind = KIND_BOOL;
    else return 0;
    char *end;
    it->vr = (fmi3ValueReference)strtoul(colon + 1, &end, 10);
    it->value = 0;
    if (*end == '=') {
        const char *x = end + 1;
        if (!strcmp(x, "true")) it->value = 1;
        else if (!strcmp(x, "false")) it->value = 0;
        else it->value = strtod(x, NULL);
    }
    return 1;
}

static fmi3Status set_item(fmi3Instance c, const item_t *it) {
    switch (it->kind) {
    case KIND_F64: { fmi3Float64 v = it->value; return fmi.SetFloat64(c, &it->vr, 1, &v, 1); }
    case KIND_I32: { fmi3Int32 v = (fmi3Int32)it->value; return fmi.SetInt32(c, &it->vr, 1, &v, 1); }
    case KIND_I64: { fmi3Int64 v = (fmi3Int64)it->value; return fmi.SetInt64(c, &it->vr, 1, &v, 1); }
    default: { fmi3Boolean v = it->value != 0; return fmi.SetBoolean(c, &it->vr, 1, &v, 1); }
    }
}

static double get_item(fmi3Instance c, const item_t *it) {
    switch (it->kind) {
    case KIND_F64: { fmi3Float64 v = NAN; OK(fmi.GetFloat64(c, &it->vr, 1, &v, 1)); return v; }
    case KIND_I32: { fmi3Int32 v = 0; OK(fmi.GetInt32(c, &it->vr, 1, &v, 1)); return v; }
    case KIND_I64: { fmi3Int64 v = 0; OK(fmi.GetInt64(c, &it->vr, 1, &v, 1)); return (double)v; }
    default: { fmi3Boolean v = false; OK(fmi.GetBoolean(c, &it->vr, 1, &v, 1)); return v ? 1 : 0; }
    }
}

#define MAX_ITEMS 64
static struct {
    const char *token;
    double stop, step, tolerance;
    bool tolerance_defined, early_return, event_mode, misuse, model_exchange;
    long cycles;
    item_t starts[MAX_ITEMS], inputs[MAX_ITEMS], outputs[MAX_ITEMS];
    int n_starts, n_inputs, n_outputs;
} run = {.stop = 5.0, .step = 0.01, .cycles = 1};

static void print_outputs(fmi3Instance c, const char *prefix, bool printing) {
    for (int i = 0; i < run.n_outputs; i++) {
        double v = get_item(c, &run.outputs[i]);
        if (printing) printf("%s %s %.17g\n", prefix, run.outputs[i].name, v);
    }
}

static void update_discrete_states(fmi3Instance c) {
    fmi3Boolean again = true, terminate = false, nominals = false, values = false, next_defined = false;
    fmi3Float64 next = 0;
    for (int i = 0; again && i < 100; i++)
        OK(fmi.UpdateDiscreteStates(c, &again, &terminate, &nominals, &values, &next_defined, &next));
    if (again || terminate) {
        fprintf(stderr, "harness: fmi3UpdateDiscreteStates: update %d, terminate %d\n", again, terminate);
        failures++;
    }
}

/* Inputs due at communication point t (each applied once). */
static void apply_inputs(fmi3Instance c, double t, bool *applied) {
    bool due = false;
    for (int i = 0; i < run.n_inputs; i++)
        if (!applied[i] && fabs(run.inputs[i].at - t) <= 1e-9 * fmax(1.0, fabs(t))) due = true;
    if (!due) return;
    if (run.event_mode) OK(fmi.EnterEventMode(c));
    for (int i = 0; i < run.n_inputs; i++)
        if (!applied[i] && fabs(run.inputs[i].at - t) <= 1e-9 * fmax(1.0, fabs(t))) {
            OK(set_item(c, &run.inputs[i]));
            applied[i] = true;
        }
    if (run.event_mode) {
        update_discrete_states(c);
        OK(fmi.EnterStepMode(c));
    }
}

/* The error paths of a careful FMU: refused with fmi3Error (and a message). */
static void misuse_before_initialization(fmi3Instance c) {
    fmi3Boolean ev, term, early;
    fmi3Float64 last;
    long before = error_messages;
    expect(fmi.DoStep(c, 0.0, run.step, true, &ev, &term, &early, &last), fmi3Error, "fmi3DoStep in Instantiated");
    expect(fmi.EnterStepMode(c), fmi3Error, "fmi3EnterStepMode in Instantiated");
    fmi3ValueReference unknown = 0x7fffffff;
    fmi3Float64 x = 1.0;
    expect(fmi.SetFloat64(c, &unknown, 1, &x, 1), fmi3Error, "fmi3SetFloat64 of an unknown value reference");
    if (error_messages == before) {
        fprintf(stderr, "harness: refused calls wrote no error message\n");
        failures++;
    }
    OK(fmi.Reset(c)); /* after fmi3Error: reset (FMI 3.0, fmi3Status) */
}

static void exercise_states(fmi3Instance c, double t) {
    fmi3FMUState s = NULL, back = NULL;
    OK(fmi.GetFMUState(c, &s));
    size_t size = 0;
    OK(fmi.SerializedFMUStateSize(c, s, &size));
    fmi3Byte *bytes = malloc(size ? size : 1);
    OK(fmi.SerializeFMUState(c, s, bytes, size));
    OK(fmi.DeserializeFMUState(c, bytes, size, &back));
    OK(fmi.SetFMUState(c, back));
    OK(fmi.GetFMUState(c, &s)); /* reuses the slot */
    if (run.misuse && size > 8) {
        fmi3FMUState bad = NULL;
        bytes[size / 2] ^= 0x10;
        expect(fmi.DeserializeFMUState(c, bytes, size, &bad), fmi3Error, "fmi3DeserializeFMUState of a corrupt state");
        expect(fmi.DeserializeFMUState(c, bytes, size - 3, &bad), fmi3Error, "fmi3DeserializeFMUState truncated");
        OK(fmi.SetFMUState(c, back)); /* after fmi3Error: restore a state */
    }
    free(bytes);
    OK(fmi.FreeFMUState(c, &s));
    OK(fmi.FreeFMUState(c, &back));
    if (s || back) {
        fprintf(stderr, "harness: fmi3FreeFMUState did not set the state to NULL at t = %g\n", t);
        failures++;
    }
}

static void life_cycle(const char *instance_name, bool printing) {
    if (run.misuse) {
        fmi3Instance wrong = fmi.InstantiateCoSimulation(instance_name, "{not-the-token}", NULL, false, true,
                                                         run.event_mode, run.early_return, NULL, 0, NULL,
                                                         log_message, NULL);
        if (wrong) {
            fprintf(stderr, "harness: a wrong instantiationToken was accepted\n");
            failures++;
            fmi.FreeInstance(wrong);
        }
    }
    fmi3Instance c = fmi.InstantiateCoSimulation(instance_name, run.token, NULL, false, true, run.event_mode,
                                                 run.early_return, NULL, 0, NULL, log_message, NULL);
    if (!c) {
        fprintf(stderr, "harness: fmi3InstantiateCoSimulation failed\n");
        failures++;
        return;
    }
    if (run.misuse) misuse_before_initialization(c);
    for (int i = 0; i < run.n_starts; i++) OK(set_item(c, &run.starts[i]));
    OK(fmi.EnterInitializationMode(c, run.tolerance_defined, run.tolerance, 0.0, true, run.stop));
    OK(fmi.ExitInitializationMode(c));
    if (run.event_mode) {
        update_discrete_states(c);
        OK(fmi.EnterStepMode(c));
    }
    bool applied[MAX_ITEMS] = {false};
    double t = 0.0;
    long n = lround(run.stop / run.step), returns = 0;
    for (long i = 1; i <= n && failures == 0; i++) {
        double target = (double)i * run.step;
        for (;;) {
            apply_inputs(c, t, applied);
            fmi3Boolean event = false, terminate = false, early = false;
            fmi3Float64 last = t;
            OK(fmi.DoStep(c, t, target - t, true, &event, &terminate, &early, &last));
            if (terminate) {
                fprintf(stderr, "harness: terminateSimulation at t = %.17g\n", last);
                failures++;
                break;
            }
            if (early && (!run.early_return || !(last >= t && last < target))) {
                fprintf(stderr, "harness: bad early return to %.17g in [%.17g, %.17g)\n", last, t, target);
                failures++;
                break;
            }
            if (event) {
                if (!run.event_mode) {
                    fprintf(stderr, "harness: eventHandlingNeeded without eventModeUsed\n");
                    failures++;
                    break;
                }
                if (printing) printf("event %.17g\n", early ? last : target);
                OK(fmi.EnterEventMode(c));
                update_discrete_states(c);
                OK(fmi.EnterStepMode(c));
            }
            if (!early) {
                t = target;
                break;
            }
            t = last;
            if (printing) printf("early_return %.17g\n", t);
            print_outputs(c, "at_return", printing);
            if (++returns > 10000) {
                fprintf(stderr, "harness: early returns do not end\n");
                failures++;
                break;
            }
        }
        if (i == n / 2) exercise_states(c, t);
    }
    print_outputs(c, "final", printing);
    OK(fmi.Terminate(c));
    OK(fmi.Reset(c));
    fmi.FreeInstance(c);
}


/* ---- Model Exchange: the importer integrates ------------------------------ */

enum { ME_MAX = 16 };
static size_t nx, nz;

static void me_rhs(fmi3Instance c, double t, const double *x, double *dx) {
    OK(fmi.SetTime(c, t));
    OK(fmi.SetContinuousStates(c, x, nx));
    OK(fmi.GetContinuousStateDerivatives(c, dx, nx));
}

static void me_rk4(fmi3Instance c, double t, const double *x, double h, double *out) {
    double k1[ME_MAX], k2[ME_MAX], k3[ME_MAX], k4[ME_MAX], y[ME_MAX];
    me_rhs(c, t, x, k1);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k1[i];
    me_rhs(c, t + 0.5 * h, y, k2);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k2[i];
    me_rhs(c, t + 0.5 * h, y, k3);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + h * k3[i];
    me_rhs(c, t + h, y, k4);
    for (size_t i = 0; i < nx; i++) out[i] = x[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
}

static bool me_crossed(fmi3Instance c, double t, const double *x, const double *z0) {
    double z[ME_MAX];
    OK(fmi.SetTime(c, t));
    OK(fmi.SetContinuousStates(c, x, nx));
    OK(fmi.GetEventIndicators(c, z, nz));
    for (size_t i = 0; i < nz; i++)
        if ((z0[i] > 0) != (z[i] > 0)) return true;
    return false;
}

static void me_life_cycle(const char *instance_name, bool printing) {
    fmi3Instance c = fmi.InstantiateModelExchange(instance_name, run.token, NULL, false, true, NULL, log_message);
    if (!c) {
        fprintf(stderr, "harness: fmi3InstantiateModelExchange failed\n");
        failures++;
        return;
    }
    for (int i = 0; i < run.n_starts; i++) OK(set_item(c, &run.starts[i]));
    OK(fmi.EnterInitializationMode(c, run.tolerance_defined, run.tolerance, 0.0, true, run.stop));
    OK(fmi.ExitInitializationMode(c));
    update_discrete_states(c);
    OK(fmi.EnterContinuousTimeMode(c));
    OK(fmi.GetNumberOfContinuousStates(c, &nx));
    OK(fmi.GetNumberOfEventIndicators(c, &nz));
    if (nx > ME_MAX || nz > ME_MAX) {
        fprintf(stderr, "harness: %zu states, %zu event indicators: more than %d\n", nx, nz, ME_MAX);
        failures++;
        fmi.FreeInstance(c);
        return;
    }
    double x[ME_MAX], x1[ME_MAX], z0[ME_MAX], t = 0.0, h = 5e-4;
    bool applied[MAX_ITEMS] = {false};
    OK(fmi.GetContinuousStates(c, x, nx));
    OK(fmi.GetEventIndicators(c, z0, nz));
    long n = lround(run.stop / h);
    for (long i = 0; i < n && failures == 0;) {
        double end = (double)(i + 1) * h;
        me_rk4(c, t, x, end - t, x1);
        if (!me_crossed(c, end, x1, z0)) {
            memcpy(x, x1, sizeof x);
            t = end;
            i++;
            fmi3Boolean enter = false, stop = false;
            OK(fmi.CompletedIntegratorStep(c, true, &enter, &stop));
            /* Inputs due at a grid point: set in Event Mode, as discrete inputs must be. */
            bool due = false;
            for (int k = 0; k < run.n_inputs; k++) due |= !applied[k] && run.inputs[k].at <= t + 1e-12;
            if (due) {
                OK(fmi.EnterEventMode(c));
                apply_inputs(c, t, applied);
                update_discrete_states(c);
                OK(fmi.EnterContinuousTimeMode(c));
                OK(fmi.GetContinuousStates(c, x, nx));
                OK(fmi.GetEventIndicators(c, z0, nz));
            }
            continue;
        }
        double lo = 0.0, hi = end - t;
        while (hi - lo > 1e-12) {
            double mid = 0.5 * (lo + hi);
            me_rk4(c, t, x, mid, x1);
            if (me_crossed(c, t + mid, x1, z0)) hi = mid; else lo = mid;
        }
        me_rk4(c, t, x, hi, x1);
        t += hi;
        OK(fmi.SetTime(c, t));
        OK(fmi.SetContinuousStates(c, x1, nx));
        if (printing) printf("event %.17g\n", t);
        OK(fmi.EnterEventMode(c));
        update_discrete_states(c);
        OK(fmi.EnterContinuousTimeMode(c));
        exercise_states(c, t); /* a Model Exchange state: got, serialized, restored */
        OK(fmi.GetContinuousStates(c, x, nx));
        OK(fmi.GetEventIndicators(c, z0, nz));
    }
    OK(fmi.SetTime(c, t));
    OK(fmi.SetContinuousStates(c, x, nx));
    print_outputs(c, "final", printing);
    OK(fmi.Terminate(c));
    OK(fmi.Reset(c));
    fmi.FreeInstance(c);
}

static int usage(void) {
    fprintf(stderr, "usage: fmi3_harness LIBRARY TOKEN [--stop T] [--step H] [--tolerance TOL] [--early-return]\n"
                    "       [--event-mode] [--set K:VR=X]... [--input-at T K:VR=X]... [--output NAME=K:VR]...\n"
                    "       [--cycles N] [--misuse] [--model-exchange]\n");
    return 2;
}

int main(int argc, char **argv) {
    if (argc < 3) return usage();
    run.token = argv[2];
    for (int i = 3; i < argc; i++) {
        const char *a = argv[i];
        bool more = i + 1 < argc;
        if (!strcmp(a, "--stop") && more) run.stop = strtod(argv[++i], NULL);
        else if (!strcmp(a, "--step") && more) run.step = strtod(argv[++i], NULL);
        else if (!strcmp(a, "--tolerance") && more) {
            run.tolerance = strtod(argv[++i], NULL);
            run.tolerance_defined = true;
        } else if (!strcmp(a, "--early-return")) run.early_return = true;
        else if (!strcmp(a, "--event-mode")) run.event_mode = true;
        else if (!strcmp(a, "--misuse")) run.misuse = true;
        else if (!strcmp(a, "--model-exchange")) run.model_exchange = true;
        else if (!strcmp(a, "--cycles") && more) run.cycles = strtol(argv[++i], NULL, 10);
        else if (!strcmp(a, "--set") && more && run.n_starts < MAX_ITEMS) {
            item_t *it = &run.starts[run.n_starts++];
            if (!parse_item(argv[++i], it)) return usage();
            it->at = -1;
        } else if (!strcmp(a, "--input-at") && i + 2 < argc && run.n_inputs < MAX_ITEMS) {
            item_t *it = &run.inputs[run.n_inputs++];
            it->at = strtod(argv[++i], NULL);
            if (!parse_item(argv[++i], it)) return usage();
        } else if (!strcmp(a, "--output") && more && run.n_outputs < MAX_ITEMS) {
            char *spec = argv[++i], *eq = strchr(spec, '=');
            if (!eq) return usage();
            *eq = '\0';
            item_t *it = &run.outputs[run.n_outputs++];
            it->name = spec;
            if (!parse_item(eq + 1, it)) return usage();
        } else return usage();
    }
    library_t lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "harness: cannot load %s\n", argv[1]);
        return 1;
    }
    struct { const char *name; void **slot; } table[] = {
#define SYM(f) {"fmi3" #f, (void **)&fmi.f}
        SYM(InstantiateCoSimulation), SYM(FreeInstance), SYM(EnterInitializationMode), SYM(ExitInitializationMode),
        SYM(EnterEventMode), SYM(EnterStepMode), SYM(UpdateDiscreteStates), SYM(DoStep), SYM(Terminate),
        SYM(Reset), SYM(GetFloat64), SYM(GetInt32), SYM(GetInt64), SYM(GetBoolean), SYM(SetFloat64),
        SYM(SetInt32), SYM(SetInt64), SYM(SetBoolean), SYM(GetFMUState), SYM(SetFMUState), SYM(FreeFMUState),
        SYM(SerializedFMUStateSize), SYM(SerializeFMUState), SYM(DeserializeFMUState),
#undef SYM
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = symbol(lib, table[i].name);
        if (!*table[i].slot) {
            fprintf(stderr, "harness: %s is not exported\n", table[i].name);
            return 1;
        }
    }
    if (run.model_exchange) {
        struct { const char *name; void **slot; } me_table[] = {
#define SYM(f) {"fmi3" #f, (void **)&fmi.f}
            SYM(InstantiateModelExchange), SYM(EnterContinuousTimeMode), SYM(CompletedIntegratorStep), SYM(SetTime),
            SYM(SetContinuousStates), SYM(GetContinuousStateDerivatives), SYM(GetEventIndicators),
            SYM(GetContinuousStates), SYM(GetNumberOfEventIndicators), SYM(GetNumberOfContinuousStates),
#undef SYM
        };
        for (size_t i = 0; i < sizeof me_table / sizeof me_table[0]; i++) {
            *me_table[i].slot = symbol(lib, me_table[i].name);
            if (!*me_table[i].slot) {
                fprintf(stderr, "harness: %s is not exported\n", me_table[i].name);
                return 1;
            }
        }
    }
    for (long cycle = 0; cycle < run.cycles && failures == 0; cycle++) {
        const char *name = cycle % 2 ? "fmi3harness-b" : "fmi3harness-a";
        if (run.model_exchange) me_life_cycle(name, cycle == run.cycles - 1);
        else life_cycle(name, cycle == run.cycles - 1);
    }
    close_library(lib);
    printf("harness: %s (%ld messages, %ld errors logged)\n", failures ? "FAILED" : "ok", messages, error_messages);
    return failures ? 1 : 0;
}
