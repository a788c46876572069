/*
 * ifpc_linalg: small dense linear algebra for the IFPC runtime. See ifpc_linalg.h.
 */
#include "ifpc_linalg.h"

#include <math.h>
#include <string.h>

/* sum_k a[k] b[k], k < n, in two interleaved partial sums. */
static inline ifpc_real dot(int n, const ifpc_real *a, const ifpc_real *b)
{
    ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0);
    int k;
    for (k = 0; k + 2 <= n; k += 2) {
        s0 += a[k] * b[k];
        s1 += a[k + 1] * b[k + 1];
    }
    if (k < n)
        s0 += a[k] * b[k];
    return s0 + s1;
}

/* *s0 = sum_k a0[k] b[k] and *s1 = sum_k a1[k] b[k], k < n: two rows against one vector (dot's sums each). */
static inline void dot2(int n, const ifpc_real *a0, const ifpc_real *a1, const ifpc_real *b, ifpc_real *s0, ifpc_real *s1)
{
    ifpc_real u0 = IFPC_C(0.0), u1 = IFPC_C(0.0), v0 = IFPC_C(0.0), v1 = IFPC_C(0.0);
    int k;
    for (k = 0; k + 2 <= n; k += 2) {
        u0 += a0[k] * b[k];
        u1 += a0[k + 1] * b[k + 1];
        v0 += a1[k] * b[k];
        v1 += a1[k + 1] * b[k + 1];
    }
    if (k < n) {
        u0 += a0[k] * b[k];
        v0 += a1[k] * b[k];
    }
    *s0 = u0 + u1;
    *s1 = v0 + v1;
}

