"""The Scenario pytree: Table II, the SMC gains, the run settings and the unit reading.

A `Scenario` is an immutable pytree. Its numeric fields (the PAM coefficients, the joint, the gains,
the target, ...) are leaves, so `total_cost` can be differentiated and vmapped over them; its
structural settings (time step, horizon, damping law, smoothing, unit reading) are static metadata,
because they fix the shape of the rollout.

Every field is named after the paper's symbol; those symbols are what the CLI's `--set NAME=VALUE`,
the TOML files and `pamjax params` use (presets, TOML and `--set` are read in `model._config`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import numpy as np

from .._errors import InputError
from .._limits import rollout_steps
from ._ranges import check_ranges

DAMPING_LAWS = ("inflation", "switching", "velocity")
UNIT_READINGS = ("paper", "si")
#: Model readings (docs/readings.md): terms the controller's model of eqs 8-9 may leave out, how it
#: gets e', and what the sign of eq 14 acts on.
MODEL_TERMS = ("KL", "K0", "B0", "K1", "B1")
E_DOT_READINGS = ("velocity", "difference")
SIGN_READINGS = ("delta", "error", "angle")
#: How a study that perturbs the muscle treats the controller (`Scenario.with_mode`).
MODES = ("matched", "mismatch")

#: Numeric fields, in the order `pamjax params` prints them, with their unit in each reading.
NUMERIC_FIELDS: dict[str, tuple[str, str]] = {
    # PAM three-element model, eqs 1-4 (P is the pressure u)
    "F0": ("N", "N"),
    "F1": ("N/kPa", "N/MPa"),
    "K0": ("N/m", "N/m"),
    "K1": ("N/(m kPa)", "N/(m MPa)"),
    "B0": ("N s/m", "N s/m"),
    "B1": ("N s/(m kPa)", "N s/(m MPa)"),
    "B2": ("N s/m", "N s/m"),
    "B3": ("N s/(m kPa)", "N s/(m MPa)"),
    # joint, eqs 6-9
    "m": ("g (used as printed)", "kg"),
    "r": ("mm (used as printed)", "m"),
    "FL": ("N", "N"),
    "M": ("kg", "kg"),
    "L": ("cm (used as printed)", "m"),
    "g0": ("m/s^2", "m/s^2"),
    # sliding-mode controller, eq 14
    "C1": ("1/s", "1/s"),
    "C2": ("rad/s^2", "rad/s^2"),
    "C3": ("1/s", "1/s"),
    # run settings
    "xd": ("rad", "rad"),
    "alpha": ("-", "-"),
    "u_max": ("kPa", "MPa"),
    "x1_0": ("rad", "rad"),
    "x2_0": ("rad/s", "rad/s"),
}

#: Static (structural) fields and their types.
STATIC_FIELDS: dict[str, type] = {
    "T": float,
    "horizon": float,
    "damping": str,
    "smoothing": float,
    "units": str,
    "g_min": float,
    # model readings (docs/readings.md); the defaults are the paper's equations as written
    "model_omits": str,
    "ctrl_delay": int,
    "e_dot": str,
    "sign_of": str,
    "valve_tau": float,
    "substeps": int,
}

#: The static fields that choose a model reading (docs/readings.md); their defaults are the
#: paper's equations as written.
READING_FIELDS = ("model_omits", "ctrl_delay", "e_dot", "sign_of", "valve_tau", "substeps")

MUSCLE_FIELDS = ("F0", "F1", "K0", "K1", "B0", "B1", "B2", "B3")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Muscle:
    """The PAM coefficients of eqs 1-4, as the controller's model of the muscle (eq 14).

    Used as `Scenario.model` when the controller's model differs from the plant (the `mismatch`
    sensitivity mode). Units as in `Scenario` (P in kPa for the `paper` reading, MPa for `si`).
    """

    F0: Any  # N; force F(P) = F0 + F1 P, eq 4
    F1: Any  # N per unit of P
    K0: Any  # N/m; stiffness K*(P) = K0 + K1 P, eq 1
    K1: Any  # N/m per unit of P
    B0: Any  # N s/m; inflation damping B(P) = B0 + B1 P, eq 2
    B1: Any  # N s/m per unit of P
    B2: Any  # N s/m; deflation damping B(P) = B2 + B3 P, eq 3
    B3: Any  # N s/m per unit of P


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Scenario:
    """One PAM-spring joint, its controller and its step-response experiment.

    Numeric fields (pytree leaves; scalars, or arrays when batched by hand):

    - F0, F1, K0, K1, B0, B1, B2, B3: PAM coefficients, eqs 1-4 (Table II).
    - m (pulley mass), r (pulley radius), FL (spring pre-tension), M (load), L (arm), g0 (gravity):
      the joint of eqs 6-9. The spring constant K_L is not a field: it is the design variable `k`
      passed beside the scenario.
    - C1, C2, C3: sliding-mode gains of eq 14 (c1 = C1, see docs/model.md).
    - xd: step target (rad); alpha: overshoot weight of eq 20; u_max: valve limit, u in [0, u_max];
      x1_0, x2_0: initial angle (rad) and velocity (rad/s).

    Static fields (pytree metadata; changing them recompiles):

    - T: Euler step (s), eq 19. horizon: simulated time (s); the cost sums eq 20 over the
      `n_steps + 1` samples x(0) ... x(n_steps), with n_steps = round(horizon / T).
    - damping: "inflation" (eq 7: B0 + B1 P always), "switching" (eq 3 while the pressure falls)
      or "velocity" (eq 3 while the angle falls, x2 < 0).
    - smoothing: 0 for the paper's exact cost; eps > 0 replaces sgn, the valve clip and the
      branch of eq 20 by smooth functions of width eps (see `model._smooth`).
    - units: "paper" (Table II's numbers used as printed) or "si"; documentation only, no conversion
      is done on the fly.
    - g_min: the controller treats |g(x)| < g_min as singular and saturates instead of dividing.
    - Model readings (docs/readings.md; the defaults are eqs 8-19 as written):
      model_omits: comma-separated terms of `MODEL_TERMS` the controller's f, g leave out ("KL":
      the spring in f, "K0", "B0": in f, "K1", "B1": in g), e.g. "K1,B1" for g = 2 F1/(m r);
      ctrl_delay: samples between a measurement and the valve acting on its command;
      e_dot: "velocity" (e' = -x2) or "difference" (e' = (e(i) - e(i-1)) / T);
      sign_of: what eq 14's sgn acts on, "delta" (D), "error" (e) or "angle" (x1, "sgn(x)");
      valve_tau: first-order lag (s) of the pressure behind the command, 0 = none;
      substeps: Euler steps of the plant per sample T (the controller still runs every T).

    `model` is the controller's model of the muscle; None means it is the plant's own coefficients.
    """

    F0: Any
    F1: Any
    K0: Any
    K1: Any
    B0: Any
    B1: Any
    B2: Any
    B3: Any
    m: Any
    r: Any
    FL: Any
    M: Any
    L: Any
    g0: Any
    C1: Any
    C2: Any
    C3: Any
    xd: Any
    alpha: Any
    u_max: Any
    x1_0: Any
    x2_0: Any
    T: float = dataclasses.field(default=0.035, metadata=dict(static=True))
    horizon: float = dataclasses.field(default=4.0, metadata=dict(static=True))
    damping: str = dataclasses.field(default="inflation", metadata=dict(static=True))
    smoothing: float = dataclasses.field(default=0.0, metadata=dict(static=True))
    units: str = dataclasses.field(default="paper", metadata=dict(static=True))
    g_min: float = dataclasses.field(default=1e-6, metadata=dict(static=True))
    model_omits: str = dataclasses.field(default="", metadata=dict(static=True))
    ctrl_delay: int = dataclasses.field(default=0, metadata=dict(static=True))
    e_dot: str = dataclasses.field(default="velocity", metadata=dict(static=True))
    sign_of: str = dataclasses.field(default="delta", metadata=dict(static=True))
    valve_tau: float = dataclasses.field(default=0.0, metadata=dict(static=True))
    substeps: int = dataclasses.field(default=1, metadata=dict(static=True))
    model: Muscle | None = None

    @property
    def n_steps(self) -> int:
        """Number of Euler steps in the horizon (the paper's S): round(horizon / T), at least 1;
        `InputError` beyond the rollout budget (`pamjax._limits.rollout_steps`)."""
        return rollout_steps(self.horizon, self.T)

    def replace(self, **changes: Any) -> Scenario:
        """A new scenario with `changes` applied and validated (symbols as field names)."""
        unknown = sorted(set(changes) - set(_ALL_FIELDS))
        if unknown:
            raise InputError(f"unknown scenario field(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes).validate()

    def unit(self, name: str) -> str:
        """The unit of numeric field `name` in this scenario's unit reading (`units`)."""
        return NUMERIC_FIELDS[name][UNIT_READINGS.index(self.units)]

    @property
    def omitted_terms(self) -> frozenset[str]:
        """The terms of `MODEL_TERMS` that the controller's f, g leave out (`model_omits`)."""
        return frozenset(_terms(self.model_omits))

    def reading_changes(self) -> dict[str, Any]:
        """The model-reading fields (`READING_FIELDS`) that differ from the paper's equations as
        written (their defaults), by name: empty for the paper's reading."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        return {n: getattr(self, n) for n in READING_FIELDS if getattr(self, n) != defaults[n]}

    def controller_muscle(self) -> Muscle:
        """The muscle coefficients the controller designs with (eq 14): `model` or the plant's."""
        return self.model if self.model is not None else self.plant_muscle()

    def plant_muscle(self) -> Muscle:
        """The plant's own muscle coefficients (eqs 1-4), whatever the controller assumes."""
        return Muscle(**{name: getattr(self, name) for name in MUSCLE_FIELDS})

    def with_mismatched_model(self) -> Scenario:
        """This scenario with the controller's model frozen at the current plant coefficients."""
        return dataclasses.replace(self, model=self.controller_muscle())

    def with_mode(self, mode: str) -> Scenario:
        """The base of a study that perturbs the muscle, in one of `MODES`:

        - "matched": `model=None`, so the controller designs with whatever the plant is and is
          redesigned for every perturbed or sampled muscle (design sensitivity);
        - "mismatch": the model frozen at the current controller muscle, so only the plant moves
          (robustness to a muscle that differs from its model).
        """
        if mode not in MODES:
            raise InputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if mode == "mismatch":
            return self.with_mismatched_model()
        return dataclasses.replace(self, model=None)

    def perturb(self, name: str, delta: Any) -> Scenario:
        """This scenario with field `name` moved by `delta` (the plant's value; a frozen `model`
        stays where it is, see `with_mode`). jit/vmap-safe: `delta` may be traced, nothing is
        validated."""
        return dataclasses.replace(self, **{name: getattr(self, name) + delta})

    def validate(self) -> Scenario:
        """Check for values no rollout can use; raise `InputError` naming the field; return self.

        A numeric field that is traced (inside jit/vmap/grad) cannot be checked and is skipped;
        the static fields are always checked.
        """
        traced = {n for n in NUMERIC_FIELDS if isinstance(getattr(self, n), jax.core.Tracer)}
        for name in NUMERIC_FIELDS:
            if name not in traced:
                _check_real(name, getattr(self, name))
        if self.model is not None:
            _validate_model(self.model)
        _validate_static(self)
        check_ranges(self)  # every field's meaning (m > 0, |xd| <= pi, F1 > 0, B0 >= 0, ...)
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view: every field under its symbol (floats, strings), `model` nested."""
        out: dict[str, Any] = {name: _as_float(getattr(self, name)) for name in NUMERIC_FIELDS}
        out.update({name: getattr(self, name) for name in STATIC_FIELDS})
        if self.model is not None:
            out["model"] = {n: _as_float(getattr(self.model, n)) for n in MUSCLE_FIELDS}
        return out


_ALL_FIELDS = (*NUMERIC_FIELDS, *STATIC_FIELDS, "model")


def _as_float(value: Any) -> Any:
    try:
        return float(value)
    except TypeError:  # a batched (array) field
        return [float(v) for v in value.ravel()]


def _validate_static(scenario: Scenario) -> None:
    """The static fields' checks of `Scenario.validate` (they never depend on a traced value)."""
    for name, kind in STATIC_FIELDS.items():
        value = getattr(scenario, name)
        if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise InputError(f"{name} must be a number, got {value!r}")
        if kind is str and not isinstance(value, str):
            raise InputError(f"{name} must be a string, got {value!r}")
        if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise InputError(f"{name} must be an integer, got {value!r}")
    for name in ("T", "horizon", "smoothing", "g_min", "valve_tau"):
        if not all(math.isfinite(v) for v in _flat(getattr(scenario, name))):
            raise InputError(f"{name} must be finite, got {_shown(getattr(scenario, name))}")
    if scenario.T <= 0:
        raise InputError(f"T must be > 0, got {scenario.T!r}")
    if scenario.horizon < scenario.T:
        raise InputError(
            f"horizon must cover at least one step (>= T = {scenario.T} s), "
            f"got {scenario.horizon!r}"
        )
    rollout_steps(scenario.horizon, scenario.T)  # finite, and within the rollout budget
    if scenario.smoothing < 0:
        raise InputError(f"smoothing must be >= 0, got {scenario.smoothing!r}")
    if scenario.g_min <= 0:
        raise InputError(f"g_min must be > 0, got {scenario.g_min!r}")
    if scenario.damping not in DAMPING_LAWS:
        raise InputError(f"damping must be one of {DAMPING_LAWS}, got {scenario.damping!r}")
    if scenario.units not in UNIT_READINGS:
        raise InputError(f"units must be one of {UNIT_READINGS}, got {scenario.units!r}")
    _validate_readings(scenario)


def _check_real(name: str, value: Any) -> None:
    """A numeric field's check: real (a number or a numeric array) and finite everywhere."""
    if isinstance(value, jax.core.Tracer):
        return
    if isinstance(value, bool) or not _is_real(value):
        raise InputError(f"{name} must be a real number, got {value!r}")
    if not all(math.isfinite(v) for v in _flat(value)):
        raise InputError(f"{name} must be finite, got {_shown(value)}")


def _validate_model(model: Any) -> None:
    """The controller's model (`[model]` in TOML): exactly the muscle's fields, each checked as
    the plant's own field is (named `model.F0`, ...)."""
    if not isinstance(model, Muscle):
        raise InputError(f"model must be a Muscle (or None), got {type(model).__name__}")
    for name in MUSCLE_FIELDS:
        _check_real(f"model.{name}", getattr(model, name))


def _shown(value: Any) -> str:
    """repr(value), but a TOML integer past float64 by its size (its repr may be refused)."""
    if isinstance(value, int) and abs(value) >= 2**1024:
        return f"an integer of {int(value.bit_length() * 0.30103)} digits"
    return repr(value)


def _terms(model_omits: str) -> list[str]:
    """The terms named in `model_omits` ("K1, B1" -> ["K1", "B1"]), repeats kept."""
    return [t.strip() for t in model_omits.split(",") if t.strip()]


def _validate_readings(scenario: Scenario) -> None:
    """The model-reading fields (docs/readings.md)."""
    terms = _terms(scenario.model_omits)
    bad = sorted(set(terms) - set(MODEL_TERMS))
    if bad or len(set(terms)) != len(terms):
        raise InputError(
            f"model_omits must be distinct terms of {MODEL_TERMS} separated by commas, "
            f"got {scenario.model_omits!r}"
        )
    if not 0 <= scenario.ctrl_delay <= 100:
        raise InputError(f"ctrl_delay must be 0 ... 100 samples, got {scenario.ctrl_delay!r}")
    if not 1 <= scenario.substeps <= 1000:
        raise InputError(f"substeps must be 1 ... 1000, got {scenario.substeps!r}")
    if scenario.e_dot not in E_DOT_READINGS:
        raise InputError(f"e_dot must be one of {E_DOT_READINGS}, got {scenario.e_dot!r}")
    if scenario.sign_of not in SIGN_READINGS:
        raise InputError(f"sign_of must be one of {SIGN_READINGS}, got {scenario.sign_of!r}")
    if scenario.valve_tau < 0:  # finite: checked with the other float fields
        raise InputError(f"valve_tau must be >= 0, got {scenario.valve_tau!r}")


def _is_real(value: Any) -> bool:
    try:
        _flat(value)
    except (TypeError, ValueError):
        return False
    return True


def _flat(value: Any) -> list[float]:
    if isinstance(value, int) and abs(value) >= 2**1024:  # a TOML integer past float64
        return [math.inf if value > 0 else -math.inf]
    if isinstance(value, int | float):
        return [float(value)]
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise TypeError(value)
    return [float(v) for v in arr.ravel()]
