/* The PAM-spring joint simulated on the MCU (the QEMU board's stand-in for the valve, the joint and
 * the IMU), in double precision: the same equations and order of operations as pamjax's plant
 * (pamjax/_plant.py: eqs 8-9 with inflation damping, the Euler step of eq 19) and the emulated
 * rig's non-idealities (pamjax/hardware/emulator/_physics.py: valve dead time, lag, dead zone, supply
 * deficit, Coulomb friction, the lower stop at 0 rad, sensor noise and quantisation). With every
 * non-ideality 0 it is pamjax's simulation; the sensor noise comes from its own generator
 * (xorshift64* and Box-Muller), so noisy runs agree with the emulator's in distribution only.
 *
 * The plant's muscle and joint are the launcher's (`plant_joint`, from `python -m
 * pamjax.hardware.qemu --preset/--config/--set`: the true joint, which may differ from the
 * controller's model, as on the emulator), or, without launch parameters, the CONFIG's (the
 * controller's model: no mismatch). The spring and the load are always the CONFIG's (what the
 * host says is installed). The switching damping law (eq 3, B2 and B3) is not modelled. */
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

/* The simulated joint: muscle (eqs 1-4, inflation damping), build and valve range, named as in
 * pj_config (and pamjax's Scenario), in this order. */
typedef struct {
    double F0, F1, K0, K1, B0, B1, m, r, FL, L, g0, u_max;
} plant_joint;
#define PLANT_JOINT_FIELDS 12

typedef struct {
    double T;                           /* period (s) */
    double x1, x2;                      /* joint angle (rad), velocity (rad/s) */
    double pressure;                    /* valve output (kPa) */
    double delay[PLANT_DELAY_SLOTS];    /* commands, newest first */
    uint64_t rng;
    plant_rig rig;
    plant_joint joint;
    int own_joint; /* 1: the joint is `joint`; 0: the CONFIG's model */
} plant;

/* `joint` NULL: the plant follows each CONFIG's model. */
void plant_init(plant *p, const plant_rig *rig, const plant_joint *joint, uint64_t seed, double T);
/* One period under command u (kPa), spring and load from CONFIG c: valve, Euler step, friction,
 * stop. */
void plant_step(plant *p, double u, const pj_config *c);
/* What the IMU reports: the state plus noise, quantised. */
void plant_measure(plant *p, double *angle, double *velocity);

#endif
