/*
 * ifpc_linalg: small dense linear algebra for the IFPC runtime. See ifpc_linalg.h.
 */
#include "ifpc_linalg.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

int ifpc_la_lu(int n, ifpc_real *a, int *piv)
{
    int i, j, k, singular = 0;
    for (k = 0; k < n; ++k) {
        int p = k;
        ifpc_real best = IFPC_FABS(a[k * n + k]), inv;
        for (i = k + 1; i < n; ++i) {
            ifpc_real v = IFPC_FABS(a[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if (p != k) {
            for (j = 0; j < n; ++j) {
                ifpc_real t = a[k * n + j];
                a[k * n + j] = a[p * n + j];
                a[p * n + j] = t;
            }
        }
        if (best == IFPC_C(0.0)) {
            singular = 1;
            continue;
        }
        inv = IFPC_C(1.0) / a[k * n + k];
        for (i = k + 1; i < n; ++i) {
            ifpc_real f = a[i * n + k] * inv;
            a[i * n + k] = f;
            for (j = k + 1; j < n; ++j)
                a[i * n + j] -= f * a[k * n + j];
        }
        a[k * n + k] = inv; /* the diagonal keeps 1 / U_kk: the solves multiply */
    }
    return singular;
}

void ifpc_la_lu_solve(int n, const ifpc_real *lu, const int *piv, ifpc_real *b, int trans)
{
    int i, j;
    if (!trans) {
        /* P A = L U: apply the swaps, then L y = P b, then U x = y. */
        for (i = 0; i < n; ++i) {
            if (piv[i] != i) {
                ifpc_real t = b[i];
                b[i] = b[piv[i]];
                b[piv[i]] = t;
            }
        }
        for (i = 0; i < n; ++i) {
            ifpc_real s = b[i];
            for (j = 0; j < i; ++j)
                s -= lu[i * n + j] * b[j];
            b[i] = s;
        }
        for (i = n - 1; i >= 0; --i) {
            ifpc_real s = b[i];
            for (j = i + 1; j < n; ++j)
                s -= lu[i * n + j] * b[j];
            b[i] = s * lu[i * n + i];
        }
    } else {
        /* A^T = U^T L^T P: U^T z = b, L^T y = z, x = P^T y. */
        for (i = 0; i < n; ++i) {
            ifpc_real s = b[i];
            for (j = 0; j < i; ++j)
                s -= lu[j * n + i] * b[j];
            b[i] = s * lu[i * n + i];
        }
        for (i = n - 1; i >= 0; --i) {
            ifpc_real s = b[i];
            for (j = i + 1; j < n; ++j)
                s -= lu[j * n + i] * b[j];
            b[i] = s;
        }
        for (i = n - 1; i >= 0; --i) {
            if (piv[i] != i) {
                ifpc_real t = b[i];
                b[i] = b[piv[i]];
                b[piv[i]] = t;
            }
        }
    }
}

int ifpc_la_chol(int n, ifpc_real *a)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        ifpc_real d = a[j * n + j], inv;
        for (k = 0; k < j; ++k)
            d -= a[j * n + k] * a[j * n + k];
        if (!(d > IFPC_C(0.0)))
            return 1; /* also catches NaN */
        inv = IFPC_C(1.0) / IFPC_SQRT(d);
        for (i = j + 1; i < n; ++i) {
            ifpc_real s = a[i * n + j];
            for (k = 0; k < j; ++k)
                s -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = s * inv;
        }
        a[j * n + j] = inv; /* the diagonal keeps 1 / L_jj: the solves multiply */
        for (i = 0; i < j; ++i)
            a[i * n + j] = IFPC_C(0.0); /* keep the upper triangle clean */
    }
    return 0;
}

void ifpc_la_chol_solve_l(int n, const ifpc_real *l, ifpc_real *b, int trans)
{
    int i, j;
    if (!trans) {
        for (i = 0; i < n; ++i) {
            ifpc_real s = b[i];
            for (j = 0; j < i; ++j)
                s -= l[i * n + j] * b[j];
            b[i] = s * l[i * n + i];
        }
    } else {
        for (i = n - 1; i >= 0; --i) {
            ifpc_real s = b[i];
            for (j = i + 1; j < n; ++j)
                s -= l[j * n + i] * b[j];
            b[i] = s * l[i * n + i];
        }
    }
}

void ifpc_la_chol_solve(int n, const ifpc_real *l, ifpc_real *b)
{
    ifpc_la_chol_solve_l(n, l, b, 0);
    ifpc_la_chol_solve_l(n, l, b, 1);
}

ifpc_real ifpc_la_norm1(int m, int n, const ifpc_real *a)
{
    ifpc_real best = IFPC_C(0.0);
    int i, j;
    for (j = 0; j < n; ++j) {
        ifpc_real s = IFPC_C(0.0);
        for (i = 0; i < m; ++i)
            s += IFPC_FABS(a[i * n + j]);
        if (s > best)
            best = s;
    }
    return best;
}

/* The solver behind the estimator: LU (with transpose) or Cholesky (symmetric). */
typedef struct {
    int n;
    const ifpc_real *f;
    const int *piv; /* NULL: Cholesky */
} solver_t;

static void solve(const solver_t *s, ifpc_real *x, int trans)
{
    if (s->piv)
        ifpc_la_lu_solve(s->n, s->f, s->piv, x, trans);
    else
        ifpc_la_chol_solve(s->n, s->f, x);
}

static ifpc_real sum_abs(int n, const ifpc_real *x)
{
    ifpc_real s = IFPC_C(0.0);
    int i;
    for (i = 0; i < n; ++i)
        s += IFPC_FABS(x[i]);
    return s;
}

/* Hager (1984) / Higham (1988, LAPACK dlacon) estimate of ||A^-1||_1, a lower bound that is almost always within a factor 3. */
static ifpc_real inv_norm1(const solver_t *s, ifpc_real *w)
{
    int n = s->n, i, it, jmax = 0;
    ifpc_real *x = w, *z = w + n;
    ifpc_real est = IFPC_C(0.0), alt;
    if (n <= 0)
        return IFPC_C(0.0);
    for (i = 0; i < n; ++i)
        x[i] = IFPC_C(1.0) / (ifpc_real)n;
    for (it = 0; it < IFPC_LA_NORMEST_ITERS; ++it) {
        ifpc_real e, zmax = -IFPC_C(1.0), ztx = IFPC_C(0.0);
        solve(s, x, 0);
        e = sum_abs(n, x);
        if (it > 0 && e <= est)
            break;
        est = e;
        for (i = 0; i < n; ++i)
            z[i] = x[i] >= IFPC_C(0.0) ? IFPC_C(1.0) : -IFPC_C(1.0);
        solve(s, z, 1);
        /* ztx = z^T x for the previous x, which was e_jmax (or the uniform vector at it = 0) */
        if (it == 0) {
            for (i = 0; i < n; ++i)
                ztx += z[i] / (ifpc_real)n;
        } else {
            ztx = z[jmax];
        }
        for (i = 0; i < n; ++i) {
            if (IFPC_FABS(z[i]) > zmax) {
                zmax = IFPC_FABS(z[i]);
                jmax = i;
            }
        }
        if (it > 0 && zmax <= ztx)
            break;
        for (i = 0; i < n; ++i)
            x[i] = IFPC_C(0.0);
        x[jmax] = IFPC_C(1.0);
    }
    /* Higham's extra test vector guards against the rare underestimates. */
    for (i = 0; i < n; ++i)
        x[i] = (i % 2 ? -IFPC_C(1.0) : IFPC_C(1.0)) * (IFPC_C(1.0) + (n > 1 ? (ifpc_real)i / (ifpc_real)(n - 1) : IFPC_C(0.0)));
    solve(s, x, 0);
    alt = IFPC_C(2.0) * sum_abs(n, x) / (IFPC_C(3.0) * (ifpc_real)n);
    return alt > est ? alt : est;
}

ifpc_real ifpc_la_lu_inv_norm1(int n, const ifpc_real *lu, const int *piv, ifpc_real *w)
{
    solver_t s;
    s.n = n;
    s.f = lu;
    s.piv = piv;
    return inv_norm1(&s, w);
}

ifpc_real ifpc_la_chol_inv_norm1(int n, const ifpc_real *l, ifpc_real *w)
{
    solver_t s;
    s.n = n;
    s.f = l;
    s.piv = 0;
    return inv_norm1(&s, w);
}

void ifpc_la_gemv(int m, int n, const ifpc_real *a, const ifpc_real *x, ifpc_real *y)
{
    int i, j;
    for (i = 0; i < m; ++i) {
        ifpc_real s = IFPC_C(0.0);
        for (j = 0; j < n; ++j)
            s += a[i * n + j] * x[j];
        y[i] = s;
    }
}

/* g[p p] = A A^T (m < n, p = m) or A^T A (m > n, p = n), full symmetric. */
static void gram(int m, int n, const ifpc_real *a, ifpc_real *g)
{
    int i, j, k;
    if (m <= n) {
        for (i = 0; i < m; ++i)
            for (j = 0; j <= i; ++j) {
                ifpc_real s = IFPC_C(0.0);
                for (k = 0; k < n; ++k)
                    s += a[i * n + k] * a[j * n + k];
                g[i * m + j] = s;
                g[j * m + i] = s;
            }
    } else {
        for (i = 0; i < n; ++i)
            for (j = 0; j <= i; ++j) {
                ifpc_real s = IFPC_C(0.0);
                for (k = 0; k < m; ++k)
                    s += a[k * n + i] * a[k * n + j];
                g[i * n + j] = s;
                g[j * n + i] = s;
            }
    }
}

int ifpc_la_solve_damped(int m, int n, const ifpc_real *a, const ifpc_real *b, ifpc_real *x, ifpc_real rcond_min,
                         ifpc_real *w, int *iw, ifpc_la_info_t *info)
{
    int p = m > n ? m : n;
    int q = m < n ? m : n; /* size of the Gram matrix */
    ifpc_real *f = w;           /* p x p: LU of A, or the Gram matrix */
    ifpc_real *g = w + p * p;   /* p x p: damped Gram matrix */
    ifpc_real *y = g + p * p;   /* p */
    ifpc_real *t = y + p;       /* 2 p: estimator scratch */
    ifpc_real rc = IFPC_C(0.0), s = IFPC_C(0.0), lambda;
    int i, j;
    info->rcond = IFPC_C(0.0);
    info->lambda = IFPC_C(0.0);
    info->damped = 0;
    for (j = 0; j < n; ++j)
        x[j] = IFPC_C(0.0);
    if (m <= 0 || n <= 0)
        return 0;

    if (m == n) {
        for (i = 0; i < n * n; ++i)
            f[i] = a[i];
        s = ifpc_la_norm1(n, n, a);
        if (s > IFPC_C(0.0) && !ifpc_la_lu(n, f, iw)) {
            ifpc_real inv = ifpc_la_lu_inv_norm1(n, f, iw, t);
            rc = inv > IFPC_C(0.0) ? IFPC_C(1.0) / (s * inv) : IFPC_C(0.0);
        }
        if (!(rc == rc))
            rc = IFPC_C(0.0);
        info->rcond = rc;
        if (rc >= rcond_min && rc > IFPC_C(0.0)) {
            for (i = 0; i < n; ++i)
                x[i] = b[i];
            ifpc_la_lu_solve(n, f, iw, x, 0);
            return 0;
        }
        gram(m, n, a, f); /* the damped branch works on A A^T */
    } else {
        ifpc_real gn;
        gram(m, n, a, f);
        gn = ifpc_la_norm1(q, q, f);
        s = IFPC_SQRT(gn);
        for (i = 0; i < q * q; ++i)
            g[i] = f[i];
        if (gn > IFPC_C(0.0) && !ifpc_la_chol(q, g)) {
            ifpc_real inv = ifpc_la_chol_inv_norm1(q, g, t);
            rc = inv > IFPC_C(0.0) ? IFPC_SQRT(IFPC_C(1.0) / (gn * inv)) : IFPC_C(0.0);
        }
        if (!(rc == rc))
            rc = IFPC_C(0.0);
        info->rcond = rc;
        if (rc >= rcond_min && rc > IFPC_C(0.0)) {
            if (m < n) { /* x = A^T (A A^T)^-1 b */
                for (i = 0; i < m; ++i)
                    y[i] = b[i];
                ifpc_la_chol_solve(m, g, y);
                for (j = 0; j < n; ++j) {
                    ifpc_real v = IFPC_C(0.0);
                    for (i = 0; i < m; ++i)
                        v += a[i * n + j] * y[i];
                    x[j] = v;
                }
            } else { /* x = (A^T A)^-1 A^T b */
                for (j = 0; j < n; ++j) {
                    ifpc_real v = IFPC_C(0.0);
                    for (i = 0; i < m; ++i)
                        v += a[i * n + j] * b[i];
                    x[j] = v;
                }
                ifpc_la_chol_solve(n, g, x);
            }
            return 0;
        }
    }

    /* Damped least squares on the Gram matrix f (q x q). */
    info->damped = 1;
    if (!(s > IFPC_C(0.0)) || !(s < IFPC_HUGE))
        return s == IFPC_C(0.0) ? 0 : 1; /* A = 0: x = 0 is the damped answer */
    {
        ifpc_real r = rc / rcond_min;
        lambda = rcond_min * s * IFPC_SQRT(r < IFPC_C(1.0) ? IFPC_C(1.0) - r * r : IFPC_C(0.0));
    }
    if (lambda < IFPC_LA_LAMBDA_FLOOR * s)
        lambda = IFPC_LA_LAMBDA_FLOOR * s;
    info->lambda = lambda;
    for (i = 0; i < q * q; ++i)
        g[i] = f[i];
    for (i = 0; i < q; ++i)
        g[i * q + i] += lambda * lambda;
    if (ifpc_la_chol(q, g)) {
        for (j = 0; j < n; ++j)
            x[j] = IFPC_C(0.0);
        return 1;
    }
    if (m <= n) {
        for (i = 0; i < m; ++i)
            y[i] = b[i];
        ifpc_la_chol_solve(m, g, y);
        for (j = 0; j < n; ++j) {
            ifpc_real v = IFPC_C(0.0);
            for (i = 0; i < m; ++i)
                v += a[i * n + j] * y[i];
            x[j] = v;
        }
    } else {
        for (j = 0; j < n; ++j) {
            ifpc_real v = IFPC_C(0.0);
            for (i = 0; i < m; ++i)
                v += a[i * n + j] * b[i];
            x[j] = v;
        }
        ifpc_la_chol_solve(n, g, x);
    }
    return 0;
}

void ifpc_la_so3_log(const ifpc_real *r, ifpc_real *w)
{
    ifpc_real c = IFPC_C(0.5) * (r[0] + r[4] + r[8] - IFPC_C(1.0));
    ifpc_real v[3], sn, th;
    int i;
    v[0] = IFPC_C(0.5) * (r[7] - r[5]);
    v[1] = IFPC_C(0.5) * (r[2] - r[6]);
    v[2] = IFPC_C(0.5) * (r[3] - r[1]);
    sn = IFPC_SQRT(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (c > IFPC_C(1.0))
        c = IFPC_C(1.0);
    if (c < -IFPC_C(1.0))
        c = -IFPC_C(1.0);
    if (c > -IFPC_C(0.9)) {
        /* theta = atan2(sin, cos) keeps full precision for small angles */
        th = IFPC_ATAN2(sn, c);
        if (sn > IFPC_TINY) {
            ifpc_real k = th / sn;
            for (i = 0; i < 3; ++i)
                w[i] = k * v[i];
        } else {
            for (i = 0; i < 3; ++i)
                w[i] = v[i];
        }
        return;
    }
    /* Near pi: the axis from the symmetric part, B = (R + R^T) / 2 - c I = (1 - c) a a^T. */
    {
        ifpc_real bm[9], a[3], norm;
        int k = 0;
        th = IFPC_ATAN2(sn, c);
        for (i = 0; i < 3; ++i) {
            int j;
            for (j = 0; j < 3; ++j)
                bm[i * 3 + j] = IFPC_C(0.5) * (r[i * 3 + j] + r[j * 3 + i]) - (i == j ? c : IFPC_C(0.0));
        }
        if (bm[4] > bm[k * 4])
            k = 1;
        if (bm[8] > bm[k * 4])
            k = 2;
        norm = IFPC_SQRT(bm[k * 4] > IFPC_C(0.0) ? bm[k * 4] : IFPC_C(0.0));
        if (!(norm > IFPC_C(0.0))) {
            w[0] = w[1] = w[2] = IFPC_C(0.0);
            return;
        }
        for (i = 0; i < 3; ++i)
            a[i] = bm[k * 3 + i] / norm;
        norm = IFPC_SQRT(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        if (a[0] * v[0] + a[1] * v[1] + a[2] * v[2] < IFPC_C(0.0))
            norm = -norm;
        for (i = 0; i < 3; ++i)
            w[i] = th * a[i] / norm;
    }
}

int ifpc_la_all_finite(int n, const ifpc_real *x)
{
    /* A double is NaN or +-Inf exactly when its exponent bits are all ones. Integer tests,
       four independent lanes (the compiler may not reorder a floating-point reduction). */
#if IFPC_FLOAT
    const uint32_t e = 0x7f800000UL; /* IEEE 754 binary32 */
    uint32_t u[4];
#else
    const uint64_t e = 0x7ff0000000000000ULL;
    uint64_t u[4];
#endif
    int i = 0, b0 = 0, b1 = 0, b2 = 0, b3 = 0;
    for (; i + 4 <= n; i += 4) {
        memcpy(u, &x[i], sizeof u);
        b0 |= (u[0] & e) == e;
        b1 |= (u[1] & e) == e;
        b2 |= (u[2] & e) == e;
        b3 |= (u[3] & e) == e;
    }
    for (; i < n; ++i) {
        memcpy(u, &x[i], sizeof u[0]);
        b0 |= (u[0] & e) == e;
    }
    return !(b0 | b1 | b2 | b3);
}
