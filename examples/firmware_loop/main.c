/*
 * firmware_loop: a generated robot and the IFPC runtime in a plain C program, driven the way a
 * firmware drives them: one ifpc_tick per control period on a fixed-rate loop (5 ms by default).
 *
 *     firmware_loop TRACE OUT.csv [--period-ms P] [--ticks N] [--repeat R]
 *
 * TRACE is a controller input trace recorded from the MuJoCo harness (ifpc_trace.py record: the
 * reset state, the gains, and the measured theta, dtheta, base pose and the references of every
 * tick). Each period the loop takes the
 * tick's "sensor readings" from the trace, calls ifpc_tick, and writes theta_ref (what would go
 * to the joint servos) as one CSV line of OUT.csv: tick, t, status, tick_ns, theta_ref0..NJ-1
 * (%.17g, exact). A last line "# ticks=... worst_ns=... mean_ns=... overruns=..." summarises the
 * time spent in ifpc_tick (CLOCK_MONOTONIC) and the periods missed.
 * --period-ms 0 runs the ticks back to back (no waiting), for tests and timing. --repeat R runs
 * every tick R times from the same controller state (ifpc_state_t holds no pointers: a copy is a
 * snapshot) and keeps the fastest, so tick_ns is the computation's own time, without the
 * preemptions and cache misses of a shared machine; the outputs are the same (the tick is
 * deterministic).
 *
 * Build (CMakeLists.txt): the generated folder's static library, runtime/c/ifpc.c and
 * ifpc_linalg.c compiled with -DIFPC_PREFIX=<prefix> -DIFPC_PREFIX_UC=<PREFIX> (and
 * -DIFPC_REAL=float for a folder derived with --real float: the trace's doubles are then rounded
 * to float on the way in, as the Python binding does).
 *
 * Memory: the controller's structs are static (caller-owned; the runtime never allocates);
 * only reading the trace file uses the heap, once, before the loop - a firmware reads its
 * sensors instead.
 */
#define _POSIX_C_SOURCE 200809L

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ifpc.h"

#define TRACE_MAGIC "IFPCTRC2"
#define TRACE_HEADER 64

/* The gains block of a trace: every field of ifpc_gains_t in struct order, as doubles (ints too), from the
   struct's own field list (IFPC_GAINS_FIELDS in ifpc.h); a matrix field has one row per extremity, NE rows in the trace. */
typedef struct {
    size_t offset; /* in ifpc_gains_t */
    int n;         /* values in the trace */
    int is_int;    /* 1: an int field */
} gains_field_t;
/* 1 for an int field, by its element type. */
#define GF_IS_INT_ifpc_real 0
#define GF_IS_INT_int 1
/* The row of field `name` with n values in the trace. */
#define GF_ROW(type, name, n) {offsetof(ifpc_gains_t, name), n, GF_IS_INT_##type},
#define GF_SCALAR(type, name) GF_ROW(type, name, 1)
#define GF_VECTOR(type, name, n) GF_ROW(type, name, n)
#define GF_MATRIX(type, name, nr, nc) GF_ROW(type, name, IFPC_NE * (nc))
static const gains_field_t gains_fields[] = {IFPC_GAINS_FIELDS(GF_SCALAR, GF_VECTOR, GF_MATRIX)};
#define N_GAINS_FIELDS (sizeof gains_fields / sizeof gains_fields[0])
/* Every matrix of ifpc_gains_t has one row per extremity (a negative array size stops the build otherwise). */
#define GF_NONE_SCALAR(type, name)
#define GF_NONE_VECTOR(type, name, n)
#define GF_CHECK_MATRIX(type, name, nr, nc) typedef char gf_check_rows_##name[(nr) == IFPC_NE1 ? 1 : -1];
IFPC_GAINS_FIELDS(GF_NONE_SCALAR, GF_NONE_VECTOR, GF_CHECK_MATRIX)
/* Doubles of the trace's gains block. */
#define GF_COUNT_SCALAR(type, name) +1
#define GF_COUNT_VECTOR(type, name, n) +(n)
#define GF_COUNT_MATRIX(type, name, nr, nc) +IFPC_NE * (nc)
#define GAINS_SIZE (0 IFPC_GAINS_FIELDS(GF_COUNT_SCALAR, GF_COUNT_VECTOR, GF_COUNT_MATRIX))

static ifpc_state_t state;
static ifpc_gains_t gains;
static ifpc_ref_t ref;
static ifpc_out_t out;
static ifpc_state_t snapshot;
/* The measured inputs of one tick in the runtime's real type. */
static ifpc_real theta_in[IFPC_NJ], dtheta_in[IFPC_NJ], base_in[16], theta0_in[IFPC_NJ], dtheta0_in[IFPC_NJ];

/* dst[n] = src[n] rounded to ifpc_real (a copy in a double build). */
static void to_real(ifpc_real *dst, const double *src, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        dst[i] = (ifpc_real)src[i];
}

