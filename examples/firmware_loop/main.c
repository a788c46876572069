/*
 * firmware_loop: a generated robot and the IFPC runtime in a plain C program, driven the way a
 * firmware drives them: one ifpc_tick per control period on a fixed-rate loop (5 ms by default).
 *
 *     firmware_loop TRACE OUT.csv [--period-ms P] [--ticks N] [--repeat R]
 *
 * TRACE is a controller input trace recorded from the MuJoCo harness (ifpc_trace.py record: the
 * reset states, the gains, and the measured theta, dtheta, base pose and the references of every
 * tick). Each period the loop takes the
 * tick's "sensor readings" from the trace, calls ifpc_tick, and writes theta_ref (what would go
 * to the joint servos) as one CSV line of OUT.csv: tick, t, status, instance, tick_ns,
 * theta_ref0..NJ-1 (%.17g, exact). A last line "# ticks=... worst_ns=... mean_ns=... overruns=..."
 * summarises the time spent in ifpc_tick (CLOCK_MONOTONIC) and the periods missed.
 * --period-ms 0 runs the ticks back to back (no waiting), for tests and timing. --repeat R runs
 * every tick R times from the same controller state (ifpc_state_t holds no pointers: a copy is a
 * snapshot) and keeps the fastest, so tick_ns is the computation's own time, without the
 * preemptions and cache misses of a shared machine; the outputs are the same (the tick is
 * deterministic).
 *
 * Two instances (a walk: the controllers of both support feet, generated/<robot> and
 * generated/<robot>_second, the same joints in the same order). Built with a second folder
 * (CMake IFPC_FOLDER2), the program links the runtime twice, once per prefix, and runs the trace's
 * instance of each tick: 0 (IFPC_FOLDER) or 1 (IFPC_FOLDER2). The trace's resets say when an
 * instance (re)starts: at tick 0 the first one from the recorded state, and at a support exchange
 * the new one either from a recorded state or, as sim/walk.py does, from the references of the
 * last tick of any instance whose status was >= 0, theta_ref clipped per joint to the new
 * instance's joint limits (<PREFIX>_THETA_MIN, <PREFIX>_THETA_MAX of its header, through
 * ifpc_model_vector) and dtheta_ref: ifpc_reset(new, clip(theta_ref), dtheta_ref). The other
 * instance keeps its memory, unticked, until it is reset again. Each instance has its own gains.
 *
 * Build (CMakeLists.txt): the generated folder's static library, runtime/c/ifpc.c and
 * ifpc_linalg.c compiled with -DIFPC_PREFIX=<prefix> -DIFPC_PREFIX_UC=<PREFIX> (and
 * -DIFPC_REAL=float for a folder derived with --real float: the trace's doubles are then rounded
 * to float on the way in, as the Python binding does); this file with the same definitions, and
 * for a second instance -DFWL_PREFIX2=<prefix2> -DFWL_PREFIX2_UC=<PREFIX2> (and the second
 * folder's library and runtime compiled with its prefix).
 *
 * How the two instances are written once: this file includes itself, once per instance, with
 * FWL_INSTANCE defined (then only its last part is compiled, from the "#else" of FWL_INSTANCE at
 * the end of the program part). Each inclusion follows
 * the IFPC_PREFIX in effect (runtime/c/ifpc.h, "Names and instances": the short names ifpc_tick,
 * ifpc_state_t, IFPC_NJ, ... are that prefix's), defines the instance's static structs and
 * functions under <prefix>_fwl_* names, and a table of them, fwl_instance_0 or fwl_instance_1,
 * through which the loop calls the instance of each tick.
 *
 * Memory: the controller's structs are static (caller-owned; the runtime never allocates);
 * only reading the trace file uses the heap, once, before the loop - a firmware reads its
 * sensors instead.
 */
#ifndef FWL_INSTANCE /* -------------------------------------------------- the program -------- */
#define _POSIX_C_SOURCE 200809L

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ifpc.h" /* the first instance: IFPC_PREFIX of the command line */

