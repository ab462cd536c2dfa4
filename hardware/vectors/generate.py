"""Generate hardware/vectors/protocol_vectors.json: the bytes and numbers both codecs must agree on.

    .venv/bin/python hardware/vectors/generate.py            # rewrite the file
    .venv/bin/python hardware/vectors/generate.py --check    # exit 1 if the file is stale

The Python side (`tests/test_firmware.py`) regenerates and compares; the C side
(`hardware/firmware/test/run_vectors.c`) reads the file. SMC cases come from `pamjax.smc` (JAX,
float64) on a fixed, hand-written scenario (not a preset, so recalibrating a preset does not move
the vectors) and fixed PRNG seeds.
"""

from __future__ import annotations

import dataclasses
import json
import struct
import sys
from pathlib import Path

import numpy as np

import pamjax
from pamjax.hardware import _protocol as P
from pamjax.hardware import _valve
from pamjax.hardware import _wire as W

#: The CONFIG fields the SMC step reads from the scenario (the spring k and g_min come separately).
SMC_FIELDS = tuple(n for n in P.CONFIG_FLOATS[: P.CONFIG_FLOATS.index("u_max") + 1] if n != "k")

PATH = Path(__file__).with_name("protocol_vectors.json")
HEADER = Path(__file__).parents[1] / "firmware" / "include" / "pj_wire.h"

BASE = dict(
    F0=15.0, F1=200.0, K0=40.0, K1=2.0, B0=20.0, B1=9.0, B2=-8.0, B3=-3.0, m=15.0, r=5.0, FL=15.0,
    M=0.0, L=1.0, g0=9.81, C1=3.0, C2=250.0, C3=4.5, xd=0.877, alpha=2.0, u_max=200.0, x1_0=0.0,
    x2_0=0.0,
)  # fmt: skip


def _smc_cases() -> list[dict]:
    rng = np.random.default_rng(20220705)
    variants = [
        dict(k=300.0),
        dict(k=60.0),
        dict(k=8000.0, C2=100.0),
        dict(k=600.0, M=0.5, L=10.0, xd=1.047),
        dict(k=2000.0, F0=18.0, K1=2.4, B1=7.2, C1=5.0),
    ]
    cases = []
    for v in variants:
        fields = {**BASE, **{n: x for n, x in v.items() if n != "k"}}
        s = pamjax.Scenario(**fields)
        k = v["k"]
        states = [(0.0, 0.0), (float(s.xd), 0.0), (0.0, (s.F1 - s.K1 * 0.0 * s.r) / (s.B1 * s.r))]
        states += [
            (float(a), float(b))
            for a, b in zip(rng.uniform(-0.1, 2.0, 12), rng.uniform(-6, 6, 12), strict=True)
        ]
        for x1, x2 in states:
            c = pamjax.smc(pamjax.State(np.float64(x1), np.float64(x2)), k, s)
            delta = s.C1 * (s.xd - x1) - x2
            if 0 < abs(delta) < 1e-6:  # skip cases whose sgn() a rounding difference could flip
                continue
            params = {n: float(fields[n]) for n in SMC_FIELDS}
            params.update(k=float(k), g_min=float(s.g_min))
            cases.append(
                {
                    "params": params,
                    "x1": x1,
                    "x2": x2,
                    "u": float(c.u),
                    "u_raw": float(c.u_raw),
                    "singular": bool(c.singular),
                }
            )
    return cases


def _frames() -> list[dict]:
    config = P.Config(**_config_values())
    messages = [
        (P.Hello(), 0, 0),
        (P.Info(2, 2, 0, 0, 35000, 200.0, -0.2, 4.012, 40.0, 789.0, 1000, 1), 0, 123),
        (P.Build("qemu", "0123456789ab", "simulated"), 1, 124),
        (P.Build("a-board-name-16c", "b" * 24, ""), 2, 125),
        (config, 1, 0),
        (P.Arm(), 2, 0),
        (P.Start(), 3, 0),
        (P.Sample(0, 0.0, 0.0, 200.0, 589, P.FLAG_SATURATED), 7, 35000),
        (P.Sample(57, 0.8769999742507935, -0.25, 12.5, 710, 0), 65535, 4294967295),
        (P.Sample(300, 1e-30, 3.5, 0.0, 789, P.FLAG_LAST | P.FLAG_SINGULAR), 256, 65536),
        (P.Stop(), 4, 0),
        (P.Vent(), 5, 0),
        (P.FaultMsg(int(P.Fault.WATCHDOG), 3.0), 9, 105000),
        (P.Heartbeat(), 6, 0),
        (P.Heartbeat(1, 0, 0.5, -0.125), 10, 140000),
        (P.Ack(int(P.Type.CONFIG), 1, 0), 11, 7),
        (P.Pressure(12, 150.25), 12, 0),
    ]
    out = []
    for msg, seq, t_us in messages:
        wire = P.encode_frame(msg, seq, t_us)
        out.append(
            {
                "type": msg.TYPE.name,
                "type_code": int(msg.TYPE),
                "seq": seq,
                "t_us": t_us,
                "fields": dataclasses.asdict(msg),
                "payload": msg.pack().hex(),
                "wire": wire.hex(),
            }
        )
    return out


def _config_values(**changes) -> dict:
    """A CONFIG the rig accepts (the fixed scenario, the linear valve map), with `changes`."""
    values = {n: float(BASE[n]) for n in P.CONFIG_FLOATS if n in BASE}
    values.update(k=300.0, angle_min=-0.2, angle_max=4.012, vel_max=40.0, g_min=1e-6)
    values.update(watchdog_s=1.0, n_samples=144, mode=0)
    values.update(zip(W.VALVE_FIELDS, _valve.named("linear", 200.0), strict=True))
    values.update(changes)
    return values


