/*
 * Plain C99 tests of the IFPC runtime: ifpc_linalg and the controller, against one generated model.
 *
 *   cc -std=c99 -Wall -Wextra -Werror -pedantic -DIFPC_PREFIX=talos_rf -DIFPC_PREFIX_UC=TALOS_RF \
 *      -I generated/talos_rf/include -I runtime/c tests/runtime/c/test_ifpc.c runtime/c/ifpc.c \
 *      runtime/c/ifpc_linalg.c generated/talos_rf/src/talos_rf_terms.c -lm
 *
 * Prints one line per failed check and "ALL OK <n> checks" at the end; exit status 0 only if all pass.
 */
#include "ifpc.h"
#include "ifpc_linalg.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int n_checks, n_failed;

#define CHECK(cond)                                                                 \
    do {                                                                            \
        ++n_checks;                                                                 \
        if (!(cond)) {                                                              \
            ++n_failed;                                                             \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                  \
        }                                                                           \
    } while (0)

/* Deterministic pseudo-random numbers in [-1, 1) (xorshift64). */
static unsigned long long rng_state = 88172645463325252ULL;
static double urand(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 4503599627370496.0 - 1.0;
}

#define MAXN 12

/* -- linear algebra ------------------------------------------------------------------ */

static void test_lu_and_estimator(void)
{
    int n, i, j, k, piv[MAXN];
    for (n = 1; n <= MAXN; ++n) {
        double a[MAXN * MAXN], lu[MAXN * MAXN], b[MAXN], x[MAXN], w[2 * MAXN], inv1 = 0.0, est;
        for (i = 0; i < n * n; ++i)
            a[i] = urand();
        for (i = 0; i < n; ++i)
            a[i * n + i] += 2.0; /* keep it comfortably invertible */
        memcpy(lu, a, sizeof(double) * n * n);
        CHECK(ifpc_la_lu(n, lu, piv) == 0);
        for (i = 0; i < n; ++i)
            b[i] = x[i] = urand();
        ifpc_la_lu_solve(n, lu, piv, x, 0);
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (j = 0; j < n; ++j)
                s += a[i * n + j] * x[j];
            CHECK(fabs(s - b[i]) < 1e-12);
        }
        for (i = 0; i < n; ++i)
            x[i] = b[i];
        ifpc_la_lu_solve(n, lu, piv, x, 1);
        for (i = 0; i < n; ++i) {
            double s = 0.0;
            for (j = 0; j < n; ++j)
                s += a[j * n + i] * x[j];
            CHECK(fabs(s - b[i]) < 1e-12);
        }
        /* exact ||A^-1||_1 from the columns of the inverse */
        for (k = 0; k < n; ++k) {
            double col[MAXN], s = 0.0;
            for (i = 0; i < n; ++i)
                col[i] = i == k ? 1.0 : 0.0;
            ifpc_la_lu_solve(n, lu, piv, col, 0);
            for (i = 0; i < n; ++i)
                s += fabs(col[i]);
            if (s > inv1)
                inv1 = s;
        }
        est = ifpc_la_lu_inv_norm1(n, lu, piv, w);
        CHECK(est <= inv1 * (1.0 + 1e-12) && est >= inv1 / 3.0);
    }
    {
        double s[9] = {1, 2, 3, 2, 4, 6, 1, 0, 1}; /* rank 2 */
        CHECK(ifpc_la_lu(3, s, piv) == 1);
    }
}

static void test_cholesky(void)
{
    int n = 7, i, j, k;
    double a[49], m[49], b[7], x[7], w[14], inv1 = 0.0, est;
    for (i = 0; i < n * n; ++i)
        a[i] = urand();
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) {
            double s = i == j ? 0.5 : 0.0;
            for (k = 0; k < n; ++k)
                s += a[i * n + k] * a[j * n + k];
            m[i * n + j] = s;
        }
    memcpy(a, m, sizeof m);
    CHECK(ifpc_la_chol(n, a) == 0);
    for (i = 0; i < n; ++i)
        b[i] = x[i] = urand();
    ifpc_la_chol_solve(n, a, x);
    for (i = 0; i < n; ++i) {
        double s = 0.0;
        for (j = 0; j < n; ++j)
            s += m[i * n + j] * x[j];
        CHECK(fabs(s - b[i]) < 1e-10);
    }
    for (k = 0; k < n; ++k) {
        double col[7], s = 0.0;
        for (i = 0; i < n; ++i)
            col[i] = i == k ? 1.0 : 0.0;
        ifpc_la_chol_solve(n, a, col);
        for (i = 0; i < n; ++i)
            s += fabs(col[i]);
        if (s > inv1)
            inv1 = s;
    }
    est = ifpc_la_chol_inv_norm1(n, a, w);
    CHECK(est <= inv1 * (1.0 + 1e-12) && est >= inv1 / 3.0);
    {
        double nd[4] = {1, 2, 2, 1};
        CHECK(ifpc_la_chol(2, nd) == 1);
    }
}

