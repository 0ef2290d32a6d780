/* Timing of the FMU through its exported C API, as an importer sees it
 * (issue 6, part b). Built and run by scripts/bench.sh:
 *
 *   bench_dostep load <binary.so> <guid>
 *       one dlopen + dlsym + fmi2Instantiate in this (fresh) process, in us
 *   bench_dostep runs <binary.so> <guid> <h> <n>
 *       n runs of 10 s of the default case in steps of h, for callgrind
 *   bench_dostep count <binary.so> <guid> <case> <tol> <n> [t_end]
 *       n runs of one fmi2DoStep from 0 to t_end (10 s) of a case of section
 *       E (plain, opening, squirrel, slipring, smoothed, constbrake, steep),
 *       for callgrind (scripts/bench_callgrind.sh)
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

#include "bare_dopri5.c"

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

/* One fmi2DoStep from 0 to t_end; seconds of the best of reps. The status
 * and one output (value reference out_vr) of the last run are returned. */
static double one_step(const Case *c, double tol, double t_end, int reps, int *status, fmi2ValueReference out_vr,
                       double *out) {
    double best = 1e300, spent = 0.0;
    /* A slow case (the stiff ones before issue 12: 0.6 s a run) stops after 2 s. */
    for (int r = 0; r < reps && (r < 3 || spent < 2.0); r++) {
        fmi2Component inst = start(c, tol);
        double t0 = now();
        *status = do_step(inst, 0.0, t_end, 1);
        double dt = now() - t0;
        spent += dt;
        if (dt < best) best = dt;
        get_real(inst, &out_vr, 1, out);
        free_instance(inst);
    }
    return best;
}

/* The cases of section E. Value references: loadCase 1, drive 3, J1 4,
 * brake.law 19, brake.c1 22; springTorque 204. */
static const Case plain = {"accelerating, constant (plain)", 1, {1}, {2}, 0, {0}, {0}};
static const Case events[] = {
    {"opening, slip ring", 1, {3}, {3}, 0, {0}, {0}},
    {"braking, smoothed", 1, {1}, {3}, 0, {0}, {0}},
    {"braking, constant", 2, {1, 19}, {3, 1}, 0, {0}, {0}},
};
static const Case squirrel = {"opening, squirrel cage", 1, {3}, {2}, 0, {0}, {0}};
static const Case steep = {"braking, steep: J1 = 0.0126, c1 = 600", 1, {1}, {3}, 2, {4, 22}, {0.0126, 600.0}};

/* A case of section E by its short name, for `count`. */
static const Case *case_named(const char *name) {
    const char *names[] = {"plain", "opening", "squirrel", "slipring", "smoothed", "constbrake", "steep"};
    const Case *found[] = {&plain, &cases[0], &squirrel, &events[0], &events[1], &events[2], &steep};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(name, names[i]) == 0) return found[i];
    fprintf(stderr, "bench_dostep: no case %s (plain, opening, squirrel, slipring, smoothed, constbrake, steep)\n", name);
    exit(2);
}

