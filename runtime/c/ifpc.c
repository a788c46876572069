/*
 * ifpc: the Inertial Forces Posture Controller, one control tick. See ifpc.h.
 */
#include "ifpc.h"
#include "ifpc_linalg.h"

#include <math.h>

#define NJ IFPC_NJ
#define NT IFPC_NT
#define NE IFPC_NE
#define NE1 IFPC_NE1

#define IFPC_MAGIC 0x49465043u /* "IFPC" */

/* Compile-time checks: a negative array size stops the build. */
/* ifpc_real (double, or float with -DIFPC_REAL=float) must be the generated folder's real type. */
typedef char ifpc_check_real_matches_folder[sizeof(((ifpc_terms_t *)0)->com[0]) == sizeof(ifpc_real) ? 1 : -1];
typedef char ifpc_check_nt[(NT == 3 && IFPC_PLANAR) || (NT == 6 && !IFPC_PLANAR) ? 1 : -1];
typedef char ifpc_check_work[sizeof(((ifpc_state_t *)0)->work) / sizeof(ifpc_real) >= IFPC_LA_SOLVE_WORK(IFPC_ROWS_MAX, NJ) ? 1 : -1];

static const ifpc_real theta_min[NJ] = IFPC_M(_THETA_MIN);
static const ifpc_real theta_max[NJ] = IFPC_M(_THETA_MAX);
static const ifpc_real posture_default[NJ] = IFPC_M(_POSTURE);
#if NE > 0
static const int ext_nc[NE] = IFPC_M(_EXT_NC);
static const int ext_joints[NE][IFPC_M(_EXT_NC_MAX)] = IFPC_M(_EXT_JOINTS);
#endif
/* The nt rows of a 6D quantity: (x z pitch) in the plane, all six otherwise. */
#if IFPC_PLANAR
static const int rows6[NT] = {0, 2, 4};
#else
static const int rows6[NT] = {0, 1, 2, 3, 4, 5};
#endif

/* -- small helpers ----------------------------------------------------------- */

/* 1 if the n values are all finite. */
static int all_finite(int n, const ifpc_real *x) { return ifpc_la_all_finite(n, x); }

/* c = a b for 4 x 4 homogeneous matrices. */
static void pose_mul(const ifpc_real *a, const ifpc_real *b, ifpc_real *c)
{
    int i, j, k;
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j) {
            ifpc_real s = IFPC_C(0.0);
            for (k = 0; k < 4; ++k)
                s += a[i * 4 + k] * b[k * 4 + j];
            c[i * 4 + j] = s;
        }
}

/* e[6] = (p_a - p_b ; log(R_a R_b^T)): the error of pose b towards pose a, in the axes of their common frame. */
static void pose_error(const ifpc_real *a, const ifpc_real *b, ifpc_real *e)
{
    ifpc_real r[9];
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        e[i] = a[i * 4 + 3] - b[i * 4 + 3];
        for (j = 0; j < 3; ++j) {
            ifpc_real s = IFPC_C(0.0);
            for (k = 0; k < 3; ++k)
                s += a[i * 4 + k] * b[j * 4 + k];
            r[i * 3 + j] = s;
        }
    }
    ifpc_la_so3_log(r, e + 3);
}

/* 1 if the 4 x 4 matrix is a rigid transform to IFPC_RIGID_TOL (orthonormal rotation, det +1, last row 0 0 0 1). */
static int is_rigid(const ifpc_real *t)
{
    int i, j, k;
    ifpc_real det;
    if (IFPC_FABS(t[12]) > IFPC_RIGID_TOL || IFPC_FABS(t[13]) > IFPC_RIGID_TOL || IFPC_FABS(t[14]) > IFPC_RIGID_TOL || IFPC_FABS(t[15] - IFPC_C(1.0)) > IFPC_RIGID_TOL)
        return 0;
    for (i = 0; i < 3; ++i)
        for (j = i; j < 3; ++j) {
            ifpc_real s = IFPC_C(0.0);
            for (k = 0; k < 3; ++k)
                s += t[k * 4 + i] * t[k * 4 + j];
            if (IFPC_FABS(s - (i == j ? IFPC_C(1.0) : IFPC_C(0.0))) > IFPC_RIGID_TOL)
                return 0;
        }
    det = t[0] * (t[5] * t[10] - t[6] * t[9]) - t[1] * (t[4] * t[10] - t[6] * t[8]) + t[2] * (t[4] * t[9] - t[5] * t[8]);
    return det > IFPC_C(0.0);
}

/* -- init / reset ------------------------------------------------------------- */

void ifpc_gains_default(ifpc_gains_t *g)
{
    int r, e, j;
    const ifpc_real wf = IFPC_C(5.0), wp = IFPC_C(10.0), wj = IFPC_C(10.0);
    if (!g)
        return;
    for (r = 0; r < NT; ++r) {
        g->kF_v[r] = IFPC_C(3.0) * wf;
        g->kF_p[r] = IFPC_C(3.0) * wf * wf;
        g->kF_i[r] = wf * wf * wf;
        g->kC_p[r] = IFPC_C(0.0);
        for (e = 0; e < NE1; ++e) {
            g->kP_v[e][r] = IFPC_C(2.0) * wp;
            g->kP_p[e][r] = wp * wp;
        }
    }
    for (j = 0; j < NJ; ++j) {
        ifpc_real range = theta_max[j] - theta_min[j];
        g->kJ_v[j] = IFPC_C(2.0) * wj;
        g->kJ_p[j] = wj * wj;
        g->kL_p[j] = IFPC_LIMIT_KP;
        g->limit_band[j] = (range > IFPC_C(0.0) && range < IFPC_C(1e6)) ? IFPC_LIMIT_BAND * range : IFPC_C(0.0); /* none for unbounded joints */
        g->armature[j] = IFPC_ARMATURE;
    }
    g->limit_weight = IFPC_LIMIT_WEIGHT;
    g->inertia_weighted = 1;
    g->rcond_support = IFPC_C(1e-3);
    g->rcond_ext = IFPC_C(2e-3);
    g->limit_tol = IFPC_LIMIT_TOL;
    g->integrate_measured = 0;
}

