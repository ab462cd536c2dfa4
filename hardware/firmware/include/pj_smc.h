/* The sliding-mode controller of eq 14 with the valve's saturation: the C port of
 * pamjax/_controller.py (smc), checked against the shared vectors.
 *
 *   u = (e + C1 e' - f(x) + C2 sgn(D) + C3 D) / g(x),  e = xd - x1, D = C1 e - x2  (step target)
 *   f = 2 (F0 - FL)/(m r) - 2 (K0 + k) x1/m - 2 B0 x2/m - 2 M g0 L sin(x1)/(m r^2)   (eq 8)
 *   g = 2 (F1 - K1 x1 r - B1 x2 r)/(m r)                                             (eq 9)
 *
 * u is clipped to [0, u_max]; when |g| < g_min the division is skipped and u goes to the limit
 * that pushes D the right way. pj_real is double by default (the Cortex-M4F emulates doubles in
 * software, but one step per 35 ms is cheap); -DPJ_REAL_FLOAT builds it in float. */
#ifndef PJ_SMC_H
#define PJ_SMC_H

#ifdef PJ_REAL_FLOAT
typedef float pj_real;
#else
typedef double pj_real;
#endif

typedef struct {
    pj_real F0, F1, K0, K1, B0, B1; /* the controller's model of the muscle (eqs 1-4) */
    pj_real m, r, FL, M, L, g0;     /* joint (eqs 6-9), paper units as printed */
    pj_real C1, C2, C3;             /* gains of eq 14 */
    pj_real k, xd, u_max, g_min;    /* spring constant K_L, target, valve limit, singular guard */
} pj_smc_params;

typedef struct {
    pj_real u;     /* applied pressure in [0, u_max] */
    pj_real u_raw; /* eq 14 before the clip (the saturated value when singular) */
    int singular;  /* |g| < g_min */
} pj_smc_out;

pj_smc_out pj_smc_step(const pj_smc_params *p, pj_real x1, pj_real x2);

#endif
