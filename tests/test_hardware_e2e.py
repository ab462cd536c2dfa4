"""`python -m pamjax.validate` end to end against the emulator, through pyserial and a pty.

The emulators run 3x faster than real time and the host scenario is cut to a 1 s horizon, so
each run takes a fraction of a second. All emulator processes start together (module fixture),
since most of their start-up is importing JAX.
"""

import csv
import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import serial

import pamjax
import pamjax.cli
from pamjax import validate

SCALE = "3"
HOST = ["--set", "horizon=1.0"]
FAULT_AT = 10
EMULATORS = {
    "ideal": ["--garbage", "40"],
    "nonideal": [
        "--dead-time",
        "0.07",
        "--lag",
        "0.05",
        "--friction",
        "2",
        "--noise-angle",
        "0.002",
    ],
    "drop": ["--drop-at", str(FAULT_AT)],
    "corrupt": ["--corrupt-at", str(FAULT_AT)],
    "stall": ["--stall-at", str(FAULT_AT)],
    "disconnect": ["--disconnect-at", str(FAULT_AT)],
    "sensor": ["--sensor-fail-at", str(FAULT_AT)],
    # A rig whose muscle is not the one the host's scenario (and controller) assumes.
    "muscle": ["--set", "K0=52", "--set", "B1=7.6", "--set", "F1=186"],
}


@pytest.fixture(scope="module")
def emulators(tmp_path_factory):
    logs = tmp_path_factory.mktemp("emulator-logs")
    procs = {}
    for name, flags in EMULATORS.items():
        log = logs / f"{name}.jsonl"
        cmd = [sys.executable, "-m", "pamjax.hardware.emulator", "--time-scale", SCALE]
        # A generous watchdog: a loaded CI machine may pause the host for several fast periods.
        # The 3-period watchdog itself is tested on the rig model and in the C firmware tests.
        cmd += ["--watchdog-periods", "40", "--log", str(log)]
        procs[name] = (subprocess.Popen(cmd + flags, stdout=subprocess.PIPE, text=True), log)
    ports = {}
    for name, (proc, log) in procs.items():
        line = proc.stdout.readline()
        assert line.startswith("PORT "), f"emulator {name} printed {line!r}"
        ports[name] = (line.split()[1], log)
    yield ports
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc, _ in procs.values():
        proc.wait(timeout=10)
        proc.stdout.close()


def _validate(port, out, *extra):
    return validate.main(["--port", port, "--spring-k", "300", "--out", str(out), *HOST, *extra])