typedef struct {
    int32_t nj, nt, ne, ticks, second_foot, has_base_pose;
    double dt;
    double *theta0, *dtheta0; /* reset state */
    double *gains;            /* gains block (GAINS_SIZE doubles) */
    double *ticks_data;       /* ticks records of tick_size doubles */
    size_t tick_size;
} trace_t;

static int fail(const char *what, const char *detail)
{
    fprintf(stderr, "firmware_loop: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    return 2;
}

/* Reads the whole trace (see ifpc_trace.py for the format); 0 on success. */
static int read_trace(const char *path, trace_t *tr)
{
    unsigned char head[TRACE_HEADER];
    int32_t ints[8];
    FILE *f = fopen(path, "rb");
    long size;
    size_t n;
    double *all;
    if (!f)
        return fail("cannot open trace", path);
    if (fread(head, 1, TRACE_HEADER, f) != TRACE_HEADER || memcmp(head, TRACE_MAGIC, 8) != 0) {
        fclose(f);
        return fail("not an IFPC trace", path);
    }
    memcpy(ints, head + 8, sizeof ints);
    memcpy(&tr->dt, head + 40, sizeof tr->dt);
    tr->nj = ints[0];
    tr->nt = ints[1];
    tr->ne = ints[2];
    tr->ticks = ints[3];
    tr->second_foot = ints[4];
    tr->has_base_pose = ints[5];
    if (tr->nj != IFPC_NJ || tr->nt != IFPC_NT || tr->ne != IFPC_NE) {
        fclose(f);
        return fail("trace dimensions differ from the compiled robot", path);
    }
    tr->tick_size = (size_t)(2 + 3 * IFPC_NJ + 16 + 3 * IFPC_NT + IFPC_NE * (16 + 2 * IFPC_NT));
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, TRACE_HEADER, SEEK_SET);
    n = (size_t)(2 * IFPC_NJ + GAINS_SIZE) + (size_t)tr->ticks * tr->tick_size;
    if (tr->ticks < 1 || size != (long)(TRACE_HEADER + n * sizeof(double))) {
        fclose(f);
        return fail("trace size does not match its header", path);
    }
    all = (double *)malloc(n * sizeof(double));
    if (!all || fread(all, sizeof(double), n, f) != n) {
        free(all);
        fclose(f);
        return fail("cannot read trace", path);
    }
    fclose(f);
    tr->theta0 = all;
    tr->dtheta0 = all + IFPC_NJ;
    tr->gains = all + 2 * IFPC_NJ;
    tr->ticks_data = all + 2 * IFPC_NJ + GAINS_SIZE;
    return 0;
}

/* Tick k of the trace into the controller's reference; returns its measured theta, dtheta, base pose and t. */
static void load_tick(const trace_t *tr, int k, const ifpc_real **theta, const ifpc_real **dtheta, const ifpc_real **base, double *t)
{
    const double *p = tr->ticks_data + (size_t)k * tr->tick_size;
    int e;
    *t = p[0];
    ref.phase = (int)p[1];
    p += 2;
    to_real(theta_in, p, IFPC_NJ);
    *theta = theta_in;
    p += IFPC_NJ;
    to_real(dtheta_in, p, IFPC_NJ);
    *dtheta = dtheta_in;
    p += IFPC_NJ;
    to_real(base_in, p, 16);
    *base = tr->has_base_pose ? base_in : NULL;
    p += 16;
    to_real(ref.Q, p, IFPC_NT);
    p += IFPC_NT;
    to_real(ref.iQ, p, IFPC_NT);
    p += IFPC_NT;
    to_real(ref.iiQ, p, IFPC_NT);
    p += IFPC_NT;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref.ext_pose[e], p + 16 * e, 16);
    p += 16 * IFPC_NE;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref.ext_vel[e], p + IFPC_NT * e, IFPC_NT);
    p += IFPC_NT * IFPC_NE;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref.ext_acc[e], p + IFPC_NT * e, IFPC_NT);
    p += IFPC_NT * IFPC_NE;
    to_real(ref.posture, p, IFPC_NJ);
}

/* The recorded gains into g: every field of ifpc_gains_t (gains_fields). */
static void load_gains(const trace_t *tr, ifpc_gains_t *g)
{
    const double *p = tr->gains;
    size_t f;
    int i;
    for (f = 0; f < N_GAINS_FIELDS; ++f) {
        char *dst = (char *)g + gains_fields[f].offset;
        for (i = 0; i < gains_fields[f].n; ++i) {
            if (gains_fields[f].is_int)
                ((int *)(void *)dst)[i] = p[i] != 0.0;
            else
                ((ifpc_real *)(void *)dst)[i] = (ifpc_real)p[i];
        }
        p += gains_fields[f].n;
    }
}

static int64_t ns_of(const struct timespec *a)
{
    return (int64_t)a->tv_sec * 1000000000 + a->tv_nsec;
}