static void test_solve_damped(void)
{
    enum { M = 4, N = 7 };
    double a[M * N], at[N * M], b[M], x[N], y[M], w[IFPC_LA_SOLVE_WORK(M, N)];
    int iw[IFPC_LA_SOLVE_IWORK(M, N)], i, j;
    ifpc_la_info_t info;
    for (i = 0; i < M * N; ++i)
        a[i] = urand();
    for (i = 0; i < M; ++i)
        b[i] = urand();
    /* minimum norm: A x = b exactly, x in the row space of A */
    CHECK(ifpc_la_solve_damped(M, N, a, b, x, 1e-6, w, iw, &info) == 0);
    CHECK(!info.damped && info.rcond > 1e-6 && info.rcond <= 1.0);
    ifpc_la_gemv(M, N, a, x, y);
    for (i = 0; i < M; ++i)
        CHECK(fabs(y[i] - b[i]) < 1e-12);
    {
        /* x = A^T z: solve the M x M system A A^T z = b and compare */
        double g[M * M], z[M];
        int k;
        for (i = 0; i < M; ++i)
            for (j = 0; j < M; ++j) {
                double s = 0.0;
                for (k = 0; k < N; ++k)
                    s += a[i * N + k] * a[j * N + k];
                g[i * M + j] = s;
            }
        for (i = 0; i < M; ++i)
            z[i] = b[i];
        CHECK(ifpc_la_chol(M, g) == 0);
        ifpc_la_chol_solve(M, g, z);
        for (j = 0; j < N; ++j) {
            double s = 0.0;
            for (i = 0; i < M; ++i)
                s += a[i * N + j] * z[i];
            CHECK(fabs(s - x[j]) < 1e-10);
        }
    }
    /* least squares (tall): A^T A x = A^T b */
    for (i = 0; i < M; ++i)
        for (j = 0; j < N; ++j)
            at[j * M + i] = a[i * N + j];
    {
        double bt[N], xt[M], r[N];
        for (j = 0; j < N; ++j)
            bt[j] = urand();
        CHECK(ifpc_la_solve_damped(N, M, at, bt, xt, 1e-6, w, iw, &info) == 0 && !info.damped);
        ifpc_la_gemv(N, M, at, xt, r);
        for (j = 0; j < N; ++j)
            r[j] -= bt[j];
        for (i = 0; i < M; ++i) { /* normal equations: A^T (A x - b) = 0 */
            double s = 0.0;
            for (j = 0; j < N; ++j)
                s += at[j * M + i] * r[j];
            CHECK(fabs(s) < 1e-12);
        }
    }
    /* a rank-deficient square matrix: damped, finite, no failure */
    {
        double s[9] = {1, 2, 3, 2, 4, 6, 1, 0, 1}, bs[3] = {1, 1, 1}, xs[3];
        CHECK(ifpc_la_solve_damped(3, 3, s, bs, xs, 1e-3, w, iw, &info) == 0);
        CHECK(info.damped && info.rcond == 0.0 && info.lambda > 0.0);
        CHECK(ifpc_la_all_finite(3, xs));
    }
    /* continuity at the threshold: just above and just below give nearly the same answer */
    {
        double s[4] = {1, 0, 0, 1e-3}, bs[2] = {1, 1e-3}, xa[2], xb[2];
        ifpc_la_info_t ia, ib;
        ifpc_la_solve_damped(2, 2, s, bs, xa, 0.9e-3, w, iw, &ia);
        ifpc_la_solve_damped(2, 2, s, bs, xb, 1.1e-3, w, iw, &ib);
        CHECK(!ia.damped && ib.damped);
        CHECK(fabs(xa[0] - xb[0]) < 1e-3 && fabs(xa[1] - xb[1]) < 0.5);
    }
    /* zero matrix: x = 0 */
    {
        double z[6] = {0}, bz[2] = {1, 2}, xz[3];
        CHECK(ifpc_la_solve_damped(2, 3, z, bz, xz, 1e-3, w, iw, &info) == 0);
        CHECK(xz[0] == 0.0 && xz[1] == 0.0 && xz[2] == 0.0);
    }
}

