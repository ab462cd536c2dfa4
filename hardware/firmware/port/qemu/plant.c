/* See plant.h. Each line follows pamjax/hardware/emulator/_physics.py (rig_step, valve, measure) and
 * pamjax/_plant.py (drift_and_gain, euler_step) so that the ideal rig rounds like the simulation. */
#include "plant.h"

#include <math.h>
#include <string.h>

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double max2(double a, double b) { return a > b ? a : b; }
static double min2(double a, double b) { return a < b ? a : b; }

void plant_init(plant *p, const plant_rig *rig, const plant_joint *joint, uint64_t seed, double T) {
    memset(p, 0, sizeof *p);
    p->T = T;
    p->rig = *rig;
    if (joint) {
        p->joint = *joint;
        p->own_joint = 1;
    }
    p->rng = seed * 0x9E3779B97F4A7C15ull + 1u; /* never 0 */
}

/* The valve: delay line (linear interpolation between periods), dead zone, supply cap, lag. */
static double valve(plant *p, double u_cmd, double u_max) {
    const plant_rig *rp = &p->rig;
    memmove(p->delay + 1, p->delay, (PLANT_DELAY_SLOTS - 1) * sizeof p->delay[0]);
    p->delay[0] = u_cmd;
    double lagged = clip(rp->dead_time / p->T, 0.0, PLANT_DELAY_SLOTS - 1.0);
    double i0 = floor(lagged);
    double frac = lagged - i0;
    int i = (int)i0, j = i + 1 < PLANT_DELAY_SLOTS ? i + 1 : PLANT_DELAY_SLOTS - 1;
    double u_delayed = (1.0 - frac) * p->delay[i] + frac * p->delay[j];
    double dz = clip(rp->dead_zone, 0.0, 0.99 * u_max);
    double p_in = max2(u_delayed - dz, 0.0) * (u_max / (u_max - dz));
    p_in = min2(p_in, u_max - clip(rp->supply_deficit, 0.0, u_max));
    double a = 1.0 - exp(-p->T / max2(rp->lag, 1e-9));
    return (1.0 - a) * p->pressure + a * p_in;
}

/* The CONFIG with the plant's own joint in place of the controller's model. */
static pj_config with_joint(const pj_config *cfg, const plant_joint *j) {
    pj_config c = *cfg;
    c.F0 = j->F0, c.F1 = j->F1, c.K0 = j->K0, c.K1 = j->K1, c.B0 = j->B0, c.B1 = j->B1;
    c.m = j->m, c.r = j->r, c.FL = j->FL, c.L = j->L, c.g0 = j->g0, c.u_max = j->u_max;
    return c;
}

void plant_step(plant *p, double u, const pj_config *cfg) {
    pj_config own;
    const pj_config *c = cfg;
    if (p->own_joint) {
        own = with_joint(cfg, &p->joint);
        c = &own;
    }
    double P = valve(p, u, c->u_max);
    /* eqs 8-9 (inflation damping B0 + B1 P), as pamjax's drift_and_gain */
    double two_m = 2.0 / c->m;
    double two_mr = two_m / c->r;
    double load_c = c->M * c->g0 * c->L * (two_mr / c->r);
    double load = load_c == 0.0 ? 0.0 : load_c * sin(p->x1);
    double f = (c->F0 - c->FL) * two_mr - (c->K0 + c->k) * two_m * p->x1 - c->B0 * two_m * p->x2 - load;
    double g = c->F1 * two_mr - c->K1 * two_m * p->x1 - c->B1 * two_m * p->x2;
    /* eq 19 */
    double x1 = p->x1 + p->T * p->x2;
    double v = p->x2 + p->T * (f + g * P);
    /* Coulomb friction: removes up to T * friction of speed, never reverses the motion */
    double slip = p->T * max2(p->rig.friction, 0.0);
    double x2 = fabs(v) <= slip ? 0.0 : v - slip * (v > 0 ? 1.0 : -1.0);
    /* the mechanism's lower stop at 0 rad (inelastic) */
    if (x1 < 0.0) {
        x1 = 0.0;
        x2 = max2(x2, 0.0);
    }
    if (!(isfinite(x1) && isfinite(x2) && isfinite(P))) {
        /* An unstable joint (a CONFIG inside its bounds can still make forward Euler diverge
         * over many periods) would stay non-finite for good: it restarts from rest instead, as a
         * real joint ends on its stops. */
        x1 = x2 = P = 0.0;
        memset(p->delay, 0, sizeof p->delay);
    }
    p->x1 = x1;
    p->x2 = x2;
    p->pressure = P;
}

static double uniform(plant *p) { /* (0, 1] */
    p->rng ^= p->rng >> 12;
    p->rng ^= p->rng << 25;
    p->rng ^= p->rng >> 27;
    return ((double)((p->rng * 0x2545F4914F6CDD1Dull) >> 11) + 1.0) * 0x1.0p-53;
}

static double normal(plant *p) {
    double r = sqrt(-2.0 * log(uniform(p)));
    return r * cos(6.283185307179586 * uniform(p));
}

static double quantise(double x, double q) { return q > 0 ? rint(x / q) * q : x; }

void plant_measure(plant *p, double *angle, double *velocity) {
    double a = p->x1, v = p->x2;
    if (p->rig.noise_angle > 0) a += p->rig.noise_angle * normal(p);
    if (p->rig.noise_velocity > 0) v += p->rig.noise_velocity * normal(p);
    *angle = quantise(a, p->rig.quant_angle);
    *velocity = quantise(v, p->rig.quant_velocity);
}