def _rows(out):
    with open(out / "rig.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _received(log):
    return [json.loads(line)["received"] for line in log.read_text().splitlines()]


def _sim(k=300.0, xd=None):
    s = pamjax.paper_scenario().replace(horizon=1.0)
    return pamjax.simulate(k, s if xd is None else s.replace(xd=xd))


def test_ideal_rig_matches_simulation_despite_garbage(emulators, tmp_path):
    port, log = emulators["ideal"]
    assert _validate(port, tmp_path) == 0
    for name in ("rig.csv", "validate.json", "report.md", "rig_vs_sim.png"):
        assert (tmp_path / name).stat().st_size > 0
    report = json.loads((tmp_path / "validate.json").read_text())
    sim = _sim()
    rows = _rows(tmp_path)
    assert [int(r["index"]) for r in rows] == list(range(len(sim.trajectory.t)))
    angle = np.array([float(r["angle_rad"]) for r in rows])
    # The ideal emulator is the simulation; only the float32 SAMPLE encoding separates them.
    np.testing.assert_allclose(angle, sim.trajectory.angle, atol=1e-6)
    rig = report["runs"][0]["rig"]
    assert rig["total_error_rad"] == pytest.approx(sim.metrics["total_error_rad"], rel=1e-5)
    assert report["status"] == "ok" and report["link"]["garbage_bytes"] > 0
    assert report["link"]["lost_samples"] == 0 and report["versions"]["protocol_rig"] == 1
    assert report["timing"]["rig_sample_interval"]["mean_ms"] == pytest.approx(35.0)
    assert "Total error (rad)" in (tmp_path / "report.md").read_text()
    assert _received(log)[-1] == "VENT"


def test_host_in_the_loop_two_targets_two_repeats(emulators, tmp_path):
    port, _ = emulators["ideal"]
    code = _validate(port, tmp_path, "--mode", "host", "--xd", "0.698", "1.047", "--repeats", "2")
    assert code == 0
    report = json.loads((tmp_path / "validate.json").read_text())
    assert len(report["runs"]) == 4 and [row["repeats"] for row in report["summary"]] == [2, 2]
    late = {}
    for r in _rows(tmp_path):
        key = (float(r["xd_rad"]), int(r["repeat"]))
        late[key] = late.get(key, 0) + bool(int(r["flags"]) & 0x04)
    assert sum(late.values()) == report["timing"]["host_late_samples"]
    # A PRESSURE that misses its period (a loaded machine) is flagged and the rig holds the last
    # one; runs where none was late are the simulation, to float32 rounding of the state.
    on_time = [run for run in report["runs"] if late[(run["xd"], run["repeat"])] == 0]
    assert on_time, "every host-in-the-loop run had late samples"
    for run in on_time:
        sim = _sim(xd=run["xd"])
        assert run["rig"]["total_error_rad"] == pytest.approx(
            sim.metrics["total_error_rad"], rel=1e-4
        )


def test_non_ideal_rig_shows_a_gap(emulators, tmp_path):
    port, _ = emulators["nonideal"]
    assert _validate(port, tmp_path) == 0
    report = json.loads((tmp_path / "validate.json").read_text())
    rig, sim = report["runs"][0]["rig"], report["runs"][0]["simulation"]
    assert rig["total_error_rad"] > 1.05 * sim["total_error_rad"]
    assert rig["delay_time_s"] > sim["delay_time_s"]  # dead time and lag slow the rise


@pytest.mark.parametrize("fault", ["drop", "corrupt", "stall", "disconnect", "sensor"])
def test_each_fault_aborts_vents_and_keeps_the_log(emulators, tmp_path, fault, capsys):
    port, log = emulators[fault]
    assert _validate(port, tmp_path, "--sample-timeout", "0.5") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "aborted" in err
    report = json.loads((tmp_path / "validate.json").read_text())
    # Every sample before the fault is in the CSV, in order, none missing.
    assert [int(r["index"]) for r in _rows(tmp_path)] == list(range(FAULT_AT)), report["reason"]
    assert report["status"] == "aborted" and report["vent"]["attempted"]
    if fault == "disconnect":
        assert "lost" in report["reason"]  # nothing left to send VENT to
    else:
        assert report["vent"]["sent"]
        assert any(r.startswith("VENT") for r in _received(log))
    assert "WATCHDOG" not in report["reason"]
    expected = {"drop": "lost sample", "corrupt": "lost sample", "stall": "stopped sending",
                "sensor": "SENSOR"}  # fmt: skip
    if fault in expected:
        assert expected[fault] in report["reason"]


def test_ctrl_c_vents_and_keeps_partial_log(emulators, tmp_path):
    port, log = emulators["ideal"]

    def interrupt():
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            path = tmp_path / "rig.csv"
            if path.exists() and len(path.read_text().splitlines()) > 6:
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.002)

    thread = threading.Thread(target=interrupt)
    thread.start()
    code = validate.main(
        ["--port", port, "--spring-k", "300", "--out", str(tmp_path), "--set", "horizon=3"]
    )
    thread.join()
    assert code == 1
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["reason"] == "interrupted (Ctrl-C)" and report["vent"]["acknowledged"]
    indices = [int(r["index"]) for r in _rows(tmp_path)]
    assert len(indices) >= 5 and indices == list(range(len(indices)))
    assert _received(log)[-1] == "VENT"


def _bad(capsys, argv):
    code = validate.main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.fixture
