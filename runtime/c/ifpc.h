/*
 * ifpc: the Inertial Forces Posture Controller (Nunez et al. 2006), one control tick in C99.
 *
 * One runtime source builds against any folder written by `ifpc derive`: compile with
 *     -DIFPC_PREFIX=talos_rf -DIFPC_PREFIX_UC=TALOS_RF -I generated/talos_rf/include
 * (optionally -DIFPC_ROBOT_HEADER='"talos_rf.h"'; the default is "<prefix>.h"), and link the
 * folder's src/<prefix>_terms.c. Every array below is sized by the generated header's macros.
 * For a folder derived with `ifpc derive --real float`, add -DIFPC_REAL=float: every real below
 * is then ifpc_real = float (ifpc_linalg.h; docs/float.md, "The runtime in float").
 *
 * Per tick (ifpc_tick), from the measured theta, dtheta, the references and the memory:
 *   - free extremities (hands, swing foot): task-space PD, eqs. 16-17, orientation error
 *     log(R_ref R^T); chains sharing joints are stacked and solved together over the union
 *     of their joints by (damped) minimum-norm inverse in the metric of the joint-space
 *     inertia, with a joint posture PD and joint-limit avoidance in the null space;
 *   - joints in no chain and not on the support leg: joint-space PD to the posture;
 *   - support leg S -> B: eq. 19 with the PID of eq. 20 on the inertial forces
 *     (uF = Q_ref + kF_v (iQ_ref - iQ) + kF_p (iiQ_ref - iiQ) + kF_i int (iiQ_ref - iiQ) dt);
 *   - double support (section 3.3): the support leg and the second foot's chain together,
 *     from eq. 19 and the closed-chain constraint "second foot's twist in S = 0" at velocity
 *     level for the new dtheta_ref;
 *   - integration (semi-implicit Euler): dtheta_ref = dtheta_0 + dt ddtheta_ref,
 *     theta_ref = theta_0 + dt dtheta_ref, where (theta_0, dtheta_0) are the previous
 *     references (default, as in the paper) or the measured state;
 *   - torque mode, eq. 13: tau = D11 ddtheta_ref + vC1 + g1 (skipped in a build with -DIFPC_TORQUE=0 for
 *     angle mode only: out.tau is then 0; every other output is the same).
 *
 * Frames and units: S is the support-foot frame (inertial, origin RF, z up); 6D rows are
 * (x y z rx ry rz), planar rows (x z pitch); matrices are row-major; SI units, rad.
 * The library never allocates, has no mutable globals and bounds its stack: the caller
 * owns every struct (ifpc_state_t holds the memory and all scratch space).
 *
 * Names and instances. Every external name of a runtime instance carries its model prefix: the
 * sources say ifpc_tick, ifpc_state_t, ifpc_la_lu, and the macros below make them
 * <prefix>_ifpc_tick, <prefix>_ifpc_state_t, <prefix>_ifpc_la_lu (functions and the struct types
 * sized by the model, for the IFPC_PREFIX in effect where the name is used; the model terms are
 * the generated <prefix>_terms and <prefix>_terms_t). So the runtime compiled for two generated
 * folders (the controllers of both feet: generated/<name> and generated/<name>_second, or two
 * robots) links into one program with no clash: each instance is its own ifpc.c, ifpc_linalg.c
 * (its private copy of the helpers: the objects of an instance never need another's) and
 * <prefix>_terms.c. What is the same for every model is declared once and not prefixed: ifpc_real
 * (all instances of one program share IFPC_REAL), the enums and IFPC_* constants below, the
 * IFPC_*_FIELDS lists and ifpc_handover_t. A file that uses one instance writes the short names;
 * a file that uses two declares the second one by defining IFPC_DECLARE_INSTANCE before including
 * this header again, and then writes the prefixed names (the short ones and IFPC_NJ, IFPC_NE1, ...
 * follow the IFPC_PREFIX of the moment, the generated <PREFIX>_NJ never change):
 *
 *     #define IFPC_PREFIX talos_rf
 *     #define IFPC_PREFIX_UC TALOS_RF
 *     #include "ifpc.h"                  // talos_rf_ifpc_state_t, talos_rf_ifpc_tick, ...
 *     #undef IFPC_PREFIX
 *     #undef IFPC_PREFIX_UC
 *     #define IFPC_PREFIX talos_rf_second
 *     #define IFPC_PREFIX_UC TALOS_RF_SECOND
 *     #define IFPC_DECLARE_INSTANCE
 *     #include "ifpc.h"                  // talos_rf_second_ifpc_state_t, talos_rf_second_ifpc_tick, ...
 *
 * (with -DIFPC_ROBOT_HEADER, redefine it too). Including ifpc.h again without IFPC_DECLARE_INSTANCE
 * declares nothing new; each instance is declared once per file.
 *
 * Support exchange (walking): ifpc_export writes the memory of one instance, re-expressed about a
 * new support frame, into a plain ifpc_handover_t; ifpc_import loads it into the instance of the
 * other foot (same joints, same order). See ifpc_export for the transport of eqs. 4-5 and 20.
 */
#ifndef IFPC_H
#define IFPC_H

#include <stddef.h>

