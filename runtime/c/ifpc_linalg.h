/*
 * ifpc_linalg: small dense linear algebra for the IFPC runtime (C99, ifpc_real: double or float).
 *
 * Model-independent: every size is an argument and every scratch buffer is the caller's.
 * Matrices are dense and row-major: element (r, c) of an R x C matrix is a[r * C + c].
 * No allocation, no global state, no recursion; every loop is bounded by the sizes
 * or by a fixed iteration count.
 *
 * Names: compiled with -DIFPC_PREFIX=<prefix>, as the runtime always is, every function below is the
 * external symbol <prefix>_ifpc_la_<name> (the macros after the types map the names the sources use,
 * ifpc_la_lu -> <prefix>_ifpc_la_lu): each runtime instance links its own copy of these helpers, so
 * that the instances of several generated folders (the controllers of both feet, or a float and a
 * double one) link into one program. Without IFPC_PREFIX the functions keep their plain names. The
 * prototypes stand outside the include guard: including this header again after a change of
 * IFPC_PREFIX (as ifpc.h does for a second instance, IFPC_DECLARE_INSTANCE) declares that prefix's.
 */
#ifndef IFPC_LINALG_H
#define IFPC_LINALG_H

/* Token pasting (shared with ifpc.h): IFPC_CAT(a, b) is ab after the expansion of a and b. */
#define IFPC_CAT_(a, b) a##b
#define IFPC_CAT(a, b) IFPC_CAT_(a, b)

/*
 * The real type of the runtime, ifpc_real: double, or float when compiled with -DIFPC_REAL=float
 * (for a folder written by `ifpc derive --real float`; ifpc.c checks at compile time that it is
 * the type of the generated struct's fields). IFPC_C(0.5) spells a constant in that type (0.5 or
 * 0.5f) and IFPC_SQRT, IFPC_FABS, IFPC_ATAN2, IFPC_HUGE the <math.h> names; the double build is
 * the same code as before the macros. Thresholds that depend on the precision (docs/float.md):
 * IFPC_RIGID_TOL, IFPC_TINY, IFPC_LA_LAMBDA_FLOOR.
 */
#ifndef IFPC_REAL
#define IFPC_REAL double
#endif
#define IFPC_REAL_IS_double 0
#define IFPC_REAL_IS_float 1
#define IFPC_REAL_CAT_(a, b) a##b
#define IFPC_REAL_CAT(a, b) IFPC_REAL_CAT_(a, b)
/* 1 for a float build, 0 for double. */
#define IFPC_FLOAT IFPC_REAL_CAT(IFPC_REAL_IS_, IFPC_REAL)
#if IFPC_FLOAT != 0 && IFPC_FLOAT != 1
#error "IFPC_REAL must be double or float"
#endif

typedef IFPC_REAL ifpc_real;

#if IFPC_FLOAT
#define IFPC_C(x) x##f
#define IFPC_SQRT sqrtf
#define IFPC_FABS fabsf
#define IFPC_ATAN2 atan2f
#define IFPC_HUGE HUGE_VALF
/* Tolerance of the rigid-transform check of the input poses: about 170 float roundings (u = 6e-8), the
   FLOAT_BUDGET of the model's configuration terms; a float32-rounded rotation is off by a few u. */
#define IFPC_RIGID_TOL 1e-5f
/* Smallest sine of the rotation logarithm divided by (FLT_MIN is 1.2e-38). */
#define IFPC_TINY 1e-30f
/* Floor of the damping, relative to the matrix scale s (lambda^2 = 1e-12 s^2 stays below the float rounding of the Gram entries). */
#define IFPC_LA_LAMBDA_FLOOR 1e-6f
#else
#define IFPC_C(x) x
#define IFPC_SQRT sqrt
#define IFPC_FABS fabs
#define IFPC_ATAN2 atan2
#define IFPC_HUGE HUGE_VAL
#define IFPC_RIGID_TOL 1e-6
#define IFPC_TINY 1e-300
#define IFPC_LA_LAMBDA_FLOOR 1e-12
#endif

