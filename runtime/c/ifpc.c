/*
 * ifpc: the Inertial Forces Posture Controller, one control tick. See ifpc.h.
 */
#include "ifpc.h"
#include "ifpc_linalg.h"

#include <math.h>
#include <string.h>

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

/* X(r) for every row r < NT of a wrench, as NT separate statements: accumulators named after r stay in registers. */
#if IFPC_PLANAR
#define NT_EACH(X) X(0) X(1) X(2)
#define NT_EACH_R(X, R) X(R, 0) X(R, 1) X(R, 2)
#else
#define NT_EACH(X) X(0) X(1) X(2) X(3) X(4) X(5)
#define NT_EACH_R(X, R) X(R, 0) X(R, 1) X(R, 2) X(R, 3) X(R, 4) X(R, 5)
#endif
/* NT_EACH_R(X, R): X(R, v) for every v < NT, inside an NT_EACH (R is then a constant: v >= R folds). */
/* X(R) for the even rows R < NT: the pairs of rows R, R + 1 (the last one alone in the plane). */
#if IFPC_PLANAR
#define NT_PAIRS(X) X(0) X(2)
#else
#define NT_PAIRS(X) X(0) X(2) X(4)
#endif

/* -- small helpers ----------------------------------------------------------- */

/* sum_k a[k] b[k], k < n, in two interleaved partial sums. */
static ifpc_real dot_n(int n, const ifpc_real *a, const ifpc_real *b)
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

/* 1 if the n values are all finite: ifpc_la_all_finite, here to be inlined with the constant sizes of its calls. */
static int all_finite(int n, const ifpc_real *x)
{
    ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0);
    int i;
    for (i = 0; i + 2 <= n; i += 2) {
        s0 += x[i] - x[i]; /* +0 if finite, NaN for NaN and +-Inf */
        s1 += x[i + 1] - x[i + 1];
    }
    if (i < n)
        s0 += x[i] - x[i];
    return s0 + s1 == IFPC_C(0.0);
}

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

#if NE > 0
/* The joints of group gi of phase ph as a tree (see ifpc_state_t): the chains of its extremities, from B
   outwards, are paths that share a common prefix (the joints near B); parents come before children in the
   local order. dense = 1, or chains that do not share a prefix: one dense path through all its joints. */
static void make_paths(ifpc_state_t *st, int ph, int gi, int dense)
{
    int ne = st->group_ne[ph][gi], n = 0, s, t, a, b, k, local[NJ];
    int *order = st->group_order[ph][gi], *depth = st->group_depth[ph][gi], *slot = st->group_slot[ph][gi];
    int *np = st->group_np[ph][gi];
    for (k = 0; k < NJ; ++k)
        local[k] = -1;
    for (s = 0; s < ne; ++s) {
        int e = st->group_ext[ph][gi][s];
        for (a = 0; a < ext_nc[e]; ++a) {
            int j = ext_joints[e][a];
            if (local[j] < 0) {
                local[j] = n;
                order[n] = j;
                depth[n] = a;
                slot[n] = s;
                ++n;
            }
            st->group_path[ph][gi][s][a] = local[j];
        }
        np[s] = ext_nc[e];
    }
    for (s = 0; s < ne; ++s)
        for (t = 0; t < ne; ++t) {
            const int *ps = st->group_path[ph][gi][s], *pt = st->group_path[ph][gi][t];
            int c;
            for (c = 0; c < np[s] && c < np[t]; ++c)
                if (ps[c] != pt[c])
                    break;
            st->group_common[ph][gi][s][t] = c;
            for (a = 0; a < np[s]; ++a)
                for (b = 0; b < np[t]; ++b)
                    if (ps[a] == pt[b] && (a != b || a >= c))
                        dense = 1; /* a joint shared off the common prefix: not a tree */
        }
    if (dense) {
        for (k = 0; k < n; ++k) {
            depth[k] = k;
            slot[k] = 0;
        }
        for (s = 0; s < ne; ++s) {
            np[s] = n;
            for (k = 0; k < n; ++k)
                st->group_path[ph][gi][s][k] = k;
            for (t = 0; t < ne; ++t)
                st->group_common[ph][gi][s][t] = n;
        }
    }
    /* the elimination order of M = L^T D L: by decreasing depth (descendants are deeper), branches interleaved */
    for (a = NJ - 1, b = 0; a >= 0; --a)
        for (k = n - 1; k >= 0; --k)
            if (depth[k] == a)
                st->group_elim[ph][gi][b++] = k;
}

/* 1 if the mass matrix mm vanishes between every two joints of group gi of phase ph that are not ancestor and
   descendant in its tree (joints that no chain holds together: D11_ij = 0 on a kinematic tree). */
