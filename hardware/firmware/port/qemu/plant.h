/* The PAM-spring joint simulated on the MCU (the QEMU board's stand-in for the valve, the joint and
 * the IMU), in double precision: the same equations and order of operations as pamjax's plant
 * (pamjax/_plant.py: eqs 8-9 with inflation damping, the Euler step of eq 19) and the emulated
 * rig's non-idealities (pamjax/hardware/emulator/_physics.py: valve dead time, lag, dead zone, supply
 * deficit, Coulomb friction, the lower stop at 0 rad, sensor noise and quantisation). With every
 * non-ideality 0 it is pamjax's simulation; the sensor noise comes from its own generator
 * (xorshift64* and Box-Muller), so noisy runs agree with the emulator's in distribution only.
 *
 * The plant's muscle, joint, spring and load are the CONFIG's (the controller's model): the ideal
 * rig has no model mismatch. The switching damping law (eq 3, B2 and B3) is not in CONFIG and is
 * not modelled. */
#ifndef PLANT_H
#define PLANT_H

#include <stdint.h>

#include "pj_codec.h"

#define PLANT_DELAY_SLOTS 24 /* dead times up to 23 periods, as the emulator */

/* pamjax.hardware.emulator._physics.RigParams, same fields, same order, same units (s, kPa, rad/s^2, rad). */
typedef struct {
    double dead_time, lag, dead_zone, friction, supply_deficit;
    double noise_angle, noise_velocity, quant_angle, quant_velocity;
} plant_rig;
#define PLANT_RIG_FIELDS 9

typedef struct {
    double T;                           /* period (s) */
    double x1, x2;                      /* joint angle (rad), velocity (rad/s) */
    double pressure;                    /* valve output (kPa) */
    double delay[PLANT_DELAY_SLOTS];    /* commands, newest first */
    uint64_t rng;
    plant_rig rig;
} plant;

void plant_init(plant *p, const plant_rig *rig, uint64_t seed, double T);
/* One period under command u (kPa) with the CONFIG's model c: valve, Euler step, friction, stop. */
void plant_step(plant *p, double u, const pj_config *c);
/* What the IMU reports: the state plus noise, quantised. */
void plant_measure(plant *p, double *angle, double *velocity);

#endif
