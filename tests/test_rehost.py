"""The real-board image on the rehost (`pamjax.hardware.rehost`): boot, faults, and mutants of
the drivers that the models must catch.

Each test builds `BOARD=stm32f405` into a temporary directory and runs the board in-process
(no pty host) for a little emulated time. Needs arm-none-eabi-gcc and unicorn; without them the
tests skip, unless PAMJAX_REQUIRE_QEMU=1 (as `.ci/run` sets), which makes that a failure.
"""

import contextlib
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "hardware" / "firmware"
REQUIRED = os.environ.get("PAMJAX_REQUIRE_QEMU") == "1"
PERIOD_S = 0.035


def _need():
    missing = [t for t in ("make", "arm-none-eabi-gcc") if shutil.which(t) is None]
    try:
        import unicorn  # noqa: F401
    except ImportError:
        missing.append("unicorn (pip install -e '.[dev]')")
    if missing:
        reason = f"needs {', '.join(missing)}"
        if REQUIRED:
            pytest.fail(f"{reason}; PAMJAX_REQUIRE_QEMU=1 forbids skipping")
        pytest.skip(reason)


def _build(src: Path, out: Path, *options: str) -> Path:
    proc = subprocess.run(["make", "-s", "-C", str(src), "BOARD=stm32f405", f"OUT={out}", *options],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "firmware.elf"


@pytest.fixture(scope="module")
def elf(tmp_path_factory):
    _need()
    return _build(FIRMWARE, tmp_path_factory.mktemp("stm32f405"))


def _board(elf_path, fault="none", wiring="normal", valve="linear", u_max=None):
    from pamjax.hardware import _valve
    from pamjax.hardware.emulator._physics import IDEAL
    from pamjax.hardware.rehost import _board, _cpu, _plant
    from pamjax.model._config import preset

    scenario = preset("paper")
    if u_max is not None:
        scenario = scenario.replace(u_max=u_max)
    plant = _plant.Plant(scenario, IDEAL, 0, _valve.load(valve, scenario.u_max))
    return _board.Board(_cpu.load_elf(elf_path), plant, fault, wiring)


def _step(board, until_s):
    """One step of the board towards `until_s`: idle time skipped, else a slice of code."""
    if board.idle():
        board.idle_to(min(board.next_event(), until_s))
    else:
        board.run_slice(2000)
    if board.error:
        raise board.error


def _run(board, until_s, stall_at=None, stop=None):
    """Run the board to `until_s`, or until `stop(board)` holds."""
    while board.tb.now < until_s and not (stop and stop(board)):
        if stall_at is not None and board.tb.now >= stall_at and not board.stalled:
            board.stalled, stall_at = True, None
        _step(board, until_s)
    return board


def _sensor_configured(board) -> bool:
    regs = board.mpu.regs
    return (regs[0x6B], regs[0x1B], regs[0x1C]) == (0x01, 0x18, 0x08)


def _systick_period(board) -> float:
    st = board.core.systick
    return (st.rvr + 1) / board.tb.hclk


def test_flash_holds_firmware_bin(elf):
    from pamjax.hardware.rehost._cpu import Core, Timebase, load_elf

    image = (elf.parent / "firmware.bin").read_bytes()
    assert Core(load_elf(elf), Timebase(16e6)).flash_bytes(len(image)) == image


def test_boot_configures_the_sensor_and_keeps_the_valve_vented(elf):
    b = _run(_board(elf), 0.5)
    assert b.resets == [(0.0, "power-on")]
    assert b.tb.hclk == 168e6 and _systick_period(b) == pytest.approx(PERIOD_S, rel=1e-9)
    assert _sensor_configured(b)
    assert b.iwdg.refreshes >= 10
    # From reset on, with no ARM, the exhaust pin never closes the exhaust (muscle vented), and
    # the valve input stays at 0 V: on the linear valve, no pressure.
    assert all(closed == 0 for _, _, closed in b.valve_log)
    assert all(duty == 0 for _, duty, _ in b.valve_log) and b.plant.valve(0.0) == 0.0
    assert b.i2c.misuses == []


def test_the_valve_inverts_its_map_over_its_range():
    from pamjax.hardware import _valve
    from pamjax.hardware.rehost._plant import valve_inverse

    linear = valve_inverse(_valve.load("linear", 200.0), 200.0)
    assert linear(0.0) == 0.0 and linear(500.0) == pytest.approx(100.0)
    assert linear(1000.0) == pytest.approx(200.0)
    coeffs = _valve.load("paper", 100.0)  # inverted: Y(0) = 789 counts is no pressure
    paper = valve_inverse(coeffs, 100.0)
    assert paper(1000.0) == 0.0 and paper(_valve.valve_pwm(coeffs, 0.0)) == pytest.approx(
        0.0, abs=0.3
    )
    assert paper(_valve.valve_pwm(coeffs, 60.0)) == pytest.approx(60.0, abs=0.3)
    assert paper(0.0) == pytest.approx(100.0)  # a low pin is full pressure on that circuit


@pytest.mark.parametrize("spec", ["paper", "no-such-map.json"])
def test_a_valve_map_the_rig_would_refuse_is_bad_input(spec, capsys):
    from pamjax.cli import _rehost

    assert _rehost.main(["--valve-map", spec]) == 2  # paper: not monotonic over [0, 200 kPa]
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "valve map" in err, err


def test_hse_dead_falls_back_to_hsi_with_the_period_kept(elf):
    b = _run(_board(elf, "hse-dead"), 0.6)
    assert not b.rcc.cr >> 17 & 1  # no HSE
    assert not b.rcc.pllcfgr >> 22 & 1  # the PLL runs from the HSI
    assert _systick_period(b) == pytest.approx(PERIOD_S, rel=1e-9)
    assert _sensor_configured(b)


def test_sda_held_low_at_boot_is_recovered(elf):
    b = _run(_board(elf, "sda-low"), 0.3)
    assert b.bus.stuck_bits == 0 and _sensor_configured(b)


def test_absent_sensor_is_not_configured(elf):
    b = _run(_board(elf, "sensor-absent"), 0.3)
    assert not _sensor_configured(b) and b.mpu.regs[0x6B] == 0x40


def test_stalled_core_is_reset_by_the_iwdg_and_vented(elf):
    b = _run(_board(elf), 1.6, stall_at=0.5)
    causes = [(round(t, 2), c) for t, c in b.resets]
    assert causes[1][1] == "IWDG" and 0.9 < b.resets[1][0] < 1.1  # ~0.5 s after the stall
    reset_at = b.resets[1][0]
    before = [entry for entry in b.valve_log if entry[0] <= reset_at][-1:]
    after = before + [entry for entry in b.valve_log if entry[0] > reset_at]
    assert after and all(closed == 0 for _, _, closed in after)
    assert _sensor_configured(b)


# Each mutant removes one thing the drivers need; the models must notice.
MC, BC = "port/stm32f405/mpu6050.c", "port/stm32f405/board.c"
STOP = "    I2C1_CR1 |= I2C_CR1_STOP;\n"
MUTANTS = {
    "stop-wait": (MC, STOP + "    return wait_idle() ? fail() : 0;", STOP + "    return 0;",
                  "none"),
    "btf-wait": (MC, "    I2C1_DR = value;\n    if (wait_sr1(I2C_SR1_BTF)) return fail();",
                 "    I2C1_DR = value;", "none"),
    "sb-wait": (MC, "    if (wait_sr1(I2C_SR1_SB)) return -1;\n", "", "none"),
    "ack-clear": (MC, "    I2C1_CR1 &= ~I2C_CR1_ACK;\n    buf[n - 3u]", "    buf[n - 3u]", "none"),
    "bus-recovery": (MC, "static void bus_recover(void) {\n", "static void bus_recover(void) {\n"
                     "    return;\n", "sda-low"),
    "watchdog-refresh": (BC, "void board_period_done(void) { IWDG_KR = 0xAAAAu; }",
                         "void board_period_done(void) {}", "none"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(MUTANTS))
def test_mutant_fails(name, elf, tmp_path):
    path, old, new, fault = MUTANTS[name]
    src = tmp_path / "firmware"
    shutil.copytree(FIRMWARE, src, ignore=shutil.ignore_patterns("build"))
    # The real build's objects, times kept: make recompiles only the mutated file, then links.
    shutil.copytree(elf.parent, tmp_path / "out")
    text = (src / path).read_text()
    assert text.count(old) == 1, f"mutant {name}: the code it removes is gone"
    (src / path).write_text(text.replace(old, new))
    image = _build(src, tmp_path / "out")
    assert image.stat().st_mtime > elf.stat().st_mtime, f"mutant {name}: not relinked"
    assert not _healthy(_run(_board(image, fault), MUTANT_S, stop=_broken)), name


#: How long a mutant runs: past the IWDG's 0.5 s timeout (the watchdog-refresh mutant is reset
#: at 0.505 s; every other mutant is unhealthy from 0.1 s on), the real driver healthy all along
#: (`test_real_driver_is_healthy`). A mutant that shows what `_healthy` can never again accept
#: (`_broken`) stops there: a mutant stuck in a driver's busy wait costs seconds of emulated code
#: per emulated second.
MUTANT_S = 0.6


def _broken(b) -> bool:
    """A second boot, a misuse seen, a stuck STOP: counts that only grow."""
    return len(b.resets) > 1 or bool(b.i2c.misuses) or b.i2c.stuck > 0


def _healthy(b) -> bool:
    """One boot, the sensor configured, a clean transfer every period, no misuse seen."""
    periods = b.tb.now / PERIOD_S
    return (not _broken(b) and _sensor_configured(b)
            and b.i2c.transfers >= 0.8 * periods)  # fmt: skip


@pytest.mark.parametrize("fault", sorted({fault for *_, fault in MUTANTS.values()}))
def test_real_driver_is_healthy(elf, fault):
    """Under each fault a mutant runs with: healthy at the mutants' horizon and after 1.2 s (the
    start-up bias learning done)."""
    b = _run(_board(elf, fault), MUTANT_S)
    assert _healthy(b)
    assert _healthy(_run(b, 1.2))


def test_readme_image_sizes_are_the_builds(elf, tmp_path):
    """The firmware README's size table is what `arm-none-eabi-size` says of both builds."""
    import re

    readme = (FIRMWARE / "README.md").read_text()
    images = {"stm32f405": elf, "qemu": None}
    proc = subprocess.run(["make", "-s", "-C", str(FIRMWARE), "BOARD=qemu", f"OUT={tmp_path}"],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    images["qemu"] = tmp_path / "firmware.elf"
    for board, path in images.items():
        out = subprocess.run(["arm-none-eabi-size", str(path)], capture_output=True, text=True)
        text, data, bss = out.stdout.splitlines()[1].split()[:3]
        row = re.search(rf"^\| {board} \| (\d+) \| (\d+) \| (\d+) \|$", readme, re.M)
        assert row, f"no size row for {board} in the README"
        assert row.groups() == (text, data, bss), f"{board}: README {row.groups()}, build {text}"


@contextlib.contextmanager
def _rehost(tmp_path, flags, time="fast"):
    """`python -m pamjax.hardware.rehost --time TIME FLAGS` in a subprocess; yields its PORT."""
    import sys

    log = open(tmp_path / "rehost.log", "w")
    cmd = [sys.executable, "-m", "pamjax.hardware.rehost", "--time", time, *flags]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("PORT "), f"rehost printed {line!r}"
        yield line.split()[1]
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        proc.stdout.close()
        log.close()


def _validate_against_rehost(tmp_path, rehost_flags, validate_flags=()):
    """The rehost in a subprocess (`_rehost`), then validate on its PORT in another."""
    import json
    import sys

    with _rehost(tmp_path, rehost_flags) as port:
        out = tmp_path / "run"
        argv = ["--port", port, "--spring-k", "300", "--out", str(out),
                "--set", "horizon=1.0", *validate_flags]  # fmt: skip
        run = subprocess.run([sys.executable, "-m", "pamjax.validate", *argv],
                             capture_output=True, text=True, timeout=600)  # fmt: skip
        return run, json.loads((out / "validate.json").read_text())


def test_validate_at_power_up_waits_for_the_first_reading(elf, tmp_path):
    # validate in this process reaches the board within its first 1.12 s of real time, while
    # the firmware learns the gyro's bias (32 periods) and has no reading: the board refuses ARM
    # (SENSOR) until its first reading, the host asks again, and the run is an ordinary one (it
    # used to end at once in FAULT SENSOR).
    import json

    from pamjax import validate

    with _rehost(tmp_path, ["--elf", str(elf)], time="real") as port:
        out = tmp_path / "run"
        argv = ["--port", port, "--spring-k", "300", "--out", str(out),
                "--set", "horizon=0.5", "--json"]  # fmt: skip
        assert validate.main(argv) == 0
        report = json.loads((out / "validate.json").read_text())
        assert [r["complete"] for r in report["runs"]] == [True]


def test_validate_sees_an_absent_sensor_as_fault_sensor_and_vents(elf, tmp_path):
    run, report = _validate_against_rehost(
        tmp_path, ["--elf", str(elf), "--fault", "sensor-absent"]
    )
    assert run.returncode == 1, run.stderr
    assert "SENSOR" in run.stderr and report["status"] == "aborted"
    assert report["vent"]["sent"]


# The rig's angle is the firmware's estimate, not the joint's: the MPU6050's gyro (an LSB of
# 1/16.4 deg/s at +-2000 deg/s) integrated by the trapezoidal rule and pulled toward the
# accelerometer's angle (an LSB of 1/8192 g at +-4 g) with a 1 s time constant, in float32, and
# the controller acts on that estimate through a 1000-count PWM. `_estimator_in_the_loop` is that
# chain computed from those parameters around the emulator's plant. With the ideal rig it is the
# rig's angle up to float32 rounding: an ulp of atan2f or of a sum (1.2e-7 rad near 1 rad) per
# sample, which the estimator's 0.034 weight on the accelerometer damps; FLOAT32_RAD leaves a
# hundredfold margin over a run's worth of such ulps (measured: 0, bit for bit, over 1 and 5 s).
FLOAT32_RAD = 1e-5


def _estimator_in_the_loop(scenario, k, coeffs, n):
    """The angles the firmware reports for `n` samples: its estimator (mpu6050.c, in float32) on
    the MPU6050 model's LSBs of the joint, its SMC on that estimate, the PWM count of `coeffs`,
    the valve inverting it, and the emulator's plant stepping once per period."""
    import math

    import jax
    import numpy as np

    from pamjax.hardware import _valve
    from pamjax.hardware.emulator._physics import IDEAL, initial_state, rig_step
    from pamjax.hardware.rehost._mpu6050 import ACCEL_LSB_PER_G, GYRO_LSB_PER_DPS, _int16
    from pamjax.hardware.rehost._plant import valve_inverse
    from pamjax.model._controller import smc
    from pamjax.model._plant import State

    f32 = np.float32
    gyro_lsb, accel_lsb = f32(GYRO_LSB_PER_DPS[3]), ACCEL_LSB_PER_G[1]  # the firmware's ranges
    T, tau, two_pi, per_deg = f32(scenario.T), f32(1.0), f32(6.2831853), f32(3.14159265) / f32(180)
    step = jax.jit(rig_step)
    control = jax.jit(lambda a, w: smc(State(a, w), k, scenario).u)
    valve = valve_inverse(coeffs, float(scenario.u_max))

    def counts(x):  # the register's int16, signed
        word = _int16(x)
        return f32(word - 65536 if word >= 32768 else word)

    rs, theta, rate_prev, out = initial_state(scenario), f32(0), f32(0), []
    for _ in range(n):
        x, w = float(rs.plant.x1), float(rs.plant.x2)
        gz = counts(math.degrees(w) * float(gyro_lsb))
        ax, ay = counts(accel_lsb * math.sin(x)), counts(accel_lsb * math.cos(x))
        rate = gz * per_deg / gyro_lsb
        pred = theta + T * f32(0.5) * (rate + rate_prev)
        rate_prev = rate
        phi = np.arctan2(ax, ay)
        phi = phi + two_pi * np.round((pred - phi) / two_pi)
        theta = f32(pred + T / (tau + T) * (phi - pred))
        out.append(float(theta))
        pwm = _valve.valve_pwm(coeffs, float(f32(control(float(theta), float(rate)))))
        rs = step(rs, valve(pwm), k, scenario, IDEAL)
    return np.array(out)


@pytest.mark.parametrize(
    "valve", [[], ["--valve-map", "paper", "--set", "u_max=100"]], ids=["linear", "paper"]
)
def test_validate_on_the_rehost_completes(elf, elf_inverted, tmp_path, valve):
    """The same map on both sides: `linear` (0 V is no pressure) and the paper's inverted
    circuit on its monotonic range (the WIRING=inverted image). The rig's angle is the firmware's
    estimator in the loop (`_estimator_in_the_loop`); that, not the joint, is what differs from
    the simulation."""
    import csv

    import numpy as np

    import pamjax
    from pamjax.hardware import _valve

    image = elf_inverted if valve else elf
    run, report = _validate_against_rehost(tmp_path, ["--elf", str(image), *valve], valve)
    assert run.returncode == 0, run.stderr
    assert report["status"] == "ok"
    assert report["valve_map"]["name"] == ("paper" if valve else "linear")
    with open(tmp_path / "run" / "rig.csv", newline="") as fh:
        angle = np.array([float(r["angle_rad"]) for r in csv.DictReader(fh)])
    scenario = pamjax.paper_scenario().replace(horizon=1.0, u_max=100.0 if valve else 200.0)
    sim = pamjax.simulate(300.0, scenario).trajectory
    x, w = np.asarray(sim.angle), np.asarray(sim.velocity)
    assert angle.shape == x.shape
    coeffs = _valve.load("paper" if valve else "linear", float(scenario.u_max))
    model = _estimator_in_the_loop(scenario, 300.0, coeffs, angle.size)
    assert np.max(np.abs(angle - model)) <= FLOAT32_RAD
    # What that explains: the trapezoidal rule runs ahead of the simulation's explicit-Euler
    # angle by T (w_k - w_0) / 2, and the loop acting on the estimate shifts the response (about
    # 0.03 rad at 1 s on both maps); the rig is within that of the simulation, and not closer.
    offset = float(scenario.T) * (w - w[0]) / 2
    explained = np.max(np.abs(model - x - offset))
    assert np.max(np.abs(angle - x - offset)) <= explained + FLOAT32_RAD
    assert explained > 0.01


# -- safe from power-up, for each wiring -------------------------------------------------------

# (the valve map of that circuit, its u_max): 0 V is no pressure on the normal wiring; on the
# paper's inverted circuit full duty is.
WIRING_VALVES = {"normal": ("linear", 200.0), "inverted": ("paper", 100.0)}


@pytest.fixture(scope="module")
def elf_inverted(tmp_path_factory):
    _need()
    return _build(FIRMWARE, tmp_path_factory.mktemp("stm32f405-inverted"), "WIRING=inverted")


def _valve_pressures(board):
    """The pressure the valve delivers for each state of its input pin since power-on (the
    exhaust aside: the valve alone must be safe)."""
    from pamjax.hardware._wire import PWM_MAX

    return [board.plant.valve(duty * PWM_MAX) for _, duty, _ in board.valve_log]


@pytest.mark.parametrize("wiring", sorted(WIRING_VALVES))
def test_reset_to_arm_holds_the_valve_at_no_pressure_on_its_wiring(elf, elf_inverted, wiring):
    """From power-on (the pin floating, the board's resistor deciding) through start-up to an
    idle rig that has had no CONFIG, the valve's input is at its no-pressure level, for the
    build's WIRING on a board wired that way."""
    valve, u_max = WIRING_VALVES[wiring]
    image = elf_inverted if wiring == "inverted" else elf
    b = _run(_board(image, wiring=wiring, valve=valve, u_max=u_max), 0.5)
    from pamjax.hardware.rehost._board import AF_TIM3, PIN_PWM

    assert _sensor_configured(b) and b._pin_af(PIN_PWM, AF_TIM3)  # the timer drives it now
    assert _valve_pressures(b) == [0.0] * len(b.valve_log)


def test_the_normal_build_on_the_inverted_circuit_is_full_pressure(elf):
    """The check above can fail: the normal image on the paper's circuit holds its PWM pin low,
    which that circuit turns into u_max (only the open exhaust vents the muscle then)."""
    valve, u_max = WIRING_VALVES["inverted"]
    b = _run(_board(elf, wiring="inverted", valve=valve, u_max=u_max), 0.5)
    assert max(_valve_pressures(b)) == pytest.approx(u_max)


# -- a silent host ------------------------------------------------------------------------------


class _Host:
    """The host side of the line, in-process: frames into the board's USART, frames out of it,
    stamped with emulated time."""

    def __init__(self, board):
        from pamjax.hardware import _protocol as P

        self.P, self.board = P, board
        self.decoder = P.Decoder(finite=False)
        self.seq, self.frames, self.last_sent = 0, [], None

    def send(self, message) -> None:
        self.board.usart.receive(self.P.encode_frame(message, self.seq))
        self.seq += 1
        self.last_sent = self.board.tb.now

    def run_until(self, done, limit_s: float) -> None:
        """Run the board until `done(frame)` holds for a frame received, or `limit_s`."""
        b, end = self.board, self.board.tb.now + limit_s
        while b.tb.now < end:
            _step(b, end)
            data = bytes(b.usart.out)
            b.usart.out.clear()
            for f in self.decoder.feed(data):
                self.frames.append((b.tb.now, f))
                if done(f):
                    return

    def request(self, message):
        """Send a command and wait for its ACK (accepted)."""
        self.send(message)
        seq = self.seq - 1
        self.run_until(lambda f: f.type == self.P.Type.ACK and f.message.acked_seq == seq, 0.5)
        _, ack = self.frames[-1]
        assert ack.type == self.P.Type.ACK and ack.message.status == 0, ack


@pytest.mark.parametrize("watchdog_s", [0.105, 0.35])
def test_a_silent_host_faults_watchdog_after_the_configured_timeout(elf, watchdog_s):
    """Rig mode: the host answers ten SAMPLEs, then says nothing. The firmware faults WATCHDOG
    CONFIG's watchdog_s (in whole periods) after the last frame it received, and from then on the
    exhaust pin is low (vented) and the valve input at the map's 0 kPa."""
    import pamjax
    from pamjax.hardware._experiment import config_message

    b = _board(elf)
    host = _Host(b)
    P = host.P
    _run(b, 1.3)  # past the start-up bias learning (32 periods)
    host.send(P.Hello())
    host.run_until(lambda f: f.type == P.Type.INFO, 0.5)
    info = host.frames[-1][1].message
    scenario = pamjax.paper_scenario().replace(horizon=2.0)
    host.request(
        config_message(scenario, 300.0, scenario.n_steps + 1, P.Mode.RIG, info, watchdog_s)
    )
    host.request(P.Arm())
    host.request(P.Start())
    answered = 0
    while answered < 10:
        host.run_until(lambda f: f.type == P.Type.SAMPLE, 0.5)
        assert host.frames[-1][1].type == P.Type.SAMPLE
        host.send(P.Heartbeat())
        answered += 1
    silent_since, start = host.last_sent, len(host.frames)
    host.run_until(lambda f: f.type == P.Type.FAULT, 2.0)
    at, fault = host.frames[-1]
    assert fault.type == P.Type.FAULT and fault.message.reason == P.Fault.WATCHDOG
    periods = round(watchdog_s / PERIOD_S)
    # The last HEARTBEAT arrives within a period, the fault comes at the tick `periods` later.
    assert periods * PERIOD_S - PERIOD_S < at - silent_since < periods * PERIOD_S + 2 * PERIOD_S
    kinds = [f.type for _, f in host.frames[start:-1]]
    assert set(kinds) <= {P.Type.SAMPLE} and periods - 1 <= len(kinds) <= periods + 1, kinds
    host.run_until(lambda f: False, 0.2)
    assert b.valve_pins() == (0.0, 0)  # the linear map's 0 kPa, the exhaust open
    assert b.plant.command == 0.0


# -- the bench command: raw PWM steps -----------------------------------------------------------


@pytest.fixture
def served(elf):
    """The board in a thread, in real time, on a pty (as `python -m pamjax.hardware.rehost`)."""
    import threading

    from pamjax.hardware.rehost import _run as rehost_run
    from pamjax.hardware.rehost import _usart

    board, pty = _board(elf), _usart.Pty()
    board.plant.spring_k = board.plant.k = 300.0  # installed (the bench's CONFIG says 1 N/m)
    _run(board, 1.3)  # booted, the gyro bias learnt: the rig can be armed
    runner = rehost_run.Runner(board, pty, 1.0)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    yield board, pty.path
    runner.stop()
    thread.join(timeout=30)
    pty.close()


def test_bench_steps_hold_each_pwm_and_fit_back_the_valve(served):
    """`valve step`'s driver on the rehost, its gauge the modelled valve's output: each count
    reaches the valve input, the points fit back the valve's own (linear) map, and the valve is
    off and vented at the end. (The modelled joint is not blocked as on a bench: the counts stay
    below 30 kPa, which it follows without saturating the gyro.)"""
    import pamjax
    from pamjax.hardware import _bench, _valve
    from pamjax.hardware._experiment import Timeouts
    from pamjax.hardware._link import open_link

    board, port = served
    scenario = pamjax.paper_scenario()  # u_max 200 kPa, as the board's linear valve
    counts = [0, 30, 60, 90, 120, 150]
    link = open_link(port)
    try:
        # The board shares this process (and its CPU share) with the host: slack for the ACKs.
        slack = Timeouts(handshake=10.0, ack=5.0)
        points = _bench.step_pwm(link, scenario, counts, lambda c: board.plant.command, 0.1,
                                 watchdog_s=1.0, timeouts=slack)  # fmt: skip
    finally:
        link.close()
    assert [c for c, _ in points] == counts
    assert [p for _, p in points] == pytest.approx([c / 5.0 for c in counts], abs=1e-6)
    fit = _valve.fit(*zip(*points, strict=True), 30.0)
    assert fit["max_counts"] < 1e-6
    assert [_valve.valve_pwm(fit["coeffs"], p) for _, p in points] == counts
    assert board.valve_pins() == (0.0, 0)


@pytest.mark.parametrize("wiring", sorted(WIRING_VALVES))
def test_the_bench_carrier_map_reaches_every_count_and_is_off_at_the_safe_level(wiring):
    from pamjax.hardware import _bench, _valve

    coeffs = _bench.carrier_map(200.0, wiring)
    assert _valve.valve_pwm(coeffs, 0.0) == (0 if wiring == "normal" else 1000)
    assert all(
        _valve.valve_pwm(coeffs, _bench.pressure_for(c, coeffs, 200.0)) == c for c in range(1001)
    )


def test_the_valve_step_command_reads_the_gauge_from_stdin(elf, tmp_path):
    """`python -m pamjax.hardware.valve step` on the rehost's port: one stdin line per count
    (an empty one skips it), the points in BENCH.csv, exit 0; a used --out is bad input."""
    import sys

    with _rehost(tmp_path, ["--elf", str(elf), "--spring-k", "300"], time="real") as port:
        out = tmp_path / "bench.csv"
        argv = [sys.executable, "-m", "pamjax.hardware.valve", "step", "--port", port,
                "--out", str(out), "--pwm", "0", "50", "100", "--hold", "0.1",
                "--watchdog", "1"]  # fmt: skip
        run = subprocess.run(argv, input="0\n\n20.5\n", capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        assert out.read_text() == "pwm,pressure_kpa\n0,0.0\n100,20.5\n"
        assert run.stderr.count("gauge pressure") == 3
        again = subprocess.run(argv, input="", capture_output=True, text=True, timeout=300)
        assert again.returncode == 2 and "exists" in again.stderr


def test_a_stopped_bench_run_vents_the_valve(served):
    """Ctrl-C (a signal through `interrupted`) in the middle of the steps: the run stops between
    two samples, and the valve is off and the exhaust open."""
    import time

    import pamjax
    from pamjax._signals import Interrupted
    from pamjax.hardware import _bench
    from pamjax.hardware._experiment import Timeouts
    from pamjax.hardware._link import open_link

    board, port = served
    points = []
    link = open_link(port)
    try:
        with pytest.raises(Interrupted):
            _bench.step_pwm(link, pamjax.paper_scenario(), [50, 100, 150], lambda c: 1.0, 0.1,
                            watchdog_s=1.0, interrupted=lambda: "Ctrl-C" if points else None,
                            on_point=lambda c, p: points.append(c),
                            timeouts=Timeouts(handshake=10.0, ack=5.0))  # fmt: skip
    finally:
        link.close()
    assert points == [50]
    assert board.valve_pins()[1] == 0  # exhaust open
    t, deadline = board.tb.now, time.monotonic() + 10
    while board.tb.now < t + 2 * PERIOD_S and time.monotonic() < deadline:
        time.sleep(0.01)  # a plant step later
    assert board.plant.command == 0.0


@pytest.mark.parametrize("wiring", sorted(WIRING_VALVES))
def test_a_map_running_against_the_wiring_is_refused(elf, elf_inverted, wiring):
    """CONFIG with the other circuit's map (whose 0 kPa would be full pressure on this one) is
    BAD_CONFIG; the wiring's own map is taken, and "valve off" is then its no pressure."""
    import pamjax
    from pamjax.hardware import _valve
    from pamjax.hardware._experiment import config_message
    from pamjax.hardware._wire import PWM_MAX

    image = elf_inverted if wiring == "inverted" else elf
    other = "normal" if wiring == "inverted" else "inverted"
    valve, u_max = WIRING_VALVES[wiring]
    b = _board(image, wiring=wiring, valve=valve, u_max=u_max)
    host = _Host(b)
    P = host.P
    _run(b, 1.3)
    host.send(P.Hello())
    host.run_until(lambda f: f.type == P.Type.INFO, 0.5)
    info = host.frames[-1][1].message
    scenario = pamjax.paper_scenario().replace(u_max=100.0)  # both maps are valid up to there
    for name, status in ((WIRING_VALVES[other][0], P.Fault.BAD_CONFIG), (valve, 0)):
        coeffs = _valve.load(name, 100.0)
        host.send(config_message(scenario, 300.0, 10, P.Mode.RIG, info, valve=coeffs))
        acked = host.seq - 1
        host.run_until(lambda f, n=acked: f.type == P.Type.ACK and f.message.acked_seq == n, 0.5)
        assert host.frames[-1][1].message.status == status, name
    host.run_until(lambda f: False, 0.1)
    assert b.plant.valve(b.valve_pins()[0] * PWM_MAX) == 0.0
