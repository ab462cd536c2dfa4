"""Validate logs emulated in-process: the emulator's period (rig physics, sensor, SMC on the
reading) scanned, without the protocol, so identification tests can make many logs fast.

Per period, as `pamjax.hardware.emulator._firmware` does it: the plant steps under the last command
(`rig_step`: valve dead time, lag, dead zone, supply cap, Euler step, friction), the sensor reads
the state (`measure`: noise, quantisation), and the controller computes the next command from the
reading. Sample i is that reading and that command, stored as float32 as a SAMPLE carries them.
Between steps the valve is off for `rest` periods and the next step starts wherever the joint came
to rest (with friction, not at 0).
"""

from __future__ import annotations

import csv
import dataclasses
import functools

import jax
import numpy as np

from pamjax.hardware._log import CSV_COLUMNS
from pamjax.hardware.emulator._physics import initial_state, measure, rig_step
from pamjax.identification._runs import Runs
from pamjax.model._controller import smc
from pamjax.model._metrics import step_metrics
from pamjax.model._plant import State
from pamjax.model._scenario import MUSCLE_FIELDS
from pamjax.model._simulate import simulate


@functools.partial(jax.jit, static_argnames=("n", "rest"))
def _step(rs, key, k, plant, control, rig, n, rest):
    def body(rs, key_i):
        x1m, x2m = measure(rs.plant, rig, key_i)
        u = smc(State(x1m, x2m), k, control).u
        return rig_step(rs, u, k, plant, rig), (x1m, x2m, u)

    rs, out = jax.lax.scan(body, rs, jax.random.split(key, n))
    rs, _ = jax.lax.scan(lambda r, _: (rig_step(r, 0.0, k, plant, rig), None), rs, None, rest)
    return rs, out


def emulate(k, host, plant, rig, xds, seed=0, rest=100):
    """Logs of steps to `xds` in turn: the host scenario's controller (its muscle model, gains,
    horizon) on the rig whose true plant is `plant` with non-idealities `rig` (`RigParams`).

    Returns a list of dicts with "xd", "angle", "velocity", "pressure" (numpy, float32 values).
    """
    rs = initial_state(plant)
    key = jax.random.PRNGKey(seed)
    muscle = host.controller_muscle()
    logs = []
    for xd in xds:
        key, sub = jax.random.split(key)
        # What CONFIG carries: the controller's muscle, gains and target; the rest is the rig's.
        control = dataclasses.replace(
            plant,
            **{n: getattr(muscle, n) for n in MUSCLE_FIELDS},
            C1=host.C1,
            C2=host.C2,
            C3=host.C3,
            xd=xd,
            model=None,
        )
        true = dataclasses.replace(plant, xd=xd)
        rs, (a, v, u) = _step(rs, sub, float(k), true, control, rig, host.n_steps + 1, rest)
        f32 = [np.asarray(x).astype(np.float32).astype(float) for x in (a, v, u)]
        logs.append(dict(xd=float(xd), angle=f32[0], velocity=f32[1], pressure=f32[2]))
    return logs


def to_runs(logs) -> Runs:
    return Runs.from_lists(
        [g["angle"] for g in logs],
        [g["velocity"] for g in logs],
        [g["pressure"] for g in logs],
        [g["xd"] for g in logs],
    )


def write_log(path, logs, T=0.035) -> None:
    """`logs` as a validate rig.csv (one repeat per step)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for step, g in enumerate(logs):
            for i, (a, v, u) in enumerate(
                zip(g["angle"], g["velocity"], g["pressure"], strict=True)
            ):
                w.writerow([step, g["xd"], 0, i, i * T, i * round(T * 1e6), a, v, u, 0, 0, 0.0])


def total_error_gap(k, host, plant, rig, xd, seed=0) -> tuple[float, float]:
    """(rig, simulation) total error of a step to `xd`: `host` run on the emulated rig from rest
    at 0, and simulated (as `python -m pamjax.validate` compares them)."""
    g = emulate(k, host, plant, rig, [xd], seed)[0]
    t = np.arange(len(g["angle"])) * host.T
    rig_total = step_metrics(t, g["angle"], xd, float(host.alpha))["total_error_rad"]
    sim_total = simulate(k, dataclasses.replace(host, xd=xd)).metrics["total_error_rad"]
    return rig_total, sim_total