static int issue12(int reps) {
    /* The stiff targets' references: the default braking and opening runs. */
    const Case *braking = &events[1], *opening = &cases[0];
    int st;
    double mk;

    /* The floor: the plain case's closed form (docs/model.md §6, the damped step
     * response) decides the accuracy; the bare DOPRI5 gets the loosest
     * tolerance whose error at 10 s does not exceed ours. */
    const Plain pp = {0.175, 0.117, 2.5, 0.054, 19.11, 7.35};
    const double wn = 102.1, omega = sqrt(pp.k / pp.j1 + pp.k / pp.j2);
    const double zeta = (pp.c / pp.j1 + pp.c / pp.j2) / (2.0 * omega), e = pp.j2 / (pp.j1 + pp.j2);
    const double mk_eq = pp.m2 + e * (pp.m1 - pp.m2), a = pp.m2 - mk_eq, wd = omega * sqrt(1.0 - zeta * zeta);
    const double truth = mk_eq + exp(-zeta * omega * 10.0) * (a * cos(wd * 10.0) + zeta * omega * a / wd * sin(wd * 10.0));
    double t_plain = one_step(&plain, 1e-6, 10.0, reps, &st, 204, &mk);
    double err_ours = fabs(mk - truth);
    const double twist = 19.11 / pp.k, scale[3] = {twist, twist * omega, wn};
    double rtol_floor = 0.0, t_floor = 0.0, err_floor = 0.0;
    long steps_floor = 0;
    for (double rtol = 1e-3; rtol >= 1e-12; rtol /= 1.25) {
        long steps;
        double err = fabs(bare_dopri5(&pp, wn, 10.0, rtol, scale, &steps) - truth);
        if (err <= err_ours) {
            rtol_floor = rtol;
            err_floor = err;
            steps_floor = steps;
            break;
        }
    }
    double best = 1e300;
    for (int r = 0; r < reps; r++) {
        long steps;
        double t0 = now();
        volatile double v = bare_dopri5(&pp, wn, 10.0, rtol_floor, scale, &steps);
        (void)v;
        double dt = now() - t0;
        if (dt < best) best = dt;
    }
    t_floor = best;
    printf("Floor: bare C DOPRI5 of the plain case (3 states, PI control, no dense output, no events)\n");
    printf("  at rtol %.2e: %ld steps, |Mk(10 s) - closed form| = %.2e N.m (ours at tol 1e-6: %.2e)\n", rtol_floor,
           steps_floor, err_floor, err_ours);
    printf("%-40s %10s %8s %8s\n", "one fmi2DoStep of 10 s, best of runs", "time", "/plain", "/floor");
    printf("%-40s %10s %8s %8.2f\n", "bare DOPRI5 (floor)", "", "", 1.0);
    printf("%-40s %7.1f us %8.2f %8.2f\n", "bare DOPRI5 time", t_floor * 1e6, t_floor / t_plain, 1.0);
    printf("%-40s %7.1f us %8.2f %8.2f\n", plain.name, t_plain * 1e6, 1.0, t_plain / t_floor);
    for (size_t i = 0; i < sizeof events / sizeof events[0]; i++) {
        double t = one_step(&events[i], 1e-6, 10.0, reps, &st, 204, &mk);
        printf("%-40s %7.1f us %8.2f %8.2f\n", events[i].name, t * 1e6, t / t_plain, t / t_floor);
    }
    printf("\nStiff modes (one fmi2DoStep per run, best of %d)\n", reps);
    double t_brake = one_step(braking, 1e-6, 10.0, reps, &st, 204, &mk);
    double t_steep = one_step(&steep, 1e-5, 10.0, reps, &st, 204, &mk);
    printf("%-46s %9.1f us\n", "default braking run, 10 s, tol 1e-6", t_brake * 1e6);
    printf("%-46s %9.1f us  = %.2f x the default braking run (status %d)\n", "steep brake, 10 s, tol 1e-5", t_steep * 1e6,
           t_steep / t_brake, st);
    double t_open = one_step(opening, 1e-6, 10.0, reps, &st, 204, &mk);
    double t_long = one_step(opening, 1e-6, 1e6, reps, &st, 204, &mk);
    printf("%-46s %9.1f us\n", "opening run, 10 s, tol 1e-6", t_open * 1e6);
    printf("%-46s %9.1f us  = %.2f x the 10 s opening run (status %d: %s)\n", "opening run, 1e6 s in one step", t_long * 1e6,
           t_long / t_open, st, st == 0 ? "fmi2OK" : "not fmi2OK");
    return st == 0 ? 0 : 1;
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
    if (strcmp(argv[1], "count") == 0) {
        /* For valgrind --tool=callgrind: n one-step runs of a case (argv[4])
         * at a tolerance (argv[5]), to t_end (argv[7], 10 s). */
        if (argc < 7) {
            fprintf(stderr, "usage: %s count <binary.so> <guid> <case> <tol> <n> [t_end]\n", argv[0]);
            return 2;
        }
        const Case *c = case_named(argv[4]);
        double tol = atof(argv[5]);
        int n = atoi(argv[6]), st = 0;
        double out, t_end = argc > 7 ? atof(argv[7]) : 10.0;
        load(argv[2]);
        for (int r = 0; r < n; r++) one_step(c, tol, t_end, 1, &st, 204, &out);
        return st == 0 ? 0 : 1;
    }
    int reps = argc > 4 ? atoi(argv[4]) : 15;
    if (reps < 1) reps = 1;
    load(argv[2]);
    if (strcmp(argv[1], "issue12") == 0) return issue12(reps);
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