/* ifpc_la_gram_solve_damped on a Gram matrix the caller forms answers as ifpc_la_solve_damped: the same solution,
   rcond estimate and damping, for a wide matrix (A A^T, x = A^T y), a tall one (A^T A of the rhs A^T b) and a
   rank-deficient one (damped). */
static void test_gram_solve(void)
{
    enum { M = 5, N = 9 };
    double a[M * N], at[N * M], g[M * M], b[M], bt[N], atb[M], x[N], xt[M], y[M], x2[N];
    double w[IFPC_LA_SOLVE_WORK(N, N)], wg[IFPC_LA_GRAM_WORK(M)];
    int iw[IFPC_LA_SOLVE_IWORK(N, N)], i, j, k, trial;
    ifpc_la_info_t i1, i2;
    for (trial = 0; trial < 3; ++trial) {
        for (i = 0; i < M * N; ++i)
            a[i] = urand();
        if (trial == 2)
            for (j = 0; j < N; ++j)
                a[(M - 1) * N + j] = a[(M - 2) * N + j]; /* two equal rows: singular A A^T */
        for (i = 0; i < M; ++i) {
            b[i] = urand();
            for (j = 0; j < M; ++j) {
                double s = 0.0;
                for (k = 0; k < N; ++k)
                    s += a[i * N + k] * a[j * N + k];
                g[i * M + j] = s;
            }
        }
        CHECK(ifpc_la_solve_damped(M, N, a, b, x, 1e-3, w, iw, &i1) == 0);
        CHECK(ifpc_la_gram_solve_damped(M, g, b, y, 1e-3, wg, &i2) == 0);
        CHECK(i1.damped == i2.damped && i1.damped == (trial == 2));
        CHECK(fabs(i1.rcond - i2.rcond) <= 1e-10 * (i1.rcond > 1e-3 ? i1.rcond : 1e-3));
        CHECK(fabs(i1.lambda - i2.lambda) <= 1e-10 * (i1.lambda > 1.0 ? i1.lambda : 1.0));
        for (j = 0; j < N; ++j) {
            double s = 0.0;
            for (i = 0; i < M; ++i)
                s += a[i * N + j] * y[i];
            x2[j] = s;
            CHECK(fabs(x2[j] - x[j]) < 1e-9 * (1.0 + fabs(x[j])));
        }
        /* tall: the least-squares solution of A^T xt = bt from the normal equations (A A^T) xt = A bt */
        for (j = 0; j < N; ++j) {
            bt[j] = urand();
            for (i = 0; i < M; ++i)
                at[j * M + i] = a[i * N + j];
        }
        for (i = 0; i < M; ++i) {
            double s = 0.0;
            for (j = 0; j < N; ++j)
                s += a[i * N + j] * bt[j];
            atb[i] = s;
        }
        CHECK(ifpc_la_solve_damped(N, M, at, bt, xt, 1e-3, w, iw, &i1) == 0);
        CHECK(ifpc_la_gram_solve_damped(M, g, atb, y, 1e-3, wg, &i2) == 0);
        CHECK(i1.damped == i2.damped && fabs(i1.rcond - i2.rcond) <= 1e-10 * (i1.rcond > 1e-3 ? i1.rcond : 1e-3));
        for (i = 0; i < M; ++i)
            CHECK(fabs(xt[i] - y[i]) < 1e-9 * (1.0 + fabs(y[i])));
    }
}

