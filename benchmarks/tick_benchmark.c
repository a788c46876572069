/*
 * Time of one IFPC tick on a generated model: the full tick (model terms included), the control law alone
 * (the same tick with the model terms evaluated beforehand) and the model terms alone.
 *
 * The robot is the rigid model with perfect joint tracking (the returned ddtheta held over the
 * period), standing on its support foot; the references move one hand on a 5 cm circle in the
 * x-z plane of B with a 1.5 s period (the paper's experiment) and sway the CoM 1 cm. Only the
 * ifpc_tick call is timed. Build and run with benchmarks/tick_benchmark.py.
 *
 * The control law alone: ifpc.c is compiled with -D<prefix>_terms=ifpc_bench_terms, so the tick calls the
 * hook below instead of the model terms; the hook evaluates the terms (full tick) or, while bench_skip_terms
 * is set, returns at once, the terms of this very state having been written to st.terms before the timed call
 * (control law alone). Both kinds of tick run on the same trajectory (alternately in mode "both": even ticks
 * full, odd ticks law alone) and give the same outputs, bit for bit (checked). After every tick the terms
 * alone are timed at the same state (into a scratch struct).
 *
 * Usage: tick_benchmark [ticks] [plain] [both|full|law]   (default 10000 ticks after 1000 warm-up ticks, both)
 *   plain  redundancy resolved in the plain metric (gains.inertia_weighted = 0)
 *   full   every tick full; law: every tick the control law alone (for callgrind: one kind of tick per run)
 */
#define _POSIX_C_SOURCE 199309L
#include "ifpc.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <time.h>

#define MAX_TICKS 1000000

static ifpc_state_t st, twin;
static ifpc_gains_t gains;
static ifpc_ref_t ref, hold;
static ifpc_out_t out, out_full;
static ifpc_terms_t terms;
static double t_full[MAX_TICKS], t_law[MAX_TICKS], t_terms[MAX_TICKS];
static int bench_skip_terms;

