"""The wire format, defined once: message ids, payload fields, the CONFIG bounds, the rig's limits.

Everything else derives from these tables: `_protocol` builds its message classes and codec from
`MESSAGES`; the emulator and the host check a CONFIG with `config_violations` (the bounds of
`CONFIG_BOUNDS` and the cross-field rules); `c_header()` writes the firmware's
`hardware/firmware/include/pj_wire.h` (ids, payload sizes, one X-macro per message's fields,
CONFIG's bounds, the enums), which `hardware/vectors/generate.py` regenerates and
`tests/test_wire.py` checks. Adding a message is the recipe in `docs/architecture.md`.

Field kinds: `u8 u16 u32` little-endian unsigned, `f32 f64` IEEE-754, `sN` N bytes of ASCII text
padded with NUL.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

PROTOCOL_VERSION = 2

STRUCT_CODES = {"u8": "B", "u16": "H", "u32": "I", "f32": "f", "f64": "d"}
C_TYPES = {"u8": "uint8_t", "u16": "uint16_t", "u32": "uint32_t", "f32": "float", "f64": "double"}


def struct_code(kind: str) -> str:
    return f"{kind[1:]}s" if kind.startswith("s") else STRUCT_CODES[kind]


class Spec(NamedTuple):
    """One message: its id, who sends it, its payload fields (name, kind) in wire order."""

    id: int
    sender: str  # "host", "rig" or "both"
    fields: tuple[tuple[str, str], ...]
    doc: str

    @property
    def layout(self) -> str:
        return "<" + "".join(struct_code(kind) for _, kind in self.fields)

    @property
    def size(self) -> int:
        return struct.calcsize(self.layout)


#: The pressure -> PWM map's range of counts (the timer's period).
PWM_MAX = 1000

#: The rig's physical limits (INFO carries them as float32; see `limit`).
RIG_LIMITS = {"u_max": 200.0, "angle_min": -0.2, "angle_max": 4.012, "vel_max": 40.0}


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def limit(name: str) -> float:
    """A rig limit as host and rig both compare with it: its float32 value, the one INFO sends
    (so -0.2 rad is -0.2000000029 on both sides)."""
    return f32(RIG_LIMITS[name])


class Bound(NamedTuple):
    lo: float
    hi: float
    unit: str
    meaning: str


_E6 = 1e6
#: CONFIG's fields and their accepted ranges (inclusive), in wire order. Every bound keeps eq 14
#: and the plant's Euler step finite: |f|, |g| < 1e18 and |u| < 1e30 before the clip.
CONFIG_BOUNDS: dict[str, Bound] = {
    "F0": Bound(-_E6, _E6, "N", "muscle force at zero pressure (controller model)"),
    "F1": Bound(1e-6, _E6, "N/kPa", "force gained per unit pressure (> 0)"),
    "K0": Bound(-_E6, _E6, "N/m", "muscle stiffness at zero pressure"),
    "K1": Bound(-_E6, _E6, "N/m/kPa", "stiffness gained per unit pressure"),
    "B0": Bound(0.0, _E6, "N s/m", "damping at zero pressure"),
    "B1": Bound(0.0, _E6, "N s/m/kPa", "damping gained per unit pressure"),
    "m": Bound(1e-3, _E6, "paper units", "the joint's mass term of eqs 8-9"),
    "r": Bound(1e-3, 1e3, "paper units", "pulley radius"),
    "FL": Bound(-_E6, _E6, "N", "the spring's preload"),
    "M": Bound(0.0, 1e3, "kg", "load"),
    "L": Bound(0.0, 1e3, "paper units", "load arm"),
    "g0": Bound(0.0, 100.0, "m/s^2", "gravity"),
    "C1": Bound(0.0, 1e4, "1/s", "gain of eq 14"),
    "C2": Bound(0.0, _E6, "", "gain of eq 14"),
    "C3": Bound(0.0, 1e4, "", "gain of eq 14"),
    "k": Bound(1e-6, _E6, "N/m", "the installed spring"),
    "xd": Bound(limit("angle_min"), limit("angle_max"), "rad", "step target"),
    "u_max": Bound(1e-3, limit("u_max"), "kPa", "valve limit of this run"),
    "angle_min": Bound(limit("angle_min"), limit("angle_max"), "rad", "angle limit (fault)"),
    "angle_max": Bound(limit("angle_min"), limit("angle_max"), "rad", "angle limit (fault)"),
    "vel_max": Bound(1e-3, limit("vel_max"), "rad/s", "velocity limit (fault)"),
    "g_min": Bound(1e-12, _E6, "", "|g| below which eq 14 saturates instead of dividing"),
    "watchdog_s": Bound(0.07, 5.0, "s", "host silence before FAULT WATCHDOG"),
    "valve_c0": Bound(-1e4, 1e4, "counts", "valve map Y(P) = c0 + c1 P + c2 P^2 + c3 P^3"),
    "valve_c1": Bound(-1e4, 1e4, "counts/kPa", "valve map"),
    "valve_c2": Bound(-1e4, 1e4, "counts/kPa^2", "valve map"),
    "valve_c3": Bound(-1e4, 1e4, "counts/kPa^3", "valve map"),
    "n_samples": Bound(1, 2**32 - 1, "", "samples in the run"),
    "mode": Bound(0, 1, "", "0: the rig runs eq 14; 1: the host sends PRESSURE"),
}
CONFIG_KINDS = {"n_samples": "u32", "mode": "u8"}  # every other CONFIG field is f64
VALVE_FIELDS = ("valve_c0", "valve_c1", "valve_c2", "valve_c3")

_EMPTY: tuple = ()
MESSAGES: dict[str, Spec] = {
    "HELLO": Spec(0x01, "host", _EMPTY, "who are you? (answered by INFO then BUILD, any version)"),
    "INFO": Spec(
        0x02,
        "rig",
        (
            ("protocol_version", "u8"),
            ("fw_major", "u8"),
            ("fw_minor", "u8"),
            ("fw_patch", "u8"),
            ("period_us", "u32"),
            ("u_max", "f32"),
            ("angle_min", "f32"),
            ("angle_max", "f32"),
            ("vel_max", "f32"),
            ("pwm_at_zero", "f32"),
            ("pwm_max", "u16"),
            ("capabilities", "u8"),
        ),
        "versions, sample period, limits, the valve map's PWM at 0 kPa, capabilities",
    ),
    "CONFIG": Spec(
        0x03,
        "host",
        tuple((n, CONFIG_KINDS.get(n, "f64")) for n in CONFIG_BOUNDS),
        "controller model, joint, gains, K, target, limits, watchdog, valve map, samples, mode",
    ),
    "ARM": Spec(0x04, "host", _EMPTY, "valve enabled at 0 kPa, watchdog on; clears a fault"),
    "START": Spec(0x05, "host", _EMPTY, "run one step response of CONFIG's n_samples"),
    "SAMPLE": Spec(
        0x06,
        "rig",
        (
            ("index", "u32"),
            ("angle", "f32"),
            ("velocity", "f32"),
            ("pressure", "f32"),
            ("pwm", "u16"),
            ("flags", "u8"),
        ),
        "one period's measurement and command",
    ),
    "STOP": Spec(0x07, "host", _EMPTY, "end the run, valve to 0 kPa (stays armed)"),
    "VENT": Spec(0x08, "host", _EMPTY, "valve to 0 kPa, exhaust open, disarm"),
    "FAULT": Spec(0x09, "rig", (("reason", "u8"), ("value", "f32")), "a safety trip"),
    "HEARTBEAT": Spec(
        0x0A,
        "both",
        (("state", "u8"), ("fault", "u8"), ("angle", "f32"), ("velocity", "f32")),
        "host: feeds the watchdog (empty payload); rig: its state and last reading",
    ),
    "ACK": Spec(
        0x0B,
        "rig",
        (("acked_type", "u8"), ("acked_seq", "u16"), ("status", "u8")),
        "a command accepted (status 0) or rejected (a Fault reason)",
    ),
    "PRESSURE": Spec(
        0x0C, "host", (("index", "u32"), ("pressure", "f32")), "host mode: one sample's pressure"
    ),
    "BUILD": Spec(
        0x0D,
        "rig",
        (("board", "s16"), ("build", "s24"), ("sensor", "s16")),
        "which image answers: board name, build id, sensor (sent after INFO)",
    ),
}

FAULTS = {
    "NONE": 0,
    "WATCHDOG": 1,
    "SENSOR": 2,
    "ANGLE_LIMIT": 3,
    "VELOCITY_LIMIT": 4,
    "PRESSURE_LIMIT": 5,
    "BAD_CONFIG": 6,
    "BAD_STATE": 7,
    "VERSION": 8,
}
FLAGS = {"SATURATED": 0x01, "SINGULAR": 0x02, "HOST_LATE": 0x04, "LAST": 0x08}
CAPABILITIES = {"HOST_MODE": 0x01}


# -- CONFIG checks (the emulator's and the host's; pj_rig.c's config_ok is the same rule) ------


def valve_map_problem(c: tuple[float, float, float, float], u_max: float) -> str | None:
    """Why the map Y(P) = c0 + c1 P + c2 P^2 + c3 P^3 cannot drive the valve over [0, u_max], or
    None: it must be monotonic there (Y' of one sign at both ends and at Y''s turning point), move
    by at least one count, and stay within [0, PWM_MAX]."""
    c0, c1, c2, c3 = c
    slopes = [c1, (3.0 * c3 * u_max + 2.0 * c2) * u_max + c1]
    if c3 != 0.0:
        turn = -c2 / (3.0 * c3)
        if 0.0 < turn < u_max:
            slopes.append((3.0 * c3 * turn + 2.0 * c2) * turn + c1)
    y0, y1 = c0, ((c3 * u_max + c2) * u_max + c1) * u_max + c0
    if not (all(s >= 0.0 for s in slopes) or all(s <= 0.0 for s in slopes)):
        return f"not monotonic over [0, {u_max:g}]"
    if not abs(y1 - y0) >= 1.0:
        return f"moves by {abs(y1 - y0):.3g} counts over [0, {u_max:g}] (less than 1)"
    if not (0.0 <= y0 <= PWM_MAX and 0.0 <= y1 <= PWM_MAX):
        return f"leaves [0, {PWM_MAX}] counts (Y(0) = {y0:.4g}, Y(u_max) = {y1:.4g})"
    return None


def config_violations(values: dict[str, float]) -> list[str]:
    """What is wrong with a CONFIG's field values (empty: the rig accepts it), field bounds first,
    then the rules between fields."""
    out = []
    for name, b in CONFIG_BOUNDS.items():
        v = values[name]
        if not (math.isfinite(v) and b.lo <= v <= b.hi):
            out.append(f"{name} = {v:g} outside [{b.lo:g}, {b.hi:g}] {b.unit}".rstrip())
    if out:
        return out
    if not values["angle_min"] < values["xd"] < values["angle_max"]:
        out.append(
            f"xd = {values['xd']:g} rad outside ({values['angle_min']:g}, {values['angle_max']:g})"
        )
    if not values["K0"] + values["k"] > 0:
        out.append("K0 + k must be > 0 (a restoring stiffness at zero pressure)")
    coeffs = tuple(values[n] for n in VALVE_FIELDS)
    problem = valve_map_problem(coeffs, values["u_max"])
    if problem is not None:
        out.append(f"valve map {problem}")
    return out


# -- the C header -------------------------------------------------------------------------------


def _c_num(x: float) -> str:
    if isinstance(x, int):
        return f"{x}u"
    return repr(float(x)).replace("inf", "HUGE_VAL")


def c_header() -> str:
    """The text of `hardware/firmware/include/pj_wire.h`."""
    lines = [
        "/* Generated by hardware/vectors/generate.py from pamjax/hardware/_wire.py: do not edit.",
        " * Message ids, payload sizes and fields, CONFIG bounds, rig limits, enums. */",
        "#ifndef PJ_WIRE_H",
        "#define PJ_WIRE_H",
        "",
        f"#define PJ_PROTOCOL_VERSION {PROTOCOL_VERSION}u",
        f"#define PJ_PWM_MAX {PWM_MAX}u",
    ]
    for name, value in RIG_LIMITS.items():
        lines.append(f"#define PJ_RIG_{name.upper()} ({value!r})")
    lines += ["", "enum pj_type {"]
    lines += [f"    PJ_{name} = 0x{spec.id:02X}," for name, spec in MESSAGES.items()]
    lines += ["};", ""]
    for name, spec in MESSAGES.items():
        lines.append(f"#define PJ_{name}_SIZE {spec.size}u")
    lines.append("")
    lines.append("/* X(kind, name) per payload field, in wire order (sN: char name[N]). */")
    for name, spec in MESSAGES.items():
        if spec.fields:
            body = " ".join(f"X({kind}, {field})" for field, kind in spec.fields)
            lines.append(f"#define PJ_{name}_FIELDS(X) {body}")
    lines += [
        "",
        "/* CONFIG's bounds: B(name, lo, hi), inclusive. */",
        "#define PJ_CONFIG_BOUNDS(B) \\",
    ]
    bounds = [f"    B({n}, {_c_num(b.lo)}, {_c_num(b.hi)})" for n, b in CONFIG_BOUNDS.items()]
    lines += [" \\\n".join(bounds), ""]
    lines.append("enum pj_fault {")
    lines += [f"    PJ_FAULT_{name} = {value}," for name, value in FAULTS.items()]
    lines += ["};", ""]
    lines += [f"#define PJ_FLAG_{name} 0x{value:02X}u" for name, value in FLAGS.items()]
    lines += [f"#define PJ_CAP_{name} 0x{value:02X}u" for name, value in CAPABILITIES.items()]
    lines += ["", "#endif", ""]
    return "\n".join(lines)