static int tree_fits(const ifpc_state_t *st, int ph, int gi, const ifpc_real *mm)
{
    const int *order = st->group_order[ph][gi], *depth = st->group_depth[ph][gi], *slot = st->group_slot[ph][gi];
    int n = st->group_nj[ph][gi], k, l;
    for (k = 0; k < n; ++k) {
        const int *path = st->group_path[ph][gi][slot[k]];
        for (l = 0; l < k; ++l) {
            int ancestor = depth[l] < depth[k] && path[depth[l]] == l;
            if (!ancestor && (mm[order[k] * NJ + order[l]] != IFPC_C(0.0) || mm[order[l] * NJ + order[k]] != IFPC_C(0.0)))
                return 0;
        }
    }
    return 1;
}
#endif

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
#if NE > 0
    {
        /* the groups as trees, checked against D11 at a second configuration and at the posture (last: st->terms
           is then the posture's, as ifpc_ref_hold expects) */
        ifpc_real th[NJ];
        int ph, gi, pass;
        for (ph = 0; ph < 2; ++ph)
            for (gi = 0; gi < st->n_groups[ph]; ++gi)
                make_paths(st, ph, gi, 0);
        for (j = 0; j < NJ; ++j) {
            th[j] = posture_default[j] + IFPC_C(0.05) * (ifpc_real)(j % 7 - 3);
            th[j] = th[j] < theta_min[j] ? theta_min[j] : th[j] > theta_max[j] ? theta_max[j] : th[j];
        }
        for (pass = 0; pass < 2; ++pass) {
            if (IFPC_TERMS(pass ? posture_default : th, zero, &st->terms) != 0)
                return IFPC_BAD_MODEL;
            for (ph = 0; ph < 2; ++ph)
                for (gi = 0; gi < st->n_groups[ph]; ++gi)
                    if (!tree_fits(st, ph, gi, st->terms.mass_matrix))
                        make_paths(st, ph, gi, 1);
        }
    }
#endif
    st->magic = IFPC_MAGIC;
    return IFPC_OK;
}

/* Keeps what ifpc_ref_hold reads of an accepted measurement's terms (the terms themselves are scratch). */
static void keep_measured(ifpc_state_t *st, const ifpc_terms_t *t)
{
    int e, k;
    for (k = 0; k < 3; ++k)
        st->com_meas[k] = t->com[k];
    for (e = 0; e < NE1; ++e)
        for (k = 0; k < 16; ++k)
#if NE > 0
            st->ext_pose_meas[e][k] = t->ext_pose[e][k];
#else
            st->ext_pose_meas[e][k] = (k % 5 == 0) ? IFPC_C(1.0) : IFPC_C(0.0);
#endif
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
        st->tau[j] = IFPC_TORQUE ? st->terms.bias[j] + st->terms.gravity[j] : IFPC_C(0.0);
    }
    for (r = 0; r < NT; ++r) {
        st->h_prev[r] = st->terms.momentum[r];
        st->int_h[r] = IFPC_C(0.0);
        st->iii_err[r] = IFPC_C(0.0);
    }
    for (j = 0; j < 16; ++j)
        st->foot_contact[j] = (j % 5 == 0) ? IFPC_C(1.0) : IFPC_C(0.0);
    keep_measured(st, &st->terms);
    st->phase = IFPC_SINGLE;
    st->ticks = 0;
    st->ready = 1;
    return IFPC_OK;
}

/* iiQ (eq. 5) from the com and the integral of h_S: linear rows m_T r_G, angular rows the integral. */
static void measured_iiq(const ifpc_real *com, const ifpc_real *int_h, ifpc_real *iiq)
{
    int r;
    for (r = 0; r < NT; ++r) {
        int k = rows6[r];
        iiq[r] = k < 3 ? IFPC_MASS * com[k] : int_h[r];
    }
}