/* The model terms as ifpc.c sees them (see the file comment). */
int ifpc_bench_terms(const ifpc_real *theta, const ifpc_real *dtheta, ifpc_terms_t *t);
int ifpc_bench_terms(const ifpc_real *theta, const ifpc_real *dtheta, ifpc_terms_t *t)
{
    if (bench_skip_terms)
        return 0;
    return IFPC_TERMS(theta, dtheta, t);
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* Prints median, p99, worst and mean of t[n] (sorted in place); returns the median. */
static double report(const char *what, double *t, int n)
{
    double sum = 0.0;
    int i;
    if (n < 1)
        return 0.0;
    for (i = 0; i < n; ++i)
        sum += t[i];
    qsort(t, (size_t)n, sizeof *t, cmp);
    printf("%-22s median %7.3f us   p99 %7.2f us   worst %7.2f us   mean %7.2f us\n", what, 1e6 * t[n / 2],
           1e6 * t[(int)(0.99 * (n - 1))], 1e6 * t[n - 1], 1e6 * sum / n);
    return t[n / 2];
}

int main(int argc, char **argv)
{
    const double dt = 0.005, amp = 0.05, period = 1.5;
    double theta[IFPC_NJ], dtheta[IFPC_NJ] = {0};
    int n = argc > 1 ? atoi(argv[1]) : 10000, warm = 1000, k, j, a, statuses[9] = {0};
    int mode = 0; /* 0 both, 1 full, 2 law */
    int n_full = 0, n_law = 0, n_terms = 0, mismatch = 0;
    if (n < 1 || n > MAX_TICKS)
        n = 10000;
    ifpc_gains_default(&gains);
    for (a = 2; a < argc; ++a) {
        if (strcmp(argv[a], "plain") == 0)
            gains.inertia_weighted = 0; /* redundancy in the plain (joint-space) metric */
        else if (strcmp(argv[a], "full") == 0)
            mode = 1;
        else if (strcmp(argv[a], "law") == 0)
            mode = 2;
    }
    ifpc_model_vector(IFPC_VECTOR_POSTURE, theta);
    if (ifpc_init(&st, dt, -1) != IFPC_OK || ifpc_reset(&st, theta, 0) != IFPC_OK) {
        fprintf(stderr, "init/reset failed\n");
        return 1;
    }
    ifpc_ref_hold(&st, &hold);
    ref = hold;
    for (k = 0; k < warm + n; ++k) {
        double t = k * dt, w = 2.0 * 3.141592653589793 / period, t0, t1;
        int law = mode == 2 || (mode == 0 && k % 2 == 1);
        /* hand 0 on a circle in x-z of B, CoM sway in x */
        if (IFPC_NE > 0) {
            ref.ext_pose[0][3] = hold.ext_pose[0][3] + amp * sin(w * t);
            ref.ext_pose[0][11] = hold.ext_pose[0][11] + amp * (cos(w * t) - 1.0);
            ref.ext_vel[0][0] = amp * w * cos(w * t);
            ref.ext_vel[0][IFPC_PLANAR ? 1 : 2] = -amp * w * sin(w * t);
            ref.ext_acc[0][0] = -amp * w * w * sin(w * t);
            ref.ext_acc[0][IFPC_PLANAR ? 1 : 2] = -amp * w * w * cos(w * t);
        }
        ref.iiQ[0] = hold.iiQ[0] + IFPC_MASS * 0.01 * sin(0.5 * w * t);
        ref.iQ[0] = IFPC_MASS * 0.01 * 0.5 * w * cos(0.5 * w * t);
        ref.Q[0] = -IFPC_MASS * 0.01 * 0.25 * w * w * sin(0.5 * w * t);

        if (law && mode == 0 && k < 200)
            twin = st; /* checked below */
        if (law) {
            /* the control law alone: the terms of this state are in st.terms before the timed call */
            IFPC_TERMS(theta, dtheta, &st.terms);
            bench_skip_terms = 1;
            t0 = now();
            ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out);
            t1 = now();
            bench_skip_terms = 0;
            if (k >= warm)
                t_law[n_law++] = t1 - t0;
        } else {
            t0 = now();
            ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out);
            t1 = now();
            if (k >= warm)
                t_full[n_full++] = t1 - t0;
        }
        statuses[out.status >= -6 && out.status <= 1 ? out.status + 6 : 8]++;
        if (law && mode == 0 && k < 200) {
            /* the same tick, full, from the same state: the outputs must be the law-alone ones, bit for bit */
            ifpc_tick(&twin, &gains, theta, dtheta, 0, &ref, &out_full);
            mismatch += memcmp(&out, &out_full, sizeof out) != 0;
        }
        if (mode != 2 && k >= warm) {
            t0 = now();
            IFPC_TERMS(theta, dtheta, &terms);
            t1 = now();
            t_terms[n_terms++] = t1 - t0;
        }
        for (j = 0; j < IFPC_NJ; ++j) { /* rigid robot, perfect tracking */
            theta[j] += dt * dtheta[j] + 0.5 * dt * dt * out.ddtheta_ref[j];
            dtheta[j] += dt * out.ddtheta_ref[j];
        }
    }
    if (mismatch) {
        fprintf(stderr, "control law alone differs from the full tick on %d ticks\n", mismatch);
        return 3;
    }
    printf("model %s: nj %d, nt %d, ne %d; %d ticks (+%d warm-up), dt %.3f s%s\n", IFPC_STR(IFPC_PREFIX), IFPC_NJ,
           IFPC_NT, IFPC_NE, n, warm, dt, gains.inertia_weighted ? "" : ", plain metric");
    {
        double full = report("ifpc_tick (full)", t_full, n_full), law = report("control law alone", t_law, n_law);
        double alone = report(IFPC_STR(IFPC_TERMS) " alone", t_terms, n_terms);
        if (n_full && n_terms)
            printf("full - terms alone (difference of the medians): %.3f us\n", 1e6 * (full - alone));
        if (n_full && n_law && n_terms)
            printf("RESULT full %.4f law %.4f terms %.4f\n", 1e6 * full, 1e6 * law, 1e6 * alone);
    }
    printf("statuses: ok %d, damped %d, errors %d\n", statuses[6], statuses[7], warm + n - statuses[6] - statuses[7]);
    return statuses[6] + statuses[7] == warm + n ? 0 : 2;
}
