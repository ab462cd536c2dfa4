"""Fit the `paper-rig` emulator preset to Table V's prototype column.

    python -m pamjax.hardware.fit_rig            # fit and print the report (JSON with --json)
    python -m pamjax.hardware.fit_rig --write    # also update emulator/rig_presets.json
    (--preset/--config/--set: the scenario whose controller and horizon the rig runs; `paper`)

The paper's prototype total errors (Table V: 19.321, 16.566, 17.818, 19.247, 48.890 rad at
K = 60, 300, 600, 2000, 8000 N/m) differ from its simulation; the paper blames the valve's delay
and dead zone and friction (section VI). This fits those non-idealities of `_physics`
(valve dead time, first-order lag, dead zone, Coulomb friction) and a sagging supply (the
paper's section IV-B: the valve's supply fell under flow) so that the emulated rig's total
error (eq 21, noise-free, the `paper` preset's controller and horizon) matches the prototype column,
minimising the mean squared *relative* error over the five K:

1. a vmapped grid over the five parameters (every grid point x every K in one batch);
2. Adam (optax) from the best grid points, through the `lax.scan` rig rollout, on
   softplus-parametrised (so non-negative) parameters.

Then an ablation says which non-ideality carries the gap: each fitted parameter is set back to 0
alone and the change of the fitted total errors is reported.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..._output import write_whole
from ..._paper_values import TABLE_KS as KS
from ..._paper_values import TABLE_V_PROTOTYPE as PROTOTYPE
from ...model._config import preset
from ...model._cost import total_cost
from ...model._scenario import Scenario
from ._physics import FITTED, PRESETS_FILE, RigParams, rig_cost

GRID = {
    "dead_time": (0.0, 0.005, 0.01, 0.02, 0.035, 0.07),
    "lag": (0.0, 0.01, 0.02, 0.04, 0.08),
    "dead_zone": (0.0, 1.0, 2.0, 4.0, 7.0),
    "friction": (0.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0, 32.0),
    "supply_deficit": (0.0, 10.0, 20.0, 40.0, 80.0),
}
#: Upper ends of the search (s, s, kPa, rad/s^2, kPa): plausible for a small valve and supply.
UPPER = {"dead_time": 0.5, "lag": 0.5, "dead_zone": 80.0, "friction": 50.0, "supply_deficit": 150.0}


def _rig(values) -> RigParams:
    return RigParams(**dict(zip(FITTED, values, strict=True)))


def costs(values, scenario: Scenario):
    """Emulated-rig total errors at the five K for non-idealities `values` (FITTED order)."""
    rp = _rig([values[i] for i in range(len(FITTED))])
    return jax.vmap(lambda k: rig_cost(k, scenario, rp))(jnp.asarray(KS))


def loss(values, scenario: Scenario):
    rel = costs(values, scenario) / jnp.asarray(PROTOTYPE) - 1.0
    return jnp.mean(rel**2)


def grid_stage(scenario: Scenario, top: int = 4) -> np.ndarray:
    points = np.array(list(itertools.product(*(GRID[n] for n in FITTED))))
    batched = jax.jit(jax.vmap(lambda v: loss(v, scenario)))
    losses = np.concatenate(
        [np.asarray(batched(jnp.asarray(c))) for c in np.array_split(points, 4)]
    )
    losses = np.where(np.isfinite(losses), losses, np.inf)
    return points[np.argsort(losses)[:top]]


def _to_raw(values):
    # inverse softplus, with a floor so that a 0 start is a small positive value
    v = np.maximum(np.asarray(values, float), 1e-3)
    return np.log(np.expm1(v))


def adam_stage(scenario: Scenario, start, steps: int = 300, lr: float = 0.05):
    upper = jnp.asarray([UPPER[n] for n in FITTED])

    def objective(raw):
        return loss(jnp.minimum(jax.nn.softplus(raw), upper), scenario)

    opt = optax.adam(lr)
    value_and_grad = jax.jit(jax.value_and_grad(objective))

    @jax.jit
    def step(raw, state):
        value, grad = value_and_grad(raw)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, state = opt.update(grad, state)
        return optax.apply_updates(raw, updates), state, value

    raw = jnp.asarray(_to_raw(start))
    state = opt.init(raw)
    best = (np.inf, None)
    for _ in range(steps):
        new_raw, state, value = step(raw, state)  # value is the loss at `raw`, before the update
        if float(value) < best[0]:
            best = (float(value), np.asarray(jnp.minimum(jax.nn.softplus(raw), upper)))
        raw = new_raw
    return best


def fit(scenario: Scenario | None = None, steps: int = 300) -> dict:
    """The whole fit; returns the report (see the module docstring)."""
    s = preset("paper") if scenario is None else scenario
    starts = grid_stage(s)
    grid_best = [float(loss(jnp.asarray(p), s)) for p in starts]
    results = [adam_stage(s, p, steps) for p in starts]
    best_loss, best = min(results, key=lambda r: r[0])
    if grid_best[0] < best_loss:  # Adam never made it worse than its start, but be explicit
        best_loss, best = grid_best[0], starts[0]
    fitted = [float(v) for v in best]
    rig_costs = [float(c) for c in costs(jnp.asarray(fitted), s)]
    sim = [float(total_cost(k, s)) for k in KS]
    ablation = {}
    for i, name in enumerate(FITTED):
        without = list(fitted)
        without[i] = 0.0
        c = [float(x) for x in costs(jnp.asarray(without), s)]
        ablation[name] = {
            "total_errors_without": c,
            "rms_rel_error_without": float(np.sqrt(float(loss(jnp.asarray(without), s)))),
            "mean_abs_change_rad": float(np.mean(np.abs(np.subtract(rig_costs, c)))),
        }
    carrier = max(ablation, key=lambda n: ablation[n]["mean_abs_change_rad"])
    return {
        "fitted": dict(zip(FITTED, fitted, strict=True)),
        "ks": list(KS),
        "prototype": list(PROTOTYPE),
        "rig_total_errors": rig_costs,
        "simulation_total_errors": sim,
        "rel_errors": [c / p - 1.0 for c, p in zip(rig_costs, PROTOTYPE, strict=True)],
        "rms_rel_error": float(np.sqrt(best_loss)),
        "rms_rel_error_simulation": float(np.sqrt(np.mean((np.array(sim) / PROTOTYPE - 1) ** 2))),
        "ablation": ablation,
        "carrier": carrier,
        "scenario_gains": {n: float(getattr(s, n)) for n in ("C1", "C2", "C3")},
        "horizon_s": s.horizon,
    }


def write_preset(report: dict, path: Path | None = None) -> Path:
    """Store the fitted non-idealities and the fit's record as `paper-rig` in the presets file
    (the sensor terms, which are not fitted, stay as they are)."""
    path = Path(path or PRESETS_FILE)
    data = json.loads(path.read_text())
    entry = data["paper-rig"]
    entry["params"].update(report["fitted"])
    keys = ("rms_rel_error", "rms_rel_error_simulation", "carrier", "scenario_gains", "horizon_s")
    entry["fit"] = {k: report[k] for k in (*keys, "rig_total_errors", "prototype")}
    text = json.dumps(data, indent=2) + "\n"
    write_whole(path, lambda tmp: tmp.write_text(text))
    return path
