"""The Scenario pytree: Table II, the SMC gains, the run settings and the unit reading.

A `Scenario` is an immutable pytree. Its numeric fields (the PAM coefficients, the joint, the gains,
the target, ...) are leaves, so `total_cost` can be differentiated and vmapped over them; its
structural settings (time step, horizon, damping law, smoothing, unit reading) are static metadata,
because they fix the shape of the rollout.

Every field is named after the paper's symbol; those symbols are what the CLI's `--set NAME=VALUE`,
the TOML files and `pamjax params` use (presets, TOML and `--set` are read in `model._config`).
"""

# ruff: noqa: RUF009 - `_numeric` and `_static` return dataclasses.field(...) with metadata

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

from .. import _jax_setup
from .._errors import InputError
from .._limits import rollout_steps
from ._ranges import DELAY_SLOTS as DELAY_SLOTS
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

#: The numeric fields (muscle, joint, gains, run, the rig's effects) and the static ones are
#: declared once, in `Scenario`'s body, with their group and units in each field's metadata; every
#: field list below derives from it.


def _numeric(group: str, paper: str, si: str | None = None):
    """A numeric field (a pytree leaf) of `group`, with its unit in each reading. An effect of the
    rig defaults to None: "not modelled", a 0 that adds no leaf and no operation."""
    meta = dict(group=group, units=(paper, paper if si is None else si))
    if group == "effect":
        return dataclasses.field(default=None, metadata=meta)
    return dataclasses.field(metadata=meta)