/* Groups of the extremities in `use` that share joints (connected components), for one phase. */
static void make_groups(ifpc_state_t *st, int ph, const int *use)
{
#if NE > 0
    int comp[NE], e, f, c, k, changed, it;
    for (e = 0; e < NE; ++e)
        comp[e] = e;
    /* label propagation: at most NE rounds */
    for (it = 0; it < NE; ++it) {
        changed = 0;
        for (e = 0; e < NE; ++e)
            for (f = 0; f < NE; ++f) {
                int shared = 0, a, b;
                if (!use[e] || !use[f] || comp[f] >= comp[e])
                    continue;
                for (a = 0; a < ext_nc[e]; ++a)
                    for (b = 0; b < ext_nc[f]; ++b)
                        if (ext_joints[e][a] == ext_joints[f][b])
                            shared = 1;
                if (shared) {
                    comp[e] = comp[f];
                    changed = 1;
                }
            }
        if (!changed)
            break;
    }
    st->n_groups[ph] = 0;
    for (c = 0; c < NE; ++c) {
        int g = st->n_groups[ph], ne = 0, nj = 0, j;
        char in[NJ];
        for (j = 0; j < NJ; ++j)
            in[j] = 0;
        for (e = 0; e < NE; ++e) {
            if (!use[e] || comp[e] != c)
                continue;
            st->group_ext[ph][g][ne++] = e;
            for (k = 0; k < ext_nc[e]; ++k)
                in[ext_joints[e][k]] = 1;
        }
        if (!ne)
            continue;
        for (j = 0; j < NJ; ++j)
            if (in[j])
                st->group_joints[ph][g][nj++] = j;
        st->group_ne[ph][g] = ne;
        st->group_nj[ph][g] = nj;
        st->n_groups[ph]++;
    }
#else
    (void)use;
    st->n_groups[ph] = 0;
#endif
}

int ifpc_init(ifpc_state_t *st, ifpc_real dt, int second_foot)
{
    char role[NJ]; /* 0 free, 1 support, 2 in an extremity chain */
    ifpc_real zero[NJ];
    int j, e, r, use[NE1];
    if (!st)
        return IFPC_BAD_ARG;
    st->magic = 0;
    st->ready = 0;
    if (!(dt > IFPC_C(0.0)) || !(dt < IFPC_C(1.0)) || second_foot < -1 || second_foot >= NE)
        return IFPC_BAD_ARG;
    st->dt = dt;
    st->second_foot = second_foot;
    for (j = 0; j < NJ; ++j) {
        zero[j] = IFPC_C(0.0);
        role[j] = 0;
    }
    if (IFPC_TERMS(posture_default, zero, &st->terms) != 0)
        return IFPC_BAD_MODEL;
    /* The support chain S -> B: exactly the joints that move B, i.e. nonzero columns of base_jac. */
    st->n_support = 0;
    for (j = 0; j < NJ; ++j) {
        ifpc_real s = IFPC_C(0.0);
        for (r = 0; r < NT; ++r)
            s += IFPC_FABS(st->terms.base_jac[r * NJ + j]);
        if (s > IFPC_C(0.0)) {
            st->support[st->n_support++] = j;
            role[j] = 1;
        }
    }
    if (st->n_support < NT)
        return IFPC_BAD_MODEL; /* eq. 19 needs at least NT support joints */
#if NE > 0
    for (e = 0; e < NE; ++e)
        for (j = 0; j < ext_nc[e]; ++j) {
            int k = ext_joints[e][j];
            if (k < 0 || k >= NJ || role[k] == 1)
                return IFPC_BAD_MODEL;
            role[k] = 2;
        }
#endif
    st->n_posture = 0;
    for (j = 0; j < NJ; ++j)
        if (role[j] == 0)
            st->posture[st->n_posture++] = j;
    st->n_foot = 0;
    if (second_foot >= 0) {
#if NE > 0
        /* the second foot's chain must be its own (shares no joint with another extremity) */
        for (e = 0; e < NE; ++e) {
            int a, b;
            if (e == second_foot)
                continue;
            for (a = 0; a < ext_nc[e]; ++a)
                for (b = 0; b < ext_nc[second_foot]; ++b)
                    if (ext_joints[e][a] == ext_joints[second_foot][b])
                        return IFPC_BAD_MODEL;
        }
        for (j = 0; j < ext_nc[second_foot]; ++j)
            st->foot[st->n_foot++] = ext_joints[second_foot][j];
        if (st->n_foot < NT)
            return IFPC_BAD_MODEL;
#endif
    }
    for (e = 0; e < NE1; ++e)
        use[e] = e < NE;
    make_groups(st, IFPC_SINGLE, use);
    if (second_foot >= 0)
        use[second_foot] = 0;
    make_groups(st, IFPC_DOUBLE, use);
    st->magic = IFPC_MAGIC;
    return IFPC_OK;
}

