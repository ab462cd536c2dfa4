/* The valve map: pressure (kPa) -> PWM counts, Y(P) = c0 + c1 P + c2 P^2 + c3 P^3, loaded with
 * each CONFIG (valve_c0..valve_c3: the rig's calibration, docs/hardware.md), rounded to the
 * nearest integer and clamped to [0, pwm_max]. The paper's fit (Y = -0.0001 P^3 + 0.0477 P^2 -
 * 6.5417 P + 788.89, an inverted circuit: 0 kPa is 79 % duty) is one such map, monotonic only up
 * to 100.05 kPa. */
#ifndef PJ_PWM_H
#define PJ_PWM_H

#include <stdint.h>

uint16_t pj_valve_pwm(const double c[4], double p_kpa, uint16_t pwm_max);
/* 1 if the map is monotonic over [0, u_max] (Y' of one sign at both ends and at its turning
 * point), moves by at least one count there and stays within [0, pwm_max]; else 0. The same rule
 * as pamjax/hardware/_wire.py's valve_map_problem, operation for operation. */
int pj_valve_map_ok(const double c[4], double u_max, uint16_t pwm_max);

#endif