#include "ifpc_linalg.h" /* ifpc_real, IFPC_C, IFPC_CAT */

/* 0: an angle-mode-only build, whose tick skips the torques of eq. 13 (out.tau and the memory's tau stay 0). */
#ifndef IFPC_TORQUE
#define IFPC_TORQUE 1
#endif

/* Stringification helpers (IFPC_CAT is ifpc_linalg.h's). */
#define IFPC_STR_(x) #x
#define IFPC_STR(x) IFPC_STR_(x)

#ifndef IFPC_ROBOT_HEADER
/* The generated header, "<prefix>.h" (of the IFPC_PREFIX in effect) unless given. */
#define IFPC_ROBOT_HEADER IFPC_STR(IFPC_PREFIX.h)
#endif

/* The external names of an instance, "Names and instances" above: <prefix>_ifpc_<name> for the IFPC_PREFIX in effect. */
#define IFPC_NAME(suffix) IFPC_CAT(IFPC_PREFIX, suffix)
#define ifpc_gains_t IFPC_NAME(_ifpc_gains_t)
#define ifpc_ref_t IFPC_NAME(_ifpc_ref_t)
#define ifpc_out_t IFPC_NAME(_ifpc_out_t)
#define ifpc_state_t IFPC_NAME(_ifpc_state_t)
#define ifpc_gains_default IFPC_NAME(_ifpc_gains_default)
#define ifpc_init IFPC_NAME(_ifpc_init)
#define ifpc_reset IFPC_NAME(_ifpc_reset)
#define ifpc_ref_hold IFPC_NAME(_ifpc_ref_hold)
#define ifpc_tick IFPC_NAME(_ifpc_tick)
#define ifpc_export IFPC_NAME(_ifpc_export)
#define ifpc_import IFPC_NAME(_ifpc_import)
#define ifpc_joint_set IFPC_NAME(_ifpc_joint_set)
#define ifpc_status_str IFPC_NAME(_ifpc_status_str)
#define ifpc_sizeof IFPC_NAME(_ifpc_sizeof)
#define ifpc_layout IFPC_NAME(_ifpc_layout)
#define ifpc_model_vector IFPC_NAME(_ifpc_model_vector)
#define ifpc_dim IFPC_NAME(_ifpc_dim)
/* The generated model-terms struct and hot-path function: <prefix>_terms_t, `<prefix>_terms(theta, dtheta, &terms)`;
   an angle-mode-only build (IFPC_TORQUE 0) calls `<prefix>_terms_angle` instead (the same struct without the
   torque terms and the support leg's D11, which it never reads; both are in src/<prefix>_terms.c). */
#define ifpc_terms_t IFPC_NAME(_terms_t)
#if IFPC_TORQUE
#define IFPC_TERMS IFPC_NAME(_terms)
#else
#define IFPC_TERMS IFPC_NAME(_terms_angle)
#endif

/* A macro of the generated header: IFPC_M(_NJ) is <PREFIX>_NJ. */
#define IFPC_M(x) IFPC_CAT(IFPC_PREFIX_UC, x)
/* Number of joints. */
#define IFPC_NJ IFPC_M(_NJ)
/* Rows of a wrench or twist: 6 (x y z rx ry rz) or 3 in the plane (x z pitch). */
#define IFPC_NT IFPC_M(_NT)
/* Number of extremities of the generated model (hands, feet other than the support). */
#define IFPC_NE IFPC_M(_NE)
/* 1 for a sagittal model. */
#define IFPC_PLANAR IFPC_M(_PLANAR)
/* Total mass, kg. */
#define IFPC_MASS IFPC_M(_MASS)
/* Extremity count used for array sizes (at least 1, so that no array is empty). */
#define IFPC_NE1 (IFPC_NE > 0 ? IFPC_NE : 1)
/* Rows of the largest stacked linear system: all extremities, or 2 NT in double support. */
#define IFPC_ROWS_MAX (IFPC_NT * (IFPC_NE1 > 2 ? IFPC_NE1 : 2))
/* Larger of IFPC_ROWS_MAX and IFPC_NJ: the largest dimension of a linear solve. */
#define IFPC_SOLVE_MAX (IFPC_ROWS_MAX > IFPC_NJ ? IFPC_ROWS_MAX : IFPC_NJ)

/* Status of ifpc_init, ifpc_reset and ifpc_tick: >= 0 references were updated, < 0 they were left unchanged. */
typedef enum {
    IFPC_OK = 0,             /* references updated, D21 ddtheta + vC2 = uF holds */
    IFPC_DAMPED = 1,         /* D21_RF (or the double-support system) ill-conditioned: damped solution, uF only approximated */
    IFPC_BAD_INPUT = -1,     /* NaN or Inf in theta, dtheta, base pose or references, or a base / extremity pose that is not a rigid transform (1e-6) */
    IFPC_OUT_OF_LIMITS = -2, /* measured theta outside [THETA_MIN - limit_tol, THETA_MAX + limit_tol] */
    IFPC_BAD_ARG = -3,       /* NULL pointer, dt <= 0, invalid phase or gains, double support without a second foot, a handover not from ifpc_export or of other dimensions */
    IFPC_NOT_READY = -4,     /* ifpc_init / ifpc_reset not called successfully */
    IFPC_NUMERIC = -5,       /* a solve failed or produced NaN/Inf despite finite inputs */
    IFPC_BAD_MODEL = -6      /* the generated model does not fit the controller (see ifpc_init) */
} ifpc_status_t;