int ifpc_reset(ifpc_state_t *st, const ifpc_real *theta, const ifpc_real *dtheta)
{
    int j, r;
    ifpc_real zero[NJ];
    if (!st || !theta)
        return IFPC_BAD_ARG;
    if (st->magic != IFPC_MAGIC)
        return IFPC_NOT_READY;
    st->ready = 0;
    for (j = 0; j < NJ; ++j)
        zero[j] = IFPC_C(0.0);
    if (!dtheta)
        dtheta = zero;
    if (!all_finite(NJ, theta) || !all_finite(NJ, dtheta))
        return IFPC_BAD_INPUT;
    for (j = 0; j < NJ; ++j)
        if (theta[j] < theta_min[j] - IFPC_LIMIT_TOL || theta[j] > theta_max[j] + IFPC_LIMIT_TOL)
            return IFPC_OUT_OF_LIMITS;
    if (IFPC_TERMS(theta, dtheta, &st->terms) != 0 || !all_finite(NT, st->terms.momentum))
        return IFPC_NUMERIC;
    for (j = 0; j < NJ; ++j) {
        st->theta_meas[j] = theta[j];
        st->theta_ref[j] = theta[j];
        st->dtheta_ref[j] = dtheta[j];
        st->ddtheta_ref[j] = IFPC_C(0.0);
        st->tau[j] = st->terms.bias[j] + st->terms.gravity[j];
    }
    for (r = 0; r < NT; ++r) {
        st->h_prev[r] = st->terms.momentum[r];
        st->int_h[r] = IFPC_C(0.0);
        st->iii_err[r] = IFPC_C(0.0);
    }
    for (j = 0; j < 16; ++j)
        st->foot_contact[j] = (j % 5 == 0) ? IFPC_C(1.0) : IFPC_C(0.0);
    st->phase = IFPC_SINGLE;
    st->ticks = 0;
    st->ready = 1;
    return IFPC_OK;
}

/* iiQ (eq. 5) from the com and the integral of h_S: linear rows m_T r_G, angular rows the integral. */
static void measured_iiq(const ifpc_terms_t *t, const ifpc_real *int_h, ifpc_real *iiq)
{
    int r;
    for (r = 0; r < NT; ++r) {
        int k = rows6[r];
        iiq[r] = k < 3 ? IFPC_MASS * t->com[k] : int_h[r];
    }
}

void ifpc_ref_hold(const ifpc_state_t *st, ifpc_ref_t *ref)
{
    int r, e, k;
    if (!st || !ref)
        return;
    ref->phase = st->phase;
    measured_iiq(&st->terms, st->int_h, ref->iiQ);
    for (r = 0; r < NT; ++r) {
        ref->Q[r] = IFPC_C(0.0);
        ref->iQ[r] = IFPC_C(0.0);
    }
    for (e = 0; e < NE1; ++e) {
        for (k = 0; k < 16; ++k)
#if NE > 0
            ref->ext_pose[e][k] = st->terms.ext_pose[e][k];
#else
            ref->ext_pose[e][k] = (k % 5 == 0) ? IFPC_C(1.0) : IFPC_C(0.0);
#endif
        for (r = 0; r < NT; ++r) {
            ref->ext_vel[e][r] = IFPC_C(0.0);
            ref->ext_acc[e][r] = IFPC_C(0.0);
        }
    }
    for (k = 0; k < NJ; ++k)
        ref->posture[k] = st->theta_meas[k];
}

/* -- tick --------------------------------------------------------------------- */

/* Sets every byte of out to 0. */
static void clear_out(ifpc_out_t *out)
{
    char *p = (char *)out;
    size_t i;
    for (i = 0; i < sizeof *out; ++i)
        p[i] = 0;
}

/* On an error: the last valid references, the status, nothing else. */
static int fail(const ifpc_state_t *st, ifpc_out_t *out, int status)
{
    int j;
    clear_out(out);
    if (st && st->magic == IFPC_MAGIC && st->ready) {
        for (j = 0; j < NJ; ++j) {
            out->theta_ref[j] = st->theta_ref[j];
            out->dtheta_ref[j] = st->dtheta_ref[j];
            out->ddtheta_ref[j] = st->ddtheta_ref[j];
            out->tau[j] = st->tau[j];
        }
    }
    out->status = status;
    return status;
}

/* 1 if the joint-limit and metric gains are finite, the armatures >= 0 and every band >= 0 and at most half its joint's range. */
static int bands_ok(const ifpc_gains_t *g)
{
    int j;
    if (!all_finite(NJ, g->kL_p) || !all_finite(NJ, g->limit_band) || !all_finite(NJ, g->armature))
        return 0;
    for (j = 0; j < NJ; ++j)
        if (g->armature[j] < IFPC_C(0.0) || g->limit_band[j] < IFPC_C(0.0) || (g->limit_band[j] > IFPC_C(0.0) && !(IFPC_C(2.0) * g->limit_band[j] <= theta_max[j] - theta_min[j])))
            return 0;
    return 1;
}

/* 1 if every gain is finite and the thresholds are in range. */
static int gains_ok(const ifpc_gains_t *g)
{
    int e;
    for (e = 0; e < NE1; ++e)
        if (!all_finite(NT, g->kP_v[e]) || !all_finite(NT, g->kP_p[e]))
            return 0;
    return all_finite(NT, g->kF_v) && all_finite(NT, g->kF_p) && all_finite(NT, g->kF_i) && all_finite(NJ, g->kJ_v) &&
           all_finite(NJ, g->kJ_p) && all_finite(NT, g->kC_p) && g->rcond_support >= IFPC_C(0.0) && g->rcond_support < IFPC_C(1.0) &&
           g->rcond_ext >= IFPC_C(0.0) && g->rcond_ext < IFPC_C(1.0) && g->limit_tol >= IFPC_C(0.0) && g->limit_tol < IFPC_HUGE &&
           bands_ok(g) && g->limit_weight >= IFPC_C(0.0) && g->limit_weight < IFPC_HUGE;
}

/* Joint-space PD to the posture: ddtheta_j = kJ_p (posture_j - theta_j) - kJ_v dtheta_j. */
static ifpc_real posture_acc(const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta, const ifpc_real *dtheta, int j)
{
    return g->kJ_p[j] * (ref->posture[j] - theta[j]) - g->kJ_v[j] * dtheta[j];
}

/* Joint-limit avoidance of joint j (see ifpc_gains_t): returns the push kL_p (band - distance) away from the
   nearer limit inside the band (0 outside), and in *scale the column scale 1 / sqrt(1 + limit_weight a^2) of the
   joint in the weighted minimum-norm inverse, a = min(1, (band - distance) / band). A band reaches at most to
   the joint's posture reference (a posture near a limit is held, not pushed away from). */