/* Iterations of the Hager-Higham 1-norm estimator (it usually stops after 2 or 3). */
#define IFPC_LA_NORMEST_ITERS 5

/* Scratch reals needed by ifpc_la_solve_damped for an m x n matrix (p = max(m, n)). */
#define IFPC_LA_SOLVE_WORK(m, n) (2 * ((m) > (n) ? (m) : (n)) * ((m) > (n) ? (m) : (n)) + 4 * ((m) > (n) ? (m) : (n)))

/* Scratch ints needed by ifpc_la_solve_damped for an m x n matrix. */
#define IFPC_LA_SOLVE_IWORK(m, n) ((m) > (n) ? (m) : (n))

/* Scratch reals needed by ifpc_la_gram_solve_damped for a q x q Gram matrix. */
#define IFPC_LA_GRAM_WORK(q) ((q) * (q) + 3 * (q))

/* Result of ifpc_la_solve_damped. */
typedef struct {
    ifpc_real rcond;/* estimated reciprocal condition number of A (1-norm based), 0 when singular */
    ifpc_real lambda;  /* damping used (0: exact solve) */
    int damped;     /* 1 when the damped least-squares branch was taken */
} ifpc_la_info_t;

#ifdef IFPC_PREFIX
/* The names of the functions below: <prefix>_ifpc_la_<name>, for the IFPC_PREFIX in effect where they are used. */
#define ifpc_la_lu IFPC_CAT(IFPC_PREFIX, _ifpc_la_lu)
#define ifpc_la_lu_solve IFPC_CAT(IFPC_PREFIX, _ifpc_la_lu_solve)
#define ifpc_la_chol IFPC_CAT(IFPC_PREFIX, _ifpc_la_chol)
#define ifpc_la_chol_solve_l IFPC_CAT(IFPC_PREFIX, _ifpc_la_chol_solve_l)
#define ifpc_la_chol_solve IFPC_CAT(IFPC_PREFIX, _ifpc_la_chol_solve)
#define ifpc_la_norm1 IFPC_CAT(IFPC_PREFIX, _ifpc_la_norm1)
#define ifpc_la_lu_inv_norm1 IFPC_CAT(IFPC_PREFIX, _ifpc_la_lu_inv_norm1)
#define ifpc_la_chol_inv_norm1 IFPC_CAT(IFPC_PREFIX, _ifpc_la_chol_inv_norm1)
#define ifpc_la_solve_damped IFPC_CAT(IFPC_PREFIX, _ifpc_la_solve_damped)
#define ifpc_la_gram_solve_damped IFPC_CAT(IFPC_PREFIX, _ifpc_la_gram_solve_damped)
#define ifpc_la_gemv IFPC_CAT(IFPC_PREFIX, _ifpc_la_gemv)
#define ifpc_la_so3_log IFPC_CAT(IFPC_PREFIX, _ifpc_la_so3_log)
#define ifpc_la_all_finite IFPC_CAT(IFPC_PREFIX, _ifpc_la_all_finite)
#endif

#endif /* IFPC_LINALG_H */

