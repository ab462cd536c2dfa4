#include "pj_pwm.h"

#include <math.h>

uint16_t pj_pressure_to_pwm(double p_kpa, uint16_t pwm_max) {
    static const double c[4] = PJ_PWM_COEFFS;
    if (!(p_kpa == p_kpa)) return 0; /* NaN: never drive the valve from garbage */
    double y = ((c[0] * p_kpa + c[1]) * p_kpa + c[2]) * p_kpa + c[3]; /* Horner, as the host */
    y = floor(y + 0.5);
    if (y < 0) return 0;
    if (y > pwm_max) return pwm_max;
    return (uint16_t)y;
}
