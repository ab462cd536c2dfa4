/* The rig's state machine: protocol handling, the 35 ms control tick, watchdog and limits.
 *
 * pj_rig_feed() takes bytes from the UART (call it from the receive interrupt or DMA callback,
 * or from the main loop); pj_rig_tick() runs once per period on a hardware timer. Both are
 * non-blocking and allocation-free. States: IDLE -> (CONFIG, ARM) ARMED -> (START) RUNNING ->
 * (n_samples or STOP) ARMED; any safety trip -> FAULTED (valve 0 and exhaust open, latched until
 * ARM); VENT -> IDLE. */
#ifndef PJ_RIG_H
#define PJ_RIG_H

#include <stdint.h>

#include "pj_codec.h"
#include "pj_smc.h"

#define PJ_FW_MAJOR 1
#define PJ_FW_MINOR 0
#define PJ_FW_PATCH 0
#define PJ_PERIOD_US 35000u       /* the paper's T = 0.035 s */
#define PJ_WATCHDOG_PERIODS 3u    /* no valid frame within three periods -> fault */
#define PJ_RIG_U_MAX 200.0        /* kPa: the valve's range (supply regulated to >= 200 kPa) */
#define PJ_RIG_ANGLE_MIN (-0.2)   /* rad: a little below the 0 stop, for sensor offset */
#define PJ_RIG_ANGLE_MAX 4.012    /* rad: the mechanism's range of motion (230 deg) */
#define PJ_RIG_VEL_MAX 40.0       /* rad/s */

enum pj_rig_state { PJ_STATE_IDLE = 0, PJ_STATE_ARMED = 1, PJ_STATE_RUNNING = 2, PJ_STATE_FAULTED = 3 };

typedef struct {
    uint8_t state, fault, configured;
    pj_config cfg;
    pj_smc_params smc;
    uint32_t index;
    uint32_t idle_ticks; /* periods since the last valid frame */
    uint32_t watchdog_periods; /* PJ_WATCHDOG_PERIODS; a board whose periods run faster than real
                                * time (the QEMU board's fast mode) scales it to keep 105 ms */
    uint16_t seq;
    uint32_t host_index; /* host mode: sample index of the last PRESSURE + 1 (0 = none) */
    /* the last reading and the applied pressure (kPa), in double like the SMC: a simulated joint
     * (the QEMU board) then follows pamjax's simulation; SAMPLE and HEARTBEAT carry float32 */
    double angle, velocity, pressure;
    pj_splitter split;
} pj_rig;

void pj_rig_init(pj_rig *rig);
void pj_rig_feed(pj_rig *rig, const uint8_t *data, size_t n);
void pj_rig_tick(pj_rig *rig);
/* Latch a fault: valve to 0, exhaust open, FAULT frame to the host. */
void pj_rig_fault(pj_rig *rig, uint8_t reason, float value);

#endif