#define TRACE_MAGIC "IFPCTRC3"
#define TRACE_MAGIC_V2 "IFPCTRC2" /* one instance, one reset; read too */
#define TRACE_HEADER 64
#define TRACE_NAME 32    /* bytes of a model name in a v3 trace (after the header, one per instance) */
#define MAX_INSTANCES 2
#define RESET_STATE 0    /* a reset to the trace's theta0, dtheta0 */
#define RESET_EXCHANGE 1 /* a reset to the last references with status >= 0, theta_ref clipped to the limits */

/* The dimensions of the program: the first instance's (a second one must have the same ones). */
enum { FWL_NJ = IFPC_NJ, FWL_NT = IFPC_NT, FWL_NE = IFPC_NE };

/* The gains block of a trace: every field of ifpc_gains_t in struct order, as doubles (ints too), from the
   struct's own field list (IFPC_GAINS_FIELDS in ifpc.h); a matrix field has one row per extremity, NE rows in the trace.
   The tables are made per instance (below), for the ifpc_gains_t of the IFPC_PREFIX in effect. */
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
/* Every matrix of ifpc_gains_t has one row per extremity (a negative array size stops the build otherwise). */
#define GF_NONE_SCALAR(type, name)
#define GF_NONE_VECTOR(type, name, n)
#define GF_CHECK_MATRIX(type, name, nr, nc) typedef char I_(check_rows_##name)[(nr) == IFPC_NE1 ? 1 : -1];
/* Doubles of the trace's gains block. */
#define GF_COUNT_SCALAR(type, name) +1
#define GF_COUNT_VECTOR(type, name, n) +(n)
#define GF_COUNT_MATRIX(type, name, nr, nc) +IFPC_NE * (nc)
#define GAINS_SIZE (0 IFPC_GAINS_FIELDS(GF_COUNT_SCALAR, GF_COUNT_VECTOR, GF_COUNT_MATRIX))
enum { FWL_GAINS_SIZE = GAINS_SIZE };

/* One reset of the trace: before tick `tick`, instance `instance` restarts (mode RESET_STATE or RESET_EXCHANGE). */
typedef struct {
    int tick, instance, mode;
    const double *theta0, *dtheta0; /* the recorded reset state (what RESET_EXCHANGE recomputes, for the record) */
} reset_t;

typedef struct {
    int version; /* 2 or 3 */
    int32_t nj, nt, ne, ticks, has_base_pose, instances, n_resets;
    int32_t second_foot[MAX_INSTANCES];
    char model[MAX_INSTANCES][TRACE_NAME + 1]; /* prefix of each instance's folder ("" in a v2 trace) */
    double dt;
    const double *gains[MAX_INSTANCES]; /* gains block of each instance (GAINS_SIZE doubles) */
    reset_t *resets;                    /* n_resets, by tick, the first at tick 0 */
    const double *ticks_data;           /* ticks records of tick_size doubles */
    size_t tick_size;
    int tick_head;                      /* doubles before theta in a record: t, phase (v2); t, phase, instance (v3) */
    double *all;                        /* the heap block of everything after the header */
} trace_t;

/* The measured inputs of one tick in the runtime's real type (shared by the instances: the same joints). */
static ifpc_real theta_in[FWL_NJ], dtheta_in[FWL_NJ], base_in[16], theta0_in[FWL_NJ], dtheta0_in[FWL_NJ];

/* dst[n] = src[n] rounded to ifpc_real (a copy in a double build). */
static void to_real(ifpc_real *dst, const double *src, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        dst[i] = (ifpc_real)src[i];
}