void ifpc_ref_hold(const ifpc_state_t *st, ifpc_ref_t *ref)
{
    int r, e, k;
    if (!st || !ref)
        return;
    ref->phase = st->phase;
    measured_iiq(st->com_meas, st->int_h, ref->iiQ);
    for (r = 0; r < NT; ++r) {
        ref->Q[r] = IFPC_C(0.0);
        ref->iQ[r] = IFPC_C(0.0);
    }
    for (e = 0; e < NE1; ++e) {
        for (k = 0; k < 16; ++k)
#if NE > 0
            ref->ext_pose[e][k] = st->ext_pose_meas[e][k];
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
/* Rows of one extremity e: b = uP - J' dtheta (eqs. 16-17) and the pose error; J over the p joints of theta indices
   cols[q] (a path of its group) into a, element (r, q) at a[r * rs + q * qs]. */
static void ext_task(const ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *dtheta, int e,
                     const int *cols, int p, ifpc_real *a, int rs, int qs, ifpc_real *b, ifpc_real *err)
{
    const ifpc_terms_t *t = &st->terms;
    const int *cj = ext_joints[e];
    ifpc_real e6[6];
    int r, c, q, nc = ext_nc[e];
    pose_error(ref->ext_pose[e], t->ext_pose[e], e6);
    for (r = 0; r < NT; ++r) {
        const ifpc_real *jr = &t->ext_jac[e][r * NJ];
        ifpc_real v = IFPC_C(0.0);
        if (cols == cj) { /* the path is the chain: J dtheta along the gather */
            for (q = 0; q < p; ++q) {
                const ifpc_real jq = jr[cj[q]];
                a[r * rs + q * qs] = jq;
                v += jq * dtheta[cj[q]];
            }
        } else {
            for (c = 0; c < nc; ++c)
                v += jr[cj[c]] * dtheta[cj[c]];
            for (q = 0; q < p; ++q)
                a[r * rs + q * qs] = jr[cols[q]];
        }
        err[r] = e6[rows6[r]];
        b[r] = ref->ext_acc[e][r] + g->kP_v[e][r] * (ref->ext_vel[e][r] - v) + g->kP_p[e][r] * err[r] -
               t->ext_jdot_dtheta[e][r];
    }
}

/* The theta indices of the path of slot s of group gi of phase ph: its extremity's chain (a tree), or the
   group's joints (one dense path). */
static const int *path_cols(const ifpc_state_t *st, int ph, int gi, int s)
{
    const int e = st->group_ext[ph][gi][s];
    return st->group_np[ph][gi][s] == ext_nc[e] ? ext_joints[e] : st->group_order[ph][gi];
}
#endif

/* The closure rows of the second foot f: C dtheta = twist of the foot in S, in B axes (C = X base_jac + ext_jac[f]), into c
   (NT x NJ). base_jac vanishes off the support chain and ext_jac[f] off the foot's chain: only their columns, of theta
   indices sup[ns] and foot[nf], are formed, the others are 0. */
static void closure_matrix(const ifpc_terms_t *t, int f, const int *sup, int ns, const int *foot, int nf, ifpc_real *c)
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
    for (r = 0; r < NT; ++r) {
        for (j = 0; j < NJ; ++j)
            c[r * NJ + j] = IFPC_C(0.0);
        for (i = 0; i < ns + nf; ++i) {
            const int jc = i < ns ? sup[i] : foot[i - ns];
            ifpc_real s = t->ext_jac[f][r * NJ + jc];
            for (k = 0; k < NT; ++k)
                s += x6[rows6[r] * 6 + rows6[k]] * t->base_jac[k * NJ + jc];
            c[r * NJ + jc] = s;
        }
    }
#else
    (void)t;
    (void)f;
    (void)sup;
    (void)ns;
    (void)foot;
    (void)nf;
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
    ifpc_real d21dd[NT];         /* D21 ddtheta before the support stage (support joints at 0) */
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
    /* the outputs a successful tick may leave unwritten (the stages write every other one; an error clears all) */
    memset(out->ext_err, 0, sizeof out->ext_err);
    memset(out->closure_vel, 0, sizeof out->closure_vel);
    memset(out->base_err, 0, sizeof out->base_err);
#if !IFPC_TORQUE
    memset(out->tau, 0, sizeof out->tau);
#endif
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
    measured_iiq(t->com, tk->int_h, tk->iiq);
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

#if NE > 0
/* ya[n] -= fa x[n] and yb[n] -= fb x[n] (x, ya and yb do not overlap), by pairs. */
static void sub_scaled2(int n, ifpc_real fa, ifpc_real fb, const ifpc_real *restrict x, ifpc_real *restrict ya,
                        ifpc_real *restrict yb)
{
    int k;
    for (k = 0; k + 2 <= n; k += 2) {
        ya[k] -= fa * x[k];
        ya[k + 1] -= fa * x[k + 1];
        yb[k] -= fb * x[k];
        yb[k + 1] -= fb * x[k + 1];
    }
    if (k < n) {
        ya[k] -= fa * x[k];
        yb[k] -= fb * x[k];
    }
}

/* The null-space target dd0 (posture PD plus joint-limit push) and column scale of each local joint of a group. */
static void group_targets(const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta, const ifpc_real *dtheta,
                          const int *order, int n, ifpc_real *dd0, ifpc_real *sc)
{
    int k;
    for (k = 0; k < n; ++k) {
        int j = order[k];
        dd0[k] = posture_acc(g, ref, theta, dtheta, j) + limit_acc(g, ref, theta, j, &sc[k]);
    }
}

/* A redundant group (more joints n than task rows m), see ifpc_gains_t: of all the solutions of J ddtheta = b, the
   one closest to dd0 in the metric W = S^-1 M S^-1,
       ddtheta = dd0 + S M^-1 S J^T y,  (K + lambda^2 I) y = b - J dd0,  K = J S M^-1 S J^T  (M = I: plain metric),
   which is ifpc_la_solve_damped's minimum-norm solution for A = J S L_c^-T, M = L_c L_c^T (A A^T = K). The tree of
   the group (ifpc_state_t) keeps the factors of M as sparse as M: Featherstone's M = L^T D L, L unit lower
   triangular over the ancestors only, eliminated from the leaves up (deepest joints first, the branches
   interleaved). The rows of extremity s live on its path, so C_s = L^-T S J_s^T is a unit triangular solve over
   the path; K's blocks are C_s^T D^-1 C_t over the common prefix of two paths (each computed once, mirrored:
   exactly symmetric), and ddtheta - dd0 = S L^-1 D^-1 (sum_s C_s y_s) (D = I, L = I in the plain metric). C_s is
   stored position-major (element (q, r) of the path position q and task row r at q NT + r). */
static int group_redundant(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta,
                           const ifpc_real *dtheta, tick_t *tk, ifpc_out_t *out, int gi)
{
    const ifpc_terms_t *t = tk->t;
    const int ph = tk->ph, ne = st->group_ne[ph][gi], n = st->group_nj[ph][gi], m = ne * NT;
    const int *order = st->group_order[ph][gi], *depth = st->group_depth[ph][gi], *slot = st->group_slot[ph][gi];
    const int *np = st->group_np[ph][gi], *elim = st->group_elim[ph][gi];
    ifpc_real *dd0 = st->lv, *sc = st->lv + NJ, *w = st->lv + 2 * NJ, *dv = st->lv + 3 * NJ; /* dv: D^-1 */
    ifpc_real *l = st->chol, *kk = st->work, *rhs = st->b, *y = st->x;
    int off[NE1], metric = g->inertia_weighted, s, u, k, q, q2, r, c, pmax = 0;
    ifpc_la_info_t info;
    group_targets(g, ref, theta, dtheta, order, n, dd0, sc);
    /* task rows: C_s = (S J_s)^T over the path, rhs = b - J dd0 */
    for (s = 0, c = 0; s < ne; ++s) {
        const int e = st->group_ext[ph][gi][s], *path = st->group_path[ph][gi][s], p = np[s];
        ifpc_real *bs = st->a + c, *rs = rhs + s * NT;
        off[s] = c;
        c += p * NT;
        pmax = p > pmax ? p : pmax;
        ext_task(st, g, ref, dtheta, e, path_cols(st, ph, gi, s), p, bs, 1, NT, rs, out->ext_err[e]);
        {
#define R_DECL(v) ifpc_real j##v = IFPC_C(0.0);
#define R_ACC(v) j##v += bq[v] * d;
#define R_SCALE(v) bq[v] *= f;
#define R_PUT(v) rs[v] -= j##v;
            NT_EACH(R_DECL)
            for (q = 0; q < p; ++q) {
                const ifpc_real d = dd0[path[q]], f = sc[path[q]];
                ifpc_real *bq = bs + q * NT;
                NT_EACH(R_ACC)
                NT_EACH(R_SCALE)
            }
            NT_EACH(R_PUT)
#undef R_DECL
#undef R_ACC
#undef R_SCALE
#undef R_PUT
        }
    }
    if (metric) {
        /* M = D11 + diag(armature) over the ancestors of each local joint: row k of l holds its depth[k] entries,
           then its diagonal */
        for (k = 0; k < n; ++k) {
            const int j = order[k], d = depth[k], *cols = path_cols(st, ph, gi, slot[k]);
            const ifpc_real *mj = t->mass_matrix + j * NJ;
            ifpc_real *row = l + k * NJ;
            for (q = 0; q < d; ++q)
                row[q] = mj[cols[q]];
            row[d] = mj[j] + g->armature[j];
        }
        /* M = L^T D L: eliminate each joint after all its descendants; row k then holds L_k. and 1 / D_k */
        for (c = 0; c < n; ++c) {
            const int kq = elim[c], d = depth[kq], *path = st->group_path[ph][gi][slot[kq]];
            ifpc_real *row = l + kq * NJ, inv;
            if (!(row[d] > IFPC_C(0.0))) {
                metric = 0; /* D11 is positive definite: the plain metric otherwise */
                break;
            }
            inv = IFPC_C(1.0) / row[d];
            row[d] = inv;
            /* the ancestor at depth q (its row: q entries, then its diagonal) -= L_kq,q M_kq,(0..q), deepest first, so
               that row[0..q] still holds M's entries when ancestor q is updated; then row[q] = L_kq,q */
            for (q = d - 1; q >= 1; q -= 2) { /* two ancestors at a time, sharing the loads of row */
                const ifpc_real fa = row[q] * inv, fb = row[q - 1] * inv;
                ifpc_real *ra = l + path[q] * NJ;
                sub_scaled2(q, fa, fb, row, ra, l + path[q - 1] * NJ);
                ra[q] -= fa * row[q];
                row[q] = fa;
                row[q - 1] = fb;
            }
            if (q == 0) {
                l[path[0] * NJ] -= row[0] * inv * row[0];
                row[0] *= inv;
            }
        }
    }
    if (metric) {
        /* C_s = L^-T C_s over each path, deepest position first (unit diagonal): C_q -= sum_{q2 > q} L_(q2, q) C_q2, two
           positions q, q - 1 at a time (the sums over q2 > q share the loads of C_q2, then C_q-1 -= L_(q, q-1) C_q) */
        for (s = 0; s < ne; ++s) {
            const int *path = st->group_path[ph][gi][s], p = np[s];
            ifpc_real *bs = st->a + off[s];
#define Z_DECL(v) ifpc_real z##v = bq[v], zp##v = bp[v];
#define Z_SUB(v) z##v -= f * b2[v]; zp##v -= e * b2[v];
#define Z_LAST(v) zp##v -= e * z##v;
#define Z_PUT(v) bq[v] = z##v; bp[v] = zp##v;
            for (q = p - 1; q >= 1; q -= 2) {
                ifpc_real *bq = bs + q * NT, *bp = bq - NT, e;
                NT_EACH(Z_DECL)
                for (q2 = q + 1; q2 < p; ++q2) {
                    const ifpc_real *lq = l + path[q2] * NJ, f = lq[q], *b2 = bs + q2 * NT; /* L_(q2, q) */
                    e = lq[q - 1];
                    NT_EACH(Z_SUB)
                }
                e = l[path[q] * NJ + q - 1];
                NT_EACH(Z_LAST)
                NT_EACH(Z_PUT)
            }
#undef Z_DECL
#undef Z_SUB
#undef Z_LAST
#undef Z_PUT
            if (q == 0) {
#define Z_DECL(v) ifpc_real z##v = bs[v];
#define Z_SUB(v) z##v -= f * b2[v];
#define Z_PUT(v) bs[v] = z##v;
                NT_EACH(Z_DECL)
                for (q2 = 1; q2 < p; ++q2) {
                    const ifpc_real f = l[path[q2] * NJ], *b2 = bs + q2 * NT; /* L_(q2, 0) */
                    NT_EACH(Z_SUB)
                }
                NT_EACH(Z_PUT)
#undef Z_DECL
#undef Z_SUB
#undef Z_PUT
            }
        }
    }
    /* D^-1 of each local joint (1 in the plain metric) */
    for (k = 0; k < n; ++k)
        dv[k] = metric ? l[k * NJ + depth[k]] : IFPC_C(1.0);
    /* K = C^T D^-1 C by blocks, rows of a block in registers; a diagonal block by its upper triangle, two rows R, R + 1
       at a time (over the columns v >= R and v > R, constants of the unrolled code), mirrored: K is symmetric */
    for (s = 0; s < ne; ++s) {
        const ifpc_real *bs = st->a + off[s];
        const int p = np[s], *path = st->group_path[ph][gi][s];
        ifpc_real *kd = kk + s * NT * m + s * NT;
#define KD_DECL(R, v) ifpc_real k##v = IFPC_C(0.0), h##v = IFPC_C(0.0);
#define KD_ACC(R, v) if ((v) >= (R)) k##v += f * bq[v]; if ((v) > (R)) h##v += e * bq[v];
#define KD_PUT(R, v) if ((v) >= (R)) { kd[(R) * m + (v)] = k##v; kd[(v) * m + (R)] = k##v; } \
                     if ((v) > (R)) { kd[((R) + 1) * m + (v)] = h##v; kd[(v) * m + (R) + 1] = h##v; }
#define KD_ROWS(R) { \
            NT_EACH_R(KD_DECL, R) \
            for (q = 0; q < p; ++q) { \
                const ifpc_real *bq = bs + q * NT, dq = dv[path[q]]; \
                const ifpc_real f = bq[R] * dq, e = (R) + 1 < NT ? bq[(R) + 1] * dq : IFPC_C(0.0); \
                NT_EACH_R(KD_ACC, R) \
            } \
            NT_EACH_R(KD_PUT, R) \
        }
        NT_PAIRS(KD_ROWS)
#undef KD_DECL
#undef KD_ACC
#undef KD_PUT
#undef KD_ROWS
    }
    for (s = 0; s < ne; ++s)
        for (u = s + 1; u < ne; ++u) {
            const ifpc_real *bs = st->a + off[s], *bu = st->a + off[u];
            const int cp = st->group_common[ph][gi][s][u], *path = st->group_path[ph][gi][s]; /* the common prefix: u's too */
            for (r = 0; r < NT; ++r) {
                ifpc_real *kr = kk + (s * NT + r) * m + u * NT;
#define K_DECL(v) ifpc_real k##v = IFPC_C(0.0);
#define K_ACC(v) k##v += f * bq[v];
#define K_PUT(v) kr[v] = k##v;
#define K_MIRROR(v) kk[(u * NT + v) * m + s * NT + r] = k##v;
                NT_EACH(K_DECL)
                for (q = 0; q < cp; ++q) {
                    const ifpc_real f = bs[q * NT + r] * dv[path[q]], *bq = bu + q * NT;
                    NT_EACH(K_ACC)
                }
                NT_EACH(K_PUT)
                NT_EACH(K_MIRROR) /* the block below the diagonal */
#undef K_DECL
#undef K_ACC
#undef K_PUT
#undef K_MIRROR
            }
        }
    if (ifpc_la_gram_solve_damped(m, kk, rhs, y, g->rcond_ext, kk + m * m, &info))
        return IFPC_NUMERIC;
    if (info.damped)
        tk->flags |= IFPC_FLAG_EXT_DAMPED;
    if (info.rcond < out->rcond_ext)
        out->rcond_ext = info.rcond;
    /* w = D^-1 C y, then L^-1 w from the root down (unit diagonal) */
    for (k = 0; k < n; ++k)
        w[k] = IFPC_C(0.0);
    for (s = 0; s < ne; ++s) {
        const int *path = st->group_path[ph][gi][s];
        const ifpc_real *bs = st->a + off[s], *ys = y + s * NT;
        for (q = 0; q < np[s]; ++q) {
            const ifpc_real *bq = bs + q * NT;
            ifpc_real v = IFPC_C(0.0);
#define W_ACC(v_) v += bq[v_] * ys[v_];
            NT_EACH(W_ACC)
#undef W_ACC
            w[path[q]] += v;
        }
    }
    if (metric)
        for (k = 0; k < n; ++k) {
            const int d = depth[k], *path = st->group_path[ph][gi][slot[k]];
            const ifpc_real *row = l + k * NJ;
            ifpc_real v = w[k] * dv[k];
            for (q = 0; q < d; ++q)
                v -= row[q] * w[path[q]];
            w[k] = v;
        }
    for (k = 0; k < n; ++k)
        tk->dd[order[k]] = dd0[k] + sc[k] * w[k];
    return IFPC_OK;
}

/* A group with as many task rows as joints or more: ddtheta = dd0 + S x, (J S) x = b - J dd0 by
   ifpc_la_solve_damped (LU when square, least squares when taller). */
static int group_square(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta,
                        const ifpc_real *dtheta, tick_t *tk, ifpc_out_t *out, int gi)
{
    const int ph = tk->ph, ne = st->group_ne[ph][gi], n = st->group_nj[ph][gi], m = ne * NT;
    const int *order = st->group_order[ph][gi];
    ifpc_real *dd0 = st->lv, *sc = st->lv + NJ, *a = st->a, *b = st->b, *x = st->x;
    int s, k, r, c;
    ifpc_la_info_t info;
    group_targets(g, ref, theta, dtheta, order, n, dd0, sc);
    for (s = 0; s < ne; ++s) { /* J over all the group's joints (zero off the extremity's chain), in local order */
        const int e = st->group_ext[ph][gi][s];
        ext_task(st, g, ref, dtheta, e, order, n, a + s * NT * n, n, 1, b + s * NT, out->ext_err[e]);
    }
    for (r = 0; r < m; ++r) {
        ifpc_real v = IFPC_C(0.0);
        for (c = 0; c < n; ++c) {
            v += a[r * n + c] * dd0[c];
            a[r * n + c] *= sc[c];
        }
        b[r] -= v;
    }
    if (ifpc_la_solve_damped(m, n, a, b, x, g->rcond_ext, st->work, st->iwork, &info))
        return IFPC_NUMERIC;
    if (info.damped)
        tk->flags |= IFPC_FLAG_EXT_DAMPED;
    if (info.rcond < out->rcond_ext)
        out->rcond_ext = info.rcond;
    for (k = 0; k < n; ++k)
        tk->dd[order[k]] = dd0[k] + sc[k] * x[k];
    return IFPC_OK;
}
#endif

/* eqs. 16-17, the free extremities: J ddtheta = uP - J' dtheta, by groups of chains sharing joints solved together over the union of their joints (see ifpc_gains_t for the redundancy); returns IFPC_OK or IFPC_NUMERIC. */
static int tick_extremities(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_ref_t *ref, const ifpc_real *theta,
                            const ifpc_real *dtheta, tick_t *tk, ifpc_out_t *out)
{
#if NE > 0
    int gi, status;
    for (gi = 0; gi < st->n_groups[tk->ph]; ++gi) {
        if (st->group_nj[tk->ph][gi] > st->group_ne[tk->ph][gi] * NT)
            status = group_redundant(st, g, ref, theta, dtheta, tk, out, gi);
        else
            status = group_square(st, g, ref, theta, dtheta, tk, out, gi);
        if (status != IFPC_OK)
            return status;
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
    ifpc_real *cm = st->cm; /* NT x NJ, also for the closure velocity of tick_integrate */
    ifpc_real foot_s[16], e6[6], vc[6], cd0;
    const ifpc_real w = IFPC_MASS;
    int f = st->second_foot, ns = st->n_support, nf = st->n_foot, r, c, k;
    closure_matrix(t, f, st->support, ns, st->foot, nf, cm);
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
    int ns = st->n_support, nf = tk->ph == IFPC_DOUBLE ? st->n_foot : 0, n = ns + nf, m, r, c, status = IFPC_OK;
    ifpc_la_info_t info;
    /* rhs = uF - vC2 - sum over the other joints of D21_i ddtheta_i (the support joints' ddtheta are still 0) */
    for (r = 0; r < NT; ++r) {
        tk->d21dd[r] = dot_n(NJ, t->d21 + r * NJ, tk->dd);
        st->b[r] = tk->uf[r] - t->vc2[r] - tk->d21dd[r];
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
#if IFPC_TORQUE
    /* eq. 13, tau = D11 ddtheta + vC1 + g1: six joints at a time down the columns of the symmetric D11 (its
       contiguous rows), the sums in registers */
    for (j = 0; j + 6 <= NJ; j += 6) {
        /* the even and the odd columns k in two sets of sums */
        const ifpc_real *mk;
        ifpc_real s0 = IFPC_C(0.0), s1 = IFPC_C(0.0), s2 = IFPC_C(0.0), s3 = IFPC_C(0.0), s4 = IFPC_C(0.0), s5 = IFPC_C(0.0);
        ifpc_real u0 = IFPC_C(0.0), u1 = IFPC_C(0.0), u2 = IFPC_C(0.0), u3 = IFPC_C(0.0), u4 = IFPC_C(0.0), u5 = IFPC_C(0.0);
        for (k = 0; k + 2 <= NJ; k += 2) {
            const ifpc_real d = dd[k], e = dd[k + 1];
            mk = t->mass_matrix + k * NJ + j;
            s0 += mk[0] * d;
            s1 += mk[1] * d;
            s2 += mk[2] * d;
            s3 += mk[3] * d;
            s4 += mk[4] * d;
            s5 += mk[5] * d;
            u0 += mk[NJ] * e;
            u1 += mk[NJ + 1] * e;
            u2 += mk[NJ + 2] * e;
            u3 += mk[NJ + 3] * e;
            u4 += mk[NJ + 4] * e;
            u5 += mk[NJ + 5] * e;
        }
        if (NJ % 2) {
            const ifpc_real d = dd[NJ - 1];
            mk = t->mass_matrix + (NJ - 1) * NJ + j;
            s0 += mk[0] * d;
            s1 += mk[1] * d;
            s2 += mk[2] * d;
            s3 += mk[3] * d;
            s4 += mk[4] * d;
            s5 += mk[5] * d;
        }
        out->tau[j] = (t->bias[j] + t->gravity[j]) + (s0 + u0);
        out->tau[j + 1] = (t->bias[j + 1] + t->gravity[j + 1]) + (s1 + u1);
        out->tau[j + 2] = (t->bias[j + 2] + t->gravity[j + 2]) + (s2 + u2);
        out->tau[j + 3] = (t->bias[j + 3] + t->gravity[j + 3]) + (s3 + u3);
        out->tau[j + 4] = (t->bias[j + 4] + t->gravity[j + 4]) + (s4 + u4);
        out->tau[j + 5] = (t->bias[j + 5] + t->gravity[j + 5]) + (s5 + u5);
    }
    for (j = NJ - NJ % 6; j < NJ; ++j) {
        ifpc_real s = t->bias[j] + t->gravity[j];
        for (k = 0; k < NJ; ++k)
            s += t->mass_matrix[k * NJ + j] * dd[k];
        out->tau[j] = s;
    }
#endif
    for (j = 0; j < NJ; ++j) {
        out->ddtheta_ref[j] = dd[j];
        out->dtheta_ref[j] = tk->dth0[j] + dt * dd[j];
        out->theta_ref[j] = tk->th0[j] + dt * out->dtheta_ref[j];
        if (out->theta_ref[j] < theta_min[j] || out->theta_ref[j] > theta_max[j])
            tk->flags |= IFPC_FLAG_REF_LIMIT;
    }
    for (r = 0; r < NT; ++r) {
        /* D21 ddtheta: the part before the support stage plus the support (and second foot) joints */
        const ifpc_real *dr = t->d21 + r * NJ;
        ifpc_real s = IFPC_C(0.0);
        for (k = 0; k < st->n_support; ++k)
            s += dr[st->support[k]] * dd[st->support[k]];
        if (tk->ph == IFPC_DOUBLE)
            for (k = 0; k < st->n_foot; ++k)
                s += dr[st->foot[k]] * dd[st->foot[k]];
        s = t->vc2[r] + t->g2[r] + (tk->d21dd[r] + s);
        out->uF[r] = tk->uf[r];
        out->wrench[r] = tk->uf[r] + t->g2[r];
        out->wrench_pred[r] = s;
        out->iQ[r] = t->momentum[r];
        out->iiQ[r] = tk->iiq[r];
        out->iiiQ_err[r] = tk->iii[r];
    }
    if (tk->ph == IFPC_DOUBLE)
        ifpc_la_gemv(NT, NJ, st->cm, out->dtheta_ref, out->closure_vel); /* st->cm from tick_closure_rows */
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
    keep_measured(st, tk->t);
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
        return fail(st, out, IFPC_BAD_ARG);   /* the last valid references, if st holds any */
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

/* -- support exchange ------------------------------------------------------------ */

/* y[NT] = the 6-row quantity x[NT] (linear ; angular rows, about the origin of S, S axes) about the origin p of S' in
   S' axes, pose = (R, p) of S' in S: y_lin = R^T x_lin, y_ang = R^T (x_ang - p x x_lin) (ifpc_export). y may be x. */
static void transport_rows(const ifpc_real *pose, const ifpc_real *x, ifpc_real *y)
{
    ifpc_real v[6], c[3], t[6];
    int i, k, r;
    for (k = 0; k < 6; ++k)
        v[k] = IFPC_C(0.0);
    for (r = 0; r < NT; ++r)
        v[rows6[r]] = x[r];
    /* c = x_ang - p x x_lin, S axes */
    c[0] = v[3] - (pose[7] * v[2] - pose[11] * v[1]);
    c[1] = v[4] - (pose[11] * v[0] - pose[3] * v[2]);
    c[2] = v[5] - (pose[3] * v[1] - pose[7] * v[0]);
    /* t = (R^T x_lin ; R^T c), (R^T)[i][k] = R[k][i] */
    for (i = 0; i < 3; ++i) {
        t[i] = IFPC_C(0.0);
        t[i + 3] = IFPC_C(0.0);
        for (k = 0; k < 3; ++k) {
            t[i] += pose[k * 4 + i] * v[k];
            t[i + 3] += pose[k * 4 + i] * c[k];
        }
    }
    for (r = 0; r < NT; ++r)
        y[r] = t[rows6[r]];
}

/* The arrays of the memory a handover carries, each with its used length: ifpc_state_t and ifpc_handover_t both name
   them so (ifpc_export copies them out, ifpc_import checks and copies them in). */
#define HANDOVER_ARRAYS(X) X(theta_meas, NJ) X(theta_ref, NJ) X(dtheta_ref, NJ) X(ddtheta_ref, NJ) X(tau, NJ) \
    X(h_prev, NT) X(int_h, NT) X(iii_err, NT)

/* y[n] = x[n]. */
static void copy_n(int n, const ifpc_real *x, ifpc_real *y)
{
    int i;
    for (i = 0; i < n; ++i)
        y[i] = x[i];
}

int ifpc_export(const ifpc_state_t *st, const ifpc_real *pose, ifpc_handover_t *h)
{
    if (!st || !h)
        return IFPC_BAD_ARG;
    if (st->magic != IFPC_MAGIC || !st->ready)
        return IFPC_NOT_READY;
    if (pose && (!all_finite(16, pose) || !is_rigid(pose) || (IFPC_PLANAR && IFPC_FABS(pose[5] - IFPC_C(1.0)) > IFPC_RIGID_TOL)))
        return IFPC_BAD_INPUT; /* planar: R_yy = 1, so R is a rotation about y */
    if (NJ > IFPC_HANDOVER_NJ)
        return IFPC_BAD_MODEL;
    memset(h, 0, sizeof *h);
    h->magic = IFPC_HANDOVER_MAGIC;
    h->nj_max = IFPC_HANDOVER_NJ;
    h->nj = NJ;
    h->nt = NT;
    h->phase = st->phase;
#define TO_HANDOVER(name, n) copy_n(n, st->name, h->name);
    HANDOVER_ARRAYS(TO_HANDOVER)
#undef TO_HANDOVER
    if (pose) {
        transport_rows(pose, h->h_prev, h->h_prev);
        transport_rows(pose, h->int_h, h->int_h);
        transport_rows(pose, h->iii_err, h->iii_err); /* its linear rows in place of int h's (ifpc.h) */
    }
    return IFPC_OK;
}

int ifpc_import(ifpc_state_t *st, const ifpc_handover_t *h)
{
    ifpc_real zero[NJ];
    int j;
    if (!st || !h)
        return IFPC_BAD_ARG;
    if (st->magic != IFPC_MAGIC)
        return IFPC_NOT_READY;
    if (h->magic != IFPC_HANDOVER_MAGIC || h->nj_max != IFPC_HANDOVER_NJ || h->nj != NJ || h->nt != NT ||
        (h->phase != IFPC_SINGLE && h->phase != IFPC_DOUBLE) || (h->phase == IFPC_DOUBLE && st->second_foot < 0))
        return IFPC_BAD_ARG;
    if (NJ > IFPC_HANDOVER_NJ)
        return IFPC_BAD_MODEL;
#define CHECK_FINITE(name, n) if (!all_finite(n, h->name)) return IFPC_BAD_INPUT;
    HANDOVER_ARRAYS(CHECK_FINITE)
#undef CHECK_FINITE
    for (j = 0; j < NJ; ++j) {
        if (h->theta_meas[j] < theta_min[j] - IFPC_LIMIT_TOL || h->theta_meas[j] > theta_max[j] + IFPC_LIMIT_TOL)
            return IFPC_OUT_OF_LIMITS;
        zero[j] = IFPC_C(0.0);
    }
    /* this model's terms at the handed-over measurement (st->terms is scratch: the memory is not touched yet) */
    if (IFPC_TERMS(h->theta_meas, zero, &st->terms) != 0 || !all_finite(3, st->terms.com))
        return IFPC_NUMERIC;
#define FROM_HANDOVER(name, n) copy_n(n, h->name, st->name);
    HANDOVER_ARRAYS(FROM_HANDOVER)
#undef FROM_HANDOVER
    for (j = 0; j < 16; ++j)
        st->foot_contact[j] = (j % 5 == 0) ? IFPC_C(1.0) : IFPC_C(0.0);
#if NE > 0
    if (h->phase == IFPC_DOUBLE)
        pose_mul(st->terms.base_pose, st->terms.ext_pose[st->second_foot], st->foot_contact);
#endif
    keep_measured(st, &st->terms);
    st->phase = h->phase;
    st->ticks = 0;
    st->ready = 1;
    return IFPC_OK;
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
    case IFPC_STRUCT_HANDOVER: return sizeof(ifpc_handover_t);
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
#define HANDOVER_SCALAR(type, name) FIELD_ROW(ifpc_handover_t, type, name, 0, 0)
#define HANDOVER_VECTOR(type, name, n) FIELD_ROW(ifpc_handover_t, type, name, n, 0)
#define HANDOVER_MATRIX(type, name, nr, nc) FIELD_ROW(ifpc_handover_t, type, name, nr, nc)

static const field_t gains_fields[] = {IFPC_GAINS_FIELDS(GAINS_SCALAR, GAINS_VECTOR, GAINS_MATRIX)};
static const field_t ref_fields[] = {IFPC_REF_FIELDS(REF_SCALAR, REF_VECTOR, REF_MATRIX)};
static const field_t out_fields[] = {IFPC_OUT_FIELDS(OUT_SCALAR, OUT_VECTOR, OUT_MATRIX)};
static const field_t handover_fields[] = {IFPC_HANDOVER_FIELDS(HANDOVER_SCALAR, HANDOVER_VECTOR, HANDOVER_MATRIX)};

int ifpc_layout(ifpc_struct_t which, int i, const char **name, size_t *offset, size_t *size, int *type, int *shape)
{
    const field_t *f;
    int n;
    switch (which) {
    case IFPC_STRUCT_GAINS: f = gains_fields; n = (int)(sizeof gains_fields / sizeof *f); break;
    case IFPC_STRUCT_REF: f = ref_fields; n = (int)(sizeof ref_fields / sizeof *f); break;
    case IFPC_STRUCT_OUT: f = out_fields; n = (int)(sizeof out_fields / sizeof *f); break;
    case IFPC_STRUCT_HANDOVER: f = handover_fields; n = (int)(sizeof handover_fields / sizeof *f); break;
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
