/*
 * ifpc_sim: one control tick's measurement of a MuJoCo model. See ifpc_sim.h.
 */
#include "ifpc_sim.h"

#define FOOT(ip, k) ((ip) + IFPC_SIM_IP_HEAD + 2 * (ip)[IFPC_SIM_IP_NJ] + IFPC_SIM_FOOT_INTS * (k))
#define FRAME(ip, k) (FOOT(ip, (ip)[IFPC_SIM_IP_NF]) + IFPC_SIM_FRAME_INTS * (k))

int ifpc_sim_size(int nj, int nf, int nk)
{
    return 2 * nj + 16 + 6 + 3 + 3 + 6 + 3 + 9 + 6 + 6 + nf * (6 + 9 + 3) + nk * (16 + 16 + 6);
}

/* 1 if 0 <= i < n. */
static int in(int i, int n)
{
    return i >= 0 && i < n;
}

/* 1 if every id of the plan names an object of m. */
static int plan_ok(const mjModel *m, const int *ip)
{
    int nj = ip[IFPC_SIM_IP_NJ], nf = ip[IFPC_SIM_IP_NF], nk = ip[IFPC_SIM_IP_NK], k;
    const int *qadr = ip + IFPC_SIM_IP_HEAD, *dadr = qadr + nj;
    if (nj < 0 || nf < 1 || nk < 0 || !in(ip[IFPC_SIM_IP_BASE], m->nbody) || !in(ip[IFPC_SIM_IP_ROOT], m->nbody) ||
        !in(ip[IFPC_SIM_IP_FLOOR], m->ngeom) || !in(ip[IFPC_SIM_IP_SUPPORT], m->nsite))
        return 0;
    for (k = 0; k < nj; ++k)
        if (!in(qadr[k], m->nq) || !in(dadr[k], m->nv))
            return 0;
    for (k = 0; k < nf; ++k) {
        const int *f = FOOT(ip, k);
        if (!in(f[0], m->nsite) || !in(f[1], m->ngeom) || !in(f[2], m->nsite) || !in(f[3], m->nbody) ||
            !in(f[4], m->nsensordata - 2) || !in(f[5], m->nsensordata - 2))
            return 0;
    }
    for (k = 0; k < nk; ++k) {
        const int *fr = FRAME(ip, k);
        if (!((fr[0] == mjOBJ_BODY && in(fr[1], m->nbody)) || (fr[0] == mjOBJ_SITE && in(fr[1], m->nsite))))
            return 0;
    }
    return 1;
}

/* y[3] = R x for the row-major 3 x 3 R (trans 0) or R^T x (trans 1), each sum from +0 in the order of k. */
static void rot(const mjtNum *r, const mjtNum *x, int trans, mjtNum *y)
{
    int i, k;
    for (i = 0; i < 3; ++i) {
        mjtNum s = 0.0;
        for (k = 0; k < 3; ++k)
            s += (trans ? r[k * 3 + i] : r[i * 3 + k]) * x[k];
        y[i] = s;
    }
}

/* The pose [16] of rotation r[9] and position p[3]. */
static void pose(const mjtNum *r, const mjtNum *p, double *t)
{
    int i, j;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j)
            t[i * 4 + j] = r[i * 3 + j];
        t[i * 4 + 3] = p[i];
    }
    t[12] = t[13] = t[14] = 0.0;
    t[15] = 1.0;
}

/* The contact wrenches of the feet about ref (foot k's at w + stride k), summed from +0 in contact order: every
   contact between the floor and a sole that has constraint rows, its force and torque from mj_contactForce (in
   its contact frame, rows: normal, tangent 1, tangent 2) in S axes, acting on the sole (the force acts on
   geom[1] along +normal), the torque moved to ref. */
static void contact_wrenches(const mjModel *m, const mjData *d, const int *ip, const mjtNum *ref, double *w, int stride)
{
    int nf = ip[IFPC_SIM_IP_NF], floor = ip[IFPC_SIM_IP_FLOOR], i, k;
    for (k = 0; k < nf; ++k)
        for (i = 0; i < 6; ++i)
            w[stride * k + i] = 0.0;
    for (i = 0; i < d->ncon; ++i) {
        const mjContact *c = d->contact + i;
        mjtNum local[6], f[3], t[3], sign;
        double *acc = 0;
        int g1 = c->geom[0], g2 = c->geom[1];
        if (c->efc_address < 0)
            continue;
        for (k = 0; k < nf && !acc; ++k) {
            const int sole = FOOT(ip, k)[1];
            if (g1 == floor && g2 == sole) {
                sign = 1.0;
                acc = w + stride * k;
            } else if (g2 == floor && g1 == sole) {
                sign = -1.0;
                acc = w + stride * k;
            }
        }
        if (!acc)
            continue;
        mj_contactForce(m, d, i, local);
        rot(c->frame, local, 1, f);
        rot(c->frame, local + 3, 1, t);
        {
            const mjtNum fx = sign * f[0], fy = sign * f[1], fz = sign * f[2];
            const mjtNum ax = c->pos[0] - ref[0], ay = c->pos[1] - ref[1], az = c->pos[2] - ref[2];
            acc[0] += fx;
            acc[1] += fy;
            acc[2] += fz;
            acc[3] += sign * t[0] + (ay * fz - az * fy);
            acc[4] += sign * t[1] + (az * fx - ax * fz);
            acc[5] += sign * t[2] + (ax * fy - ay * fx);
        }
    }
}