static int fail(const char *what, const char *detail)
{
    fprintf(stderr, "firmware_loop: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    return 2;
}

/* 1 if x is an integer in [lo, hi]. */
static int is_int_in(double x, int lo, int hi)
{
    return x >= lo && x <= hi && x == (double)(int)x;
}

/* Reads the whole trace (see ifpc_trace.py for the format); 0 on success. */
static int read_trace(const char *path, trace_t *tr)
{
    unsigned char head[TRACE_HEADER];
    unsigned char names[MAX_INSTANCES * TRACE_NAME];
    int32_t ints[8];
    FILE *f = fopen(path, "rb");
    long size, start;
    size_t n, n_gains, rec;
    double *all;
    const double *p;
    int i, k, r, cur;
    if (!f)
        return fail("cannot open trace", path);
    if (fread(head, 1, TRACE_HEADER, f) != TRACE_HEADER) {
        fclose(f);
        return fail("not an IFPC trace", path);
    }
    if (memcmp(head, TRACE_MAGIC, 8) == 0)
        tr->version = 3;
    else if (memcmp(head, TRACE_MAGIC_V2, 8) == 0)
        tr->version = 2;
    else {
        fclose(f);
        return fail("not an IFPC trace (IFPCTRC2 or IFPCTRC3)", path);
    }
    memcpy(ints, head + 8, sizeof ints);
    memcpy(&tr->dt, head + 40, sizeof tr->dt);
    tr->nj = ints[0];
    tr->nt = ints[1];
    tr->ne = ints[2];
    tr->ticks = ints[3];
    tr->second_foot[0] = ints[4];
    tr->has_base_pose = ints[5];
    tr->instances = tr->version < 3 ? 1 : ints[6];
    tr->n_resets = tr->version < 3 ? 1 : ints[7];
    tr->second_foot[1] = -1;
    if (tr->version >= 3)
        memcpy(&tr->second_foot[1], head + 48, sizeof tr->second_foot[1]);
    memset(tr->model, 0, sizeof tr->model);
    if (tr->nj != FWL_NJ || tr->nt != FWL_NT || tr->ne != FWL_NE) {
        fclose(f);
        return fail("trace dimensions differ from the compiled robot", path);
    }
    if (tr->instances < 1 || tr->instances > MAX_INSTANCES || tr->n_resets < 1 || tr->ticks < 1 ||
        tr->n_resets > tr->ticks) {
        fclose(f);
        return fail("bad trace header (instances, resets or ticks)", path);
    }
    start = TRACE_HEADER;
    if (tr->version >= 3) {
        if (fread(names, TRACE_NAME, (size_t)tr->instances, f) != (size_t)tr->instances) {
            fclose(f);
            return fail("cannot read trace", path);
        }
        for (i = 0; i < tr->instances; ++i)
            memcpy(tr->model[i], names + TRACE_NAME * i, TRACE_NAME);
        start += TRACE_NAME * tr->instances;
    }
    tr->tick_head = tr->version < 3 ? 2 : 3;
    tr->tick_size = (size_t)(tr->tick_head + 3 * FWL_NJ + 16 + 3 * FWL_NT + FWL_NE * (16 + 2 * FWL_NT));
    rec = (size_t)(3 + 2 * FWL_NJ); /* a v3 reset record: tick, instance, mode, theta0, dtheta0 */
    n_gains = (size_t)tr->instances * FWL_GAINS_SIZE;
    n = (tr->version < 3 ? (size_t)(2 * FWL_NJ) : (size_t)tr->n_resets * rec) + n_gains + (size_t)tr->ticks * tr->tick_size;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, start, SEEK_SET);
    if (size != (long)(start + (long)(n * sizeof(double)))) {
        fclose(f);
        return fail("trace size does not match its header", path);
    }
    all = (double *)malloc(n * sizeof(double));
    tr->resets = (reset_t *)malloc((size_t)tr->n_resets * sizeof(reset_t));
    if (!all || !tr->resets || fread(all, sizeof(double), n, f) != n) {
        free(all);
        free(tr->resets);
        fclose(f);
        return fail("cannot read trace", path);
    }
    fclose(f);
    tr->all = all;
    if (tr->version < 3) { /* theta0, dtheta0, gains, ticks */
        tr->resets[0].tick = tr->resets[0].instance = 0;
        tr->resets[0].mode = RESET_STATE;
        tr->resets[0].theta0 = all;
        tr->resets[0].dtheta0 = all + FWL_NJ;
        tr->gains[0] = all + 2 * FWL_NJ;
        tr->ticks_data = all + 2 * FWL_NJ + FWL_GAINS_SIZE;
        return 0;
    }
    /* v3: the gains of each instance, the resets, the ticks */
    for (i = 0; i < tr->instances; ++i)
        tr->gains[i] = all + (size_t)i * FWL_GAINS_SIZE;
    p = all + n_gains;
    for (r = 0; r < tr->n_resets; ++r, p += rec) {
        reset_t *rs = &tr->resets[r];
        if (!is_int_in(p[0], r == 0 ? 0 : tr->resets[r - 1].tick + 1, r == 0 ? 0 : tr->ticks - 1) ||
            !is_int_in(p[1], 0, tr->instances - 1) || !is_int_in(p[2], RESET_STATE, r == 0 ? RESET_STATE : RESET_EXCHANGE)) {
            free(all);
            free(tr->resets);
            return fail("bad reset record in the trace (ticks ascending from 0, instance, mode)", path);
        }
        rs->tick = (int)p[0];
        rs->instance = (int)p[1];
        rs->mode = (int)p[2];
        rs->theta0 = p + 3;
        rs->dtheta0 = p + 3 + FWL_NJ;
    }
    tr->ticks_data = p;
    /* the instance of every tick is the one its last reset started */
    for (k = 0, r = 0, cur = -1; k < tr->ticks; ++k) {
        if (r < tr->n_resets && tr->resets[r].tick == k)
            cur = tr->resets[r++].instance;
        if (tr->ticks_data[(size_t)k * tr->tick_size + 2] != (double)cur) { /* cur: a valid instance, from the resets */
            free(all);
            free(tr->resets);
            return fail("a tick's instance is not the one its last reset started", path);
        }
    }
    return 0;
}

