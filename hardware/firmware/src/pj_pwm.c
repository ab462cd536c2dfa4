#include "pj_pwm.h"

#include <math.h>

uint16_t pj_valve_pwm(const double c[4], double p_kpa, uint16_t pwm_max) {
    if (!(p_kpa == p_kpa)) return (uint16_t)0; /* NaN: never drive the valve from garbage */
    double y = ((c[3] * p_kpa + c[2]) * p_kpa + c[1]) * p_kpa + c[0]; /* Horner, as the host */
    y = floor(y + 0.5);
    if (!(y >= 0)) return 0;
    if (y > pwm_max) return pwm_max;
    return (uint16_t)y;
}

static double slope(const double c[4], double p) { return (3.0 * c[3] * p + 2.0 * c[2]) * p + c[1]; }

int pj_valve_map_ok(const double c[4], double u_max, uint16_t pwm_max) {
    double s[3] = {c[1], slope(c, u_max), 0.0};
    int n = 2, up = 1, down = 1;
    if (c[3] != 0.0) {
        double turn = -c[2] / (3.0 * c[3]);
        if (0.0 < turn && turn < u_max) s[n++] = slope(c, turn);
    }
    for (int i = 0; i < n; i++) {
        up &= s[i] >= 0.0;
        down &= s[i] <= 0.0;
    }
    double y0 = c[0], y1 = ((c[3] * u_max + c[2]) * u_max + c[1]) * u_max + c[0];
    return (up || down) && fabs(y1 - y0) >= 1.0 && 0.0 <= y0 && y0 <= pwm_max && 0.0 <= y1 &&
           y1 <= pwm_max;
}
