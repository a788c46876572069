/*
 * Time of one full IFPC tick (model terms included) on a generated model.
 *
 * The robot is the rigid model with perfect joint tracking (the returned ddtheta held over the
 * period), standing on its support foot; the references move one hand on a 5 cm circle in the
 * x-z plane of B with a 1.5 s period (the paper's experiment) and sway the CoM 1 cm. Only the
 * ifpc_tick call is timed. Build and run with benchmarks/tick_benchmark.py.
 *
 * Usage: tick_benchmark [ticks]   (default 10000, after 1000 warm-up ticks)
 */
#define _POSIX_C_SOURCE 199309L
#include "ifpc.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <time.h>

#define MAX_TICKS 1000000

static ifpc_state_t st;
static ifpc_gains_t gains;
static ifpc_ref_t ref, hold;
static ifpc_out_t out;
static ifpc_terms_t terms;
static double t_tick[MAX_TICKS], t_terms[MAX_TICKS];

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
    for (i = 0; i < n; ++i)
        sum += t[i];
    qsort(t, (size_t)n, sizeof *t, cmp);
    printf("%-22s median %7.2f us   p99 %7.2f us   worst %7.2f us   mean %7.2f us\n", what, 1e6 * t[n / 2],
           1e6 * t[(int)(0.99 * (n - 1))], 1e6 * t[n - 1], 1e6 * sum / n);
    return t[n / 2];
}

int main(int argc, char **argv)
{
    const double dt = 0.005, amp = 0.05, period = 1.5;
    double theta[IFPC_NJ], dtheta[IFPC_NJ] = {0};
    int n = argc > 1 ? atoi(argv[1]) : 10000, warm = 1000, k, j, statuses[9] = {0};
    if (n < 1 || n > MAX_TICKS)
        n = 10000;
    ifpc_gains_default(&gains);
    if (argc > 2 && strcmp(argv[2], "plain") == 0)
        gains.inertia_weighted = 0; /* redundancy in the plain (joint-space) metric */
    ifpc_model_vector(IFPC_VECTOR_POSTURE, theta);
    if (ifpc_init(&st, dt, -1) != IFPC_OK || ifpc_reset(&st, theta, 0) != IFPC_OK) {
        fprintf(stderr, "init/reset failed\n");
        return 1;
    }
    ifpc_ref_hold(&st, &hold);
    ref = hold;
    for (k = 0; k < warm + n; ++k) {
        double t = k * dt, w = 2.0 * 3.141592653589793 / period, t0, t1;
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

        t0 = now();
        ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out);
        t1 = now();
        if (k >= warm)
            t_tick[k - warm] = t1 - t0;
        statuses[out.status >= -6 && out.status <= 1 ? out.status + 6 : 8]++;
        for (j = 0; j < IFPC_NJ; ++j) { /* rigid robot, perfect tracking */
            theta[j] += dt * dtheta[j] + 0.5 * dt * dt * out.ddtheta_ref[j];
            dtheta[j] += dt * out.ddtheta_ref[j];
        }
    }
    for (k = 0; k < n; ++k) {
        double t0 = now(), t1;
        IFPC_TERMS(theta, dtheta, &terms);
        t1 = now();
        t_terms[k] = t1 - t0;
        theta[k % IFPC_NJ] += 1e-12 * terms.com[0]; /* keep the call live */
    }
    printf("model %s: nj %d, nt %d, ne %d; %d ticks (+%d warm-up), dt %.3f s\n", IFPC_STR(IFPC_PREFIX), IFPC_NJ,
           IFPC_NT, IFPC_NE, n, warm, dt);
    {
        double full = report("ifpc_tick (full)", t_tick, n), alone = report("<prefix>_terms alone", t_terms, n);
        printf("control law (difference of the medians, terms cache-warm when alone): %.2f us\n", 1e6 * (full - alone));
    }
    printf("statuses: ok %d, damped %d, errors %d\n", statuses[6], statuses[7], warm + n - statuses[6] - statuses[7]);
    return statuses[6] + statuses[7] == warm + n ? 0 : 2;
}
