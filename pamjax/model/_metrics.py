"""Step-response metrics of Table IV, for simulations and rig logs alike.

Definitions (all relative to the *target*, as MATLAB's `stepinfo(y, t, yfinal)` with
`yfinal = target`; python-control's `step_info` uses the same 10-90 % and 2 % conventions):

- overshoot_rad: max(y) - target, or 0 if y never exceeds the target (Table IV gives rad, not %).
- delay_time_s: first time y reaches 50 % of the target.
- rise_time_s: time from first reaching 10 % to first reaching 90 % of the target.
- settling_time_s: time after which y stays within +-2 % of the target until the end of the record;
  None if the last sample is outside the band ("never settles within the horizon", Table IV's inf).
- steady_state_error_rad: |target - y| at the last sample.
- total_error_rad: eq 20 summed over the samples, i.e. the cost of eq 21 for this response.

Crossing times are linearly interpolated between samples, so they do not snap to the 35 ms grid.
Times are measured from t[0]. A level never reached gives None.
"""

from __future__ import annotations

import numpy as np

SETTLING_BAND = 0.02
RISE_LEVELS = (0.1, 0.9)
DELAY_LEVEL = 0.5


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float, sign: float) -> float | None:
    """First time sign * (y - level) >= 0, interpolated between the samples around it."""
    above = np.nonzero(sign * (y - level) >= 0)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    y0, y1 = y[i - 1], y[i]
    frac = (level - y0) / (y1 - y0) if y1 != y0 else 1.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _settling_time(t: np.ndarray, y: np.ndarray, target: float) -> float | None:
    band = SETTLING_BAND * abs(target)
    outside = np.nonzero(np.abs(y - target) > band)[0]
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == len(y) - 1:
        return None
    # Interpolate where the response re-enters the band between samples i and i+1.
    edge = target + np.sign(y[i] - target) * band
    y0, y1 = y[i], y[i + 1]
    frac = (edge - y0) / (y1 - y0) if y1 != y0 else 1.0
    return float(t[i] + frac * (t[i + 1] - t[i]))


def step_metrics(t, y, target: float, alpha: float = 2.0) -> dict[str, float | None]:
    """Table IV metrics of a sampled step response y(t) from y(0) = 0 towards `target`.

    `t`, `y`: 1-D sequences of equal length (s, rad). Returns plain floats (None where a level is
    never reached, or for a response that never settles). See the module docstring.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2:
        raise ValueError("t and y must be 1-D arrays of the same length (at least 2 samples)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and y must be finite")
    if target == 0:
        raise ValueError("target must be non-zero")
    sign = float(np.sign(target))
    t = t - t[0]
    t10 = _first_crossing(t, y, RISE_LEVELS[0] * target, sign)
    t90 = _first_crossing(t, y, RISE_LEVELS[1] * target, sign)
    d = target - y
    errors = np.where(sign * d > 0, sign * d, -alpha * sign * d)
    return {
        "overshoot_rad": float(max(0.0, np.max(sign * (y - target)))),
        "delay_time_s": _first_crossing(t, y, DELAY_LEVEL * target, sign),
        "rise_time_s": None if t10 is None or t90 is None else t90 - t10,
        "settling_time_s": _settling_time(t, y, target),
        "steady_state_error_rad": float(abs(target - y[-1])),
        "total_error_rad": float(np.sum(errors)),
    }
