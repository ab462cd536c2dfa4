"""`python -m pamjax.validate` end to end against the emulator, through pyserial and a pty.

The emulators run 3x faster than real time and the host scenario is cut to a 1 s horizon, so
each run takes a fraction of a second. All emulator processes start together (module fixture),
since most of their start-up is importing JAX. Nothing here waits on a fixed sleep: signals are
sent when the CSV or the emulator's log shows the moment they are meant for, so the tests hold on
a loaded machine (one test loads it on purpose).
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
from pamjax.hardware import _protocol as P
from pamjax.hardware._log import RUN_FILES
from pamjax.model._scenario import MUSCLE_FIELDS

from helpers import busy_processes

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
    "nan": ["--nan-at", str(FAULT_AT)],
    "stall2": ["--stall-at", str(FAULT_AT)],  # for the second Ctrl-C during the VENT
    "paper-rig": ["--rig", "paper-rig"],
    # A rig whose muscle is not the one the host's scenario (and controller) assumes.
    "muscle": ["--set", "K0=52", "--set", "B1=7.6", "--set", "F1=186"],
}


@pytest.fixture(scope="module")
def emulators(tmp_path_factory):
    logs = tmp_path_factory.mktemp("emulator-logs")
    procs, ports = {}, {}

    def start(name):
        log = logs / f"{name}.jsonl"
        cmd = [sys.executable, "-m", "pamjax.hardware.emulator", "--time-scale", SCALE]
        # A generous watchdog: a loaded CI machine may pause the host for several fast periods.
        # The 3-period watchdog itself is tested on the rig model and in the C firmware tests.
        cmd += ["--watchdog-periods", "40", "--log", str(log)]
        proc = subprocess.Popen(cmd + EMULATORS[name], stdout=subprocess.PIPE, text=True)
        procs[name] = (proc, log)

    def port(name):
        proc, log = procs[name]
        line = proc.stdout.readline()
        assert line.startswith("PORT "), f"emulator {name} printed {line!r}"
        ports[name] = (line.split()[1], log)

    # The first one alone: it compiles the emulator's program into the suite's compilation cache
    # (tests/conftest.py) before it opens its port; the others, started then, read it from there.
    first, *rest = EMULATORS
    start(first)
    port(first)
    for name in rest:
        start(name)
    for name in rest:
        port(name)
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
    assert (
        report["link"]["lost_samples"] == 0
        and report["versions"]["protocol_rig"] == P.PROTOCOL_VERSION
    )
    assert report["timing"]["rig_sample_interval"]["mean_ms"] == pytest.approx(35.0)
    assert "Total error (rad)" in (tmp_path / "report.md").read_text()
    assert _received(log)[-1] == "VENT"


def _replay(k, scenario, start, pressure):
    """Samples 0..n of the plant (eq 19) from `start`, driven by `pressure[i]` from i to i + 1."""
    state = pamjax.State(np.float64(start[0]), np.float64(start[1]))
    angles = [start[0]]
    for u in pressure:
        state = pamjax.euler_step(state, u, k, scenario)
        angles.append(float(state.x1))
    return np.array(angles)


def test_host_in_the_loop_two_targets_two_repeats(emulators, tmp_path):
    port, _ = emulators["ideal"]
    code = _validate(port, tmp_path, "--mode", "host", "--xd", "0.698", "1.047", "--repeats", "2")
    assert code == 0
    report = json.loads((tmp_path / "validate.json").read_text())
    assert len(report["runs"]) == 4 and [row["repeats"] for row in report["summary"]] == [2, 2]
    runs = {}
    for r in _rows(tmp_path):
        runs.setdefault((float(r["xd_rad"]), int(r["repeat"])), []).append(r)
    late = {key: sum(bool(int(r["flags"]) & 0x04) for r in rows) for key, rows in runs.items()}
    assert sum(late.values()) == report["timing"]["host_late_samples"]
    # In host mode SAMPLE i reports the pressure the rig held up to sample i (the host's answer
    # to sample i - 1, or an older one when that answer came late: flag 0x04). So on a loaded
    # machine too, the logged angles are the plant driven by the logged pressures, shifted by one.
    # Each run starts where the last one left the joint: SAMPLE 0's reading is its start.
    for run in report["runs"]:
        rows = runs[(run["xd"], run["repeat"])]
        start = (float(rows[0]["angle_rad"]), float(rows[0]["velocity_rad_s"]))
        assert (run["start"]["angle_rad"], run["start"]["velocity_rad_s"]) == start
        pressure = np.array([float(r["pressure_kpa"]) for r in rows])
        angle = np.array([float(r["angle_rad"]) for r in rows])
        scenario = pamjax.paper_scenario().replace(horizon=1.0, xd=run["xd"])
        np.testing.assert_allclose(angle, _replay(300.0, scenario, start, pressure[1:]), atol=1e-5)
        # Runs where no answer was late are the simulation from that start, to float32.
        if late[(run["xd"], run["repeat"])] == 0:
            assert run["rig"]["total_error_rad"] == pytest.approx(
                run["simulation"]["total_error_rad"], rel=1e-4
            )


def test_multi_step_runs_on_a_rig_with_friction(emulators, tmp_path, capsys):
    # The README's first command against the paper-rig emulator: its Coulomb friction stops the
    # joint short of 0 after the first step (the spring's pull near 0 is below the friction), so
    # the second step starts from there, and its simulation does too; validate says it started
    # off the scenario's start, with the prediction from there beside it.
    port, _ = emulators["paper-rig"]
    code = validate.main(
        ["--port", port, "--spring-k", "300", "--xd", "0.698", "1.047", "--out", str(tmp_path)]
    )
    report = json.loads((tmp_path / "validate.json").read_text())
    assert code == 0, report["reason"]
    first, second = report["runs"]
    assert abs(first["start"]["angle_rad"]) < 0.01 and second["start"]["angle_rad"] > 0.02
    rows = [r for r in _rows(tmp_path) if r["step"] == "1"]
    assert float(rows[0]["angle_rad"]) == second["start"]["angle_rad"]
    scenario = pamjax.paper_scenario().replace(xd=1.047)
    nominal = pamjax.simulate(300.0, scenario)
    start = second["start"]
    from_start = scenario.replace(x1_0=start["angle_rad"], x2_0=start["velocity_rad_s"])
    from_start = pamjax.simulate(300.0, from_start)
    assert second["simulation"] == pytest.approx(from_start.metrics)
    assert second["simulation"]["total_error_rad"] < nominal.metrics["total_error_rad"]
    assert not first["off_start"] and second["off_start"]
    row = report["summary"][1]
    assert [r["off_start_runs"] for r in report["summary"]] == [0, 1]
    assert row["simulation_from_x1_0"] == pytest.approx(nominal.metrics)
    text = (tmp_path / "report.md").read_text()
    assert "Start angle" in text and "started away from the scenario's start x1_0 = 0" in text
    (warning,) = [line for line in capsys.readouterr().err.splitlines() if "x1_0" in line]
    assert warning.startswith("validate: warning: 1 of 1 run(s) at xd = 1.047 rad started away")


def test_non_ideal_rig_shows_a_gap(emulators, tmp_path):
    port, _ = emulators["nonideal"]
    assert _validate(port, tmp_path) == 0
    report = json.loads((tmp_path / "validate.json").read_text())
    rig, sim = report["runs"][0]["rig"], report["runs"][0]["simulation"]
    assert rig["total_error_rad"] > 1.05 * sim["total_error_rad"]
    assert rig["delay_time_s"] > sim["delay_time_s"]  # dead time and lag slow the rise


@pytest.mark.parametrize("fault", ["drop", "corrupt", "stall", "disconnect", "sensor", "nan"])
def test_each_fault_aborts_vents_and_keeps_the_log(emulators, tmp_path, fault, capsys):
    port, log = emulators[fault]
    assert _validate(port, tmp_path, "--sample-timeout", "0.5") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "aborted" in err
    report = json.loads((tmp_path / "validate.json").read_text())
    # Every sample before the fault is in the CSV, in order, none missing, every value finite.
    rows = _rows(tmp_path)
    assert [int(r["index"]) for r in rows] == list(range(FAULT_AT)), report["reason"]
    assert all(np.isfinite(float(v)) for r in rows for v in r.values())
    assert report["status"] == "aborted" and report["vent"]["attempted"]
    # The aborted run has its own report, which says why, and the partial run is not scored.
    assert "**aborted**" in (tmp_path / "report.md").read_text()
    (run,) = report["runs"]
    assert run["samples"] == FAULT_AT and not run["complete"] and run["rig"] is None
    assert run["note"].startswith(f"incomplete: {FAULT_AT} of ")
    if fault == "disconnect":
        assert "lost" in report["reason"]  # nothing left to send VENT to
    else:
        assert report["vent"]["sent"]
        assert any(r.startswith("VENT") for r in _received(log))
    assert "WATCHDOG" not in report["reason"]
    expected = {"drop": "lost sample", "corrupt": "lost sample", "stall": "stopped sending",
                "sensor": "SENSOR", "nan": "non-finite angle in SAMPLE"}  # fmt: skip
    if fault in expected:
        assert expected[fault] in report["reason"]


def _lines(path) -> int:
    try:
        return len(path.read_text().splitlines())
    except FileNotFoundError:
        return 0


def _when(condition, timeout=60.0):
    """Wait (polling) until `condition()` holds; fails the test after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.002)


