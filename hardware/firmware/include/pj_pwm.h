/* Pressure -> PWM map of the paper's rig (SMC ITV0030 proportional valve):
 *   Y = -0.0001 P^3 + 0.0477 P^2 - 6.5417 P + 788.89   (P in kPa, R^2 = 0.9902)
 * rounded to the nearest integer and clamped to [0, pwm_max]. The coefficients are the paper's;
 * a rig with another valve replaces PJ_PWM_COEFFS (highest power first). */
#ifndef PJ_PWM_H
#define PJ_PWM_H

#include <stdint.h>

#define PJ_PWM_COEFFS {-0.0001, 0.0477, -6.5417, 788.89}
#define PJ_PWM_MAX 1000u

uint16_t pj_pressure_to_pwm(double p_kpa, uint16_t pwm_max);

#endif
