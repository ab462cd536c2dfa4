"""A validate log (`rig.csv`) read for identification, and what such a log must hold.

Columns are found by name in the header (order and extra columns do not matter): `step`, `repeat`
and `index` group the samples into runs (one per step and repeat, in index order), `xd_rad` is each
run's target, `angle_rad`, `velocity_rad_s` and `pressure_kpa` are the measured state and the
command applied over the next period (pressure in the scenario's unit). Every run must be whole:
samples 0 ... n-1 with no gap, every value finite, the joint moving and the pressure changing.

`controller_spring` checks the log against the spring constant it is said to come from: on the
pamjax firmware each logged pressure is the sliding-mode command for the logged state (eq 14),
which depends on K, so a log recorded with another spring shows it.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ._controller import smc
from ._errors import InputError
from ._identify import Runs
from ._plant import State
from ._scenario import Scenario

COLUMNS = ("step", "repeat", "index", "xd_rad", "angle_rad", "velocity_rad_s", "pressure_kpa")
#: Fewest samples a run may have (0.7 s at the paper's 35 ms).
MIN_SAMPLES = 20
#: A run whose angle spans less than this share of its target (and 0.01 rad) did not move.
FLAT_SHARE = 0.05
#: Plausible readings: beyond these a value is corruption, not a joint (the rig's own limits are
#: -0.2 ... 4.012 rad and 40 rad/s; the pressure is checked against the scenario's u_max).
LIMITS = (
    ("angle_rad", -10.0, 10.0, "rad"),
    ("velocity_rad_s", -100.0, 100.0, "rad/s"),
    ("pressure_kpa", 0.0, 1e4, "pressure units"),
)


def read_log(path) -> dict[str, np.ndarray]:
    """The log's columns by name (float arrays); `InputError` saying what is wrong with it."""
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise InputError(f"log not found: {path}") from None
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path} is not a pamjax validate log: byte {exc.start} is not UTF-8 text"
        ) from None
    except (OSError, csv.Error) as exc:
        raise InputError(f"cannot read log {path}: {exc}") from None
    if not rows:
        raise InputError(f"{path} is empty: no header and no samples")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path} is not a pamjax validate log: no column(s) {', '.join(missing)}")
    body = rows[1:]
    while body and not any(cell.strip() for cell in body[-1]):
        body.pop()
    if not body:
        raise InputError(f"{path} has a header but no samples")
    cols = [header.index(c) for c in COLUMNS]
    values = np.empty((len(body), len(COLUMNS)))
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise InputError(
                f"{path} line {i + 2} has {len(row)} fields, the header {len(header)}: the log is "
                "truncated or corrupted (validate flushes whole rows; was the file cut?)"
            )
        for j, c in enumerate(cols):
            try:
                values[i, j] = float(row[c])
            except ValueError:
                raise InputError(
                    f"{path} line {i + 2}: {COLUMNS[j]} = {row[c]!r} is not a number"
                ) from None
    return {name: values[:, j] for j, name in enumerate(COLUMNS)}


def runs_from_log(columns: dict[str, np.ndarray]) -> Runs:
    """Split a log's columns into its runs by (step, repeat), checking each is usable."""
    keys = np.stack([columns["step"], columns["repeat"]], axis=1)
    angles, velocities, pressures, targets = [], [], [], []
    for key in np.unique(keys, axis=0):
        sel = np.all(keys == key, axis=1)
        order = np.argsort(columns["index"][sel], kind="stable")
        run = {name: columns[name][sel][order] for name in COLUMNS}
        targets.append(_check_run(run, f"step {key[0]:g} repeat {key[1]:g}"))
        angles.append(run["angle_rad"])
        velocities.append(run["velocity_rad_s"])
        pressures.append(run["pressure_kpa"])
    return Runs.from_lists(angles, velocities, pressures, targets)