static ifpc_real limit_acc(const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta, int j, ifpc_real *scale)
{
    ifpc_real band = g->limit_band[j], p = ref->posture[j], blo, bhi, lo, hi, a;
    *scale = IFPC_C(1.0);
    if (!(band > IFPC_C(0.0)))
        return IFPC_C(0.0);
    /* the band ends at the posture reference if that is closer to the limit: no push at the posture */
    blo = p - theta_min[j] < band ? p - theta_min[j] : band;
    bhi = theta_max[j] - p < band ? theta_max[j] - p : band;
    lo = blo - (theta[j] - theta_min[j]); /* > 0: inside the lower band */
    hi = bhi - (theta_max[j] - theta[j]); /* > 0: inside the upper band (the bands do not overlap) */
    if (lo > IFPC_C(0.0) && blo > IFPC_C(0.0)) {
        a = lo < blo ? lo / blo : IFPC_C(1.0);
        *scale = IFPC_C(1.0) / IFPC_SQRT(IFPC_C(1.0) + g->limit_weight * a * a);
        return g->kL_p[j] * lo;
    }
    if (hi > IFPC_C(0.0) && bhi > IFPC_C(0.0)) {
        a = hi < bhi ? hi / bhi : IFPC_C(1.0);
        *scale = IFPC_C(1.0) / IFPC_SQRT(IFPC_C(1.0) + g->limit_weight * a * a);
        return -g->kL_p[j] * hi;
    }
    return IFPC_C(0.0);
}

#if NE > 0
/* Rows of one extremity: b = uP - J' dtheta (eqs. 16-17) and the pose error; J rows written to a (n columns = joints). */
static void ext_task(const ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *dtheta, int e,
                     const int *joints, int n, ifpc_real *a, ifpc_real *b, ifpc_real *err)
{
    const ifpc_terms_t *t = &st->terms;
    ifpc_real e6[6], v[NT];
    int r, c;
    pose_error(ref->ext_pose[e], t->ext_pose[e], e6);
    for (r = 0; r < NT; ++r) {
        const ifpc_real *jr = &t->ext_jac[e][r * NJ];
        ifpc_real s = IFPC_C(0.0);
        for (c = 0; c < ext_nc[e]; ++c)
            s += jr[ext_joints[e][c]] * dtheta[ext_joints[e][c]];
        v[r] = s;
        for (c = 0; c < n; ++c)
            a[r * n + c] = jr[joints[c]];
        err[r] = e6[rows6[r]];
        b[r] = ref->ext_acc[e][r] + g->kP_v[e][r] * (ref->ext_vel[e][r] - v[r]) + g->kP_p[e][r] * err[r] -
               t->ext_jdot_dtheta[e][r];
    }
}
#endif

/* The closure rows of the second foot f: C dtheta = twist of the foot in S, in B axes (C = X base_jac + ext_jac[f]), into a (NT x NJ). */
static void closure_matrix(const ifpc_terms_t *t, int f, ifpc_real *c)
{
#if NE > 0
    /* X maps the base twist in S (v_B ; w_B) to R^T v_B - [p]x R^T w_B ; R^T w_B, p = foot origin in B */
    ifpc_real x6[36], p[3];
    const ifpc_real *T = t->base_pose;
    int i, j, k, r;
    for (i = 0; i < 36; ++i)
        x6[i] = IFPC_C(0.0);
    p[0] = t->ext_pose[f][3];
    p[1] = t->ext_pose[f][7];
    p[2] = t->ext_pose[f][11];
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            x6[i * 6 + j] = T[j * 4 + i];             /* R^T */
            x6[(i + 3) * 6 + j + 3] = T[j * 4 + i];   /* R^T */
        }
    /* -[p]x R^T: row i is -(p x column-of-R^T) */
    for (j = 0; j < 3; ++j) {
        ifpc_real col[3];
        for (i = 0; i < 3; ++i)
            col[i] = T[j * 4 + i]; /* (R^T)[i][j] = R[j][i] */
        x6[0 * 6 + j + 3] = -(p[1] * col[2] - p[2] * col[1]);
        x6[1 * 6 + j + 3] = -(p[2] * col[0] - p[0] * col[2]);
        x6[2 * 6 + j + 3] = -(p[0] * col[1] - p[1] * col[0]);
    }
    for (r = 0; r < NT; ++r)
        for (j = 0; j < NJ; ++j) {
            ifpc_real s = t->ext_jac[f][r * NJ + j];
            for (k = 0; k < NT; ++k)
                s += x6[rows6[r] * 6 + rows6[k]] * t->base_jac[k * NJ + j];
            c[r * NJ + j] = s;
        }
#else
    (void)t;
    (void)f;
    (void)c;
#endif
}

/* The values the stages of one tick hand on to each other (on ifpc_tick's stack). */
typedef struct {
    const ifpc_terms_t *t;       /* model terms at the measured state (st->terms) */
    ifpc_real dt;                /* control period, s */
    int ph;                      /* ifpc_phase_t of this tick */
    int switched;                /* 1 if the phase changed on this tick */
    unsigned flags;              /* IFPC_FLAG_* bits so far */
    const ifpc_real *th0, *dth0; /* start of the integration [NJ]: the previous references or the measured state */
    ifpc_real int_h[NT];         /* integral of the measured h_S since reset, up to this tick */
    ifpc_real iiq[NT];           /* measured eq. 5 term */
    ifpc_real iii[NT];           /* integral of iiQ_ref - iiQ since reset, up to this tick */
    ifpc_real uf[NT];            /* commanded inertial wrench, eq. 20 */
    ifpc_real dd[NJ];            /* joint accelerations of this tick, filled stage by stage */
    ifpc_real contact[16];       /* double support: pose in S of the second foot when double support began */
} tick_t;

