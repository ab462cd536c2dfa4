"""Why one loop cannot give every table: measurements behind docs/readings.md's findings.

- `euler_stability`: the pressure P_ss that holds the target at each K (f + g P = 0 at x = xd,
  x2 = 0), the plant's damping rate 2 (B0 + B1 P) / m there, and the spectral radius of one
  forward-Euler step of the plant with the pressure held (`substeps` steps of T / substeps).
  A radius > 1 means the controller must cancel that damping exactly, every sample, or the
  sampled loop diverges.
- `settling_delay_search`: over gain triples drawn log-uniformly from the calibration's box,
  the step response at one K and its settling/delay ratio; the shortest ratio a reading's loop
  reaches, against Table IV's 770/400 ms.
- `mean_times`: what Table V's totals say about the paper's responses: for a settled step,
  T times eq 21's sum is about the integral of the error, and that over xd is the response's
  mean arrival time, comparable with Table IV's delay time (its median arrival).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .. import _paper_values as pv
from ..analysis._calibrate import GAIN_BOX
from ..model._config import paper_scenario
from ..model._cost import costs_at
from ..model._metrics import step_metrics
from ..model._plant import State, damping, drift_and_gain, euler_step
from ..model._rollout import rollout
from ..model._scenario import Scenario
from . import _fits, _registry

#: Responses counted by `settling_delay_search`: settled within 2 s, Table IV's time scale (its
#: longest finite settling time is 1560 ms).
MAX_SETTLING_S = 2.0
#: Table IV's settling/delay ratio at its optimum, 770 / 400 ms.
PAPER_RATIO = pv.TABLE_IV_SIM["settling_time_ms"][1] / pv.TABLE_IV_SIM["delay_time_ms"][1]


@jax.jit
def _holding_pressure(k, scenario: Scenario):
    s = scenario
    plant = s.plant_muscle()
    b_a, b_b = damping(s, plant, False)
    xd = jnp.asarray(s.xd, float)
    f, g = drift_and_gain(State(xd, jnp.zeros_like(xd)), k, s, plant, b_a, b_b)
    return -f / g


def holding_pressure(k: float, scenario: Scenario) -> float:
    """The pressure at which the plant rests at the target: f + g P = 0 at (xd, 0)."""
    return float(_holding_pressure(float(k), scenario))


@jax.jit
def _plant_jacobian(k, pressure, scenario: Scenario):
    """The plant's sample map (substeps Euler steps, pressure held) differentiated at (xd, 0)."""
    s = scenario
    h = s.T / s.substeps

    def sample(x):
        step = lambda _, st: euler_step(st, pressure, k, s, False, dt=h)  # noqa: E731
        out = jax.lax.fori_loop(0, s.substeps, step, State(x[0], x[1]))
        return jnp.stack([out.x1, out.x2])

    return jax.jacobian(sample)(jnp.stack([jnp.asarray(s.xd, float), 0.0]))


def _plant_radius(k: float, pressure: float, scenario: Scenario) -> float:
    """Spectral radius of the plant's sample map at (xd, 0) with the pressure held."""
    jac = np.asarray(_plant_jacobian(float(k), float(pressure), scenario))
    return float(np.max(np.abs(np.linalg.eigvals(jac))))


def euler_stability(scenario: Scenario, ks=pv.TABLE_KS) -> list[dict]:
    """One row per K: holding pressure, damping rate, c T per step, and the plant's radius."""
    s = scenario
    rows = []
    for k in ks:
        p = holding_pressure(float(k), s)
        rate = 2.0 * (float(s.B0) + float(s.B1) * p) / float(s.m)  # 1/s, damping of x2' at P
        rows.append(
            {
                "k": float(k),
                "pressure": p,
                "reachable": bool(0.0 <= p <= float(s.u_max)),
                "damping_rate": rate,
                "rate_times_step": rate * s.T / s.substeps,
                "radius": _plant_radius(float(k), min(max(p, 0.0), float(s.u_max)), s),
            }
        )
    return rows


def _held_radius(k: float, scenario: Scenario) -> float:
    p = min(max(holding_pressure(k, scenario), 0.0), float(scenario.u_max))
    return _plant_radius(k, p, scenario)


def critical_spring(scenario: Scenario, k_max: float = 1e4, rtol: float = 1e-3) -> float | None:
    """The smallest K up to `k_max` (N/m) whose held plant has an Euler radius > 1, or None if
    every K in 10 ... k_max is stable (the paper's design range is 0 ... 10000 N/m).

    Scans a log grid of 61 K, then bisects the first unstable interval to `rtol`.
    """
    ks = np.geomspace(10.0, k_max, 61)
    unstable = [k for k in ks if _held_radius(float(k), scenario) > 1.0]
    if not unstable:
        return None
    hi = float(unstable[0])
    lo = float(ks[max(int(np.searchsorted(ks, hi)) - 1, 0)])
    if lo == hi:
        return hi
    while hi / lo - 1 > rtol:
        mid = (lo * hi) ** 0.5
        lo, hi = (lo, mid) if _held_radius(mid, scenario) > 1.0 else (mid, hi)
    return hi