/* Default tolerance on the measured joint limits (gains.limit_tol), also used by ifpc_reset, rad or m. */
#define IFPC_LIMIT_TOL IFPC_C(1e-3)

/* Default joint-limit avoidance (ifpc_gains_default): band width as a fraction of each joint's range, push gain (1/s^2), weight at the limit. */
#define IFPC_LIMIT_BAND IFPC_C(0.1)
#define IFPC_LIMIT_KP IFPC_C(100.0)
#define IFPC_LIMIT_WEIGHT IFPC_C(50.0)
/* Default armature of every joint (ifpc_gains_default), kg m^2 or kg: a typical reflected rotor inertia. */
#define IFPC_ARMATURE IFPC_C(0.1)

/* Bits of ifpc_out_t.flags (informational, any status >= 0). */
#define IFPC_FLAG_SUPPORT_DAMPED 1u /* the support-leg solve was damped (status IFPC_DAMPED) */
#define IFPC_FLAG_EXT_DAMPED 2u     /* an extremity Jacobian was ill-conditioned: its task is tracked approximately */
#define IFPC_FLAG_REF_LIMIT 4u      /* the new theta_ref lies outside the joint limits (not clamped) */
#define IFPC_FLAG_PHASE_SWITCH 8u   /* the support phase changed on this tick */

/* Support phase, ifpc_ref_t.phase. */
typedef enum {
    IFPC_SINGLE = 0, /* standing on the support foot S only */
    IFPC_DOUBLE = 1  /* the second foot (ifpc_init's second_foot) is also on the ground */
} ifpc_phase_t;

/* Public structs, the selector of ifpc_sizeof and ifpc_layout. */
typedef enum {
    IFPC_STRUCT_STATE = 0, /* ifpc_state_t (opaque: ifpc_layout lists no field) */
    IFPC_STRUCT_GAINS = 1, /* ifpc_gains_t */
    IFPC_STRUCT_REF = 2,   /* ifpc_ref_t */
    IFPC_STRUCT_OUT = 3,   /* ifpc_out_t */
    IFPC_STRUCT_HANDOVER = 4 /* ifpc_handover_t */
} ifpc_struct_t;

/* Element type of a struct field, as ifpc_layout reports it. */
typedef enum {
    IFPC_TYPE_REAL = 0,    /* ifpc_real (double, or float with -DIFPC_REAL=float) */
    IFPC_TYPE_INT = 1,     /* int */
    IFPC_TYPE_UNSIGNED = 2 /* unsigned int */
} ifpc_type_t;

/* Joint index sets that ifpc_init derives, the selector of ifpc_joint_set. */
typedef enum {
    IFPC_JOINT_SET_SUPPORT = 0,     /* the support chain S -> B (eq. 19's theta_RF) */
    IFPC_JOINT_SET_SECOND_FOOT = 1, /* the second foot's chain (empty without a second foot) */
    IFPC_JOINT_SET_POSTURE = 2      /* the joints in no chain (joint-space posture PD) */
} ifpc_joint_set_t;

/* Model vectors of the generated header compiled in, the selector of ifpc_model_vector. */
typedef enum {
    IFPC_VECTOR_THETA_MIN = 0, /* lower joint limits, <PREFIX>_THETA_MIN, rad or m */
    IFPC_VECTOR_THETA_MAX = 1, /* upper joint limits, <PREFIX>_THETA_MAX */
    IFPC_VECTOR_POSTURE = 2    /* the configured posture, <PREFIX>_POSTURE */
} ifpc_vector_t;

/* Model dimensions compiled in, the selector of ifpc_dim. */
typedef enum {
    IFPC_DIM_NJ = 0,    /* IFPC_NJ, joints */
    IFPC_DIM_NT = 1,    /* IFPC_NT, rows of a wrench or twist */
    IFPC_DIM_NE = 2,    /* IFPC_NE, extremities */
    IFPC_DIM_PLANAR = 3 /* IFPC_PLANAR, 1 for a sagittal model */
} ifpc_dim_t;

/*
 * The public structs ifpc_gains_t, ifpc_ref_t and ifpc_out_t are each written once, as a list of
 * their fields in struct order (X-macros, as MuJoCo's mjxmacro.h): IFPC_<STRUCT>_FIELDS(SCALAR,
 * VECTOR, MATRIX) calls, per field, one of
 *     SCALAR(type, name)             type name;
 *     VECTOR(type, name, n)          type name[n];
 *     MATRIX(type, name, nr, nc)     type name[nr][nc];   (row-major, nr x nc)
 * with type ifpc_real, int or unsigned. The lists expand to the typedefs below (IFPC_DECLARE_*), to
 * the field tables behind ifpc_layout in ifpc.c, and through ifpc_layout to the Python binding
 * (ifpc.runtime.controller builds its ctypes structs from what the library reports).
 */