/* Checks the state, gains, phase and inputs of a tick (pointers not NULL): returns IFPC_OK, IFPC_NOT_READY, IFPC_BAD_ARG, IFPC_BAD_INPUT or IFPC_OUT_OF_LIMITS. */
static int tick_check(const ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_real *theta, const ifpc_real *dtheta,
                      const ifpc_real *base_pose, const ifpc_ref_t *ref)
{
    int e, j;
    if (st->magic != IFPC_MAGIC || !st->ready)
        return IFPC_NOT_READY;
    if (!gains_ok(g) || (ref->phase != IFPC_SINGLE && ref->phase != IFPC_DOUBLE) ||
        (ref->phase == IFPC_DOUBLE && st->second_foot < 0))
        return IFPC_BAD_ARG;
    if (!all_finite(NJ, theta) || !all_finite(NJ, dtheta) || (base_pose && !all_finite(16, base_pose)) ||
        !all_finite(NT, ref->Q) || !all_finite(NT, ref->iQ) || !all_finite(NT, ref->iiQ) || !all_finite(NJ, ref->posture))
        return IFPC_BAD_INPUT;
    if (base_pose && !is_rigid(base_pose))
        return IFPC_BAD_INPUT;
    for (e = 0; e < NE; ++e) {
        if (ref->phase == IFPC_DOUBLE && e == st->second_foot)
            continue; /* the second foot follows the closure: its reference is not read */
        if (!all_finite(16, ref->ext_pose[e]) || !all_finite(NT, ref->ext_vel[e]) || !all_finite(NT, ref->ext_acc[e]) ||
            !is_rigid(ref->ext_pose[e]))
            return IFPC_BAD_INPUT;
    }
    for (j = 0; j < NJ; ++j)
        if (theta[j] < theta_min[j] - g->limit_tol || theta[j] > theta_max[j] + g->limit_tol)
            return IFPC_OUT_OF_LIMITS;
    return IFPC_OK;
}

/* Evaluates the model terms of eqs. 13-15 at the measured state and starts the tick (out cleared, phase, integration start); returns IFPC_OK or IFPC_NUMERIC. */
static int tick_begin(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_real *theta, const ifpc_real *dtheta,
                      const ifpc_ref_t *ref, tick_t *tk, ifpc_out_t *out)
{
    int j;
    if (IFPC_TERMS(theta, dtheta, &st->terms) != 0)
        return IFPC_NUMERIC;
    tk->t = &st->terms;
    tk->dt = st->dt;
    tk->ph = ref->phase;
    tk->switched = tk->ph != st->phase;
    tk->flags = 0;
    tk->th0 = g->integrate_measured ? theta : st->theta_ref;
    tk->dth0 = g->integrate_measured ? dtheta : st->dtheta_ref;
    for (j = 0; j < NJ; ++j)
        tk->dd[j] = IFPC_C(0.0);
    for (j = 0; j < 16; ++j)
        tk->contact[j] = IFPC_C(0.0);
    clear_out(out);
    out->rcond_ext = IFPC_C(1.0);
    return IFPC_OK;
}

/* eq. 20, the PID on the inertial forces: uF = Q_ref + kF_v (iQ_ref - iQ) + kF_p (iiQ_ref - iiQ) + kF_i int (iiQ_ref - iiQ) dt, iiQ from eq. 5 with the trapezoidal integral of h_S. */
static void tick_force_pid(const ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, tick_t *tk)
{
    const ifpc_terms_t *t = tk->t;
    const ifpc_real dt = tk->dt;
    int r;
    for (r = 0; r < NT; ++r)
        tk->int_h[r] = st->int_h[r] + IFPC_C(0.5) * dt * (st->h_prev[r] + t->momentum[r]);
    measured_iiq(t, tk->int_h, tk->iiq);
    for (r = 0; r < NT; ++r) {
        ifpc_real e2 = ref->iiQ[r] - tk->iiq[r];
        tk->iii[r] = st->iii_err[r] + dt * e2;
        tk->uf[r] = ref->Q[r] + g->kF_v[r] * (ref->iQ[r] - t->momentum[r]) + g->kF_p[r] * e2 + g->kF_i[r] * tk->iii[r];
    }
}

/* The joints in no chain (outside eqs. 16 and 19): the joint-space PD to the posture, posture_acc. */
static void tick_posture(const ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta,
                         const ifpc_real *dtheta, tick_t *tk)
{
    int k;
    for (k = 0; k < st->n_posture; ++k) {
        int j = st->posture[k];
        tk->dd[j] = posture_acc(g, ref, theta, dtheta, j);
    }
}