def _ctrl_c_after(csv_path, rows: int) -> threading.Thread:
    """A thread that sends this process SIGINT once `csv_path` has more than `rows` lines."""

    def interrupt():
        _when(lambda: _lines(csv_path) > rows)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=interrupt)
    thread.start()
    return thread


def test_ctrl_c_vents_and_keeps_partial_log(emulators, tmp_path):
    port, log = emulators["ideal"]
    thread = _ctrl_c_after(tmp_path / "rig.csv", 6)
    code = validate.main(
        ["--port", port, "--spring-k", "300", "--out", str(tmp_path), "--set", "horizon=20"]
    )
    thread.join()
    assert code == 1
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["reason"].startswith("interrupted (Ctrl-C); stopped in step 0, repeat 0")
    assert report["vent"]["acknowledged"] and report["signals"] == ["Ctrl-C"]
    indices = [int(r["index"]) for r in _rows(tmp_path)]
    assert len(indices) >= 5 and indices == list(range(len(indices)))
    assert f"after {len(indices)} of 572 samples" in report["reason"]
    assert _received(log)[-1] == "VENT"


def _validate_process(port, out, *extra):
    cmd = [sys.executable, "-m", "pamjax.validate", "--port", port, "--spring-k", "300"]
    cmd += ["--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_are_handled_like_ctrl_c(emulators, tmp_path, signum):
    port, log = emulators["ideal"]
    proc = _validate_process(port, tmp_path, "--set", "horizon=20")
    _when(lambda: _lines(tmp_path / "rig.csv") > 6)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and err.count("\n") == 1 and "Traceback" not in err
    name = signal.Signals(signum).name
    assert f"run aborted: interrupted ({name})" in err
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["reason"].startswith(f"interrupted ({name})") and report["signals"] == [name]
    assert report["vent"]["acknowledged"] and _received(log)[-1] == "VENT"
    indices = [int(r["index"]) for r in _rows(tmp_path)]
    assert len(indices) >= 6 and indices == list(range(len(indices)))
    assert "**aborted**" in (tmp_path / "report.md").read_text()


def test_a_second_ctrl_c_during_the_vent_is_held_until_the_files_are_written(emulators, tmp_path):
    # The stalled rig never ACKs the VENT, so the host waits for it; the second Ctrl-C arrives
    # then (the emulator's log shows the VENT arrived), and the shutdown still completes.
    port, log = emulators["stall2"]
    proc = _validate_process(port, tmp_path, "--sample-timeout", "30", *HOST)
    _when(lambda: _lines(tmp_path / "rig.csv") > FAULT_AT)
    proc.send_signal(signal.SIGINT)
    _when(lambda: "VENT (while stalled)" in _received(log))
    assert proc.poll() is None, "validate finished before the second Ctrl-C"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert "run aborted: interrupted (Ctrl-C)" in err and "then Ctrl-C during the shutdown" in err
    assert "before the run started" not in err
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["vent"]["sent"] and not report["vent"]["acknowledged"]
    assert [int(r["index"]) for r in _rows(tmp_path)] == list(range(FAULT_AT))
    for name in ("report.md", "rig_vs_sim.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_a_second_signal_during_the_vent_deterministic(emulators, tmp_path, monkeypatch, capsys):
    # The same, in process, with the second signal raised inside the VENT itself.
    from pamjax.hardware._experiment import Experiment

    vent = Experiment.vent

    def vent_interrupted(self):
        os.kill(os.getpid(), signal.SIGTERM)
        vent(self)

    monkeypatch.setattr(Experiment, "vent", vent_interrupted)
    port, log = emulators["ideal"]
    thread = _ctrl_c_after(tmp_path / "rig.csv", 3)
    code = _validate(port, tmp_path, "--set", "horizon=20")
    thread.join()
    err = capsys.readouterr().err
    assert code == 1 and "interrupted (Ctrl-C)" in err and "then SIGTERM during the shutdown" in err
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["signals"] == ["Ctrl-C", "SIGTERM"] and report["vent"]["acknowledged"]
    assert _received(log)[-1] == "VENT"


def test_runs_under_cpu_load_lose_no_sample(emulators, tmp_path):
    # Three busy processes on top of the emulators (CI has two cores): the host reads late and
    # gets ACKs and SAMPLEs in bursts; no sample may be lost for that.
    with busy_processes(3):
        port, _ = emulators["ideal"]
        code = _validate(port, tmp_path, "--xd", "0.698", "1.047", "--repeats", "2")
    report = json.loads((tmp_path / "validate.json").read_text())
    assert code == 0, report["reason"]
    assert report["link"]["lost_samples"] == 0 and len(report["runs"]) == 4
    assert all(run["complete"] and run["samples"] == 30 for run in report["runs"])


def _bad(capsys, argv):
    code = validate.main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.fixture
def in_process_emulator():
    """The emulator's own serve loop on a pty, in a thread (for handshake-only tests: no JAX
    start-up cost). Yields a function (rig options, not_a_rig) -> port path."""
    from pamjax.hardware.emulator import _server
    from pamjax.hardware.emulator._firmware import EmulatedRig
    from pamjax.hardware.emulator._physics import IDEAL

    started = []

    def start(not_a_rig=False, **options):
        rig = EmulatedRig(pamjax.paper_scenario(), IDEAL, **options)
        master, slave, path = _server.open_pty()
        rng = np.random.default_rng(1)
        args = (rig, master, 0.035, rng, 0, not_a_rig)
        thread = threading.Thread(target=_server.serve, args=args, daemon=True)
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
    port = in_process_emulator(protocol_version=9)
    err = _bad(capsys, ["--port", port, "--spring-k", "300", "--out", str(tmp_path)])
    assert "version mismatch" in err and "v9" in err


@pytest.mark.parametrize(
    "k, words",
    [
        # past the forward-Euler bound the simulated angle runs off to 1e27 rad: no simulation
        ("1e6", "is not finite"),
        # bounded, but it swings to -0.71 rad, past the rig's lower limit (-0.2 rad)
        ("3.04e4", "outside the rig's range"),
    ],
)
def test_a_simulation_the_rig_cannot_follow_is_bad_input(
    in_process_emulator, tmp_path, capsys, k, words
):
    port = in_process_emulator()
    err = _bad(capsys, ["--port", port, "--spring-k", k, "--out", str(tmp_path), *HOST])
    assert words in err and not list(tmp_path.iterdir())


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


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--spring-k", "-3"], "--spring-k"),
        (["--spring-k", "inf"], "--spring-k"),
        (["--spring-k", "1e200"], "not finite"),  # far past the forward-Euler bound
        (["--xd", "0"], "xd = 0 rad"),
        (["--xd", "0.5", "-1"], "xd = -1 rad"),
        (["--xd", "nan"], "--xd"),
        (["--set", "xd=0"], "xd = 0 rad"),
        # past the rollout budget (pamjax._limits) before validate's own samples budget
        (["--set", "horizon=1e7"], "2.86e+08 Euler steps per rollout; the limit is 1e+07"),
        (["--set", "T=1e-9"], "Euler steps per rollout; the limit is 1e+07"),
        (["--set", "horizon=1e300", "--set", "T=1e-300"], "inf Euler steps per rollout"),
        (["--set", "horizon=1e5"], "the limit is 2e+06 samples"),
        (["--repeats", "100000000000"], "x 100000000000 run(s)"),
        (["--repeats", "0"], "--repeats"),
        (["--max-lost", "-1"], "--max-lost"),
        (["--max-samples", "0"], "--max-samples"),
        (["--load-kg", "-1"], "--load-kg"),
        (["--baud", "0"], "--baud"),
        (["--sample-timeout", "nan"], "--sample-timeout"),
        (["--set", "u_max=-5"], "u_max"),
    ],
)
def test_bad_values(tmp_path, capsys, args, needle):
    argv = ["--port", "/dev/ttyDOESNOTEXIST", "--spring-k", "300", "--out", str(tmp_path), *args]
    assert needle in _bad(capsys, argv)
    assert not (tmp_path / "rig.csv").exists()


