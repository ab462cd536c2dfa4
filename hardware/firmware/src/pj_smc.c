/* Eq 14; see pj_smc.h. The order of operations follows pamjax/_controller.py so that the host
 * build agrees with JAX to rounding (the vectors allow 1e-9 relative). */
#include "pj_smc.h"

#include <math.h>

#ifdef PJ_REAL_FLOAT
#define PJ_SIN sinf
#define PJ_FABS fabsf
#else
#define PJ_SIN sin
#define PJ_FABS fabs
#endif

static pj_real sgn(pj_real v) { return (v > 0) ? (pj_real)1 : ((v < 0) ? (pj_real)-1 : (pj_real)0); }

pj_smc_out pj_smc_step(const pj_smc_params *p, pj_real x1, pj_real x2) {
    pj_smc_out out;
    pj_real f = (pj_real)2 * (p->F0 - p->FL) / (p->m * p->r) - (pj_real)2 * (p->K0 + p->k) * x1 / p->m
                - (pj_real)2 * p->B0 * x2 / p->m
                - (pj_real)2 * p->M * p->g0 * p->L * PJ_SIN(x1) / (p->m * p->r * p->r);
    pj_real g = (pj_real)2 * (p->F1 - p->K1 * x1 * p->r - p->B1 * x2 * p->r) / (p->m * p->r);
    pj_real e = p->xd - x1;
    pj_real e_dot = -x2;
    pj_real delta = p->C1 * e - x2;
    pj_real num = e + p->C1 * e_dot - f + p->C2 * sgn(delta) + p->C3 * delta;
    out.singular = PJ_FABS(g) < p->g_min;
    if (out.singular) out.u_raw = (num * g >= 0) ? p->u_max : (pj_real)0;
    else out.u_raw = num / g;
    out.u = out.u_raw < 0 ? (pj_real)0 : (out.u_raw > p->u_max ? p->u_max : out.u_raw);
    return out;
}
