"""`python -m pamjax.hardware.bringup --port P`: which image answers, the IMU at rest and the PWM
at 0 kPa, without arming the valve.

    python -m pamjax.hardware.bringup --port /dev/ttyUSB0 [--samples N] [--valve-map MAP]
        [--preset P] [--config F.toml] [--set NAME=VALUE] [--json]

Prints (or with `--json` writes to stdout as one object): the protocol and firmware versions, the
board, build id and sensor (BUILD: a flash check), the rig's period and limits; the IMU at rest
over N periods (angle, noise, the velocity's bias); the PWM the rig drives at 0 kPa now (INFO)
and the PWM at 0 kPa and at u_max of the valve map a run would load (`--valve-map`, default
linear), with the wiring it implies. The rig stays IDLE and vented throughout.

Exit codes: 0 done; 1 the rig stopped answering; 2 bad input (port, version mismatch, a map the
rig would refuse), one line on stderr.
"""

from __future__ import annotations

from .._output import to_json
from ..hardware import _bringup, _valve
from ..hardware import _protocol as P
from ..hardware._link import open_link
from ..hardware._realtime import freeze_heap
from ._common import (
    Parser,
    add_json_option,
    add_scenario_options,
    emit,
    exit_code,
    int_in,
    positive_float,
    positive_int,
    scenario_from_args,
)


def build_parser() -> Parser:
    p = Parser(prog="python -m pamjax.hardware.bringup", description=__doc__.split("\n")[0])
    p.add_argument("--port", required=True, help="serial port or pyserial URL")
    p.add_argument("--baud", type=positive_int, default=115200, help="baud rate (115200)")
    p.add_argument(
        "--samples",
        type=int_in(2, 10_000, "sample count (2 to 10000)"),
        default=40,
        metavar="N",
        help="idle IMU readings, one per period (40)",
    )
    p.add_argument(
        "--valve-map", default="linear", metavar="MAP", help="the map a run would load (linear)"
    )
    p.add_argument(
        "--handshake-timeout", type=positive_float, default=3.0, metavar="S", help="(3 s)"
    )
    add_scenario_options(p)  # u_max, for the valve map
    add_json_option(p)
    return p


def report(args) -> dict:
    scenario = scenario_from_args(args)
    u_max = float(scenario.u_max)
    coeffs = _valve.load(args.valve_map, u_max)
    freeze_heap()
    link = open_link(args.port, args.baud)
    try:
        info, build = _bringup.identify(link, args.handshake_timeout)
        imu = _bringup.imu_at_rest(link, args.samples, info.period_us * 1e-6)
    finally:
        link.close()
    return {
        "port": args.port,
        "protocol": info.protocol_version,
        "firmware": f"{info.fw_major}.{info.fw_minor}.{info.fw_patch}",
        "board": build.board if build else None,
        "build": build.build if build else None,
        "sensor": build.sensor if build else None,
        "period_us": info.period_us,
        "limits": {n: getattr(info, n) for n in ("u_max", "angle_min", "angle_max", "vel_max")},
        "host_mode": bool(info.capabilities & P.CAP_HOST_MODE),
        "imu_at_rest": imu,
        "pwm_at_zero_now": info.pwm_at_zero,
        "valve_map": {
            "name": args.valve_map,
            "u_max": u_max,
            **_bringup.map_summary(coeffs, u_max),
        },
        "armed": False,
    }


def _text(r: dict) -> str:
    imu, vm = r["imu_at_rest"], r["valve_map"]
    return "\n".join(
        [
            f"firmware {r['firmware']} (protocol v{r['protocol']}) on board {r['board']}, build "
            f"{r['build']}, sensor {r['sensor']}; period {r['period_us']} us",
            f"IMU at rest ({imu['samples']} periods): angle {imu['angle_rad']:.5f} rad, noise "
            f"{imu['angle_noise_rad']:.2g} rad; velocity bias {imu['velocity_bias_rad_s']:.3g} "
            f"rad/s, noise {imu['velocity_noise_rad_s']:.2g} rad/s",
            f"PWM at 0 kPa now: {r['pwm_at_zero_now']:g}; valve map {vm['name']}: "
            f"{vm['pwm_at_zero']} at 0, {vm['pwm_at_u_max']} at {vm['u_max']:g} ({vm['wiring']} "
            "wiring); not armed",
        ]
    )


def main(argv=None) -> int:
    def run() -> int:
        args = build_parser().parse_args(argv)
        r = report(args)
        emit(to_json(r) if args.json else _text(r))
        return 0

    return exit_code("bringup", run)
