/* Timing of the FMU through its exported C API, as an importer sees it
 * (issue 6, part b). Built and run by scripts/bench.sh:
 *
 *   bench_dostep load <binary.so> <guid>
 *       one dlopen + dlsym + fmi2Instantiate in this (fresh) process, in us
 *   bench_dostep runs <binary.so> <guid> <h> <n>
 *       n runs of 10 s of the default case in steps of h, for callgrind
 *   bench_dostep step <binary.so> <guid> [reps]
 *       per load case and tolerance: 10 s in fmi2DoStep calls of h = 1 ms
 *       (mean per call, median over reps; then the per-call median, p99 and
 *       max of one run, each call timed on its own) and 10 s in h = 1 s calls
 *
 * No logging in the timed part (loggingOn = fmi2False). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s %d %s] ", name ? name : "?", (int)status, category ? category : "?");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void *library;
static const char *guid;
static Instantiate instantiate;
static FreeInstance free_instance;
static SetupExperiment setup_experiment;
static Simple enter_init, exit_init;
static DoStep do_step;
static SetInteger set_integer;
static SetReal set_real;
static GetReal get_real;

static void *sym(const char *name) {
    void *p = dlsym(library, name);
    if (!p) {
        fprintf(stderr, "bench_dostep: %s not exported: %s\n", name, dlerror());
        exit(1);
    }
    return p;
}

static void load(const char *path) {
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "bench_dostep: dlopen %s: %s\n", path, dlerror());
        exit(1);
    }
    instantiate = (Instantiate)sym("fmi2Instantiate");
    free_instance = (FreeInstance)sym("fmi2FreeInstance");
    setup_experiment = (SetupExperiment)sym("fmi2SetupExperiment");
    enter_init = (Simple)sym("fmi2EnterInitializationMode");
    exit_init = (Simple)sym("fmi2ExitInitializationMode");
    do_step = (DoStep)sym("fmi2DoStep");
    set_integer = (SetInteger)sym("fmi2SetInteger");
    set_real = (SetReal)sym("fmi2SetReal");
    get_real = (GetReal)sym("fmi2GetReal");
}

static void check(fmi2Status s, const char *what) {
    if (s != fmi2OK) {
        fprintf(stderr, "bench_dostep: %s returned %d\n", what, (int)s);
        exit(1);
    }
}

/* A load case: integer parameters (value reference, value) and real ones. */
typedef struct {
    const char *name;
    int n_int;
    fmi2ValueReference int_vr[3];
    fmi2Integer int_val[3];
    int n_real;
    fmi2ValueReference real_vr[2];
    fmi2Real real_val[2];
} Case;

/* Value references of modelDescription.xml: loadCase 1, drive 3, brake.law 19,
 * brake.c1 22, brake.c2 23. */
static const Case cases[] = {
    {"opening, constant", 0, {0}, {0}, 0, {0}, {0}},
    {"opening, slip ring", 1, {3}, {3}, 0, {0}, {0}},
    {"braking, smoothed c = 1", 1, {1}, {3}, 0, {0}, {0}},
    {"braking, smoothed c = 10", 1, {1}, {3}, 2, {22, 23}, {10.0, 10.0}},
};

static fmi2Component start(const Case *c, double tol) {
    fmi2Component inst = instantiate("bench", fmi2CoSimulation, guid, "", &callbacks, 0, 0);
    if (!inst) {
        fprintf(stderr, "bench_dostep: fmi2Instantiate returned NULL\n");
        exit(1);
    }
    check(setup_experiment(inst, 1, tol, 0.0, 0, 0.0), "fmi2SetupExperiment");
    check(enter_init(inst), "fmi2EnterInitializationMode");
    if (c->n_int) check(set_integer(inst, c->int_vr, (size_t)c->n_int, c->int_val), "fmi2SetInteger");
    if (c->n_real) check(set_real(inst, c->real_vr, (size_t)c->n_real, c->real_val), "fmi2SetReal");
    check(exit_init(inst), "fmi2ExitInitializationMode");
    return inst;
}