/* Declares a scalar field of a public struct. */
#define IFPC_DECLARE_SCALAR(type, name) type name;
/* Declares a vector field, name[n]. */
#define IFPC_DECLARE_VECTOR(type, name, n) type name[n];
/* Declares a matrix field, name[nr][nc]. */
#define IFPC_DECLARE_MATRIX(type, name, nr, nc) type name[nr][nc];

/*
 * Fields of ifpc_gains_t. Redundancy resolution of extremity groups with more joints than task rows
 * (no effect on their task accelerations, nor on square chains, the support leg or the posture
 * joints): of the accelerations that realise the tasks, the one closest to the null-space target
 * (posture PD + joint-limit push) in the metric S^-1 M S^-1, M = D11 + diag(armature) over the
 * group's joints (inertia_weighted) or I. Joint-limit avoidance: in the band of width limit_band
 * inside a limit (ending at the posture reference if that is nearer the limit: a posture near a
 * limit is held, not pushed from), at depth a = (band - distance to the limit) / band in [0, 1], the
 * null-space target gets a push kL_p (band - distance) away from the limit and
 * S_jj = 1 / sqrt(1 + limit_weight a^2): the joint keeps its target, the other joints carry the task.
 */
#define IFPC_GAINS_FIELDS(SCALAR, VECTOR, MATRIX)                                                                     \
    VECTOR(ifpc_real, kF_v, IFPC_NT)            /* eq. 20 gain on iQ_ref - iQ (momentum error), 1/s */                \
    VECTOR(ifpc_real, kF_p, IFPC_NT)            /* eq. 20 gain on iiQ_ref - iiQ (eq. 5 error), 1/s^2 */               \
    VECTOR(ifpc_real, kF_i, IFPC_NT)            /* eq. 20 gain on the integral of iiQ_ref - iiQ, 1/s^3 */             \
    MATRIX(ifpc_real, kP_v, IFPC_NE1, IFPC_NT)  /* eq. 17 velocity gain per extremity and row, 1/s */                 \
    MATRIX(ifpc_real, kP_p, IFPC_NE1, IFPC_NT)  /* eq. 17 position gain per extremity and row, 1/s^2 */               \
    VECTOR(ifpc_real, kJ_v, IFPC_NJ)            /* joint posture velocity gain (posture joints and null space), 1/s */ \
    VECTOR(ifpc_real, kJ_p, IFPC_NJ)            /* joint posture position gain, 1/s^2 */                              \
    VECTOR(ifpc_real, kC_p, IFPC_NT)            /* double support: drift correction of the second foot pose (S rows), 1/s; 0 = pure velocity constraint */ \
    SCALAR(ifpc_real, rcond_support)            /* below this rcond estimate of D21_RF the support solve is damped */ \
    SCALAR(ifpc_real, rcond_ext)                /* below this rcond estimate of an extremity Jacobian its solve is damped */ \
    SCALAR(ifpc_real, limit_tol)                /* tolerance on the measured joint limits, rad or m */                \
    SCALAR(int, integrate_measured)             /* 0: integrate from the previous references (paper); 1: from the measured state */ \
    VECTOR(ifpc_real, kL_p, IFPC_NJ)            /* joint-limit push gain, 1/s^2 */                                    \
    VECTOR(ifpc_real, limit_band, IFPC_NJ)      /* width of the band inside each limit, rad or m; 0 = no avoidance for that joint */ \
    SCALAR(ifpc_real, limit_weight)             /* extra weight of a joint at the limit in the minimum-norm inverse, >= 0 */ \
    VECTOR(ifpc_real, armature, IFPC_NJ)        /* reflected rotor inertia of each joint, kg m^2 (kg for a prismatic joint), added to D11's diagonal in the metric (a light joint with a heavy rotor, e.g. a wrist roll, is not free) */ \
    SCALAR(int, inertia_weighted)               /* 1: the minimum-norm inverse of redundant groups in the metric M = D11 + diag(armature) of their joints (least kinetic energy: heavy joints such as the torso move least); 0: M = I */

/* Fields of ifpc_ref_t. Poses and twists of extremities are relative to B, in B axes. */
#define IFPC_REF_FIELDS(SCALAR, VECTOR, MATRIX)                                                                       \
    SCALAR(int, phase)                          /* ifpc_phase_t */                                                    \
    VECTOR(ifpc_real, Q, IFPC_NT)               /* desired inertial wrench about RF, eq. 3 (= dh_S/dt), S axes, N and N m */ \
    VECTOR(ifpc_real, iQ, IFPC_NT)              /* desired momentum about RF h_S, eq. 4, N s and N m s */             \
    VECTOR(ifpc_real, iiQ, IFPC_NT)             /* eq. 5: linear rows m_T r_G (kg m), angular rows the integral of the angular rows of h_S since reset (N m s^2) */ \
    MATRIX(ifpc_real, ext_pose, IFPC_NE1, 16)   /* pose of each extremity in B, 4 x 4 homogeneous, row-major */       \
    MATRIX(ifpc_real, ext_vel, IFPC_NE1, IFPC_NT) /* twist of each extremity relative to B: (origin velocity ; angular velocity), B axes */ \
    MATRIX(ifpc_real, ext_acc, IFPC_NE1, IFPC_NT) /* its derivative (acceleration of the origin ; angular acceleration), B axes */ \
    VECTOR(ifpc_real, posture, IFPC_NJ)         /* joint posture reference (posture joints and null-space target), rad or m */