static int64_t ns_of(const struct timespec *a)
{
    return (int64_t)a->tv_sec * 1000000000 + a->tv_nsec;
}

/* What the loop calls of an instance (fwl_instance_0, fwl_instance_1: the part below, once per prefix). */
typedef struct {
    const char *name; /* its prefix */
    /* ifpc_gains_default, then the trace's gains block; ifpc_init with the trace's dt and second foot; its limits */
    int (*setup)(const trace_t *tr, int i);
    /* ifpc_reset(theta0 [clipped to the joint limits if clip], dtheta0) */
    int (*reset)(const ifpc_real *theta0, const ifpc_real *dtheta0, int clip);
    /* tick k of the trace (repeat times from the same memory, the fastest kept in *ns); its status, t and the new references */
    int (*tick)(const trace_t *tr, int k, int repeat, int64_t *ns, double *t, ifpc_real *theta_ref, ifpc_real *dtheta_ref);
    const char *(*status_str)(int status);
} fwl_instance_t;

/* The instances: the one of the command line's IFPC_PREFIX, then the second one's (FWL_PREFIX2). */
#define FWL_INSTANCE
#define FWL_ID 0
#include "main.c"
#undef FWL_ID
#ifdef FWL_PREFIX2
#undef IFPC_PREFIX
#undef IFPC_PREFIX_UC
#define IFPC_PREFIX FWL_PREFIX2
#define IFPC_PREFIX_UC FWL_PREFIX2_UC
#define IFPC_DECLARE_INSTANCE
#include "ifpc.h"
#define FWL_ID 1
#include "main.c"
#undef FWL_ID
#define FWL_INSTANCES 2
static const fwl_instance_t *const instances[MAX_INSTANCES] = {&fwl_instance_0, &fwl_instance_1};
#else
#define FWL_INSTANCES 1
static const fwl_instance_t *const instances[MAX_INSTANCES] = {&fwl_instance_0, NULL};
#endif
#undef FWL_INSTANCE
/* From here on the short names (ifpc_tick, IFPC_NJ, ...) would be the last instance's: the loop uses only the tables. */