def test_unusable_out(tmp_path, capsys):
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert "cannot write" in _bad(
        capsys, ["--port", "x", "--spring-k", "300", "--out", str(blocked / "d")]
    )
    _bad(capsys, ["--spring-k", "300", "--out", str(tmp_path)])  # no --port


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_a_used_out_is_refused(tmp_path, capsys, overwrite):
    argv = ["--port", "/dev/ttyDOESNOTEXIST", "--spring-k", "300", "--out", str(tmp_path)]
    (tmp_path / "notes.txt").write_text("mine")  # not a run's file: no reason to refuse
    assert "not found" in _bad(capsys, argv + overwrite)
    (tmp_path / "report.md").write_text("an earlier run")
    if overwrite:  # checked, refused later for the port; nothing deleted before the rig answers
        assert "not found" in _bad(capsys, argv + overwrite)
        assert (tmp_path / "report.md").read_text() == "an earlier run"
    else:
        err = _bad(capsys, argv)
        assert str(tmp_path) in err and "report.md" in err and "--overwrite" in err
    # A directory named like a run's file is never deleted: a clean refusal either way.
    (tmp_path / "rig.csv").mkdir()
    err = _bad(capsys, argv + overwrite)
    assert "rig.csv" in err and "directory" in err and (tmp_path / "rig.csv").is_dir()
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_overwrite_leaves_only_the_new_run(emulators, tmp_path, capsys):
    port, _ = emulators["ideal"]
    for name in RUN_FILES:
        (tmp_path / name).write_text("an earlier run")
    # The new run aborts before its first sample (a rest timeout): it writes no plot, and the
    # old plot must not be left beside its report.
    code = _validate(port, tmp_path, "--overwrite", "--rest-timeout", "0.001")
    assert code == 1 and "did not come to rest" in capsys.readouterr().err
    files = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert files == ["report.md", "rig.csv", "validate.json"]
    report = json.loads((tmp_path / "validate.json").read_text())
    assert report["status"] == "aborted" and "did not come to rest" in report["reason"]
    assert "did not come to rest" in (tmp_path / "report.md").read_text()
    assert _rows(tmp_path) == [] and report["runs"] == []
    # Then a good run over the aborted one.
    assert _validate(port, tmp_path, "--overwrite") == 0
    assert json.loads((tmp_path / "validate.json").read_text())["status"] == "ok"
    assert len(_rows(tmp_path)) == 30 and (tmp_path / "rig_vs_sim.png").stat().st_size > 0


def test_identify_recovers_the_emulated_muscle(emulators, tmp_path, capsys):
    port, _ = emulators["muscle"]
    assert _validate(port, tmp_path, "--xd", "0.698", "1.047") == 0
    capsys.readouterr()
    log = str(tmp_path / "rig.csv")
    assert pamjax.cli.main(["identify", log, *HOST, "--json"]) == 0  # k from validate.json
    params = json.loads(capsys.readouterr().out)["params"]
    truth = dict(pamjax.paper_scenario().to_dict(), K0=52.0, B1=7.6, F1=186.0)
    # Stated bound: 0.1 % on every muscle coefficient (the SAMPLEs carry float32 angle and
    # velocity); the rig's effects, fitted too, are 0 on this ideal rig: within 3 standard errors
    # where identified, else on their bound or fixed at the prior (0).
    for name, p in params.items():
        if name in MUSCLE_FIELDS:
            assert p["fitted"] == pytest.approx(truth[name], rel=1e-3), name
        elif p["status"] == "identified":
            assert abs(p["fitted"]) <= 3 * p["std"], (name, p)
        else:
            assert p["fitted"] == pytest.approx(0.0, abs=1e-6), (name, p)
