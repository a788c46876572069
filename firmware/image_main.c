/*
 * The smallest firmware image that uses a generated folder and the IFPC runtime:
 * firmware/image.py links it for the Cortex-M4F to measure what a real image takes (flash, RAM,
 * the library functions pulled in) and to check the linked symbols. It is never run. The
 * application owns every buffer, here as file-scope statics (.bss).
 *
 * Defines: IFPC_PREFIX, IFPC_PREFIX_UC (the folder's prefix, as for the runtime; IFPC_REAL=float
 * for a float folder), FW_REAL (double or float: the folder's real type).
 *
 * Two instances (firmware/image.py build_pair: the controllers of both feet in one image, as a
 * walking firmware links them): FW_PREFIX1, FW_PREFIX1_UC and FW_PREFIX2, FW_PREFIX2_UC instead of
 * IFPC_PREFIX and IFPC_PREFIX_UC. Both instances are declared here (runtime/c/ifpc.h, "Names and
 * instances") and called by their prefixed names; the first one ticks, hands its memory over
 * (ifpc_export about the second support frame, ifpc_import), and the second one ticks.
 */
#ifndef FW_PREFIX2

#include "ifpc.h"

void fw_entry(void);

static ifpc_state_t fw_state;
static ifpc_gains_t fw_gains;
static ifpc_ref_t fw_ref;
static ifpc_out_t fw_out;
static FW_REAL fw_theta[IFPC_NJ];
static FW_REAL fw_dtheta[IFPC_NJ];
static volatile int fw_sink;

void fw_entry(void)
{
    ifpc_gains_default(&fw_gains);
    if (ifpc_init(&fw_state, (FW_REAL)0.005, -1) != IFPC_OK || ifpc_reset(&fw_state, fw_theta, fw_dtheta) != IFPC_OK)
        fw_sink = -1;
    ifpc_ref_hold(&fw_state, &fw_ref);
    for (;;)
        fw_sink = ifpc_tick(&fw_state, &fw_gains, fw_theta, fw_dtheta, 0, &fw_ref, &fw_out);
}

#else /* two instances */

#define IFPC_PREFIX FW_PREFIX1
#define IFPC_PREFIX_UC FW_PREFIX1_UC
#include "ifpc.h"
#undef IFPC_PREFIX
#undef IFPC_PREFIX_UC
#define IFPC_PREFIX FW_PREFIX2
#define IFPC_PREFIX_UC FW_PREFIX2_UC
#define IFPC_DECLARE_INSTANCE
#include "ifpc.h"

/* A name of the first or the second instance: FW_A(_ifpc_tick) is <prefix 1>_ifpc_tick. */
#define FW_A(x) IFPC_CAT(FW_PREFIX1, x)
#define FW_B(x) IFPC_CAT(FW_PREFIX2, x)
#define FW_NJ IFPC_CAT(FW_PREFIX1_UC, _NJ)

/* The support exchange needs one joint order: the same number of joints at least. */
typedef char fw_check_same_nj[FW_NJ == IFPC_CAT(FW_PREFIX2_UC, _NJ) ? 1 : -1];

void fw_entry(void);

static FW_A(_ifpc_state_t) fw_state_a;
static FW_B(_ifpc_state_t) fw_state_b;
static FW_A(_ifpc_gains_t) fw_gains_a;
static FW_B(_ifpc_gains_t) fw_gains_b;
static FW_A(_ifpc_ref_t) fw_ref_a;
static FW_B(_ifpc_ref_t) fw_ref_b;
static FW_A(_ifpc_out_t) fw_out_a;
static FW_B(_ifpc_out_t) fw_out_b;
static ifpc_handover_t fw_handover;
static FW_REAL fw_pose[16];     /* pose of the second support frame in the first */
static FW_REAL fw_theta[FW_NJ];
static FW_REAL fw_dtheta[FW_NJ];
static volatile int fw_sink;

void fw_entry(void)
{
    FW_A(_ifpc_gains_default)(&fw_gains_a);
    FW_B(_ifpc_gains_default)(&fw_gains_b);
    if (FW_A(_ifpc_init)(&fw_state_a, (FW_REAL)0.005, -1) != IFPC_OK || FW_B(_ifpc_init)(&fw_state_b, (FW_REAL)0.005, -1) != IFPC_OK ||
        FW_A(_ifpc_reset)(&fw_state_a, fw_theta, fw_dtheta) != IFPC_OK)
        fw_sink = -1;
    FW_A(_ifpc_ref_hold)(&fw_state_a, &fw_ref_a);
    for (;;) {
        fw_sink = FW_A(_ifpc_tick)(&fw_state_a, &fw_gains_a, fw_theta, fw_dtheta, 0, &fw_ref_a, &fw_out_a);
        if (FW_A(_ifpc_export)(&fw_state_a, fw_pose, &fw_handover) != IFPC_OK || FW_B(_ifpc_import)(&fw_state_b, &fw_handover) != IFPC_OK)
            fw_sink = -1;
        FW_B(_ifpc_ref_hold)(&fw_state_b, &fw_ref_b);
        fw_sink = FW_B(_ifpc_tick)(&fw_state_b, &fw_gains_b, fw_theta, fw_dtheta, 0, &fw_ref_b, &fw_out_b);
    }
}

#endif