def in_process_emulator():
    """The emulator's own serve loop on a pty, in a thread (for handshake-only tests: no JAX
    start-up cost). Yields a function (rig options, not_a_rig) -> port path."""
    from pamjax.hardware import emulator
    from pamjax.hardware._rig import EmulatedRig
    from pamjax.hardware._rigmodel import IDEAL

    started = []

    def start(not_a_rig=False, **options):
        rig = EmulatedRig(pamjax.paper_scenario(), IDEAL, **options)
        master, slave, path = emulator._open_pty()
        rng = np.random.default_rng(1)
        args = (rig, master, 0.035, rng, 0, not_a_rig)
        thread = threading.Thread(target=emulator.serve, args=args, daemon=True)
        thread.start()
        started.append((rig, thread, master, slave))
        return path

    yield start
    for rig, thread, master, slave in started:
        rig.disconnected = True
        thread.join(timeout=5)
        os.close(master)
        os.close(slave)


def test_version_mismatch_is_bad_input(in_process_emulator, tmp_path, capsys):
    port = in_process_emulator(protocol_version=2)
    err = _bad(capsys, ["--port", port, "--spring-k", "300", "--out", str(tmp_path)])
    assert "version mismatch" in err and "v2" in err


def test_a_line_of_garbage_is_not_a_rig(in_process_emulator, tmp_path, capsys):
    port = in_process_emulator(not_a_rig=True)
    argv = [
        "--port",
        port,
        "--spring-k",
        "300",
        "--out",
        str(tmp_path),
        "--handshake-timeout",
        "0.6",
    ]
    assert "no pamjax rig answered" in _bad(capsys, argv)


def test_missing_port(tmp_path, capsys):
    err = _bad(
        capsys, ["--port", "/dev/ttyDOESNOTEXIST", "--spring-k", "300", "--out", str(tmp_path)]
    )
    assert "not found" in err


@pytest.mark.parametrize("kind", ["directory", "regular file"])
def test_unusable_path(tmp_path, capsys, kind):
    path = tmp_path / "port"
    path.mkdir() if kind == "directory" else path.write_text("not a tty")
    err = _bad(capsys, ["--port", str(path), "--spring-k", "300", "--out", str(tmp_path / "out")])
    assert str(path) in err


def test_permission_denied_mentions_dialout(tmp_path, capsys, monkeypatch):
    # Tests may run as root, where chmod cannot forbid; inject the error pyserial raises instead.
    def denied(url, **kw):
        raise serial.SerialException(
            errno.EACCES, f"could not open port {url}: [Errno 13] Permission denied"
        )

    monkeypatch.setattr(serial, "serial_for_url", denied)
    err = _bad(capsys, ["--port", "/dev/ttyUSB0", "--spring-k", "300", "--out", str(tmp_path)])
    assert "permission denied" in err and "dialout" in err


def test_busy_port(emulators, tmp_path, capsys):
    port = emulators["ideal"][0]
    holder = serial.serial_for_url(port, exclusive=True)
    try:
        err = _bad(capsys, ["--port", port, "--spring-k", "300", "--out", str(tmp_path)])
    finally:
        holder.close()
    assert "busy" in err


def test_bad_values(tmp_path, capsys):
    _bad(capsys, ["--port", "/dev/null", "--spring-k", "-3", "--out", str(tmp_path)])
    _bad(capsys, ["--spring-k", "300", "--out", str(tmp_path)])
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert "cannot write" in _bad(
        capsys, ["--port", "x", "--spring-k", "300", "--out", str(blocked / "d")]
    )


def test_identify_recovers_the_emulated_muscle(emulators, tmp_path, capsys):
    port, _ = emulators["muscle"]
    assert _validate(port, tmp_path, "--xd", "0.698", "1.047") == 0
    capsys.readouterr()
    log = str(tmp_path / "rig.csv")
    assert pamjax.cli.main(["identify", log, *HOST, "--json"]) == 0  # k from validate.json
    fitted = {n: p["fitted"] for n, p in json.loads(capsys.readouterr().out)["params"].items()}
    truth = dict(pamjax.paper_scenario().to_dict(), K0=52.0, B1=7.6, F1=186.0)
    # Stated bound: 0.1 % on every coefficient (the SAMPLEs carry float32 angle and velocity).
    for name, value in fitted.items():
        assert value == pytest.approx(truth[name], rel=1e-3), name