int ifpc_la_lu(int n, ifpc_real *a, int *piv)
{
    int i, j, k, singular = 0;
    for (k = 0; k < n; ++k) {
        ifpc_real *rk = a + k * n;
        int p = k;
        ifpc_real best = IFPC_FABS(rk[k]), inv;
        for (i = k + 1; i < n; ++i) {
            ifpc_real v = IFPC_FABS(a[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if (p != k) {
            ifpc_real *rp = a + p * n;
            for (j = 0; j < n; ++j) {
                ifpc_real t = rk[j];
                rk[j] = rp[j];
                rp[j] = t;
            }
        }
        if (best == IFPC_C(0.0)) {
            singular = 1;
            continue;
        }
        inv = IFPC_C(1.0) / rk[k];
        for (i = k + 1; i + 2 <= n; i += 2) { /* two rows at a time, sharing the pivot row */
            ifpc_real *ri = a + i * n, *rn = ri + n;
            const ifpc_real f = ri[k] * inv, h = rn[k] * inv;
            ri[k] = f;
            rn[k] = h;
            for (j = k + 1; j < n; ++j) {
                ri[j] -= f * rk[j];
                rn[j] -= h * rk[j];
            }
        }
        if (i < n) {
            ifpc_real *ri = a + i * n;
            const ifpc_real f = ri[k] * inv;
            ri[k] = f;
            for (j = k + 1; j < n; ++j)
                ri[j] -= f * rk[j];
        }
        rk[k] = inv; /* the diagonal keeps 1 / U_kk: the solves multiply */
    }
    return singular;
}

/* P b: the row swaps of ifpc_la_lu applied to b[n], in order. */
static void lu_permute(int n, const int *piv, ifpc_real *b)
{
    int i;
    for (i = 0; i < n; ++i) {
        const int p = piv[i];
        if (p != i) {
            ifpc_real t = b[i];
            b[i] = b[p];
            b[p] = t;
        }
    }
}

void ifpc_la_lu_solve(int n, const ifpc_real *lu, const int *piv, ifpc_real *b, int trans)
{
    int i, j;
    if (!trans) {
        /* P A = L U: apply the swaps, then L y = P b, then U x = y. */
        lu_permute(n, piv, b);
        for (i = 1; i < n; ++i)
            b[i] -= dot(i, lu + i * n, b);
        for (i = n - 1; i >= 0; --i) {
            const ifpc_real *ri = lu + i * n;
            b[i] = (b[i] - dot(n - 1 - i, ri + i + 1, b + i + 1)) * ri[i];
        }
    } else {
        /* A^T = U^T L^T P: U^T z = b, L^T y = z, x = P^T y; column-oriented (rows of the factors are contiguous). */
        for (i = 0; i < n; ++i) {
            const ifpc_real *ri = lu + i * n;
            const ifpc_real z = b[i] * ri[i];
            b[i] = z;
            for (j = i + 1; j < n; ++j)
                b[j] -= ri[j] * z;
        }
        for (i = n - 1; i > 0; --i) {
            const ifpc_real *ri = lu + i * n;
            const ifpc_real z = b[i];
            for (j = 0; j < i; ++j)
                b[j] -= ri[j] * z;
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
        ifpc_real *rj = a + j * n;
        ifpc_real d = rj[j], inv;
        for (k = 0; k < j; ++k)
            d -= rj[k] * rj[k];
        if (!(d > IFPC_C(0.0)))
            return 1; /* also catches NaN */
        inv = IFPC_C(1.0) / IFPC_SQRT(d);
        for (i = j + 1; i < n; ++i) {
            ifpc_real *ri = a + i * n;
            ifpc_real s = ri[j];
            for (k = 0; k < j; ++k)
                s -= ri[k] * rj[k];
            ri[j] = s * inv;
        }
        rj[j] = inv; /* the diagonal keeps 1 / L_jj: the solves multiply */
        for (k = j + 1; k < n; ++k)
            rj[k] = IFPC_C(0.0); /* keep the upper triangle clean (row j is final) */
    }
    return 0;
}

void ifpc_la_chol_solve_l(int n, const ifpc_real *l, ifpc_real *b, int trans)
{
    int i, j;
    if (!trans) {
        for (i = 0; i < n; ++i) {
            const ifpc_real *ri = l + i * n;
            ifpc_real s = b[i];
            for (j = 0; j < i; ++j)
                s -= ri[j] * b[j];
            b[i] = s * ri[i];
        }
    } else {
        /* column-oriented: row i of L is column i of L^T */
        for (i = n - 1; i >= 0; --i) {
            const ifpc_real *ri = l + i * n;
            ifpc_real z = b[i] * ri[i];
            b[i] = z;
            for (j = 0; j < i; ++j)
                b[j] -= ri[j] * z;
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

/*
 * Private factor formats, whose triangular solves all run along contiguous rows with a recurrence through the
 * latest unknown of one multiply and one subtract (the dot product with the older unknowns is off the critical
 * path):
 *   ldl_both   A = L D L^T of a symmetric positive definite matrix (no square root), L unit lower triangular:
 *              L_ij below the diagonal, L_ji above it (row i of L^T), 1 / D_i on the diagonal;
 *   lu_scaled  the factors of ifpc_la_lu with the rows of U divided by U_ii (1 / U_ii stays on the diagonal).
 */

/* ldl_both: factors the n x n matrix a in place (lower triangle read); t[n], dg[n] scratch; returns 0, or 1 if a
   pivot D_j is not positive (A not positive definite). */
static int ldl_both(int n, ifpc_real *a, ifpc_real *t, ifpc_real *dg)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        ifpc_real *rj = a + j * n, d, inv, s0, s1;
        for (k = 0; k < j; ++k)
            t[k] = rj[k] * dg[k]; /* L_jk D_k */
        d = rj[j] - dot(j, rj, t);
        if (!(d > IFPC_C(0.0)))
            return 1; /* also catches NaN */
        inv = IFPC_C(1.0) / d;
        dg[j] = d;
        for (i = j + 1; i + 2 <= n; i += 2) { /* two rows at a time */
            ifpc_real *ri = a + i * n, *rn = ri + n;
            dot2(j, ri, rn, t, &s0, &s1);
            s0 = (ri[j] - s0) * inv;
            s1 = (rn[j] - s1) * inv;
            ri[j] = s0;
            rj[i] = s0;
            rn[j] = s1;
            rj[i + 1] = s1;
        }
        if (i < n) {
            ifpc_real *ri = a + i * n;
            const ifpc_real v = (ri[j] - dot(j, ri, t)) * inv;
            ri[j] = v;
            rj[i] = v;
        }
        rj[j] = inv;
    }
    return 0;
}

/* Solves L D L^T x = b in place in x[n] with the factor of ldl_both; x[k] = 0 for k < lead (a known zero head).
   Two rows at a time: the dot products over the known unknowns together, then the newest one. */
static void ldl_both_solve(int n, const ifpc_real *f, ifpc_real *x, int lead)
{
    int i;
    ifpc_real s0, s1;
    for (i = lead + 1; i + 2 <= n; i += 2) {
        const ifpc_real *ri = f + i * n, *rn = ri + n;
        dot2(i - lead, ri + lead, rn + lead, x + lead, &s0, &s1);
        x[i] -= s0;
        x[i + 1] = (x[i + 1] - s1) - rn[i] * x[i];
    }
    if (i < n)
        x[i] -= dot(i - lead, f + i * n + lead, x + lead);
    for (i = lead; i < n; ++i)
        x[i] *= f[i * n + i];
    for (i = n - 2; i - 1 >= 0; i -= 2) {
        const ifpc_real *ri = f + i * n, *rp = ri - n;
        dot2(n - 1 - i, ri + i + 1, rp + i + 1, x + i + 1, &s0, &s1);
        x[i] -= s0;
        x[i - 1] = (x[i - 1] - s1) - rp[i] * x[i];
    }
    if (i == 0)
        x[0] -= dot(n - 1, f + 1, x + 1);
}

/* s[c] = sum_k a[k] v_c[k], k < n, for the three vectors v = x, y, z that share a. */
static inline void dot3(int n, const ifpc_real *a, const ifpc_real *x, const ifpc_real *y, const ifpc_real *z, ifpc_real *s)
{
    ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0), s2 = IFPC_C(0.0);
    int k;
    for (k = 0; k < n; ++k) {
        const ifpc_real v = a[k];
        s0 += v * x[k];
        s1 += v * y[k];
        s2 += v * z[k];
    }
    s[0] = s0;
    s[1] = s1;
    s[2] = s2;
}

/* ldl_both_solve of three right-hand sides at once. */
static void ldl_both_solve3(int n, const ifpc_real *f, ifpc_real *x, ifpc_real *y, ifpc_real *z)
{
    ifpc_real s[3];
    int i;
    for (i = 1; i < n; ++i) {
        const ifpc_real *ri = f + i * n, l = ri[i - 1];
        dot3(i - 1, ri, x, y, z, s);
        x[i] = (x[i] - s[0]) - l * x[i - 1];
        y[i] = (y[i] - s[1]) - l * y[i - 1];
        z[i] = (z[i] - s[2]) - l * z[i - 1];
    }
    for (i = 0; i < n; ++i) {
        const ifpc_real d = f[i * n + i];
        x[i] *= d;
        y[i] *= d;
        z[i] *= d;
    }
    for (i = n - 2; i >= 0; --i) {
        const ifpc_real *ri = f + i * n, u = ri[i + 1];
        dot3(n - 2 - i, ri + i + 2, x + i + 2, y + i + 2, z + i + 2, s);
        x[i] = (x[i] - s[0]) - u * x[i + 1];
        y[i] = (y[i] - s[1]) - u * y[i + 1];
        z[i] = (z[i] - s[2]) - u * z[i + 1];
    }
}

/* lu_scaled from the factors of ifpc_la_lu, in place. */
static void lu_scale(int n, ifpc_real *lu)
{
    int i, j;
    for (i = 0; i < n; ++i) {
        ifpc_real *ri = lu + i * n;
        const ifpc_real d = ri[i];
        for (j = i + 1; j < n; ++j)
            ri[j] *= d;
    }
}

/* Solves A x = b (trans 0) or A^T x = b (1) in place in b[n] with the factors of lu_scaled. */
static void lu_scaled_solve(int n, const ifpc_real *lu, const int *piv, ifpc_real *b, int trans)
{
    int i, j;
    if (!trans) {
        ifpc_real s0, s1;
        lu_permute(n, piv, b);
        for (i = 1; i + 2 <= n; i += 2) { /* two rows at a time, as in ldl_both_solve */
            const ifpc_real *ri = lu + i * n, *rn = ri + n;
            dot2(i, ri, rn, b, &s0, &s1);
            b[i] -= s0;
            b[i + 1] = (b[i + 1] - s1) - rn[i] * b[i];
        }
        if (i < n)
            b[i] -= dot(i, lu + i * n, b);
        b[n - 1] *= lu[n * n - 1];
        for (i = n - 2; i - 1 >= 0; i -= 2) {
            const ifpc_real *ri = lu + i * n, *rp = ri - n;
            dot2(n - 1 - i, ri + i + 1, rp + i + 1, b + i + 1, &s0, &s1);
            b[i] = ri[i] * b[i] - s0;
            b[i - 1] = (rp[i - 1] * b[i - 1] - s1) - rp[i] * b[i];
        }
        if (i == 0)
            b[0] = lu[0] * b[0] - dot(n - 1, lu + 1, b + 1);
    } else {
        /* U^T z = b: z_i = b_i / U_ii, then b_j -= (U_ij / U_ii) b_i; L^T y = z (unit); x = P^T y. Column-oriented,
           two columns at a time (one pass over b for both). */
        for (i = 0; i + 2 <= n; i += 2) {
            const ifpc_real *ri = lu + i * n, *rn = ri + n;
            const ifpc_real v = b[i], u = b[i + 1] - ri[i + 1] * v;
            for (j = i + 2; j < n; ++j)
                b[j] -= ri[j] * v + rn[j] * u;
            b[i] = v * ri[i];
            b[i + 1] = u * rn[i + 1];
        }
        if (i < n)
            b[i] *= lu[i * n + i];
        for (i = n - 1; i - 1 > 0; i -= 2) {
            const ifpc_real *ri = lu + i * n, *rp = ri - n;
            const ifpc_real z = b[i], y = b[i - 1] - ri[i - 1] * z;
            b[i - 1] = y;
            for (j = 0; j < i - 1; ++j)
                b[j] -= ri[j] * z + rp[j] * y;
        }
        if (i == 1)
            b[0] -= lu[n] * b[1];
        for (i = n - 1; i >= 0; --i) {
            if (piv[i] != i) {
                ifpc_real t = b[i];
                b[i] = b[piv[i]];
                b[piv[i]] = t;
            }
        }
    }
}

/* lu_scaled_solve (trans 0) of three right-hand sides at once. */
static void lu_scaled_solve3(int n, const ifpc_real *lu, const int *piv, ifpc_real *x, ifpc_real *y, ifpc_real *z)
{
    ifpc_real s[3];
    int i;
    lu_permute(n, piv, x);
    lu_permute(n, piv, y);
    lu_permute(n, piv, z);
    for (i = 1; i < n; ++i) {
        const ifpc_real *ri = lu + i * n, l = ri[i - 1];
        dot3(i - 1, ri, x, y, z, s);
        x[i] = (x[i] - s[0]) - l * x[i - 1];
        y[i] = (y[i] - s[1]) - l * y[i - 1];
        z[i] = (z[i] - s[2]) - l * z[i - 1];
    }
    for (i = n - 1; i >= 0; --i) {
        const ifpc_real *ri = lu + i * n;
        const ifpc_real d = ri[i];
        if (i < n - 1) {
            const ifpc_real u = ri[i + 1];
            dot3(n - 2 - i, ri + i + 2, x + i + 2, y + i + 2, z + i + 2, s);
            x[i] = (d * x[i] - s[0]) - u * x[i + 1];
            y[i] = (d * y[i] - s[1]) - u * y[i + 1];
            z[i] = (d * z[i] - s[2]) - u * z[i + 1];
        } else {
            x[i] *= d;
            y[i] *= d;
            z[i] *= d;
        }
    }
}

/* The factors behind the estimator. */
enum { FACT_LU, FACT_CHOL, FACT_LDL, FACT_LU_SCALED };
typedef struct {
    int n;
    const ifpc_real *f;
    const int *piv; /* the LU's row swaps */
    int kind;       /* FACT_* */
} solver_t;

/* x = A^-1 x (trans 0) or A^-T x (1); x[k] = 0 for k < lead. */
static void solve(const solver_t *s, ifpc_real *x, int trans, int lead)
{
    switch (s->kind) {
    case FACT_LU: ifpc_la_lu_solve(s->n, s->f, s->piv, x, trans); break;
    case FACT_CHOL: ifpc_la_chol_solve(s->n, s->f, x); break;
    case FACT_LDL: ldl_both_solve(s->n, s->f, x, lead); break;
    default: lu_scaled_solve(s->n, s->f, s->piv, x, trans); break;
    }
}

static ifpc_real sum_abs(int n, const ifpc_real *x)
{
    ifpc_real s = IFPC_C(0.0);
    int i;
    for (i = 0; i < n; ++i)
        s += IFPC_FABS(x[i]);
    return s;
}

/* The estimator's first vector (uniform, 1 / n) into x[n] and Higham's extra test vector into v[n] (either may be NULL). */
static void est_vectors(int n, ifpc_real *x, ifpc_real *v)
{
    /* v_i = (-1)^i (1 + i / (n - 1)), the step 1 / (n - 1) once (0 for n = 1), the signs by pairs */
    const ifpc_real u = IFPC_C(1.0) / (ifpc_real)n, h = n > 1 ? IFPC_C(1.0) / (ifpc_real)(n - 1) : IFPC_C(0.0);
    int i;
    if (x)
        for (i = 0; i < n; ++i)
            x[i] = u;
    if (v) {
        for (i = 0; i + 2 <= n; i += 2) {
            v[i] = IFPC_C(1.0) + (ifpc_real)i * h;
            v[i + 1] = -(IFPC_C(1.0) + (ifpc_real)(i + 1) * h);
        }
        if (i < n)
            v[i] = IFPC_C(1.0) + (ifpc_real)i * h;
    }
}

/* Hager (1984) / Higham (1988, LAPACK dlacon) estimate of ||A^-1||_1, a lower bound that is almost always within
   a factor 3, given x[n] = A^-1 (1 / n, ..., 1 / n) and v[n] = A^-1 of Higham's extra test vector (est_vectors;
   v NULL: solved here, in x); z[n] scratch, x overwritten. */
static ifpc_real inv_norm1_from(const solver_t *s, ifpc_real *x, ifpc_real *z, const ifpc_real *v)
{
    int n = s->n, i, it, jmax = 0;
    ifpc_real est = IFPC_C(0.0), alt;
    for (it = 0; it < IFPC_LA_NORMEST_ITERS; ++it) {
        ifpc_real e = IFPC_C(0.0), zmax = -IFPC_C(1.0), ztx = IFPC_C(0.0);
        if (it > 0)
            solve(s, x, 0, jmax);
        for (i = 0; i < n; ++i) {
            e += IFPC_FABS(x[i]);
            z[i] = x[i] >= IFPC_C(0.0) ? IFPC_C(1.0) : -IFPC_C(1.0);
        }
        if (it > 0 && e <= est)
            break;
        est = e;
        solve(s, z, 1, 0);
        /* ztx = z^T x for the previous x, which was e_jmax (or the uniform vector at it = 0) */
        if (it > 0)
            ztx = z[jmax];
        for (i = 0; i < n; ++i) {
            const ifpc_real a = IFPC_FABS(z[i]);
            if (it == 0)
                ztx += z[i] / (ifpc_real)n;
            if (a > zmax) {
                zmax = a;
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
    if (!v) {
        est_vectors(n, 0, x);
        solve(s, x, 0, 0);
        v = x;
    }
    alt = IFPC_C(2.0) * sum_abs(n, v) / (IFPC_C(3.0) * (ifpc_real)n);
    return alt > est ? alt : est;
}

/* inv_norm1_from with its first solve; w[2 n] scratch. */
static ifpc_real inv_norm1(const solver_t *s, ifpc_real *w)
{
    int n = s->n;
    ifpc_real *x = w, *z = w + n;
    if (n <= 0)
        return IFPC_C(0.0);
    est_vectors(n, x, 0);
    solve(s, x, 0, 0);
    return inv_norm1_from(s, x, z, 0);
}

ifpc_real ifpc_la_lu_inv_norm1(int n, const ifpc_real *lu, const int *piv, ifpc_real *w)
{
    solver_t s;
    s.n = n;
    s.f = lu;
    s.piv = piv;
    s.kind = FACT_LU;
    return inv_norm1(&s, w);
}

ifpc_real ifpc_la_chol_inv_norm1(int n, const ifpc_real *l, ifpc_real *w)
{
    solver_t s;
    s.n = n;
    s.f = l;
    s.piv = 0;
    s.kind = FACT_CHOL;
    return inv_norm1(&s, w);
}

/* g[p p] = A A^T (m < n, p = m) or A^T A (m > n, p = n), full symmetric. */
static void gram(int m, int n, const ifpc_real *a, ifpc_real *g)
{
    int i, j, k;
    if (m <= n) {
        for (i = 0; i < m; ++i) {
            const ifpc_real *ai = a + i * n;
            for (j = 0; j <= i; ++j) {
                const ifpc_real *aj = a + j * n;
                ifpc_real s = IFPC_C(0.0);
                for (k = 0; k < n; ++k)
                    s += ai[k] * aj[k];
                g[i * m + j] = s;
                g[j * m + i] = s;
            }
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

/* ||A||_1 of the symmetric n x n matrix a: its largest row sum (the column sums, up to the order of the terms). */
static ifpc_real norm1_sym(int n, const ifpc_real *a)
{
    ifpc_real best = IFPC_C(0.0);
    int i, j;
    for (i = 0; i < n; ++i) {
        const ifpc_real *ri = a + i * n;
        ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0);
        for (j = 0; j + 2 <= n; j += 2) {
            s0 += IFPC_FABS(ri[j]);
            s1 += IFPC_FABS(ri[j + 1]);
        }
        if (j < n)
            s0 += IFPC_FABS(ri[j]);
        s0 += s1;
        if (s0 > best)
            best = s0;
    }
    return best;
}

/* ifpc_la_norm1 of the n x n matrix a along its rows (the same sums, term for term); cs[n] scratch. */
static ifpc_real norm1_rows(int n, const ifpc_real *a, ifpc_real *cs)
{
    ifpc_real best = IFPC_C(0.0);
    int i, j;
    for (j = 0; j < n; ++j)
        cs[j] = IFPC_FABS(a[j]);
    for (i = 1; i < n; ++i) {
        const ifpc_real *ri = a + i * n;
        for (j = 0; j + 2 <= n; j += 2) {
            cs[j] += IFPC_FABS(ri[j]);
            cs[j + 1] += IFPC_FABS(ri[j + 1]);
        }
        if (j < n)
            cs[j] += IFPC_FABS(ri[j]);
    }
    for (j = 0; j < n; ++j)
        if (cs[j] > best)
            best = cs[j];
    return best;
}

/* The damped branch on the q x q Gram matrix f, scale s and rcond estimate rc: y = (f + lambda^2 I)^-1 b, with
   the lambda of ifpc_la_solve_damped; g[q q] scratch. Returns 0 (y = 0 for s = 0), or 1 on failure (y = 0). */
static int damped_gram(int q, const ifpc_real *f, const ifpc_real *b, ifpc_real *y, ifpc_real rc, ifpc_real s,
                       ifpc_real rcond_min, ifpc_real *g, ifpc_la_info_t *info)
{
    ifpc_real lambda;
    int i;
    info->damped = 1;
    for (i = 0; i < q; ++i)
        y[i] = IFPC_C(0.0);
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
    if (ifpc_la_chol(q, g))
        return 1;
    for (i = 0; i < q; ++i)
        y[i] = b[i];
    ifpc_la_chol_solve(q, g, y);
    return 0;
}

int ifpc_la_gram_solve_damped(int q, const ifpc_real *f, const ifpc_real *b, ifpc_real *y, ifpc_real rcond_min,
                              ifpc_real *w, ifpc_la_info_t *info)
{
    ifpc_real *g = w;         /* q x q: factor of f (ldl_both) */
    ifpc_real *x = w + q * q; /* 3 q: estimator vectors */
    ifpc_real *z = x + q, *v = z + q;
    ifpc_real rc = IFPC_C(0.0), gn, s;
    info->rcond = IFPC_C(0.0);
    info->lambda = IFPC_C(0.0);
    info->damped = 0;
    if (q <= 0)
        return 0;
    gn = norm1_sym(q, f);
    s = IFPC_SQRT(gn);
    memcpy(g, f, sizeof *g * (size_t)(q * q));
    memcpy(y, b, sizeof *y * (size_t)q);
    if (gn > IFPC_C(0.0) && !ldl_both(q, g, x, z)) {
        /* the solution (used if undamped) and the estimator's two fixed vectors in one pass over the factor */
        solver_t sv;
        ifpc_real inv;
        sv.n = q;
        sv.f = g;
        sv.piv = 0;
        sv.kind = FACT_LDL;
        est_vectors(q, x, v);
        ldl_both_solve3(q, g, y, x, v);
        inv = inv_norm1_from(&sv, x, z, v);
        rc = inv > IFPC_C(0.0) ? IFPC_SQRT(IFPC_C(1.0) / (gn * inv)) : IFPC_C(0.0);
    }
    if (!(rc == rc))
        rc = IFPC_C(0.0);
    info->rcond = rc;
    if (rc >= rcond_min && rc > IFPC_C(0.0))
        return 0;
    return damped_gram(q, f, b, y, rc, s, rcond_min, g, info);
}

int ifpc_la_solve_damped(int m, int n, const ifpc_real *a, const ifpc_real *b, ifpc_real *x, ifpc_real rcond_min,
                         ifpc_real *w, int *iw, ifpc_la_info_t *info)
{
    int p = m > n ? m : n;
    int q = m < n ? m : n;      /* size of the Gram matrix */
    ifpc_real *f = w;           /* p x p: LU of A, or the Gram matrix */
    ifpc_real *g = w + p * p;   /* p x p: damped Gram matrix (or Cholesky factor and estimator scratch) */
    ifpc_real *y = g + p * p;   /* p */
    ifpc_real *t = y + p;       /* 2 p: estimator scratch */
    ifpc_real rc = IFPC_C(0.0), s = IFPC_C(0.0);
    int i, j, fail;
    info->rcond = IFPC_C(0.0);
    info->lambda = IFPC_C(0.0);
    info->damped = 0;
    for (j = 0; j < n; ++j)
        x[j] = IFPC_C(0.0);
    if (m <= 0 || n <= 0)
        return 0;

    if (m == n) {
        memcpy(f, a, sizeof *f * (size_t)(n * n));
        s = norm1_rows(n, a, y);
        if (s > IFPC_C(0.0) && !ifpc_la_lu(n, f, iw)) {
            /* the solution (used if undamped) and the estimator's two fixed vectors in one pass over the factors */
            solver_t sv;
            ifpc_real inv, *v = y, *x0 = t, *z = t + n; /* y and t: 3 n */
            sv.n = n;
            sv.f = f;
            sv.piv = iw;
            sv.kind = FACT_LU_SCALED;
            lu_scale(n, f);
            memcpy(x, b, sizeof *x * (size_t)n);
            est_vectors(n, x0, v);
            lu_scaled_solve3(n, f, iw, x, x0, v);
            inv = inv_norm1_from(&sv, x0, z, v);
            rc = inv > IFPC_C(0.0) ? IFPC_C(1.0) / (s * inv) : IFPC_C(0.0);
        }
        if (!(rc == rc))
            rc = IFPC_C(0.0);
        info->rcond = rc;
        if (rc >= rcond_min && rc > IFPC_C(0.0))
            return 0;
        for (j = 0; j < n; ++j)
            x[j] = IFPC_C(0.0);
        gram(m, n, a, f); /* the damped branch works on A A^T */
        fail = damped_gram(q, f, b, y, rc, s, rcond_min, g, info);
    } else {
        /* f[q q], then the Gram solve's scratch, then y[p]: 2 q^2 + 3 q + p <= IFPC_LA_SOLVE_WORK */
        g = f + q * q;
        y = g + IFPC_LA_GRAM_WORK(q);
        gram(m, n, a, f);
        if (m > n) { /* the rhs of the normal equations, A^T b */
            for (j = 0; j < n; ++j) {
                ifpc_real v = IFPC_C(0.0);
                for (i = 0; i < m; ++i)
                    v += a[i * n + j] * b[i];
                y[j] = v;
            }
            fail = ifpc_la_gram_solve_damped(q, f, y, x, rcond_min, g, info); /* x = (A^T A + lambda^2 I)^-1 A^T b */
            if (fail)
                for (j = 0; j < n; ++j)
                    x[j] = IFPC_C(0.0);
            return fail;
        }
        fail = ifpc_la_gram_solve_damped(q, f, b, y, rcond_min, g, info);
    }
    if (fail)
        return 1;
    /* x = A^T (A A^T + lambda^2 I)^-1 b */
    for (j = 0; j < n; ++j) {
        ifpc_real v = IFPC_C(0.0);
        for (i = 0; i < m; ++i)
            v += a[i * n + j] * y[i];
        x[j] = v;
    }
    return 0;
}

void ifpc_la_gemv(int m, int n, const ifpc_real *a, const ifpc_real *x, ifpc_real *y)
{
    int i, j;
    for (i = 0; i < m; ++i) {
        const ifpc_real *ai = a + i * n;
        ifpc_real s = IFPC_C(0.0);
        for (j = 0; j < n; ++j)
            s += ai[j] * x[j];
        y[i] = s;
    }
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
    /* x - x is +0 for every finite x and NaN for NaN and +-Inf (IEEE 754, as this file assumes throughout: not
       valid under -ffinite-math-only / -ffast-math), so the sum of the differences is 0 exactly when every x is
       finite; two interleaved sums (pairs of elements, a vector operation where there is one). */
    ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0);
    int i;
    for (i = 0; i + 2 <= n; i += 2) {
        s0 += x[i] - x[i];
        s1 += x[i + 1] - x[i + 1];
    }
    if (i < n)
        s0 += x[i] - x[i];
    return s0 + s1 == IFPC_C(0.0);
}