/* R = exp([w]x) by Rodrigues. */
static void so3_exp(const double *w, double *r)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double k[3] = {0, 0, 0}, c = cos(th), s = sin(th), v = 1.0 - c;
    int i, j;
    if (th > 0.0)
        for (i = 0; i < 3; ++i)
            k[i] = w[i] / th;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            r[i * 3 + j] = v * k[i] * k[j] + (i == j ? c : 0.0);
    r[1] -= s * k[2];
    r[2] += s * k[1];
    r[3] += s * k[2];
    r[5] -= s * k[0];
    r[6] -= s * k[1];
    r[7] += s * k[0];
}

static void test_so3_log(void)
{
    const double angles[] = {0.0, 1e-12, 1e-6, 0.3, 1.5, 2.5, 2.9, 3.1, 3.14159, 3.141592653};
    int a, t, i;
    for (a = 0; a < (int)(sizeof angles / sizeof *angles); ++a)
        for (t = 0; t < 5; ++t) {
            double axis[3], n = 0.0, w[3], r[9], back[3];
            for (i = 0; i < 3; ++i) {
                axis[i] = urand();
                n += axis[i] * axis[i];
            }
            n = sqrt(n);
            for (i = 0; i < 3; ++i)
                w[i] = angles[a] * axis[i] / n;
            so3_exp(w, r);
            ifpc_la_so3_log(r, back);
            for (i = 0; i < 3; ++i)
                CHECK(fabs(back[i] - w[i]) < (angles[a] > 3.14 ? 1e-6 : 1e-12));
        }
    {
        double nan3[3] = {0, 1, 2};
        CHECK(ifpc_la_all_finite(3, nan3));
        nan3[1] = NAN;
        CHECK(!ifpc_la_all_finite(3, nan3));
        nan3[1] = -INFINITY;
        CHECK(!ifpc_la_all_finite(3, nan3));
    }
}

/* -- controller --------------------------------------------------------------------- */

static ifpc_state_t st, twin;
static ifpc_gains_t gains;
static ifpc_ref_t ref;
static ifpc_out_t out, out2;
static ifpc_terms_t terms;

static void model_posture(double *theta) { CHECK(ifpc_model_vector(IFPC_VECTOR_POSTURE, theta) == 0); }

static void test_controller_basics(void)
{
    double theta[IFPC_NJ], dtheta[IFPC_NJ] = {0}, bad[IFPC_NJ];
    int j;
    model_posture(theta);
    ifpc_gains_default(&gains);
    CHECK(ifpc_init(0, 0.005, -1) == IFPC_BAD_ARG);
    CHECK(ifpc_init(&st, 0.0, -1) == IFPC_BAD_ARG);
    CHECK(ifpc_init(&st, 0.005, IFPC_NE) == IFPC_BAD_ARG);
    CHECK(ifpc_init(&st, 0.005, -1) == IFPC_OK);
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) == IFPC_NOT_READY);
    CHECK(ifpc_reset(&st, theta, 0) == IFPC_OK);
    ifpc_ref_hold(&st, &ref);
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) == IFPC_OK);
    for (j = 0; j < IFPC_NJ; ++j) {
        CHECK(fabs(out.ddtheta_ref[j]) < 1e-9);
        CHECK(fabs(out.theta_ref[j] - theta[j]) < 1e-12);
    }
    CHECK(ifpc_tick(0, &gains, theta, dtheta, 0, &ref, &out) == IFPC_BAD_ARG);
    CHECK(ifpc_tick(&st, 0, theta, dtheta, 0, &ref, &out) == IFPC_BAD_ARG);
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, 0) == IFPC_BAD_ARG);
    ref.phase = 5;
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) == IFPC_BAD_ARG);
    ref.phase = IFPC_DOUBLE; /* no second foot given to ifpc_init */
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) == IFPC_BAD_ARG);
    ref.phase = IFPC_SINGLE;
    /* NaN / limits: error, memory untouched, references held */
    memcpy(&twin, &st, sizeof st);
    memcpy(bad, theta, sizeof bad);
    bad[0] = NAN;
    CHECK(ifpc_tick(&st, &gains, bad, dtheta, 0, &ref, &out2) == IFPC_BAD_INPUT);
    CHECK(memcmp(&twin, &st, sizeof st) == 0);
    CHECK(memcmp(out2.theta_ref, out.theta_ref, sizeof out.theta_ref) == 0);
    bad[0] = theta[0];
    bad[IFPC_NJ - 1] = 100.0;
    CHECK(ifpc_tick(&st, &gains, bad, dtheta, 0, &ref, &out2) == IFPC_OUT_OF_LIMITS);
    CHECK(memcmp(&twin, &st, sizeof st) == 0);
    CHECK(ifpc_reset(&st, bad, 0) == IFPC_OUT_OF_LIMITS);
    CHECK(!st.ready);
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out2) == IFPC_NOT_READY);
    CHECK(ifpc_reset(&st, theta, 0) == IFPC_OK);
    CHECK(ifpc_status_str(IFPC_DAMPED)[0] != '\0' && ifpc_status_str(12345)[0] != '\0');
    CHECK(ifpc_sizeof(IFPC_STRUCT_STATE) == sizeof(ifpc_state_t) && ifpc_sizeof((ifpc_struct_t)9) == 0);
    CHECK(ifpc_dim(IFPC_DIM_NJ) == IFPC_NJ && ifpc_dim(IFPC_DIM_NT) == IFPC_NT && ifpc_dim(IFPC_DIM_NE) == IFPC_NE);
    CHECK(ifpc_dim(IFPC_DIM_PLANAR) == IFPC_PLANAR && ifpc_dim((ifpc_dim_t)4) == -1);
    CHECK(ifpc_model_vector((ifpc_vector_t)3, bad) == 1 && ifpc_model_vector(IFPC_VECTOR_THETA_MIN, 0) == 1);
}