def _check_run(run: dict[str, np.ndarray], label: str) -> float:
    index = run["index"]
    n = len(index)
    if not np.all(np.isfinite(index)) or np.any(index != np.arange(n)):
        dup = np.flatnonzero(np.diff(index) == 0)
        if dup.size:
            raise InputError(f"{label} has sample {index[dup[0]]:g} twice: two logs mixed?")
        gap = np.flatnonzero(index != np.arange(n))[0]
        raise InputError(
            f"{label} misses samples from {gap} on (index jumps to {index[gap]:g}): identify "
            "needs every sample of a run (lost on the link? record it again)"
        )
    xd = run["xd_rad"]
    for name in ("angle_rad", "velocity_rad_s", "pressure_kpa", "xd_rad"):
        bad = np.flatnonzero(~np.isfinite(run[name]))
        if bad.size:
            raise InputError(
                f"{label} has no valid {name} at {bad.size} sample(s) (first: sample {bad[0]}): "
                "identify needs every sample finite"
            )
    for name, lo, hi, unit in LIMITS:
        out = np.flatnonzero((run[name] < lo) | (run[name] > hi))
        if out.size:
            raise InputError(
                f"{label}: {name} = {run[name][out[0]]:g} at sample {out[0]} is outside "
                f"[{lo:g}, {hi:g}] {unit}: not a reading of a PAM joint"
            )
    if n < MIN_SAMPLES:
        raise InputError(
            f"{label} has {n} samples: at least {MIN_SAMPLES} are needed to identify from "
            "(a run cut short? record longer steps)"
        )
    span = float(np.ptp(run["angle_rad"]))
    if span < max(FLAT_SHARE * abs(float(xd[0])), 0.01):
        raise InputError(
            f"{label} is flat: the angle spans only {span:.3g} rad towards xd = {xd[0]:g} rad, "
            "so it holds no response to identify (air supply off, valve or joint blocked?)"
        )
    if float(np.ptp(run["pressure_kpa"])) == 0.0:
        raise InputError(
            f"{label} has a constant pressure: nothing excites the muscle to identify it from"
        )
    if np.ptp(xd) != 0:
        raise InputError(f"{label} changes its target xd within the run: not a validate log")
    return float(xd[0])


def recorded_k(log_path) -> tuple[float | None, dict | None]:
    """(k, scenario dict) from the validate.json beside the log, (None, None) if unreadable."""
    meta = Path(log_path).with_name("validate.json")
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
        k = float(data["k"])
    except (OSError, ValueError, KeyError, TypeError):
        return None, None
    scenario = data.get("scenario") if isinstance(data.get("scenario"), dict) else None
    return (k if np.isfinite(k) and k > 0 else None), scenario


def _commands(angle, velocity, xd, k, scenario):
    s = dataclasses.replace(scenario, xd=xd)
    return jax.vmap(lambda a, v: smc(State(a, v), k, s).u_raw)(angle, velocity)


_commands_jit = jax.jit(_commands)


def controller_spring(runs: Runs, scenario: Scenario, k: float) -> tuple[str, float | None]:
    """Does the log's pressure follow this scenario's controller for spring `k`?

    Returns ("match", k), ("other spring", the k it follows) or ("unknown", None) when the
    pressures follow no spring of this controller (another controller, other gains, or too few
    unsaturated samples to tell). Pressures are matched at the sample (rig mode) and one sample
    later (host mode, where each command is applied when it arrives). The command is linear in K
    where it is not saturated: u = u0 + K (u1 - u0), u0 and u1 the commands for K = 0 and 1.
    """
    for lag in (0, 1):
        samples = _unsaturated(runs, scenario, lag)
        if sum(int(s[3].sum()) for s in samples) < 10:
            return "unknown", None
        if _share(samples, k) >= 0.9:
            return "match", k
        k_i = [((u - u0) / np.where(ok, u1 - u0, 1.0))[ok] for u, u0, u1, ok in samples]
        k_est = float(np.median(np.concatenate(k_i)))
        if _share(samples, k_est) >= 0.9:
            return "other spring", k_est
    return "unknown", None


def _unsaturated(runs: Runs, scenario: Scenario, lag: int):
    """Per run with a known target: (logged u, u0, u1, unsaturated mask), u paired with the state
    `lag` samples before it."""
    out = []
    columns = (runs.angle, runs.velocity, runs.pressure, runs.mask, runs.xd)
    for a, v, u, w, xd in zip(*columns, strict=True):
        n = int(w.sum()) - lag
        if not np.isfinite(xd) or n < 2:
            continue
        a, v, u = jnp.asarray(a[:n]), jnp.asarray(v[:n]), np.asarray(u[lag : lag + n])
        u0 = np.asarray(_commands_jit(a, v, xd, 0.0, scenario))
        u1 = np.asarray(_commands_jit(a, v, xd, 1.0, scenario))
        ok = (u > 0) & (u < float(scenario.u_max)) & (np.abs(u1 - u0) > 1e-9)
        out.append((u, u0, u1, ok))
    return out


def _share(samples, k: float) -> float:
    """Share of the unsaturated samples whose logged command is the controller's for `k`."""
    hits = total = 0
    for u, u0, u1, ok in samples:
        close = np.abs(u0 + k * (u1 - u0) - u) <= 1e-3 * (1.0 + np.abs(u))
        hits += int(np.sum(close & ok))
        total += int(np.sum(ok))
    return hits / max(total, 1)