/* The ground wrench under the feet from their ankle force/torque sensors, about ref, summed from +0 in foot order.
   MuJoCo's force and torque sensors give the wrench the parent applies to the foot subtree, in the sensor site's
   axes, about the site p; standing (no acceleration), the ground's is minus that minus the weight of the mass
   below the sensor, at its CoM c: f = -R f_s + g, t = -(R t_s + (p - ref) x R f_s) + (c - ref) x g, g = (0, 0, m g). */
static void ft_wrench(const mjData *d, const int *ip, const double *dp, const mjtNum *ref, double *w)
{
    int nf = ip[IFPC_SIM_IP_NF], k, i;
    for (i = 0; i < 6; ++i)
        w[i] = 0.0;
    for (k = 0; k < nf; ++k) {
        const int *ft = FOOT(ip, k);
        const mjtNum *r = d->site_xmat + 9 * ft[2], *p = d->site_xpos + 3 * ft[2], *c = d->subtree_com + 3 * ft[3];
        const mjtNum gx = 0.0, gy = 0.0, gz = dp[1 + k];
        mjtNum f[3], t[3];
        rot(r, d->sensordata + ft[4], 0, f);
        rot(r, d->sensordata + ft[5], 0, t);
        {
            const mjtNum ax = p[0] - ref[0], ay = p[1] - ref[1], az = p[2] - ref[2];
            const mjtNum bx = c[0] - ref[0], by = c[1] - ref[1], bz = c[2] - ref[2];
            w[0] += -f[0] + gx;
            w[1] += -f[1] + gy;
            w[2] += -f[2] + gz;
            w[3] += -(t[0] + (ay * f[2] - az * f[1])) + (by * gz - bz * gy);
            w[4] += -(t[1] + (az * f[0] - ax * f[2])) + (bz * gx - bx * gz);
            w[5] += -(t[2] + (ax * f[1] - ay * f[0])) + (bx * gy - by * gx);
        }
    }
}

/* inv[16] = T_b^-1 = (R_b^T, -R_b^T o_b) of the pose t_b[16]. */
static void pose_inverse(const double *t_b, double *inv)
{
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        mjtNum s = 0.0;
        for (j = 0; j < 3; ++j)
            inv[i * 4 + j] = t_b[j * 4 + i];
        for (k = 0; k < 3; ++k)
            s += -t_b[k * 4 + i] * t_b[k * 4 + 3];
        inv[i * 4 + 3] = s;
    }
    inv[12] = inv[13] = inv[14] = 0.0;
    inv[15] = 1.0;
}

/* A frame's pose in S (ts), in B (tb) and its velocity relative to B in B axes (v: linear ; angular), given B's
   pose t_b, its inverse inv and twist vb (linear at B's origin ; angular, S axes):
     T_B = T_b^-1 T,  v = R_b^T (v_o - v_b - w_b x (o - o_b) ; w - w_b)  (v_o, w: the frame's origin's, S axes). */
static void frame(const mjModel *m, const mjData *d, const int *fr, const double *t_b, const double *inv,
                  const double *vb, double *ts, double *tb, double *v)
{
    const int body = fr[0] == mjOBJ_BODY;
    const mjtNum *r = body ? d->xmat + 9 * fr[1] : d->site_xmat + 9 * fr[1];
    const mjtNum *p = body ? d->xpos + 3 * fr[1] : d->site_xpos + 3 * fr[1];
    mjtNum vel[6], lin[3], ang[3];
    int i, j, k;
    pose(r, p, ts);
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j) {
            mjtNum s = 0.0;
            for (k = 0; k < 4; ++k)
                s += inv[i * 4 + k] * ts[k * 4 + j];
            tb[i * 4 + j] = s;
        }
    mj_objectVelocity(m, d, fr[0], fr[1], vel, 0); /* (angular ; linear) at the frame's origin, S axes */
    {
        const mjtNum ax = p[0] - t_b[3], ay = p[1] - t_b[7], az = p[2] - t_b[11];
        lin[0] = vel[3] - vb[0] - (vb[4] * az - vb[5] * ay);
        lin[1] = vel[4] - vb[1] - (vb[5] * ax - vb[3] * az);
        lin[2] = vel[5] - vb[2] - (vb[3] * ay - vb[4] * ax);
        ang[0] = vel[0] - vb[3];
        ang[1] = vel[1] - vb[4];
        ang[2] = vel[2] - vb[5];
    }
    for (i = 0; i < 3; ++i) { /* R_b^T lin, R_b^T ang */
        mjtNum s = 0.0, u = 0.0;
        for (k = 0; k < 3; ++k) {
            s += t_b[k * 4 + i] * lin[k];
            u += t_b[k * 4 + i] * ang[k];
        }
        v[i] = s;
        v[3 + i] = u;
    }
}