/* Counts the fields of an X-macro list of ifpc.h. */
#define COUNT_SCALAR(type, name) +1
#define COUNT_VECTOR(type, name, n) +1
#define COUNT_MATRIX(type, name, nr, nc) +1

/* ifpc_layout against the compiler's own layout: every field in order, no overlap, sizes from the element type and shape. */
static void test_layout_struct(ifpc_struct_t which, int n_fields)
{
    const char *name;
    size_t offset, size, end = 0;
    int i, type, shape[2];
    for (i = 0; ifpc_layout(which, i, &name, &offset, &size, &type, shape) == 0; ++i) {
        size_t elem = type == IFPC_TYPE_REAL ? sizeof(ifpc_real) : type == IFPC_TYPE_INT ? sizeof(int) : sizeof(unsigned);
        size_t count = (size_t)(shape[0] ? shape[0] : 1) * (size_t)(shape[1] ? shape[1] : 1);
        CHECK(type == IFPC_TYPE_REAL || type == IFPC_TYPE_INT || type == IFPC_TYPE_UNSIGNED);
        CHECK(shape[0] >= 0 && shape[1] >= 0 && !(shape[0] == 0 && shape[1] > 0));
        CHECK(size == elem * count);
        CHECK(offset >= end && offset % elem == 0); /* in struct order, no overlap */
        end = offset + size;
        CHECK(name[0] != '\0');
    }
    CHECK(i == n_fields);
    CHECK(end <= ifpc_sizeof(which) && ifpc_sizeof(which) - end < sizeof(ifpc_real) + sizeof(int));
    CHECK(ifpc_layout(which, -1, 0, 0, 0, 0, 0) == 1 && ifpc_layout(which, n_fields, 0, 0, 0, 0, 0) == 1);
}

