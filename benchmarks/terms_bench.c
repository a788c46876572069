/* Time <prefix>_terms, the combined model-terms tick, on varying states.
 * Build: cc -std=c99 -O2 -DBENCH_HEADER='"talos_rf.h"' -DBENCH_PREFIX=talos_rf -DBENCH_UPPER=TALOS_RF ...
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include BENCH_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define STR_(a) #a
#define STR(a) STR_(a)
#define NJ CAT(BENCH_UPPER, _NJ)
#define TERMS CAT(BENCH_PREFIX, _terms)
#define TERMS_T CAT(BENCH_PREFIX, _terms_t)

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    int reps = argc > 1 ? atoi(argv[1]) : 20000, i, j;
    double theta[NJ], dtheta[NJ], sink = 0.0, *samples = malloc(sizeof(double) * (size_t)reps);
    TERMS_T out;
    for (i = 0; i < reps; ++i) {
        double t0;
        for (j = 0; j < NJ; ++j) {
            theta[j] = 0.3 * ((i * 7 + j * 13) % 17 - 8) / 8.0;
            dtheta[j] = 0.5 * ((i * 5 + j * 11) % 13 - 6) / 6.0;
        }
        t0 = now();
        TERMS(theta, dtheta, &out);
        samples[i] = now() - t0;
        sink += out.com[2] + out.vc2[0];
    }
    qsort(samples, (size_t)reps, sizeof(double), cmp);
    printf("%s_terms: median %.3f us, p99 %.3f us, max %.3f us over %d calls (checksum %.6g)\n",
           STR(BENCH_PREFIX), 1e6 * samples[reps / 2], 1e6 * samples[(int)(0.99 * reps)], 1e6 * samples[reps - 1], reps, sink);
    free(samples);
    return 0;
}