int main(int argc, char **argv)
{
    static ifpc_real theta_ref[FWL_NJ], dtheta_ref[FWL_NJ];          /* this tick's references */
    static ifpc_real last_theta_ref[FWL_NJ], last_dtheta_ref[FWL_NJ]; /* of the last tick with status >= 0 */
    trace_t tr;
    FILE *csv;
    double period_ms = 5.0, t = 0.0;
    int64_t period_ns, worst_ns = 0, sum_ns = 0, wall0, wall1;
    int k, j, i, rc = 0, ticks, repeat = 1, worst_tick = 0, overruns = 0, not_ok = 0, have_last = 0;
    int next_reset = 0, active = -1, exchanges = 0;
    char robot[256] = ""; /* the instances' prefixes, joined by + */
    struct timespec next, b;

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

    if (tr.instances > FWL_INSTANCES)
        return fail("the trace runs two instances, this program was built with one (CMake IFPC_FOLDER2)", argv[1]);
    for (i = 0; i < tr.instances; ++i) {
        if (tr.model[i][0] && strcmp(tr.model[i], instances[i]->name) != 0) {
            fprintf(stderr, "firmware_loop: instance %d of the trace is %s, built: %s\n", i, tr.model[i], instances[i]->name);
            return 2;
        }
        rc = instances[i]->setup(&tr, i);
        if (rc != IFPC_OK)
            return fail("ifpc_init", instances[i]->status_str(rc));
        j = (int)strlen(robot);
        snprintf(robot + j, sizeof robot - (size_t)j, "%s%s", i > 0 ? "+" : "", instances[i]->name);
    }

    csv = fopen(argv[2], "w");
    if (!csv)
        return fail("cannot write", argv[2]);
    fprintf(csv, "tick,t,status,instance,tick_ns");
    for (j = 0; j < FWL_NJ; ++j)
        fprintf(csv, ",theta_ref%d", j);
    fprintf(csv, "\n");

    clock_gettime(CLOCK_MONOTONIC, &next);
    wall0 = ns_of(&next);
    for (k = 0; k < ticks; ++k) {
        int64_t dt_ns = 0;
        if (next_reset < tr.n_resets && tr.resets[next_reset].tick == k) {
            /* (re)start an instance: at tick 0 the first one, later a support exchange */
            const reset_t *rs = &tr.resets[next_reset++];
            const fwl_instance_t *in = instances[rs->instance];
            if (rs->mode == RESET_EXCHANGE) { /* from the last references, as sim/walk.py does */
                if (!have_last) {
                    fprintf(stderr, "firmware_loop: tick %d: a support exchange before any tick with status >= 0\n", k);
                    fclose(csv);
                    return 2;
                }
                rc = in->reset(last_theta_ref, last_dtheta_ref, 1);
            } else {
                to_real(theta0_in, rs->theta0, FWL_NJ);
                to_real(dtheta0_in, rs->dtheta0, FWL_NJ);
                rc = in->reset(theta0_in, dtheta0_in, 0);
            }
            if (rc != IFPC_OK) {
                fprintf(stderr, "firmware_loop: tick %d: ifpc_reset of %s: %s\n", k, in->name, in->status_str(rc));
                fclose(csv);
                return 2;
            }
            exchanges += active >= 0;
            active = rs->instance;
        }
        /* the "sensor readings" of this period into the active instance, and its tick */
        rc = instances[active]->tick(&tr, k, repeat, &dt_ns, &t, theta_ref, dtheta_ref);
        sum_ns += dt_ns;
        if (dt_ns > worst_ns) {
            worst_ns = dt_ns;
            worst_tick = k;
        }
        if (rc < 0)
            ++not_ok;
        else {
            memcpy(last_theta_ref, theta_ref, sizeof theta_ref);
            memcpy(last_dtheta_ref, dtheta_ref, sizeof dtheta_ref);
            have_last = 1;
        }
        /* theta_ref goes to the joint servos: here, one CSV line */
        fprintf(csv, "%d,%.17g,%d,%d,%lld", k, t, rc, active, (long long)dt_ns);
        for (j = 0; j < FWL_NJ; ++j)
            fprintf(csv, ",%.17g", (double)theta_ref[j]);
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
    fprintf(csv, "# robot=%s ticks=%d period_ms=%g repeat=%d worst_ns=%lld worst_tick=%d mean_ns=%.1f overruns=%d not_ok=%d "
                 "exchanges=%d wall_s=%.6f\n",
            robot, ticks, period_ms, repeat, (long long)worst_ns, worst_tick, (double)sum_ns / ticks, overruns, not_ok,
            exchanges, (double)(wall1 - wall0) * 1e-9);
    fclose(csv);
    printf("%s: %d ticks, period %g ms, ifpc_tick worst %.1f us (tick %d), mean %.1f us, %d overruns, %d errors, "
           "%d exchanges\n",
           robot, ticks, period_ms, (double)worst_ns * 1e-3, worst_tick, (double)sum_ns / ticks * 1e-3, overruns, not_ok,
           exchanges);
    free(tr.all);
    free(tr.resets);
    return 0;
}

#else /* FWL_INSTANCE ------------------------------- one instance, for the IFPC_PREFIX in effect -------- */

/* The names of this instance: <prefix>_fwl_<x>. */
#define I_(x) IFPC_NAME(_fwl_##x)

/* The instance has the program's dimensions (the trace has one nj, nt, ne; a negative array size stops the build). */
typedef char I_(same_dimensions)[IFPC_NJ == FWL_NJ && IFPC_NT == FWL_NT && IFPC_NE == FWL_NE &&
                                 GAINS_SIZE == FWL_GAINS_SIZE ? 1 : -1];
IFPC_GAINS_FIELDS(GF_NONE_SCALAR, GF_NONE_VECTOR, GF_CHECK_MATRIX)
static const gains_field_t I_(gains_fields)[] = {IFPC_GAINS_FIELDS(GF_SCALAR, GF_VECTOR, GF_MATRIX)};

static ifpc_state_t I_(state);
static ifpc_state_t I_(snapshot);
static ifpc_gains_t I_(gains);
static ifpc_ref_t I_(ref);
static ifpc_out_t I_(out);
static ifpc_real I_(theta_min)[IFPC_NJ], I_(theta_max)[IFPC_NJ]; /* the joint limits of the generated header */

static int I_(setup)(const trace_t *tr, int i)
{
    const double *p = tr->gains[i];
    size_t f;
    int j, rc;
    ifpc_gains_default(&I_(gains));
    for (f = 0; f < sizeof I_(gains_fields) / sizeof I_(gains_fields)[0]; ++f) {
        char *dst = (char *)&I_(gains) + I_(gains_fields)[f].offset;
        for (j = 0; j < I_(gains_fields)[f].n; ++j) {
            if (I_(gains_fields)[f].is_int)
                ((int *)(void *)dst)[j] = p[j] != 0.0;
            else
                ((ifpc_real *)(void *)dst)[j] = (ifpc_real)p[j];
        }
        p += I_(gains_fields)[f].n;
    }
    rc = ifpc_init(&I_(state), (ifpc_real)tr->dt, tr->second_foot[i]);
    if (rc != IFPC_OK)
        return rc;
    if (ifpc_model_vector(IFPC_VECTOR_THETA_MIN, I_(theta_min)) || ifpc_model_vector(IFPC_VECTOR_THETA_MAX, I_(theta_max)))
        return IFPC_BAD_MODEL;
    return IFPC_OK;
}

static int I_(reset)(const ifpc_real *theta0, const ifpc_real *dtheta0, int clip)
{
    ifpc_real th[IFPC_NJ];
    int j;
    for (j = 0; j < IFPC_NJ; ++j) {
        ifpc_real x = theta0[j];
        /* np.clip(x, lo, hi) of sim/walk.py: a plain min / max per joint */
        th[j] = !clip ? x : x < I_(theta_min)[j] ? I_(theta_min)[j] : x > I_(theta_max)[j] ? I_(theta_max)[j] : x;
    }
    return ifpc_reset(&I_(state), th, dtheta0);
}

/* Tick k of the trace into the instance's reference; returns its measured theta, dtheta, base pose and t. */
static void I_(load_tick)(const trace_t *tr, int k, const ifpc_real **theta, const ifpc_real **dtheta, const ifpc_real **base,
                          double *t)
{
    const double *p = tr->ticks_data + (size_t)k * tr->tick_size;
    ifpc_ref_t *ref = &I_(ref);
    int e;
    *t = p[0];
    ref->phase = (int)p[1];
    p += tr->tick_head;
    to_real(theta_in, p, IFPC_NJ);
    *theta = theta_in;
    p += IFPC_NJ;
    to_real(dtheta_in, p, IFPC_NJ);
    *dtheta = dtheta_in;
    p += IFPC_NJ;
    to_real(base_in, p, 16);
    *base = tr->has_base_pose ? base_in : NULL;
    p += 16;
    to_real(ref->Q, p, IFPC_NT);
    p += IFPC_NT;
    to_real(ref->iQ, p, IFPC_NT);
    p += IFPC_NT;
    to_real(ref->iiQ, p, IFPC_NT);
    p += IFPC_NT;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref->ext_pose[e], p + 16 * e, 16);
    p += 16 * IFPC_NE;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref->ext_vel[e], p + IFPC_NT * e, IFPC_NT);
    p += IFPC_NT * IFPC_NE;
    for (e = 0; e < IFPC_NE; ++e)
        to_real(ref->ext_acc[e], p + IFPC_NT * e, IFPC_NT);
    p += IFPC_NT * IFPC_NE;
    to_real(ref->posture, p, IFPC_NJ);
}