/* Fields of ifpc_out_t. On an error status the references hold the last valid ones. */
#define IFPC_OUT_FIELDS(SCALAR, VECTOR, MATRIX)                                                                       \
    SCALAR(int, status)                         /* ifpc_status_t, also the return value of ifpc_tick */               \
    SCALAR(unsigned, flags)                     /* IFPC_FLAG_* bits */                                                \
    SCALAR(ifpc_real, rcond_support)            /* rcond estimate of the support solve (D21_RF, or the double-support system) */ \
    SCALAR(ifpc_real, rcond_ext)                /* smallest rcond estimate over the extremity groups (1 if none) */   \
    VECTOR(ifpc_real, theta_ref, IFPC_NJ)       /* joint angle references for the next period (angle mode), rad or m */ \
    VECTOR(ifpc_real, dtheta_ref, IFPC_NJ)      /* joint velocity references for the next period */                   \
    VECTOR(ifpc_real, ddtheta_ref, IFPC_NJ)     /* joint accelerations of this tick (eqs. 16, 19) */                  \
    VECTOR(ifpc_real, tau, IFPC_NJ)             /* torque mode, eq. 13: D11 ddtheta_ref + vC1 + g1, N m or N (single-support model) */ \
    VECTOR(ifpc_real, uF, IFPC_NT)              /* commanded inertial wrench, eq. 20 */                               \
    VECTOR(ifpc_real, wrench, IFPC_NT)          /* desired ground wrench about RF, Q_RF = uF + g2, S axes */          \
    VECTOR(ifpc_real, wrench_pred, IFPC_NT)     /* ground wrench the rigid model predicts for ddtheta_ref: D21 ddtheta_ref + vC2 + g2 */ \
    VECTOR(ifpc_real, iQ, IFPC_NT)              /* measured h_S (eq. 4) */                                            \
    VECTOR(ifpc_real, iiQ, IFPC_NT)             /* measured eq. 5 term (m_T r_G ; integral of the angular momentum since reset) */ \
    VECTOR(ifpc_real, iiiQ_err, IFPC_NT)        /* integral of iiQ_ref - iiQ since reset (the third PID term) */      \
    MATRIX(ifpc_real, ext_err, IFPC_NE1, IFPC_NT) /* pose error of each extremity (position ; log(R_ref R^T)), B axes */ \
    VECTOR(ifpc_real, closure_vel, IFPC_NT)     /* double support: twist of the second foot relative to S for dtheta_ref, in B axes (0 when the constraint holds); 0 in single support */ \
    VECTOR(ifpc_real, base_err, IFPC_NT)        /* measured base pose minus the kinematic one (position ; log(R_meas R_kin^T)), S axes; 0 without base pose */

/*
 * Fields of ifpc_handover_t: the memory one instance hands to another at a support exchange (ifpc_export,
 * ifpc_import). Model-independent, so that the instances of both feet share the type: the joint arrays hold
 * IFPC_HANDOVER_NJ reals of which nj are used (the joint order of the generated folders, the same in both),
 * the 6-row arrays hold nt used rows ((x y z rx ry rz), planar (x z pitch)); no pointers: copy, send or store it.
 */
#define IFPC_HANDOVER_FIELDS(SCALAR, VECTOR, MATRIX)                                                                  \
    SCALAR(unsigned, magic)                     /* IFPC_HANDOVER_MAGIC, written by ifpc_export */                     \
    SCALAR(int, nj_max)                         /* IFPC_HANDOVER_NJ of the exporter's build */                        \
    SCALAR(int, nj)                             /* joints of the exporting model (nj entries of each joint array) */  \
    SCALAR(int, nt)                             /* rows of a wrench of the exporting model (3 or 6) */                \
    SCALAR(int, phase)                          /* ifpc_phase_t of the exporter's last successful tick (or of its reset) */ \
    VECTOR(ifpc_real, theta_meas, IFPC_HANDOVER_NJ)  /* theta of the last accepted measurement, rad or m */           \
    VECTOR(ifpc_real, theta_ref, IFPC_HANDOVER_NJ)   /* references of the last successful tick: the next tick integrates from them */ \
    VECTOR(ifpc_real, dtheta_ref, IFPC_HANDOVER_NJ)  /* (section 4's semi-implicit Euler, from the previous references) */ \
    VECTOR(ifpc_real, ddtheta_ref, IFPC_HANDOVER_NJ) /* accelerations of the last successful tick */                  \
    VECTOR(ifpc_real, tau, IFPC_HANDOVER_NJ)         /* torques of the last successful tick (eq. 13) */              \
    VECTOR(ifpc_real, h_prev, 6)                /* measured h (eq. 4) of the last tick, about the new support point, in its axes */ \
    VECTOR(ifpc_real, int_h, 6)                 /* integral of the measured h since reset, transported (angular rows: eq. 5's) */ \
    VECTOR(ifpc_real, iii_err, 6)               /* integral of iiQ_ref - iiQ since reset (eq. 20's third term), transported */