int main(int argc, char **argv)
{
    trace_t tr;
    FILE *csv;
    double period_ms = 5.0, t = 0.0;
    int64_t period_ns, worst_ns = 0, sum_ns = 0, wall0, wall1;
    int k, j, i, r, rc = 0, ticks, repeat = 1, worst_tick = 0, overruns = 0, not_ok = 0;
    struct timespec next, a, b;

    memset(&tr, 0, sizeof tr);
    if (argc < 3)
        return fail("usage: firmware_loop TRACE OUT.csv [--period-ms P] [--ticks N] [--repeat R]", NULL);
    ticks = -1;
    for (i = 3; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--period-ms") == 0)
            period_ms = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--ticks") == 0)
            ticks = atoi(argv[i + 1]);
        else if (strcmp(argv[i], "--repeat") == 0)
            repeat = atoi(argv[i + 1]);
        else
            return fail("unknown option", argv[i]);
    }
    if (repeat < 1 || repeat > 1000)
        return fail("--repeat: expected 1 to 1000", NULL);
    if (read_trace(argv[1], &tr))
        return 2;
    if (ticks < 0 || ticks > tr.ticks)
        ticks = tr.ticks;
    period_ns = (int64_t)(period_ms * 1e6);

    ifpc_gains_default(&gains);
    load_gains(&tr, &gains);
    rc = ifpc_init(&state, (ifpc_real)tr.dt, tr.second_foot);
    if (rc != IFPC_OK)
        return fail("ifpc_init", ifpc_status_str(rc));
    to_real(theta0_in, tr.theta0, IFPC_NJ);
    to_real(dtheta0_in, tr.dtheta0, IFPC_NJ);
    rc = ifpc_reset(&state, theta0_in, dtheta0_in);
    if (rc != IFPC_OK)
        return fail("ifpc_reset", ifpc_status_str(rc));

    csv = fopen(argv[2], "w");
    if (!csv)
        return fail("cannot write", argv[2]);
    fprintf(csv, "tick,t,status,tick_ns");
    for (j = 0; j < IFPC_NJ; ++j)
        fprintf(csv, ",theta_ref%d", j);
    fprintf(csv, "\n");

    clock_gettime(CLOCK_MONOTONIC, &next);
    wall0 = ns_of(&next);
    for (k = 0; k < ticks; ++k) {
        const ifpc_real *theta, *dtheta, *base;
        int64_t dt_ns = 0;
        load_tick(&tr, k, &theta, &dtheta, &base, &t);   /* the "sensor readings" of this period */
        if (repeat > 1)
            memcpy(&snapshot, &state, sizeof state);
        for (r = 0; r < repeat; ++r) {
            int64_t run_ns;
            if (r > 0)
                memcpy(&state, &snapshot, sizeof state);
            clock_gettime(CLOCK_MONOTONIC, &a);
            rc = ifpc_tick(&state, &gains, theta, dtheta, base, &ref, &out);
            clock_gettime(CLOCK_MONOTONIC, &b);
            run_ns = ns_of(&b) - ns_of(&a);
            if (r == 0 || run_ns < dt_ns)
                dt_ns = run_ns;
        }
        sum_ns += dt_ns;
        if (dt_ns > worst_ns) {
            worst_ns = dt_ns;
            worst_tick = k;
        }
        if (rc < 0)
            ++not_ok;
        /* theta_ref goes to the joint servos: here, one CSV line */
        fprintf(csv, "%d,%.17g,%d,%lld", k, t, rc, (long long)dt_ns);
        for (j = 0; j < IFPC_NJ; ++j)
            fprintf(csv, ",%.17g", (double)out.theta_ref[j]);
        fprintf(csv, "\n");
        if (period_ns > 0) {
            struct timespec now;
            int64_t due;
            next.tv_nsec += (long)(period_ns % 1000000000);
            next.tv_sec += (time_t)(period_ns / 1000000000);
            if (next.tv_nsec >= 1000000000) {
                next.tv_nsec -= 1000000000;
                next.tv_sec += 1;
            }
            due = ns_of(&next);
            clock_gettime(CLOCK_MONOTONIC, &now);
            if (ns_of(&now) > due)
                ++overruns;          /* the period is already over: run the next tick at once */
            else
                clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    wall1 = ns_of(&b);
    fprintf(csv, "# robot=%s ticks=%d period_ms=%g repeat=%d worst_ns=%lld worst_tick=%d mean_ns=%.1f overruns=%d not_ok=%d wall_s=%.6f\n",
            IFPC_STR(IFPC_PREFIX), ticks, period_ms, repeat, (long long)worst_ns, worst_tick, (double)sum_ns / ticks,
            overruns, not_ok, (double)(wall1 - wall0) * 1e-9);
    fclose(csv);
    printf("%s: %d ticks, period %g ms, ifpc_tick worst %.1f us (tick %d), mean %.1f us, %d overruns, %d errors\n",
           IFPC_STR(IFPC_PREFIX), ticks, period_ms, (double)worst_ns * 1e-3, worst_tick, (double)sum_ns / ticks * 1e-3,
           overruns, not_ok);
    free(tr.theta0);
    return 0;
}