int ifpc_sim_sample(const mjModel *m, mjData *d, const int *ip, const double *dp, const double *point, double *out)
{
    int nj, nf, nk, k, i;
    const int *qadr, *dadr;
    const mjtNum *ref;
    double *o = out, *base_pose, *base_twist;
    mjtNum v[6];
    if (!m || !d || !ip || !dp || !out || !plan_ok(m, ip))
        return -1;
    nj = ip[IFPC_SIM_IP_NJ];
    nf = ip[IFPC_SIM_IP_NF];
    nk = ip[IFPC_SIM_IP_NK];
    qadr = ip + IFPC_SIM_IP_HEAD;
    dadr = qadr + nj;
    ref = point ? point : d->site_xpos + 3 * ip[IFPC_SIM_IP_SUPPORT];
    for (k = 0; k < nj; ++k)
        o[k] = d->qpos[qadr[k]];
    o += nj;
    for (k = 0; k < nj; ++k)
        o[k] = d->qvel[dadr[k]];
    o += nj;
    {
        const int b = ip[IFPC_SIM_IP_BASE], r = ip[IFPC_SIM_IP_ROOT];
        const double mass = dp[0];
        const mjtNum *com = d->subtree_com + 3 * r, *vcom, *h;
        mjtNum lx, ly, lz;
        base_pose = o;
        pose(d->xmat + 9 * b, d->xpos + 3 * b, o);
        o += 16;
        mj_objectVelocity(m, d, mjOBJ_BODY, b, v, 0); /* (angular ; linear), S axes */
        base_twist = o;
        for (i = 0; i < 3; ++i) {
            o[i] = v[3 + i];
            o[3 + i] = v[i];
        }
        o += 6;
        mj_subtreeVel(m, d);
        vcom = d->subtree_linvel + 3 * r;
        h = d->subtree_angmom + 3 * r;
        for (i = 0; i < 3; ++i) {
            o[i] = com[i];
            o[3 + i] = vcom[i];
        }
        o += 6;
        lx = mass * vcom[0];
        ly = mass * vcom[1];
        lz = mass * vcom[2];
        /* (m dr_G ; r_G x m dr_G + L_G) */
        o[0] = lx;
        o[1] = ly;
        o[2] = lz;
        o[3] = (com[1] * lz - com[2] * ly) + h[0];
        o[4] = (com[2] * lx - com[0] * lz) + h[1];
        o[5] = (com[0] * ly - com[1] * lx) + h[2];
        o += 6;
    }
    {
        const int s = ip[IFPC_SIM_IP_SUPPORT];
        for (i = 0; i < 3; ++i)
            o[i] = d->site_xpos[3 * s + i];
        for (i = 0; i < 9; ++i)
            o[3 + i] = d->site_xmat[9 * s + i];
        o += 12;
    }
    {
        double *total = o, *feet = o + 12;
        contact_wrenches(m, d, ip, ref, feet, 18);
        for (k = 0; k < nf; ++k) {
            double *blk = feet + 18 * k;
            const int site = FOOT(ip, k)[0];
            for (i = 0; i < 9; ++i)
                blk[6 + i] = d->site_xmat[9 * site + i];
            for (i = 0; i < 3; ++i)
                blk[15 + i] = d->site_xpos[3 * site + i];
        }
        for (i = 0; i < 6; ++i) {
            double s = 0.0;
            for (k = 0; k < nf; ++k)
                s += feet[18 * k + i];
            total[i] = s;
        }
        ft_wrench(d, ip, dp, ref, o + 6);
        o += 12 + 18 * nf;
    }
    if (nk > 0) {
        double inv[16];
        pose_inverse(base_pose, inv);
        for (k = 0; k < nk; ++k, o += 38)
            frame(m, d, FRAME(ip, k), base_pose, inv, base_twist, o, o + 16, o + 32);
    }
    return 0;
}

void ifpc_sim_accel(int n, int nj, double h, const double *tau, const double *sd, const double *in, const double *kv_kp,
                    double *end, double *ctrl)
{
    const double c = 0.5 * h;
    int i, j;
    for (j = 0; j < nj; ++j) {
        const double ps = in[j], vs = in[nj + j], p1 = in[2 * nj + j], v1 = in[3 * nj + j];
        const double a = (v1 - vs) / h, half_a = 0.5 * a;
        /* corr = (p1 - h/2 v1) - (ps + vs h + a/2 h h), h = tau[n] */
        const double corr = (p1 - c * v1) - ((ps + vs * tau[n]) + (half_a * tau[n]) * tau[n]);
        for (i = 0; i <= n; ++i) {
            const double t = tau[i];
            const double pos = ((ps + vs * t) + (half_a * t) * t) + corr * sd[i];
            const double vel = (vs + a * t) + (corr * sd[n + 1 + i]) / h;
            if (i < n) {
                ctrl[i * nj + j] = pos + kv_kp[j] * vel;
            } else {
                end[j] = pos;
                end[nj + j] = vel;
            }
        }
    }
}