/* 10 s in n steps of h: seconds for the whole run (setup excluded). */
static double run(const Case *c, double tol, int n, double h, double *per_call, double *peak) {
    fmi2Component inst = start(c, tol);
    double t0 = now();
    for (int i = 0; i < n; i++) {
        double t = i * h;
        double t1 = per_call ? now() : 0.0;
        check(do_step(inst, t, (i + 1) * h - t, 1), "fmi2DoStep");
        if (per_call) per_call[i] = now() - t1;
    }
    double dt = now() - t0;
    if (peak) {
        const fmi2ValueReference vr = 208; /* peakSpringTorque */
        check(get_real(inst, &vr, 1, peak), "fmi2GetReal");
    }
    free_instance(inst);
    return dt;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, (size_t)n, sizeof *v, cmp);
    return v[n / 2];
}

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: %s load|step|runs <binary.so> <guid> [reps | h n]\n", argv[0]);
        return 2;
    }
    guid = argv[3];
    if (strcmp(argv[1], "load") == 0) {
        double t0 = now();
        load(argv[2]);
        fmi2Component inst = instantiate("bench", fmi2CoSimulation, guid, "", &callbacks, 0, 0);
        double dt = now() - t0;
        if (!inst) {
            fprintf(stderr, "bench_dostep: fmi2Instantiate returned NULL\n");
            return 1;
        }
        free_instance(inst);
        printf("%.1f\n", dt * 1e6);
        return 0;
    }
    if (strcmp(argv[1], "runs") == 0) {
        /* For valgrind --tool=callgrind: n runs of 10 s of the default case at
         * tolerance 1e-6 in steps of h (argv[4], argv[5]). */
        double h = argc > 4 ? atof(argv[4]) : 1e-3;
        int n = argc > 5 ? atoi(argv[5]) : 1;
        int steps = (int)(10.0 / h + 0.5);
        load(argv[2]);
        for (int r = 0; r < n; r++) run(&cases[0], 1e-6, steps, h, NULL, NULL);
        return 0;
    }
    int reps = argc > 4 ? atoi(argv[4]) : 15;
    if (reps < 1) reps = 1;
    load(argv[2]);
    /* Cost of the clock itself, subtracted from the calls timed one by one. */
    double clk[1001], gaps[1000];
    for (int i = 0; i <= 1000; i++) clk[i] = now();
    for (int i = 0; i < 1000; i++) gaps[i] = clk[i + 1] - clk[i];
    double clock_cost = median(gaps, 1000);

    enum { N = 10000 };
    static double per_call[N];
    double *samples = malloc(sizeof(double) * (size_t)reps);
    printf("%-26s %6s | %12s %12s %10s %10s | %12s\n", "load case", "tol", "1 ms: mean", "median call", "p99 call",
           "max call", "10 s in 1 s");
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        const double tols[] = {1e-6, 1e-10};
        for (int j = 0; j < 2; j++) {
            double tol = tols[j], peak_fine, peak_coarse;
            for (int r = 0; r < reps; r++) samples[r] = run(&cases[k], tol, N, 1e-3, NULL, &peak_fine) / N;
            double mean = median(samples, reps);
            run(&cases[k], tol, N, 1e-3, per_call, NULL);
            for (int i = 0; i < N; i++) per_call[i] -= clock_cost;
            double med = median(per_call, N); /* sorts per_call */
            double p99 = per_call[N * 99 / 100], max = per_call[N - 1];
            for (int r = 0; r < reps; r++) samples[r] = run(&cases[k], tol, 10, 1.0, NULL, &peak_coarse);
            double coarse = median(samples, reps);
            if (peak_fine != peak_coarse)
                fprintf(stderr, "bench_dostep: %s: peak %.17g with h = 1 ms, %.17g with h = 1 s\n", cases[k].name,
                        peak_fine, peak_coarse);
            printf("%-26s %6.0e | %9.0f ns %9.0f ns %7.0f ns %7.1f us | %9.1f us\n", cases[k].name, tol, mean * 1e9,
                   med * 1e9, p99 * 1e9, max * 1e6, coarse * 1e6);
        }
    }
    printf("(clock_gettime costs %.0f ns, subtracted from the per-call figures; mean = 10 s / 10000 calls, median of %d runs)\n",
           clock_cost * 1e9, reps);
    free(samples);
    return 0;
}