static void test_layout(void)
{
    const char *name;
    size_t offset, size;
    int type, shape[2], i, found = 0;
    test_layout_struct(IFPC_STRUCT_GAINS, 0 IFPC_GAINS_FIELDS(COUNT_SCALAR, COUNT_VECTOR, COUNT_MATRIX));
    test_layout_struct(IFPC_STRUCT_REF, 0 IFPC_REF_FIELDS(COUNT_SCALAR, COUNT_VECTOR, COUNT_MATRIX));
    test_layout_struct(IFPC_STRUCT_OUT, 0 IFPC_OUT_FIELDS(COUNT_SCALAR, COUNT_VECTOR, COUNT_MATRIX));
    CHECK(ifpc_layout(IFPC_STRUCT_STATE, 0, &name, &offset, &size, &type, shape) == 1); /* opaque */
    CHECK(ifpc_layout((ifpc_struct_t)7, 0, &name, &offset, &size, &type, shape) == 1);
    CHECK(ifpc_sizeof(IFPC_STRUCT_GAINS) == sizeof(ifpc_gains_t) && ifpc_sizeof(IFPC_STRUCT_REF) == sizeof(ifpc_ref_t) &&
          ifpc_sizeof(IFPC_STRUCT_OUT) == sizeof(ifpc_out_t));
    /* spot checks of each kind of field */
    for (i = 0; ifpc_layout(IFPC_STRUCT_GAINS, i, &name, &offset, &size, &type, shape) == 0; ++i) {
        if (strcmp(name, "kP_v") == 0) {
            found |= 1;
            CHECK(offset == offsetof(ifpc_gains_t, kP_v) && size == sizeof gains.kP_v && type == IFPC_TYPE_REAL);
            CHECK(shape[0] == IFPC_NE1 && shape[1] == IFPC_NT);
        }
        if (strcmp(name, "kJ_v") == 0) {
            found |= 2;
            CHECK(offset == offsetof(ifpc_gains_t, kJ_v) && shape[0] == IFPC_NJ && shape[1] == 0);
        }
        if (strcmp(name, "inertia_weighted") == 0) {
            found |= 4;
            CHECK(offset == offsetof(ifpc_gains_t, inertia_weighted) && type == IFPC_TYPE_INT && shape[0] == 0 && shape[1] == 0);
        }
    }
    for (i = 0; ifpc_layout(IFPC_STRUCT_OUT, i, &name, &offset, &size, &type, shape) == 0; ++i)
        if (strcmp(name, "flags") == 0) {
            found |= 8;
            CHECK(offset == offsetof(ifpc_out_t, flags) && type == IFPC_TYPE_UNSIGNED);
        }
    for (i = 0; ifpc_layout(IFPC_STRUCT_REF, i, &name, &offset, &size, &type, shape) == 0; ++i)
        if (strcmp(name, "ext_pose") == 0) {
            found |= 16;
            CHECK(offset == offsetof(ifpc_ref_t, ext_pose) && shape[0] == IFPC_NE1 && shape[1] == 16);
        }
    CHECK(found == 31);
}

/* The joint sets of ifpc_init by their enum names. */
static void test_joint_sets(void)
{
    int idx[IFPC_NJ], n, k, seen[IFPC_NJ];
    ifpc_joint_set_t which;
    CHECK(ifpc_init(&st, 0.005, -1) == IFPC_OK);
    CHECK(ifpc_joint_set(&st, IFPC_JOINT_SET_SUPPORT, idx) == st.n_support && st.n_support >= IFPC_NT);
    for (k = 0; k < st.n_support; ++k)
        CHECK(idx[k] == st.support[k]);
    CHECK(ifpc_joint_set(&st, IFPC_JOINT_SET_SECOND_FOOT, idx) == 0);
    CHECK(ifpc_joint_set(&st, IFPC_JOINT_SET_POSTURE, idx) == st.n_posture);
    CHECK(ifpc_joint_set(&st, (ifpc_joint_set_t)3, idx) == -1 && ifpc_joint_set(&st, IFPC_JOINT_SET_SUPPORT, 0) == -1);
    /* the three sets do not overlap */
    for (k = 0; k < IFPC_NJ; ++k)
        seen[k] = 0;
    for (which = IFPC_JOINT_SET_SUPPORT; which <= IFPC_JOINT_SET_POSTURE; which = (ifpc_joint_set_t)(which + 1)) {
        n = ifpc_joint_set(&st, which, idx);
        for (k = 0; k < n; ++k)
            seen[idx[k]]++;
    }
    for (k = 0; k < IFPC_NJ; ++k)
        CHECK(seen[k] <= 1);
}