/* eqs. 16-17, the free extremities: J ddtheta = uP - J' dtheta, by groups of chains sharing joints solved together over the union of their joints (see ifpc_gains_t for the redundancy); returns IFPC_OK or IFPC_NUMERIC. */
static int tick_extremities(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta,
                            const ifpc_real *dtheta, tick_t *tk, ifpc_out_t *out)
{
#if NE > 0
    const ifpc_terms_t *t = tk->t;
    ifpc_real *dd = tk->dd;
    ifpc_real sc[NJ]; /* column scales of the weighted inverse */
    int ph = tk->ph, gi, metric, k, e, r;
    ifpc_la_info_t info;
    for (gi = 0; gi < st->n_groups[ph]; ++gi) {
        int ne = st->group_ne[ph][gi], n = st->group_nj[ph][gi], m = ne * NT, c;
        const int *joints = st->group_joints[ph][gi];
        ifpc_real *a = st->a, *b = st->b, *x = st->x;
        for (k = 0; k < ne; ++k) {
            e = st->group_ext[ph][gi][k];
            ext_task(st, g, ref, dtheta, e, joints, n, a + k * NT * n, b + k * NT, out->ext_err[e]);
        }
        /* Of all the solutions of J ddtheta = b, the one closest to dd0 (the posture PD plus the
           joint-limit push) in the metric W = S^-1 M S^-1 (see ifpc_gains_t):
             ddtheta = dd0 + S L^-T (J S L^-T)# (b - J dd0),  M = L L^T (M = I: L = I).
           Joints deep in a limit band (small S) and heavy joints keep their dd0. */
        for (c = 0; c < n; ++c)
            dd[joints[c]] = posture_acc(g, ref, theta, dtheta, joints[c]) + limit_acc(g, ref, theta, joints[c], &sc[c]);
        metric = g->inertia_weighted && n > m;
        if (metric) {
            int i;
            for (i = 0; i < n; ++i)
                for (c = 0; c < n; ++c)
                    st->chol[i * n + c] = t->mass_matrix[joints[i] * NJ + joints[c]] + (i == c ? g->armature[joints[i]] : IFPC_C(0.0));
            metric = !ifpc_la_chol(n, st->chol); /* D11 is positive definite: the plain metric otherwise */
        }
        for (r = 0; r < m; ++r) {
            ifpc_real s = IFPC_C(0.0);
            for (c = 0; c < n; ++c) {
                s += a[r * n + c] * dd[joints[c]];
                a[r * n + c] *= sc[c];
            }
            b[r] -= s;
            if (metric)
                ifpc_la_chol_solve_l(n, st->chol, a + r * n, 0); /* row r of J S L^-T */
        }
        if (ifpc_la_solve_damped(m, n, a, b, x, g->rcond_ext, st->work, st->iwork, &info))
            return IFPC_NUMERIC;
        if (info.damped)
            tk->flags |= IFPC_FLAG_EXT_DAMPED;
        if (info.rcond < out->rcond_ext)
            out->rcond_ext = info.rcond;
        if (metric)
            ifpc_la_chol_solve_l(n, st->chol, x, 1);
        for (c = 0; c < n; ++c)
            dd[joints[c]] += sc[c] * x[c];
    }
#else
    (void)st;
    (void)g;
    (void)ref;
    (void)theta;
    (void)dtheta;
    (void)tk;
    (void)out;
#endif
    return IFPC_OK;
}

#if NE > 0
/* Section 3.3, the closed chain in double support: rows NT..2NT-1 of the support system (n columns, st->a and st->b), C (dtheta_0 + dt ddtheta) = v_corr for the second foot's twist in S, scaled by m_T to match D21's units; v_corr is the drift correction kC_p towards the contact pose, which it records in tk->contact. */
static void tick_closure_rows(ifpc_state_t *st, const ifpc_gains_t *g, tick_t *tk, int n)
{
    const ifpc_terms_t *t = tk->t;
    ifpc_real *a = st->a;
    ifpc_real *cm = st->work; /* NT x NJ, consumed before the support solve reuses work */
    ifpc_real foot_s[16], e6[6], vc[6], cd0;
    const ifpc_real w = IFPC_MASS;
    int f = st->second_foot, ns = st->n_support, nf = st->n_foot, r, c, k;
    closure_matrix(t, f, cm);
    pose_mul(t->base_pose, t->ext_pose[f], foot_s);
    for (k = 0; k < 16; ++k)
        tk->contact[k] = tk->switched ? foot_s[k] : st->foot_contact[k];
    /* drift correction: twist towards the contact pose, S axes, then rotated to B axes */
    pose_error(tk->contact, foot_s, e6);
    for (k = 0; k < 6; ++k)
        vc[k] = IFPC_C(0.0);
    for (r = 0; r < NT; ++r)
        vc[rows6[r]] = g->kC_p[r] * e6[rows6[r]];
    for (k = 0; k < 3; ++k) {
        int i;
        e6[k] = e6[k + 3] = IFPC_C(0.0);
        for (i = 0; i < 3; ++i) {
            e6[k] += t->base_pose[i * 4 + k] * vc[i];
            e6[k + 3] += t->base_pose[i * 4 + k] * vc[i + 3];
        }
    }
    for (r = 0; r < NT; ++r) {
        cd0 = IFPC_C(0.0);
        for (c = 0; c < ns; ++c) {
            a[(NT + r) * n + c] = w * cm[r * NJ + st->support[c]];
            cd0 += cm[r * NJ + st->support[c]] * tk->dth0[st->support[c]];
        }
        for (c = 0; c < nf; ++c) {
            a[(NT + r) * n + ns + c] = w * cm[r * NJ + st->foot[c]];
            cd0 += cm[r * NJ + st->foot[c]] * tk->dth0[st->foot[c]];
        }
        st->b[NT + r] = w * (e6[rows6[r]] - cd0) / tk->dt;
    }
}
#endif

/* eq. 19, the support leg S -> B: D21_RF ddtheta_RF = uF - vC2 - sum_i D21_i ddtheta_i, solved with the second foot's chain and the closure rows in double support; returns IFPC_OK, IFPC_DAMPED or IFPC_NUMERIC. */
static int tick_support(ifpc_state_t *st, const ifpc_gains_t *g, tick_t *tk, ifpc_out_t *out)
{
    const ifpc_terms_t *t = tk->t;
    ifpc_real *a = st->a, *x = st->x;
    int ns = st->n_support, nf = tk->ph == IFPC_DOUBLE ? st->n_foot : 0, n = ns + nf, m, r, j, c, status = IFPC_OK;
    ifpc_la_info_t info;
    /* rhs = uF - vC2 - sum over the other joints of D21_i ddtheta_i */
    for (r = 0; r < NT; ++r) {
        ifpc_real s = tk->uf[r] - t->vc2[r];
        for (j = 0; j < NJ; ++j)
            s -= t->d21[r * NJ + j] * tk->dd[j];
        st->b[r] = s;
    }
    m = tk->ph == IFPC_DOUBLE ? 2 * NT : NT;
    for (r = 0; r < NT; ++r) {
        for (c = 0; c < ns; ++c)
            a[r * n + c] = t->d21[r * NJ + st->support[c]];
        for (c = 0; c < nf; ++c)
            a[r * n + ns + c] = t->d21[r * NJ + st->foot[c]];
    }
#if NE > 0
    if (tk->ph == IFPC_DOUBLE)
        tick_closure_rows(st, g, tk, n);
#endif
    if (ifpc_la_solve_damped(m, n, a, st->b, x, g->rcond_support, st->work, st->iwork, &info))
        return IFPC_NUMERIC;
    out->rcond_support = info.rcond;
    if (info.damped) {
        tk->flags |= IFPC_FLAG_SUPPORT_DAMPED;
        status = IFPC_DAMPED;
    }
    for (c = 0; c < ns; ++c)
        tk->dd[st->support[c]] = x[c];
    for (c = 0; c < nf; ++c)
        tk->dd[st->foot[c]] = x[ns + c];
    return status;
}

