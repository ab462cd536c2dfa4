/* The QEMU board's closed loop on the host: the simulated plant (port/qemu/plant.c) under the C
 * SMC step (double readings and pressure, as pj_rig), one line per sample:
 * "angle velocity pressure" (%.17g). tests/test_firmware.py compares it with pamjax.
 *
 * Usage: plant_trace N F0 F1 K0 K1 B0 B1 m r FL M L g0 C1 C2 C3 k xd u_max [9 rig parameters
 *        [12 joint parameters [noise seed]]]
 * (the rig parameters in pamjax.hardware.emulator._physics.RigParams order, default all 0, the
 * ideal rig; the joint's F0 F1 K0 K1 B0 B1 m r FL L g0 u_max, default the model's). */
#include <stdio.h>
#include <stdlib.h>

#include "pj_smc.h"
#include "plant.h"

#define N_MODEL 18

int main(int argc, char **argv) {
    int with_rig = 2 + N_MODEL + PLANT_RIG_FIELDS, with_joint = with_rig + PLANT_JOINT_FIELDS;
    if (argc != 2 + N_MODEL && argc != with_rig && argc != with_joint && argc != with_joint + 1) {
        fprintf(stderr, "usage: plant_trace N F0 F1 K0 K1 B0 B1 m r FL M L g0 C1 C2 C3 k xd u_max "
                        "[rig x9 [joint x12]]\n");
        return 2;
    }
    long n = strtol(argv[1], NULL, 10);
    pj_config c = {0};
    double *v = &c.F0;
    for (int i = 0; i < N_MODEL; i++) v[i] = strtod(argv[2 + i], NULL);
    plant_rig rig = {0};
    double *r = &rig.dead_time;
    if (argc >= with_rig)
        for (int i = 0; i < PLANT_RIG_FIELDS; i++) r[i] = strtod(argv[2 + N_MODEL + i], NULL);
    plant_joint joint;
    double *j = &joint.F0;
    if (argc >= with_joint)
        for (int i = 0; i < PLANT_JOINT_FIELDS; i++) j[i] = strtod(argv[with_rig + i], NULL);
    uint64_t seed = argc == with_joint + 1 ? strtoull(argv[with_joint], NULL, 10) : 0;
    pj_smc_params s = {c.F0, c.F1, c.K0, c.K1, c.B0, c.B1, c.m, c.r, c.FL, c.M, c.L, c.g0,
                       c.C1, c.C2, c.C3, c.k, c.xd, c.u_max, 1e-6};
    plant p;
    plant_init(&p, &rig, argc >= with_joint ? &joint : NULL, seed, 0.035);
    double u = 0.0;
    for (long i = 0; i < n; i++) {
        double angle, velocity;
        if (i > 0) plant_step(&p, u, &c);
        plant_measure(&p, &angle, &velocity);
        u = pj_smc_step(&s, angle, velocity).u;
        printf("%.17g %.17g %.17g\n", p.x1, p.x2, u);
    }
    return 0;
}