/* The functions (declared for the current IFPC_PREFIX at each inclusion; see "Names" above). */
#ifdef __cplusplus
extern "C" {
#endif

/* LU factorisation with partial pivoting of the n x n matrix a, in place (L below the diagonal, U above, 1 / U_kk on the diagonal); piv[n] receives the row swaps; returns 0, or 1 if a pivot is exactly zero. */
int ifpc_la_lu(int n, ifpc_real *a, int *piv);

/* Solves A x = b (trans = 0) or A^T x = b (trans = 1) in place in b[n] with the factors of ifpc_la_lu. */
void ifpc_la_lu_solve(int n, const ifpc_real *lu, const int *piv, ifpc_real *b, int trans);

/* Cholesky factorisation A = L L^T of the symmetric n x n matrix a (lower triangle read), in place: L strictly below the diagonal, 1 / L_jj on it, 0 above; returns 0, or 1 if A is not positive definite. */
int ifpc_la_chol(int n, ifpc_real *a);

/* Solves L x = b (trans = 0) or L^T x = b (trans = 1) in place in b[n] with the factor of ifpc_la_chol. */
void ifpc_la_chol_solve_l(int n, const ifpc_real *l, ifpc_real *b, int trans);

/* Solves L L^T x = b in place in b[n] with the factor of ifpc_la_chol. */
void ifpc_la_chol_solve(int n, const ifpc_real *l, ifpc_real *b);

/* 1-norm (largest absolute column sum) of the m x n matrix a. */
ifpc_real ifpc_la_norm1(int m, int n, const ifpc_real *a);

/* Estimate of ||A^-1||_1 from the LU factors of the n x n matrix A (Hager-Higham, bounded iterations); w[2 n] scratch. */
ifpc_real ifpc_la_lu_inv_norm1(int n, const ifpc_real *lu, const int *piv, ifpc_real *w);

/* Estimate of ||A^-1||_1 from the Cholesky factor of the symmetric n x n matrix A; w[2 n] scratch. */
ifpc_real ifpc_la_chol_inv_norm1(int n, const ifpc_real *l, ifpc_real *w);

/*
 * Solves A x = b for the m x n matrix a, exactly when A is well conditioned and by damped
 * least squares when it is not:
 *   rc = estimated rcond of A: 1 / (||A||_1 ||A^-1||_1) if m == n, sqrt of that of A A^T
 *        (m < n) or A^T A (m > n) otherwise;
 *   rc >= rcond_min: x = A^-1 b (LU), A^T (A A^T)^-1 b (minimum norm) or (A^T A)^-1 A^T b
 *        (least squares);
 *   rc <  rcond_min: x = A^T (A A^T + lambda^2 I)^-1 b (or its m > n dual) with
 *        lambda = rcond_min s sqrt(1 - (rc / rcond_min)^2), s = ||A||_1 (square) or
 *        sqrt(||A A^T||_1), so lambda rises continuously from 0 at the threshold.
 * a[m n], b[m], x[n]; w[IFPC_LA_SOLVE_WORK(m, n)], iw[IFPC_LA_SOLVE_IWORK(m, n)] scratch; a and b are not modified.
 * Returns 0, or 1 if even the damped system failed (x is then zero).
 */
int ifpc_la_solve_damped(int m, int n, const ifpc_real *a, const ifpc_real *b, ifpc_real *x, ifpc_real rcond_min,
                         ifpc_real *w, int *iw, ifpc_la_info_t *info);

/*
 * The Gram-matrix half of ifpc_la_solve_damped, for a caller that forms G itself (G = A A^T of an m x n
 * matrix A with m < n, or A^T A with m > n; q = min(m, n)): y = (G + lambda^2 I)^-1 b with
 * rc = sqrt(1 / (||G||_1 ||G^-1||_1)) (estimated) and lambda = 0 if rc >= rcond_min, else the lambda
 * of ifpc_la_solve_damped with s = sqrt(||G||_1). Then x = A^T y (m < n) or x = y for b = A^T b' (m > n)
 * is the answer of ifpc_la_solve_damped. f[q q] full symmetric, b[q], y[q]; w[IFPC_LA_GRAM_WORK(q)]
 * scratch; f and b are not modified. Returns 0, or 1 if even the damped system failed (y is then zero).
 */
int ifpc_la_gram_solve_damped(int q, const ifpc_real *f, const ifpc_real *b, ifpc_real *y, ifpc_real rcond_min,
                              ifpc_real *w, ifpc_la_info_t *info);

/* y[m] = A x for the m x n matrix a and x[n]. */
void ifpc_la_gemv(int m, int n, const ifpc_real *a, const ifpc_real *x, ifpc_real *y);

/* Rotation logarithm: w[3] such that R = exp([w]x) for the 3 x 3 rotation r (row-major), |w| <= pi; robust near 0 and pi. */
void ifpc_la_so3_log(const ifpc_real *r, ifpc_real *w);

/* 1 if every one of the n values is finite (no NaN, no Inf), else 0 (IEEE 754 binary64, or binary32 in a float build). */
int ifpc_la_all_finite(int n, const ifpc_real *x);

#ifdef __cplusplus
}
#endif