/* Section 4's integration (semi-implicit Euler) of the accelerations into the references, the torques of eq. 13, the wrenches (eq. 20's uF + g2 and eq. 15's prediction), the closure velocity and the base pose error; returns IFPC_OK, or IFPC_NUMERIC for a non-finite output. */
static int tick_integrate(ifpc_state_t *st, const ifpc_real *base_pose, tick_t *tk, ifpc_out_t *out)
{
    const ifpc_terms_t *t = tk->t;
    const ifpc_real dt = tk->dt, *dd = tk->dd;
    int j, k, r;
    for (j = 0; j < NJ; ++j) {
        ifpc_real s = t->bias[j] + t->gravity[j];
        for (k = 0; k < NJ; ++k)
            s += t->mass_matrix[j * NJ + k] * dd[k];
        out->tau[j] = s;
        out->ddtheta_ref[j] = dd[j];
        out->dtheta_ref[j] = tk->dth0[j] + dt * dd[j];
        out->theta_ref[j] = tk->th0[j] + dt * out->dtheta_ref[j];
        if (out->theta_ref[j] < theta_min[j] || out->theta_ref[j] > theta_max[j])
            tk->flags |= IFPC_FLAG_REF_LIMIT;
    }
    for (r = 0; r < NT; ++r) {
        ifpc_real s = t->vc2[r] + t->g2[r];
        for (j = 0; j < NJ; ++j)
            s += t->d21[r * NJ + j] * dd[j];
        out->uF[r] = tk->uf[r];
        out->wrench[r] = tk->uf[r] + t->g2[r];
        out->wrench_pred[r] = s;
        out->iQ[r] = t->momentum[r];
        out->iiQ[r] = tk->iiq[r];
        out->iiiQ_err[r] = tk->iii[r];
    }
    if (tk->ph == IFPC_DOUBLE) {
        closure_matrix(t, st->second_foot, st->a);
        ifpc_la_gemv(NT, NJ, st->a, out->dtheta_ref, out->closure_vel);
    }
    if (base_pose) {
        ifpc_real e6[6];
        pose_error(base_pose, t->base_pose, e6);
        for (r = 0; r < NT; ++r)
            out->base_err[r] = e6[rows6[r]];
    }
    if (tk->switched)
        tk->flags |= IFPC_FLAG_PHASE_SWITCH;
    if (!all_finite(NJ, out->ddtheta_ref) || !all_finite(NJ, out->theta_ref) || !all_finite(NJ, out->dtheta_ref) ||
        !all_finite(NJ, out->tau) || !all_finite(NT, out->wrench_pred))
        return IFPC_NUMERIC;
    return IFPC_OK;
}

/* Commits the memory of a successful tick: the references, the integrals of eqs. 5 and 20, the contact pose and the phase. */
static void tick_commit(ifpc_state_t *st, const ifpc_real *theta, const tick_t *tk, const ifpc_out_t *out)
{
    int j, r, k;
    for (j = 0; j < NJ; ++j) {
        st->theta_meas[j] = theta[j];
        st->theta_ref[j] = out->theta_ref[j];
        st->dtheta_ref[j] = out->dtheta_ref[j];
        st->ddtheta_ref[j] = out->ddtheta_ref[j];
        st->tau[j] = out->tau[j];
    }
    for (r = 0; r < NT; ++r) {
        st->h_prev[r] = tk->t->momentum[r];
        st->int_h[r] = tk->int_h[r];
        st->iii_err[r] = tk->iii[r];
    }
    if (tk->ph == IFPC_DOUBLE)
        for (k = 0; k < 16; ++k)
            st->foot_contact[k] = tk->contact[k];
    st->phase = tk->ph;
    st->ticks++;
}

int ifpc_tick(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_real *theta, const ifpc_real *dtheta,
              const ifpc_real *base_pose, const ifpc_ref_t *ref, ifpc_out_t *out)
{
    tick_t tk;
    int status;
    if (!out)
        return IFPC_BAD_ARG;
    if (!st || !g || !theta || !dtheta || !ref)
        return fail(0, out, IFPC_BAD_ARG);
    status = tick_check(st, g, theta, dtheta, base_pose, ref);
    if (status == IFPC_OK)
        status = tick_begin(st, g, theta, dtheta, ref, &tk, out);
    if (status != IFPC_OK)
        return fail(st, out, status);
    tick_force_pid(st, g, ref, &tk);                                   /* eq. 20 */
    tick_posture(st, g, ref, theta, dtheta, &tk);
    status = tick_extremities(st, g, ref, theta, dtheta, &tk, out);    /* eqs. 16-17 */
    if (status == IFPC_OK)
        status = tick_support(st, g, &tk, out);                        /* eq. 19 */
    if (status >= 0 && tick_integrate(st, base_pose, &tk, out) != IFPC_OK)
        status = IFPC_NUMERIC;
    if (status < 0)
        return fail(st, out, status);
    tick_commit(st, theta, &tk, out);
    out->flags = tk.flags;
    out->status = status;
    return status;
}

/* -- introspection ------------------------------------------------------------- */

int ifpc_joint_set(const ifpc_state_t *st, ifpc_joint_set_t which, int *idx)
{
    const int *src;
    int n, j;
    if (!st || !idx || st->magic != IFPC_MAGIC)
        return -1;
    switch (which) {
    case IFPC_JOINT_SET_SUPPORT: src = st->support; n = st->n_support; break;
    case IFPC_JOINT_SET_SECOND_FOOT: src = st->foot; n = st->n_foot; break;
    case IFPC_JOINT_SET_POSTURE: src = st->posture; n = st->n_posture; break;
    default: return -1;
    }
    for (j = 0; j < n; ++j)
        idx[j] = src[j];
    return n;
}