/* Joints an ifpc_handover_t holds; ifpc_export and ifpc_import return IFPC_BAD_MODEL for a model with more (define
   it larger for such a model; every file of a program must see the same value, ifpc_import checks nj_max). */
#ifndef IFPC_HANDOVER_NJ
#define IFPC_HANDOVER_NJ 64
#endif
/* ifpc_handover_t.magic of a handover written by ifpc_export ("IFHX"). */
#define IFPC_HANDOVER_MAGIC 0x49464858u

/* The memory of a support exchange (ifpc_export, ifpc_import): plain data of a fixed size, the same type for every instance. */
typedef struct {
    IFPC_HANDOVER_FIELDS(IFPC_DECLARE_SCALAR, IFPC_DECLARE_VECTOR, IFPC_DECLARE_MATRIX)
} ifpc_handover_t;

/* Bytes of ifpc_state_t that are the controller's memory (everything before its scratch): a call that returns a status < 0 leaves them unchanged. */
#define IFPC_STATE_MEMORY_BYTES offsetof(ifpc_state_t, terms)

/* This first inclusion declares the instance of its IFPC_PREFIX (a later one declares another with IFPC_DECLARE_INSTANCE). */
#define IFPC_DECLARE_INSTANCE

#endif /* IFPC_H */

/* -- one instance: the structs sized by the model and the functions, for the IFPC_PREFIX in effect ---------- */
#ifdef IFPC_DECLARE_INSTANCE
#undef IFPC_DECLARE_INSTANCE

#ifndef IFPC_PREFIX
#error "compile the IFPC runtime with -DIFPC_PREFIX=<prefix> -DIFPC_PREFIX_UC=<PREFIX> of a generated folder"
#endif
#ifndef IFPC_PREFIX_UC
#error "compile the IFPC runtime with -DIFPC_PREFIX_UC=<PREFIX> (the upper-case prefix of the generated macros)"
#endif

#include IFPC_ROBOT_HEADER
#include "ifpc_linalg.h" /* the helpers of this prefix */

