"""Bring-up and valve calibration against the emulator (in process, on a pty): nothing armed, the
image named, the IMU at rest, the PWM at 0 kPa, a bench fit loaded and read back."""

import json
import os
import threading

import numpy as np
import pytest

import pamjax
from pamjax.cli import _bringup, _valve
from pamjax.hardware import _valve as V
from pamjax.hardware.emulator import _server as emulator
from pamjax.hardware.emulator._firmware import EmulatedRig
from pamjax.hardware.emulator._physics import RIG_PRESETS


@pytest.fixture(scope="module")
def rig():
    """The paper-rig emulator (noise, quantisation) served in a thread; yields (rig, port)."""
    rig = EmulatedRig(pamjax.paper_scenario(), RIG_PRESETS["paper-rig"])
    rig.warm_up()
    master, slave, path = emulator.open_pty()
    args = (rig, master, 0.035, np.random.default_rng(1), 0, False)
    thread = threading.Thread(target=emulator.serve, args=args, daemon=True)
    thread.start()
    yield rig, path
    rig.disconnected = True
    thread.join(timeout=5)
    os.close(master)
    os.close(slave)


def _json(capsys, main, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_bringup_names_the_image_and_reads_the_imu_without_arming(rig, capsys):
    emulated, port = rig
    r = _json(capsys, _bringup.main, ["--port", port, "--samples", "30", "--json"])
    assert (r["board"], r["sensor"], r["protocol"]) == ("emulator", "simulated", 2)
    assert r["armed"] is False and emulated.state == 0 and emulated.vented
    assert "ARM" not in emulated.received and "CONFIG" not in emulated.received
    imu, noise = r["imu_at_rest"], RIG_PRESETS["paper-rig"].noise_angle
    assert imu["samples"] == 30 and abs(imu["angle_rad"]) < 4 * noise
    assert 0.5 * noise < imu["angle_noise_rad"] < 2 * noise  # the preset's noise, quantised
    assert r["pwm_at_zero_now"] == 0.0 and r["valve_map"]["wiring"] == "normal"


def test_bringup_shows_the_papers_map_as_an_inverted_circuit(rig, capsys):
    _, port = rig
    argv = ["--port", port, "--samples", "5", "--valve-map", "paper", "--set", "u_max=100"]
    vm = _json(capsys, _bringup.main, [*argv, "--json"])["valve_map"]
    assert (vm["pwm_at_zero"], vm["pwm_at_u_max"], vm["wiring"]) == (789, 512, "inverted")


def test_a_map_the_rig_would_refuse_is_bad_input(rig, capsys):
    _, port = rig
    assert _bringup.main(["--port", port, "--valve-map", "paper"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not monotonic over [0, 200]" in err


def test_a_bench_fit_is_loaded_and_read_back(rig, tmp_path, capsys):
    emulated, port = rig
    rng = np.random.default_rng(3)
    pwm = np.arange(0, 1001, 50)
    pressure = 200 * (pwm / 1000) ** 1.1 + rng.normal(0, 0.5, pwm.size)  # a bench's gauge
    bench = tmp_path / "bench.csv"
    rows = "".join(f"{a},{max(b, 0.0):.2f}\n" for a, b in zip(pwm, pressure, strict=True))
    bench.write_text("pwm,pressure_kpa\n" + rows)
    out = tmp_path / "valve.json"
    fit = _json(
        capsys, _valve.main, ["fit", str(bench), "--u-max", "190", "--out", str(out), "--json"]
    )
    assert fit["rms_counts"] < 5 and json.loads(out.read_text())["coeffs"] == fit["coeffs"]
    argv = ["load", "--port", port, "--map", str(out), "--set", "u_max=190"]
    assert _valve.main(argv) == 0
    zero = V.valve_pwm(fit["coeffs"], 0.0)
    assert f"PWM {zero} at 0 kPa" in capsys.readouterr().out
    assert emulated.valve == tuple(fit["coeffs"]) and emulated.state == 0  # loaded, not armed


@pytest.mark.parametrize(
    "text, words",
    [("pwm,pressure_kpa\n1,2\n", "at least 5"), ("a,b\n1,2\n", "columns pwm and pressure_kpa"),
     ("pwm,pressure_kpa\n" + "".join(f"{i},5\n" for i in range(9)), "never changed"),
     ("pwm,pressure_kpa\nx,1\n", "not a CSV of numbers")],
)  # fmt: skip
def test_bad_bench_files_are_one_line_exit_2(tmp_path, capsys, text, words):
    bench = tmp_path / "bench.csv"
    bench.write_text(text)
    argv = ["fit", str(bench), "--u-max", "100", "--out", str(tmp_path / "m.json")]
    assert _valve.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
