/*
 * ifpc_sim: one control tick's measurement of a MuJoCo model, in C (see ifpc/sim/native.py, which builds and
 * calls it, and ifpc/sim/measure.py for the frames and conventions).
 *
 * The world frame is S. Wrenches are (fx, fy, fz, tx, ty, tz), linear first, in S axes; 4 x 4 poses and 3 x 3
 * rotations are row-major. The caller owns every array; nothing is allocated.
 */
#ifndef IFPC_SIM_H
#define IFPC_SIM_H

#include <mujoco/mujoco.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Integer plan of a sample, ip[] (IFPC_SIM_IP_* are the offsets of its head):
 *   nj, nf, nk, base body, root body, floor geom, support site,
 *   qpos address [nj], qvel address [nj] of the joints in generated order,
 *   per foot [nf] (the support foot first): sole site, sole geom, F/T site, F/T body, force sensor address,
 *   torque sensor address,
 *   per frame [nk]: object type (mjOBJ_BODY or mjOBJ_SITE), id.
 * Real plan, dp[]: total mass, then per foot [nf] the weight m g of the mass below its F/T sensor. */
enum {
    IFPC_SIM_IP_NJ, IFPC_SIM_IP_NF, IFPC_SIM_IP_NK, IFPC_SIM_IP_BASE, IFPC_SIM_IP_ROOT, IFPC_SIM_IP_FLOOR,
    IFPC_SIM_IP_SUPPORT, IFPC_SIM_IP_HEAD
};
#define IFPC_SIM_FOOT_INTS 6
#define IFPC_SIM_FRAME_INTS 2

/* Number of reals ifpc_sim_sample writes for nj joints, nf feet and nk frames: the layout
 *   theta [nj], dtheta [nj], base pose [16], base twist [6] (velocity of B's origin ; angular velocity),
 *   CoM [3], CoM velocity [3], momentum [6] (m dr_G ; r_G x m dr_G + L_G, about the origin of S),
 *   RF [3] (support site), support sole rotation [9], contact wrench [6], F/T wrench [6] (both about point),
 *   per foot: its contact wrench [6] about point, its sole rotation [9] and position [3],
 *   per frame: pose in S [16], pose in B [16], velocity relative to B in B axes [6] (linear ; angular). */
int ifpc_sim_size(int nj, int nf, int nk);

/* Fills out[ifpc_sim_size(nj, nf, nk)] with the measurement of d (after mj_step or mj_forward; runs
 * mj_subtreeVel), wrenches about point[3] (NULL: RF); returns 0, or -1 if the plan names an object the model
 * does not have (out is then not written). */
int ifpc_sim_sample(const mjModel *m, mjData *d, const int *ip, const double *dp, const double *point, double *out);

/* The accel servo interpolation of one control period of n physics steps (ifpc.sim.harness, servo_interp
 * "accel"): for each of the nj joints, from the servo target now (ps, vs) towards (p1 - h/2 v1, v1) at the
 * period's end h = tau[n],
 *     a = (v1 - vs) / h,  corr = (p1 - h/2 v1) - (ps + vs h + a/2 h^2),
 *     pos(t) = ps + vs t + a/2 t^2 + corr s(t),  vel(t) = vs + a t + corr s'(t) / h,
 * at the ends tau[n + 1] of the steps (the last one the period's end), s, s' the smoothstep and its derivative
 * there (sd[2][n + 1]); in[4][nj] = (ps, vs, p1, v1). Writes the servo controls ctrl[n][nj] = pos + kv_kp vel
 * of the steps and end[2][nj] = (pos, vel) at the period's end. */
void ifpc_sim_accel(int n, int nj, double h, const double *tau, const double *sd, const double *in, const double *kv_kp,
                    double *end, double *ctrl);

#ifdef __cplusplus
}
#endif

#endif