#ifdef __cplusplus
extern "C" {
#endif

/* Gains and options, diagonal gain matrices stored as vectors; fill with ifpc_gains_default, then adjust. */
typedef struct {
    IFPC_GAINS_FIELDS(IFPC_DECLARE_SCALAR, IFPC_DECLARE_VECTOR, IFPC_DECLARE_MATRIX)
} ifpc_gains_t;

/* References of one tick (motion generator output). */
typedef struct {
    IFPC_REF_FIELDS(IFPC_DECLARE_SCALAR, IFPC_DECLARE_VECTOR, IFPC_DECLARE_MATRIX)
} ifpc_ref_t;

/* Outputs of one tick. */
typedef struct {
    IFPC_OUT_FIELDS(IFPC_DECLARE_SCALAR, IFPC_DECLARE_VECTOR, IFPC_DECLARE_MATRIX)
} ifpc_out_t;

/* Controller memory and scratch space: opaque, caller-owned, no pointers inside (copy it to snapshot the controller). */
typedef struct {
    unsigned magic;                      /* set by ifpc_init */
    int ready;                           /* 1 after a successful ifpc_reset */
    ifpc_real dt;                        /* control period, s */
    int second_foot;                     /* extremity index of the second foot, or -1 */
    int phase;                           /* phase of the last successful tick */
    long ticks;                          /* successful ticks since reset */
    /* tables, from ifpc_init */
    int n_support;                       /* joints of the support chain S -> B */
    int support[IFPC_NJ];                /* theta indices of the support chain (n_support used) */
    int n_foot;                          /* joints of the second foot's chain */
    int foot[IFPC_NJ];                   /* theta indices of the second foot's chain (n_foot used) */
    int n_posture;                       /* joints in no chain */
    int posture[IFPC_NJ];                /* theta indices of the joints in no chain (n_posture used) */
    int n_groups[2];                     /* per phase: groups of extremities sharing joints */
    int group_ne[2][IFPC_NE1];           /* extremities of each group */
    int group_ext[2][IFPC_NE1][IFPC_NE1]; /* extremity indices of each group (group_ne used) */
    int group_nj[2][IFPC_NE1];           /* joints of each group (union of its chains) */
    int group_joints[2][IFPC_NE1][IFPC_NJ]; /* theta indices of each group's joints, ascending (group_nj used) */
    /* each group's joints as a tree (ifpc_init): "local" joint k of a group is theta index group_order[k],
       parents before children; the chain of the group's extremity s (its slot) is the path group_path[s] of
       local joints, root first, and the ancestors of local joint k are the first group_depth[k] joints of the
       path of slot group_slot[k]. If D11 does not vanish between every two joints no chain holds together,
       the group is one dense path (depth k, every slot's path all the group's joints). */
    int group_order[2][IFPC_NE1][IFPC_NJ]; /* theta index of each local joint */
    int group_depth[2][IFPC_NE1][IFPC_NJ]; /* ancestors of each local joint in the group */
    int group_slot[2][IFPC_NE1][IFPC_NJ];  /* a slot whose path holds the local joint */
    int group_np[2][IFPC_NE1][IFPC_NE1];   /* joints of each slot's path */
    int group_path[2][IFPC_NE1][IFPC_NE1][IFPC_NJ]; /* local joints of each slot's path, root first */
    int group_common[2][IFPC_NE1][IFPC_NE1][IFPC_NE1]; /* joints two slots' paths share: their common prefix */
    int group_elim[2][IFPC_NE1][IFPC_NJ];  /* local joints by decreasing depth: each after all its descendants */
    /* memory */
    ifpc_real theta_meas[IFPC_NJ];       /* theta of the last evaluation of the model */
    ifpc_real theta_ref[IFPC_NJ];        /* references of the last successful tick (or of the reset) */
    ifpc_real dtheta_ref[IFPC_NJ];
    ifpc_real ddtheta_ref[IFPC_NJ];
    ifpc_real tau[IFPC_NJ];
    ifpc_real h_prev[IFPC_NT];           /* measured h_S at the last tick (trapezoidal integral) */
    ifpc_real int_h[IFPC_NT];            /* integral of the measured h_S since reset */
    ifpc_real iii_err[IFPC_NT];          /* integral of iiQ_ref - iiQ since reset */
    ifpc_real foot_contact[16];          /* pose in S of the second foot when double support began */
    ifpc_real com_meas[3];               /* CoM in S at the last accepted measurement (ifpc_ref_hold) */
    ifpc_real ext_pose_meas[IFPC_NE1][16]; /* extremity poses in B at the last accepted measurement (ifpc_ref_hold) */
    /* scratch: contents unspecified between calls */
    ifpc_terms_t terms;                  /* model terms of the last evaluation */
    ifpc_real a[IFPC_ROWS_MAX * IFPC_NJ]; /* matrix of the current linear system, row-major */
    ifpc_real b[IFPC_SOLVE_MAX];         /* its right-hand side */
    ifpc_real x[IFPC_SOLVE_MAX];         /* its solution */
    ifpc_real work[2 * IFPC_SOLVE_MAX * IFPC_SOLVE_MAX + 4 * IFPC_SOLVE_MAX]; /* ifpc_la_solve_damped scratch */
    ifpc_real chol[IFPC_NJ * IFPC_NJ];   /* factor M = L^T D L of the metric of a redundant group, row k (stride NJ): L over the depth ancestors of local joint k, then 1 / D_k */
    int iwork[IFPC_SOLVE_MAX];           /* ifpc_la_solve_damped integer scratch */
    ifpc_real lv[4 * IFPC_NJ];           /* a group's local vectors: null-space target, column scales, the correction, D^-1 */
    ifpc_real cm[IFPC_NT * IFPC_NJ];     /* closure matrix of the second foot (double support) */
} ifpc_state_t;

/* Fills g with the default gains: critically damped PDs at 10 rad/s, a triple pole at 5 rad/s for the force PID, rcond thresholds 1e-3 / 2e-3; joint-limit avoidance in bands of 10 % of each joint's range (IFPC_LIMIT_BAND, IFPC_LIMIT_KP, IFPC_LIMIT_WEIGHT); redundancy resolved in the metric D11 + diag(IFPC_ARMATURE). */
void ifpc_gains_default(ifpc_gains_t *g);

/* Prepares st for period dt (0 < dt < 1 s) and the given second foot (extremity index, or -1 for none): derives the support chain from base_jac, the extremity groups and the posture joints; returns IFPC_OK, IFPC_BAD_ARG or IFPC_BAD_MODEL. */
int ifpc_init(ifpc_state_t *st, ifpc_real dt, int second_foot);

/* Restarts the memory at the state theta[NJ], dtheta[NJ] (NULL: zero): references = state, integrals = 0, phase single; returns IFPC_OK, IFPC_BAD_INPUT (NaN/Inf), IFPC_OUT_OF_LIMITS (beyond IFPC_LIMIT_TOL), IFPC_NUMERIC (the model terms overflow, e.g. a huge dtheta), IFPC_NOT_READY or IFPC_BAD_ARG; after a failed reset the controller is not ready. */
int ifpc_reset(ifpc_state_t *st, const ifpc_real *theta, const ifpc_real *dtheta);

/* References that hold the last accepted measurement (of ifpc_reset or of a tick that returned >= 0): extremities at their pose then, zero momentum, iiQ = measured, posture = measured theta. */
void ifpc_ref_hold(const ifpc_state_t *st, ifpc_ref_t *ref);

/* One control tick from the measured theta[NJ], dtheta[NJ] and optional measured base pose base_pose[16] (B in S, NULL if none); fills out and returns out->status. */
int ifpc_tick(ifpc_state_t *st, const ifpc_gains_t *g, const ifpc_real *theta, const ifpc_real *dtheta,
              const ifpc_real *base_pose, const ifpc_ref_t *ref, ifpc_out_t *out);

/*
 * Support exchange, step 1 (walking: the support passes to the other foot, whose instance takes over). Writes the
 * memory of st into h, re-expressed about the new support frame S', whose pose in the support frame S of st is
 * pose[16] (4 x 4 homogeneous, row-major: rotation R, the axes of S' in S, and origin p of S' in S; NULL: S' = S,
 * a plain copy). The joint quantities (theta_meas, the references theta_ref and dtheta_ref, the last ddtheta_ref
 * and tau: the joint order is the same in both folders) and the phase are copied. The 6-row quantities are momenta
 * about the support point, or their integrals. h_S = (l ; L_RF), eq. 4, is the linear momentum l = m_T dr_G and
 * the angular momentum about RF, the origin of S; about another point P' its angular rows are
 * L_P' = L_RF + (RF - P') x l, the linear ones do not change. With P' = p and in the axes of S':
 *     h'_lin = R^T h_lin,        h'_ang = R^T (h_ang - p x h_lin).
 * Both feet are on the ground at an exchange: S and S' are inertial, the map is constant and linear, so integrals
 * over time move by the same map with the integral of the linear rows in place of l:
 *     (int h)'_lin = R^T (int h)_lin,        (int h)'_ang = R^T ((int h)_ang - p x (int h)_lin),
 * the angular rows being those of eq. 5 (iiQ: int_0^t (r_RF,G x m_T dr_RF,G + L_G) dtau), and this is exactly what
 * the runtime would have summed about P' (its trapezoidal sums are linear too); the measured h of the last tick
 * (the first term of the next trapezoid) moves as h. eq. 20's third term, iiiQ = int (iiQ_ref - iiQ) dt, moves
 * the same way, its linear rows int m_T (r_G,ref - r_G) dt (a difference of points: rotated only) in place of
 * (int h)_lin: the error of the angular rows about P' is that about RF plus (RF - P') x int (l_ref - l) dt, and
 * int_0^t (l_ref - l) dt is the linear rows' error m_T (r_G,ref - r_G) when the references are consistent (the
 * linear rows of iiQ_ref integrate those of iQ_ref) and that error was 0 at reset (ifpc_ref_hold's iiQ): then the
 * transport is exact up to the integration error of the sums, as for a motion generator that re-expresses its own
 * references about P' the same way. Planar models (rows x z pitch): a pose in the plane (a rotation about y; the
 * y of p plays no part). Returns IFPC_OK, IFPC_BAD_ARG (NULL st or h), IFPC_NOT_READY (no successful ifpc_reset or
 * ifpc_import), IFPC_BAD_INPUT (pose not finite, not a rigid transform or, planar, not in the plane) or
 * IFPC_BAD_MODEL (NJ > IFPC_HANDOVER_NJ); h is written only on IFPC_OK.
 */
int ifpc_export(const ifpc_state_t *st, const ifpc_real *pose, ifpc_handover_t *h);

/*
 * Support exchange, step 2: loads the memory h (of ifpc_export on the instance of the other foot, about this
 * instance's support frame) into st, prepared by ifpc_init. The references, the integrals and the phase are h's;
 * what depends on this instance's model is recomputed at h's theta_meas: the CoM and the extremity poses that
 * ifpc_ref_hold reads and, in double support, the contact pose of the second foot in S that the drift correction
 * (gains.kC_p) holds, which is where the foot is now; the tick count restarts. The next tick integrates from h's
 * references and sums on from h's integrals, as the exporter's next tick would have. Returns IFPC_OK,
 * IFPC_BAD_ARG (NULL, h not written by ifpc_export or of another nj, nt or IFPC_HANDOVER_NJ, an invalid phase,
 * double support without a second foot), IFPC_NOT_READY (no ifpc_init), IFPC_BAD_INPUT (NaN or Inf in h),
 * IFPC_OUT_OF_LIMITS (theta_meas beyond IFPC_LIMIT_TOL), IFPC_NUMERIC (the model terms at theta_meas fail) or
 * IFPC_BAD_MODEL (NJ > IFPC_HANDOVER_NJ); on a status < 0 the memory of st is unchanged.
 */
int ifpc_import(ifpc_state_t *st, const ifpc_handover_t *h);

/* Joint index set `which` from ifpc_init (ifpc_joint_set_t) into idx[NJ]; returns its count, or -1 for a bad argument. */
int ifpc_joint_set(const ifpc_state_t *st, ifpc_joint_set_t which, int *idx);

/* A short English description of a status code. */
const char *ifpc_status_str(int status);

/* sizeof of the public struct `which`; 0 for another value. */
size_t ifpc_sizeof(ifpc_struct_t which);

/* Field i of the public struct `which` in struct order (IFPC_STRUCT_STATE has none): its name, byte offset, byte size,
   element type type (ifpc_type_t) and shape[2] (0 0 for a scalar, n 0 for a vector of n, nr nc for a nr x nc matrix);
   any output may be NULL; returns 0, or 1 past the last field. */
int ifpc_layout(ifpc_struct_t which, int i, const char **name, size_t *offset, size_t *size, int *type, int *shape);

/* Copies the model vector `which` compiled in to out[NJ]; returns 0, or 1 for a bad argument. */
int ifpc_model_vector(ifpc_vector_t which, ifpc_real *out);

/* The model dimension `which` compiled in; -1 for another value. */
int ifpc_dim(ifpc_dim_t which);

#ifdef __cplusplus
}
#endif

#endif /* IFPC_DECLARE_INSTANCE */