def _config_cases() -> dict:
    """CONFIGs at, just inside and just outside every bound, non-finite values, the rules between
    fields, and random ones; `ok` holds `_wire.config_violations`' verdicts, which the C check
    (pj_config_ok) must repeat. Compact, as changes to `base` ("name=float64 bits in hex;..."):
    the QEMU board's test reads this file into 192 KiB of RAM."""
    rng = np.random.default_rng(21)
    paper = dict(zip(W.VALVE_FIELDS, _valve.PAPER, strict=True))
    cases: list[dict] = []
    for name, b in W.CONFIG_BOUNDS.items():
        if name in ("n_samples", "mode"):
            # (no negative integer: the C test's double -> unsigned conversion would be undefined)
            values = [b.lo, b.hi, b.hi + 1] if name == "mode" else [b.lo, b.hi, b.lo - 1]
        else:
            values = [b.lo, b.hi, np.nextafter(b.lo, -np.inf), np.nextafter(b.hi, np.inf)]
            values += [np.nan, np.inf, -np.inf, 1e308, -1e308]
        cases += [{name: v} for v in values]
    cases += [
        dict(xd=-0.2, angle_min=-0.2),  # xd on the limit: refused
        dict(angle_min=1.0, angle_max=0.5, xd=0.7),
        dict(K0=-300.0),  # K0 + k = 0
        dict(K0=-299.999),
        paper,  # over [0, 200]: not monotonic
        dict(u_max=100.0, **paper),
        dict(valve_c0=1000.0, valve_c1=-5.0),  # inverted linear: accepted
        dict(valve_c1=5.0000001),  # past PWM_MAX at u_max
        dict(valve_c1=0.004),  # less than one count over the range
    ]
    floats = [n for n in W.CONFIG_BOUNDS if n not in ("n_samples", "mode")]
    for _ in range(40):  # a random field across and beyond its bounds
        name = str(rng.choice(floats))
        b = W.CONFIG_BOUNDS[name]
        span = max(abs(b.lo), abs(b.hi), 1.0)
        cases.append({name: float(rng.uniform(-2 * span, 2 * span))})
    base = _config_values()
    changes, verdicts = [], ""
    for change in cases:
        verdicts += "0" if W.config_violations({**base, **change}) else "1"
        changes.append(
            ";".join(f"{n}={struct.pack('>d', float(v)).hex()}" for n, v in change.items())
        )
    return {"base": P.Config(**base).pack().hex(), "changes": changes, "ok": verdicts}


def _valve_cases() -> list[dict]:
    maps = [_valve.PAPER, _valve.named("linear", 200.0), (1000.0, -5.0, 0.0, 0.0),
            (0.0, 2.0, 0.02, -1e-4), (0.0, 10.0, -0.1, 0.0003)]  # fmt: skip
    pressures = [0.0, 1.0, 50.0, 99.9, 100.0, 150.5, 199.99, 200.0, -5.0, 230.0, 1000.0]
    u_maxes = [50.0, 100.0, 100.048, 100.05, 150.0, 200.0]
    return [
        {
            "coeffs": list(c),
            "pressures": pressures,
            "pwm": [_valve.valve_pwm(c, p) for p in pressures],
            "u_max": u_maxes,
            "ok": "".join("1" if W.valve_map_problem(c, u) is None else "0" for u in u_maxes),
        }
        for c in maps
    ]


def _bad_frames() -> list[dict]:
    good = P.encode_frame(P.Sample(1, 0.5, 0.1, 100.0, 500, 0), 3, 70000)[:-1]
    flipped = bytearray(good)
    flipped[10] ^= 0x40
    short = P.cobs_encode(b"\x01\x06\x00")
    runs_past = bytearray(good)
    runs_past[0] = 0xFE
    return [
        {"why": "crc", "encoded": bytes(flipped).hex()},
        {"why": "short", "encoded": short.hex()},
        {"why": "cobs code past the end", "encoded": bytes(runs_past).hex()},
        {"why": "empty", "encoded": ""},
    ]


def build() -> dict:
    rng = np.random.default_rng(7)
    crc_data = [b"", b"123456789", b"\x00", b"\xff" * 4, bytes(range(256)), rng.bytes(100)]
    cobs_data = [b"", b"\x00", b"\x00\x00", b"\x11\x22\x00\x33", b"\x11\x00\x00\x00",
                 bytes(range(1, 255)), bytes(range(1, 256)), bytes(range(0, 256)),
                 b"\x01" * 254 + b"\x00", b"\x01" * 253, rng.bytes(300)]  # fmt: skip
    return {
        "protocol_version": P.PROTOCOL_VERSION,
        "crc": [{"data": d.hex(), "crc": P.crc16_ccitt(d)} for d in crc_data],
        "cobs": [{"raw": d.hex(), "encoded": P.cobs_encode(d).hex()} for d in cobs_data],
        "frames": _frames(),
        "bad_frames": _bad_frames(),
        "smc": _smc_cases(),
        "valve_maps": _valve_cases(),
        "configs": _config_cases(),
    }


def dumps(vectors: dict) -> str:
    return json.dumps(vectors, indent=1, sort_keys=True) + "\n"


if __name__ == "__main__":
    outputs = {PATH: dumps(build()), HEADER: W.c_header()}
    if "--check" in sys.argv[1:]:
        stale = [p for p, text in outputs.items() if not p.exists() or p.read_text() != text]
        for p in stale:
            print(f"{p} is stale: run {Path(__file__).name} without --check", file=sys.stderr)
        sys.exit(1 if stale else 0)
    for p, text in outputs.items():
        p.write_text(text)
        print(f"wrote {p}")