/* max |D21 ddtheta + vC2 - uF| over random states and references, in single and (if any) double support. */
static void test_force_law(int second_foot)
{
    double theta[IFPC_NJ], dtheta[IFPC_NJ], lo[IFPC_NJ], hi[IFPC_NJ], worst = 0.0;
    int k, j, r, e, phase;
    ifpc_model_vector(IFPC_VECTOR_THETA_MIN, lo);
    ifpc_model_vector(IFPC_VECTOR_THETA_MAX, hi);
    CHECK(ifpc_init(&st, 0.005, second_foot) == IFPC_OK);
    for (phase = 0; phase <= (second_foot >= 0); ++phase)
        for (k = 0; k < 20; ++k) {
            model_posture(theta);
            for (j = 0; j < IFPC_NJ; ++j) {
                theta[j] += 0.1 * urand();
                if (theta[j] < lo[j]) theta[j] = lo[j];
                if (theta[j] > hi[j]) theta[j] = hi[j];
                dtheta[j] = 0.5 * urand();
            }
            CHECK(ifpc_reset(&st, theta, dtheta) == IFPC_OK);
            ifpc_ref_hold(&st, &ref);
            ref.phase = phase;
            for (r = 0; r < IFPC_NT; ++r) {
                ref.Q[r] = 10.0 * urand();
                ref.iQ[r] = urand();
                ref.iiQ[r] += 0.5 * urand();
            }
            for (e = 0; e < IFPC_NE; ++e)
                for (r = 0; r < 3; ++r)
                    ref.ext_pose[e][r * 4 + 3] += 0.01 * urand();
            if (ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) != IFPC_OK) {
                CHECK(out.status == IFPC_OK);
                continue;
            }
            IFPC_TERMS(theta, dtheta, &terms);
            for (r = 0; r < IFPC_NT; ++r) {
                double s = terms.vc2[r] - out.uF[r];
                for (j = 0; j < IFPC_NJ; ++j)
                    s += terms.d21[r * IFPC_NJ + j] * out.ddtheta_ref[j];
                if (fabs(s) > worst)
                    worst = fabs(s);
                if (phase == IFPC_DOUBLE)
                    CHECK(fabs(out.closure_vel[r]) < 1e-9);
            }
            for (j = 0; j < IFPC_NJ; ++j) { /* torque mode, eq. 13 */
                double s = terms.bias[j] + terms.gravity[j] - out.tau[j];
                int c;
                for (c = 0; c < IFPC_NJ; ++c)
                    s += terms.mass_matrix[j * IFPC_NJ + c] * out.ddtheta_ref[c];
                CHECK(fabs(s) < 1e-9);
            }
        }
    printf("force law: max |D21 ddtheta + vC2 - uF| = %.3g (second foot %d)\n", worst, second_foot);
    CHECK(worst < 1e-9);
}

/* The straight support leg: ill-conditioned D21_RF -> IFPC_DAMPED with finite outputs. */
static void test_straight_leg(void)
{
    double theta[IFPC_NJ], dtheta[IFPC_NJ] = {0};
    int k;
    CHECK(ifpc_init(&st, 0.005, -1) == IFPC_OK);
    model_posture(theta);
    for (k = 0; k < st.n_support; ++k)
        theta[st.support[k]] = 0.0;
    CHECK(ifpc_reset(&st, theta, 0) == IFPC_OK);
    ifpc_ref_hold(&st, &ref);
    ref.iiQ[0] += 0.5;
    CHECK(ifpc_tick(&st, &gains, theta, dtheta, 0, &ref, &out) == IFPC_DAMPED);
    CHECK((out.flags & IFPC_FLAG_SUPPORT_DAMPED) != 0);
    CHECK(ifpc_la_all_finite(IFPC_NJ, out.ddtheta_ref) && ifpc_la_all_finite(IFPC_NJ, out.theta_ref));
    CHECK(out.rcond_support < gains.rcond_support);
}

int main(void)
{
    int foot = -1;
    test_lu_and_estimator();
    test_cholesky();
    test_solve_damped();
    test_gram_solve();
    test_so3_log();
    test_controller_basics();
    test_layout();
    test_joint_sets();
    test_force_law(-1);
#if IFPC_NE > 0
    {
        /* the extremity whose chain has NT joints and none shared is a candidate second foot; use the last one */
        static const char *names[] = IFPC_M(_EXT_NAMES);
        int e;
        for (e = 0; e < IFPC_NE; ++e)
            if (strstr(names[e], "foot"))
                foot = e;
    }
#endif
    if (foot >= 0)
        test_force_law(foot);
    test_straight_leg();
    printf("%s %d checks, %d failed\n", n_failed ? "FAILED" : "ALL OK", n_checks, n_failed);
    return n_failed ? 1 : 0;
}