const char *ifpc_status_str(int status)
{
    switch (status) {
    case IFPC_OK: return "ok";
    case IFPC_DAMPED: return "D21_RF ill-conditioned: damped support solution";
    case IFPC_BAD_INPUT: return "NaN/Inf or invalid pose in the inputs: references unchanged";
    case IFPC_OUT_OF_LIMITS: return "measured theta outside the joint limits: references unchanged";
    case IFPC_BAD_ARG: return "invalid argument (NULL, dt, phase, gains)";
    case IFPC_NOT_READY: return "controller not initialised (ifpc_init, ifpc_reset)";
    case IFPC_NUMERIC: return "numerical failure: references unchanged";
    case IFPC_BAD_MODEL: return "generated model unsuitable for the controller";
    default: return "unknown status";
    }
}

size_t ifpc_sizeof(ifpc_struct_t which)
{
    switch (which) {
    case IFPC_STRUCT_STATE: return sizeof(ifpc_state_t);
    case IFPC_STRUCT_GAINS: return sizeof(ifpc_gains_t);
    case IFPC_STRUCT_REF: return sizeof(ifpc_ref_t);
    case IFPC_STRUCT_OUT: return sizeof(ifpc_out_t);
    default: return 0;
    }
}

/* One row of a layout table: a field of a public struct. */
typedef struct {
    const char *name; /* field name */
    size_t offset;    /* byte offset in the struct */
    size_t size;      /* byte size */
    int type;         /* ifpc_type_t of its elements */
    int shape[2];     /* 0 0 scalar, n 0 vector of n, nr nc matrix */
} field_t;

/* The ifpc_type_t of a field declared with element type ifpc_real, int or unsigned (by token pasting: any
   other type, a pointer in particular, does not compile, so the public structs stay plain data). */
#define IFPC_TYPE_OF_ifpc_real IFPC_TYPE_REAL
#define IFPC_TYPE_OF_int IFPC_TYPE_INT
#define IFPC_TYPE_OF_unsigned IFPC_TYPE_UNSIGNED

/* A layout table row for field `name` of struct T, of shape (n0, n1). */
#define FIELD_ROW(T, type, name, n0, n1) {#name, offsetof(T, name), sizeof(((T *)0)->name), IFPC_TYPE_OF_##type, {n0, n1}},

/* The rows of each struct's X-macro list (ifpc.h). */
#define GAINS_SCALAR(type, name) FIELD_ROW(ifpc_gains_t, type, name, 0, 0)
#define GAINS_VECTOR(type, name, n) FIELD_ROW(ifpc_gains_t, type, name, n, 0)
#define GAINS_MATRIX(type, name, nr, nc) FIELD_ROW(ifpc_gains_t, type, name, nr, nc)
#define REF_SCALAR(type, name) FIELD_ROW(ifpc_ref_t, type, name, 0, 0)
#define REF_VECTOR(type, name, n) FIELD_ROW(ifpc_ref_t, type, name, n, 0)
#define REF_MATRIX(type, name, nr, nc) FIELD_ROW(ifpc_ref_t, type, name, nr, nc)
#define OUT_SCALAR(type, name) FIELD_ROW(ifpc_out_t, type, name, 0, 0)
#define OUT_VECTOR(type, name, n) FIELD_ROW(ifpc_out_t, type, name, n, 0)
#define OUT_MATRIX(type, name, nr, nc) FIELD_ROW(ifpc_out_t, type, name, nr, nc)

static const field_t gains_fields[] = {IFPC_GAINS_FIELDS(GAINS_SCALAR, GAINS_VECTOR, GAINS_MATRIX)};
static const field_t ref_fields[] = {IFPC_REF_FIELDS(REF_SCALAR, REF_VECTOR, REF_MATRIX)};
static const field_t out_fields[] = {IFPC_OUT_FIELDS(OUT_SCALAR, OUT_VECTOR, OUT_MATRIX)};

int ifpc_layout(ifpc_struct_t which, int i, const char **name, size_t *offset, size_t *size, int *type, int *shape)
{
    const field_t *f;
    int n;
    switch (which) {
    case IFPC_STRUCT_GAINS: f = gains_fields; n = (int)(sizeof gains_fields / sizeof *f); break;
    case IFPC_STRUCT_REF: f = ref_fields; n = (int)(sizeof ref_fields / sizeof *f); break;
    case IFPC_STRUCT_OUT: f = out_fields; n = (int)(sizeof out_fields / sizeof *f); break;
    default: return 1;
    }
    if (i < 0 || i >= n)
        return 1;
    f += i;
    if (name)
        *name = f->name;
    if (offset)
        *offset = f->offset;
    if (size)
        *size = f->size;
    if (type)
        *type = f->type;
    if (shape) {
        shape[0] = f->shape[0];
        shape[1] = f->shape[1];
    }
    return 0;
}

int ifpc_model_vector(ifpc_vector_t which, ifpc_real *out)
{
    const ifpc_real *src;
    int j;
    switch (which) {
    case IFPC_VECTOR_THETA_MIN: src = theta_min; break;
    case IFPC_VECTOR_THETA_MAX: src = theta_max; break;
    case IFPC_VECTOR_POSTURE: src = posture_default; break;
    default: return 1;
    }
    if (!out)
        return 1;
    for (j = 0; j < NJ; ++j)
        out[j] = src[j];
    return 0;
}

int ifpc_dim(ifpc_dim_t which)
{
    switch (which) {
    case IFPC_DIM_NJ: return NJ;
    case IFPC_DIM_NT: return NT;
    case IFPC_DIM_NE: return NE;
    case IFPC_DIM_PLANAR: return IFPC_PLANAR;
    default: return -1;
    }
}
