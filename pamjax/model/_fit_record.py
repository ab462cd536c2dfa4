"""What a fitted scenario's data leave uncertain, kept in the TOML that `identify --toml` writes.

The `[fit]` table beside the scenario's fields (`model._config.load_toml` skips it, as it skips
`[meta]`):

    [fit]
    fields = ["F0", "F1", ...]          # the identified fields, in the order of `covariance`
    covariance = [[...], ...]           # their covariance (their units squared), start states
                                        # marginalised, standard errors inflated for the
                                        # residuals' autocorrelation (`identification`)
    start_angles_rad = [...]            # each recorded run's fitted start angle
    noise_angle_rad = 0.002             # rms residual of the angle (sensor noise and misfit)
    noise_velocity_rad_s = 0.02

`FitRecord` is that table read back; `analysis._springs` draws scenarios from it.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._errors import InputError
from ._scenario import NUMERIC_FIELDS


class FitRecord(NamedTuple):
    """The `[fit]` table of a scenario TOML (see the module docstring)."""

    fields: tuple[str, ...]
    covariance: np.ndarray  # (n, n)
    start_angles: np.ndarray  # (runs,) rad
    noise_angle: float  # rad
    noise_velocity: float  # rad/s

    def std(self) -> dict[str, float]:
        return {n: float(math.sqrt(self.covariance[i, i])) for i, n in enumerate(self.fields)}


def fit_toml(fields, covariance, start_angles, noise: tuple[float, float]) -> str:
    """The `[fit]` table's TOML text."""
    names = "[" + ", ".join(f'"{n}"' for n in fields) + "]"
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in covariance)
    starts = "[" + ", ".join(repr(float(a)) for a in start_angles) + "]"
    return (
        "\n[fit]\n"
        f"fields = {names}\n"
        f"covariance = [{rows}]\n"
        f"start_angles_rad = {starts}\n"
        f"noise_angle_rad = {float(noise[0])!r}\n"
        f"noise_velocity_rad_s = {float(noise[1])!r}\n"
    )


def read_fit(path: str | Path | None) -> FitRecord | None:
    """The `[fit]` table of the scenario TOML at `path`; None without a path or a table.

    `InputError` for a table that is not one `fit_toml` writes: unknown fields, a covariance that
    is not square, symmetric, positive semi-definite and finite, negative noise levels.
    """
    if path is None:
        return None
    try:
        with open(path, "rb") as fh:
            table = tomllib.load(fh).get("fit")
    except (OSError, ValueError):  # load_toml has read it already and says what is wrong
        return None
    if table is None:
        return None
    where = f"{path}: [fit]"
    try:
        fields = tuple(table["fields"])
        cov = np.asarray(table["covariance"], float).reshape(len(fields), len(fields))
        starts = np.asarray(table.get("start_angles_rad", []), float).ravel()
        noise = (
            float(table.get("noise_angle_rad", 0.0)),
            float(table.get("noise_velocity_rad_s", 0.0)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{where} is not a fit record ({exc})") from None
    unknown = [n for n in fields if n not in NUMERIC_FIELDS or not isinstance(n, str)]
    if unknown or len(set(fields)) != len(fields):
        raise InputError(f"{where} fields must be distinct scenario fields, got {list(fields)}")
    finite = np.all(np.isfinite(cov)) and np.all(np.isfinite(starts))
    if not finite or not all(math.isfinite(x) and x >= 0 for x in noise):
        raise InputError(f"{where} holds a non-finite or negative number")
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=0.0) or (
        cov.size and np.linalg.eigvalsh(cov).min() < -1e-9 * max(np.abs(cov).max(), 1e-300)
    ):
        raise InputError(f"{where} covariance is not symmetric positive semi-definite")
    return FitRecord(fields, cov, starts, *noise)