@jax.jit
def _angles_and_totals(k, scenario, gains):
    """Per gain triple: the angle at spring k, and eq 21 at Table V's five K."""
    ks = jnp.asarray(pv.TABLE_KS)

    def one(c):
        s = dataclasses.replace(scenario, C1=c[0], C2=c[1], C3=c[2])
        return rollout(k, s).angle, costs_at(ks, s)

    return jax.vmap(one)(gains)


def settling_delay_search(
    scenario: Scenario,
    k: float = 300.0,
    samples: int = 2048,
    seed: int = 0,
    max_settling_s: float = MAX_SETTLING_S,
) -> dict:
    """The shortest settling/delay ratio over `samples` gain draws at spring `k` (N/m).

    Gains are drawn log-uniformly from the calibration's box (`analysis._calibrate.GAIN_BOX`),
    PRNG-keyed by `seed`. Only responses that settle within `max_settling_s` count (Table IV's
    time scale; a crawl that enters the band at the end of the horizon says nothing). Also the
    ratio at the scenario's own gains, how many draws come within 10 % of Table IV's delay and
    settling time at once, and the best Table V fit (rms relative error) among those draws.
    """
    box = np.log(10.0) * np.asarray(GAIN_BOX)
    draws = jax.random.uniform(
        jax.random.PRNGKey(seed), (samples, 3), minval=box[:, 0], maxval=box[:, 1]
    )
    gains = jnp.exp(draws)
    angles, totals = (np.asarray(a) for a in _angles_and_totals(float(k), scenario, gains))
    rms_v = np.sqrt(np.mean((totals / np.asarray(pv.TABLE_V_SIM) - 1.0) ** 2, axis=1))
    t = np.arange(angles.shape[1]) * scenario.T
    xd = float(scenario.xd)
    paper_td = pv.TABLE_IV_SIM["delay_time_ms"][1] / 1000.0
    paper_ts = pv.TABLE_IV_SIM["settling_time_ms"][1] / 1000.0
    best = near_best = None
    settled = near = 0
    for row, c, rms in zip(angles, np.asarray(gains), rms_v, strict=True):
        if not np.all(np.isfinite(row)):
            continue
        m = step_metrics(t, row, xd)
        td, ts = m["delay_time_s"], m["settling_time_s"]
        if td is None or ts is None or td <= 0 or ts > max_settling_s:
            continue
        settled += 1
        row_out = {"ratio": ts / td, "delay_ms": 1e3 * td, "settling_ms": 1e3 * ts,
                   "overshoot_rad": m["overshoot_rad"], "table_v_rms": float(rms),
                   "C1": float(c[0]), "C2": float(c[1]), "C3": float(c[2])}  # fmt: skip
        if abs(td / paper_td - 1) <= 0.1 and abs(ts / paper_ts - 1) <= 0.1:
            near += 1
            if near_best is None or rms < near_best["table_v_rms"]:
                near_best = row_out
        if best is None or ts / td < best["ratio"]:
            best = row_out
    own = step_metrics(t, np.asarray(rollout(float(k), scenario).angle), xd)
    own_ratio = (
        None
        if own["settling_time_s"] is None or not own["delay_time_s"]
        else own["settling_time_s"] / own["delay_time_s"]
    )
    return {
        "k": float(k),
        "samples": samples,
        "seed": seed,
        "settled": settled,
        "near_table_iv": near,
        "near_table_iv_best_fit": near_best,
        "best_table_v_rms": float(np.nanmin(rms_v)),
        "shortest": best,
        "fitted_ratio": own_ratio,
        "paper_ratio": PAPER_RATIO,
        "max_settling_s": max_settling_s,
    }


def mean_times(t: float = 0.035) -> list[dict]:
    """Table V's totals as mean error times beside Table IV's delay times (ms).

    Eq 21 sums e(0) ... e(S) at the step T, so T * sum ~ integral of e dt + T e(0) / 2 for a
    response that has settled by t_S; divided by xd, the integral is the response's mean arrival
    time, where the 50 % delay time is its median.
    """
    xd = float(paper_scenario().xd)  # the target of every Table IV-V run
    return [
        {"k": k, "total": v, "mean_time_ms": 1e3 * (t * v / xd - t / 2), "table_iv_delay_ms": d}
        for k, v, d in zip(
            pv.TABLE_KS, pv.TABLE_V_SIM, pv.TABLE_IV_SIM["delay_time_ms"], strict=True
        )
    ]


def collect(result, samples: int = 20000) -> dict:
    """The measurements behind docs/readings.md's findings, for a `StudyResult`.

    Euler stability of the held plant for each distinct (mass, sub-steps) among the readings,
    the critical spring of each, the settling/delay search at K = 300 N/m
    for the `paper` reading and the reading closest to each table, and Table V as mean times.
    """
    scenarios = {
        e["name"]: _fits.scenario(_registry.get(e["name"]), result.fits) for e in result.readings
    }
    stability = {}
    for name, s in scenarios.items():
        key = f"m={float(s.m):g}, substeps={s.substeps}"
        if key not in stability:
            stability[key] = {
                "rows": euler_stability(s),
                "critical_k": critical_spring(s),
                "reading": name,
            }
    searched = dict.fromkeys(n for n in ("paper", *result.closest.values()) if n in scenarios)
    search = {name: settling_delay_search(scenarios[name], samples=samples) for name in searched}
    return {"euler_stability": stability, "settling_delay": search, "mean_times": mean_times()}
