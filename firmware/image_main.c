/*
 * The smallest firmware image that uses a generated folder and the IFPC runtime:
 * firmware/image.py links it for the Cortex-M4F to measure what a real image takes (flash, RAM,
 * the library functions pulled in) and to check the linked symbols. It is never run. The
 * application owns every buffer, here as file-scope statics (.bss).
 *
 * Defines: IFPC_PREFIX, IFPC_PREFIX_UC (the folder's prefix, as for the runtime; IFPC_REAL=float
 * for a float folder), FW_REAL (double or float: the folder's real type).
 */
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