def _static(group: str, kind: type, default: Any, unit: str = ""):
    """A static field (pytree metadata: changing it recompiles) of type `kind`, with its unit (the
    same in both readings; "" for a word)."""
    meta = dict(group=group, kind=kind, static=True, units=(unit, unit))
    return dataclasses.field(default=default, metadata=meta)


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
    - The rig's effects (`model._effects`; the plant's, never the controller's): friction
      (Coulomb, rad/s^2; the joint sticks while the drive cannot overcome it), viscous (1/s, a
      deceleration viscous * x2), dead_zone (pressure: commands below it give none, the range
      rescaled), dead_time (s, continuous: interpolated between samples), valve_tau (s, the
      valve's first-order lag), supply_deficit (pressure: the valve delivers at most
      u_max - supply_deficit). None (the default) means 0, not modelled: no leaf, no operation.

    Static fields (pytree metadata; changing them recompiles):

    - T: Euler step (s), eq 19. horizon: simulated time (s); the cost sums eq 20 over the
      `n_steps + 1` samples x(0) ... x(n_steps), with n_steps = round(horizon / T).
    - damping: "inflation" (eq 7: B0 + B1 P always), "switching" (eq 3 while the pressure falls)
      or "velocity" (eq 3 while the angle falls, x2 < 0).
    - smoothing: 0 for the paper's exact cost; eps > 0 replaces sgn, the valve clip, the branch of
      eq 20 and the rig's effects by smooth functions of width eps (see `model._smooth`).
    - units: "paper" (Table II's numbers used as printed) or "si"; documentation only, no conversion
      is done on the fly.
    - g_min: the controller treats |g(x)| < g_min as singular and saturates instead of dividing.
    - Model readings (docs/readings.md; the defaults are eqs 8-19 as written):
      model_omits: comma-separated terms of `MODEL_TERMS` the controller's f, g leave out ("KL":
      the spring in f, "K0", "B0": in f, "K1", "B1": in g), e.g. "K1,B1" for g = 2 F1/(m r);
      ctrl_delay: samples between a measurement and the valve acting on its command;
      e_dot: "velocity" (e' = -x2) or "difference" (e' = (e(i) - e(i-1)) / T);
      sign_of: what eq 14's sgn acts on, "delta" (D), "error" (e) or "angle" (x1, "sgn(x)");
      substeps: Euler steps of the plant per sample T (the controller still runs every T).

    `model` is the controller's model of the muscle; None means it is the plant's own coefficients.
    """

    # PAM three-element model, eqs 1-4 (P is the pressure u)
    F0: Any = _numeric("muscle", "N")
    F1: Any = _numeric("muscle", "N/kPa", "N/MPa")
    K0: Any = _numeric("muscle", "N/m")
    K1: Any = _numeric("muscle", "N/(m kPa)", "N/(m MPa)")
    B0: Any = _numeric("muscle", "N s/m")
    B1: Any = _numeric("muscle", "N s/(m kPa)", "N s/(m MPa)")
    B2: Any = _numeric("muscle", "N s/m")
    B3: Any = _numeric("muscle", "N s/(m kPa)", "N s/(m MPa)")
    # joint, eqs 6-9
    m: Any = _numeric("joint", "g (used as printed)", "kg")
    r: Any = _numeric("joint", "mm (used as printed)", "m")
    FL: Any = _numeric("joint", "N")
    M: Any = _numeric("joint", "kg")
    L: Any = _numeric("joint", "cm (used as printed)", "m")
    g0: Any = _numeric("joint", "m/s^2")
    # sliding-mode controller, eq 14
    C1: Any = _numeric("gains", "1/s")
    C2: Any = _numeric("gains", "rad/s^2")
    C3: Any = _numeric("gains", "1/s")
    # run settings
    xd: Any = _numeric("run", "rad")
    alpha: Any = _numeric("run", "-")
    u_max: Any = _numeric("run", "kPa", "MPa")
    x1_0: Any = _numeric("run", "rad")
    x2_0: Any = _numeric("run", "rad/s")
    # the rig's effects (`model._effects`)
    friction: Any = _numeric("effect", "rad/s^2")
    viscous: Any = _numeric("effect", "1/s")
    dead_zone: Any = _numeric("effect", "kPa", "MPa")
    dead_time: Any = _numeric("effect", "s")
    valve_tau: Any = _numeric("effect", "s")
    supply_deficit: Any = _numeric("effect", "kPa", "MPa")
    # structure
    T: float = _static("structure", float, 0.035, "s")
    horizon: float = _static("structure", float, 4.0, "s")
    damping: str = _static("structure", str, "inflation")
    smoothing: float = _static("structure", float, 0.0, "- (in each smoothed quantity's unit)")
    units: str = _static("structure", str, "paper")
    g_min: float = _static("structure", float, 1e-6, "as g(x) of eq 14")
    # model readings (docs/readings.md); the defaults are the paper's equations as written
    model_omits: str = _static("reading", str, "")
    ctrl_delay: int = _static("reading", int, 0, "samples")
    e_dot: str = _static("reading", str, "velocity")
    sign_of: str = _static("reading", str, "delta")
    substeps: int = _static("reading", int, 1, "per sample T")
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
        stays where it is, see `with_mode`; an effect not modelled moves from 0). jit/vmap-safe:
        `delta` may be traced, nothing is validated."""
        return dataclasses.replace(self, **{name: self.value(name) + delta})

    def value(self, name: str) -> Any:
        """Numeric field `name`; 0.0 for an effect of the rig that is not modelled (None)."""
        value = getattr(self, name)
        return 0.0 if value is None else value

    def leaf_fields(self) -> tuple[str, ...]:
        """The numeric fields that are leaves of this scenario's pytree: every required one and
        the effects that are modelled (not None)."""
        return tuple(n for n in NUMERIC_FIELDS if getattr(self, n) is not None)

    def effects(self) -> dict[str, Any]:
        """The rig's effects that are modelled (`EFFECT_FIELDS` not None), by name."""
        return {n: getattr(self, n) for n in EFFECT_FIELDS if getattr(self, n) is not None}

    def validate(self) -> Scenario:
        """Check for values no rollout can use; raise `InputError` naming the field; return self.

        A numeric field that is traced (inside jit/vmap/grad) cannot be checked and is skipped;
        the static fields are always checked.
        """
        names = self.leaf_fields()
        traced = {n for n in names if _is_traced(getattr(self, n))}
        for name in names:
            if name not in traced:
                _check_real(name, getattr(self, name))
        if self.model is not None:
            _validate_model(self.model)
        _validate_static(self)
        check_ranges(self)  # every field's meaning (m > 0, |xd| <= pi, F1 > 0, B0 >= 0, ...)
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python view: every field under its symbol (floats, strings; an effect not
        modelled as 0.0), `model` nested."""
        out: dict[str, Any] = {name: _as_float(self.value(name)) for name in NUMERIC_FIELDS}
        out.update({name: getattr(self, name) for name in STATIC_FIELDS})
        if self.model is not None:
            out["model"] = {n: _as_float(getattr(self.model, n)) for n in MUSCLE_FIELDS}
        return out


def _fields_of(*groups: str) -> tuple[dataclasses.Field, ...]:
    return tuple(f for f in dataclasses.fields(Scenario) if f.metadata.get("group") in groups)


#: Numeric fields, in the order `pamjax params` prints them, with their unit in each reading.
NUMERIC_FIELDS: dict[str, tuple[str, str]] = {
    f.name: f.metadata["units"] for f in _fields_of("muscle", "joint", "gains", "run", "effect")
}
#: The numeric fields every scenario gives (the rig's effects may be left out: None, not modelled).
REQUIRED_FIELDS = tuple(f.name for f in _fields_of("muscle", "joint", "gains", "run"))
#: The rig's effects (`model._effects`): the plant's, never in the controller's model.
EFFECT_FIELDS = tuple(f.name for f in _fields_of("effect"))
#: Static (structural) fields and their types.
STATIC_FIELDS: dict[str, type] = {
    f.name: f.metadata["kind"] for f in _fields_of("structure", "reading")
}
#: The static fields' units in each reading, as `NUMERIC_FIELDS` gives them ("" for a word).
STATIC_UNITS: dict[str, tuple[str, str]] = {
    f.name: f.metadata["units"] for f in _fields_of("structure", "reading")
}
#: The static fields that choose a model reading (docs/readings.md); their defaults are the
#: paper's equations as written.
READING_FIELDS = tuple(f.name for f in _fields_of("reading"))
MUSCLE_FIELDS = tuple(f.name for f in _fields_of("muscle"))
_ALL_FIELDS = (*NUMERIC_FIELDS, *STATIC_FIELDS, "model")

#: The PAM coefficients of eqs 1-4 as the controller's model of the muscle (eq 14): used as
#: `Scenario.model` when the controller's model differs from the plant (the `mismatch` sensitivity
#: mode). Fields `MUSCLE_FIELDS`, units as in `Scenario`.
Muscle = dataclasses.make_dataclass(
    "Muscle",
    [(n, Any) for n in MUSCLE_FIELDS],
    frozen=True,
    namespace={"__module__": __name__, "__doc__": "The PAM coefficients of eqs 1-4."},
)


def register_pytrees(jax) -> None:
    """Make `Muscle` and `Scenario` JAX pytrees (numeric fields leaves, static ones metadata).

    Called by `pamjax._jax_setup` once JAX is imported: this module does not import JAX
    itself, so the command line can build and check a scenario before JAX is loaded."""
    jax.tree_util.register_dataclass(Muscle)
    jax.tree_util.register_dataclass(Scenario)


_jax_setup.on_import(register_pytrees)


def _is_traced(value: Any) -> bool:
    """A value traced by jit/vmap/grad (without JAX loaded, nothing is)."""
    jax = sys.modules.get("jax")
    return jax is not None and isinstance(value, jax.core.Tracer)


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
    for name in ("T", "horizon", "smoothing", "g_min"):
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
    if _is_traced(value):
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
    import numpy as np  # an array was given, so numpy is loaded already

    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise TypeError(value)
    return [float(v) for v in arr.ravel()]