static int I_(tick)(const trace_t *tr, int k, int repeat, int64_t *ns, double *t, ifpc_real *theta_ref, ifpc_real *dtheta_ref)
{
    const ifpc_real *theta, *dtheta, *base;
    struct timespec a, b;
    int r, rc = 0;
    I_(load_tick)(tr, k, &theta, &dtheta, &base, t); /* the "sensor readings" of this period */
    if (repeat > 1)
        memcpy(&I_(snapshot), &I_(state), sizeof I_(state));
    for (r = 0; r < repeat; ++r) {
        int64_t run_ns;
        if (r > 0)
            memcpy(&I_(state), &I_(snapshot), sizeof I_(state));
        clock_gettime(CLOCK_MONOTONIC, &a);
        rc = ifpc_tick(&I_(state), &I_(gains), theta, dtheta, base, &I_(ref), &I_(out));
        clock_gettime(CLOCK_MONOTONIC, &b);
        run_ns = ns_of(&b) - ns_of(&a);
        if (r == 0 || run_ns < *ns)
            *ns = run_ns;
    }
    memcpy(theta_ref, I_(out).theta_ref, sizeof I_(out).theta_ref);
    memcpy(dtheta_ref, I_(out).dtheta_ref, sizeof I_(out).dtheta_ref);
    return rc;
}

static const fwl_instance_t IFPC_CAT(fwl_instance_, FWL_ID) = {IFPC_STR(IFPC_PREFIX), I_(setup), I_(reset), I_(tick),
                                                               ifpc_status_str};
#undef I_

#endif /* FWL_INSTANCE */
