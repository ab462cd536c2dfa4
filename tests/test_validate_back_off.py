"""`validate --back-off`: a run the rig stops at its angle or velocity limit is recorded again to
a lower target, and `pamjax identify` fits the complete runs of such a log.

The rig here is the ideal emulator with a muscle stronger than the host's scenario (F1 = 400
against the paper's 200): the controller's steps overshoot, so the step to 2.5 rad drives the
joint past the rig's angle range (FAULT ANGLE_LIMIT after about 18 samples), while 0.5 rad and the
back-off's 1.5 rad (half-way from 0.5) stay inside every limit. Rig mode, 5x real time, a 1 s
horizon: each run takes a fraction of a second. The back-off loop itself is also driven by a
stand-in experiment (no rig) for what a real rig rarely shows: every back-off faulting again, a
fault that is not a limit, repeats.
"""

import csv
import json
import signal
import subprocess
import sys

import numpy as np
import pytest

import pamjax
import pamjax.cli
from pamjax import validate
from pamjax._errors import RunFailed
from pamjax.hardware import _protocol as P
from pamjax.hardware._back_off import MAX_BACK_OFFS, lower_target, run_steps
from pamjax.hardware._experiment import RigFault

from helpers import Terminal

STRONG = ["--set", "F1=400"]
EMULATORS = {"strong": STRONG, "strong-sensor": [*STRONG, "--sensor-fail-at", "55"]}
ARGS = ["--spring-k", "300", "--set", "horizon=1.0", "--xd", "0.5", "2.5"]


@pytest.fixture(scope="module")
def emulators():
    procs = {}
    for name, flags in EMULATORS.items():
        cmd = [sys.executable, "-m", "pamjax.hardware.emulator", "--time-scale", "5"]
        cmd += ["--watchdog-periods", "200", *flags]
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    ports = {}
    for name, proc in procs.items():
        line = proc.stdout.readline()
        assert line.startswith("PORT "), f"emulator {name} printed {line!r}"
        ports[name] = line.split()[1]
    yield ports
    for proc in procs.values():
        proc.send_signal(signal.SIGTERM)
    for proc in procs.values():
        proc.wait(timeout=10)
        proc.stdout.close()


def _validate(port, out, capsys, *extra):
    code = validate.main(["--port", port, *ARGS, "--out", str(out), *extra])
    err = capsys.readouterr().err
    report = json.loads((out / "validate.json").read_text())
    with open(out / "rig.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return code, err, report, rows


def _run_rows(rows, step):
    return [r for r in rows if int(r["step"]) == step]


def test_a_step_past_the_rigs_limit_is_recorded_lower_and_identified(emulators, tmp_path, capsys):
    out = tmp_path / "rec"
    code, err, report, rows = _validate(emulators["strong"], out, capsys, "--back-off")
    assert code == 0, err
    assert report["status"] == "ok" and report["back_off"] is True
    (back_off,) = report["back_offs"]
    assert back_off["fault"] in {f.name for f in P.MOTION_LIMITS}
    assert (back_off["asked_xd"], back_off["xd"], back_off["step"]) == (2.5, 2.5, 1)
    assert back_off["retry_xd"] == pytest.approx(0.5 * (0.5 + 2.5))
    back_off_lines = [line for line in err.splitlines() if line.startswith("validate: back-off:")]
    assert len(back_off_lines) == 1 and "xd = 1.5 rad (step 2)" in back_off_lines[0], err
    assert back_off_lines[0].removeprefix("validate: back-off: ") in (out / "report.md").read_text()
    assert report["targets"] == [0.5, 2.5] and report["recorded_targets"] == [0.5, 1.5]
    assert [r["xd"] for r in report["summary"]] == [0.5, 1.5]
    assert all(r["repeats"] == 1 for r in report["summary"])
    runs = [(r["step"], r["xd"], r["complete"]) for r in report["runs"]]
    assert runs == [(0, 0.5, True), (1, 2.5, False), (2, 1.5, True)]
    # The faulted run's samples are in the log, up to the fault; the run recorded instead stays
    # inside every limit of the rig.
    faulted = _run_rows(rows, 1)
    assert len(faulted) == back_off["samples"] == report["runs"][1]["samples"] > 0
    assert {float(r["xd_rad"]) for r in faulted} == {2.5}
    lower = _run_rows(rows, 2)
    assert len(lower) == report["runs"][2]["samples"] == 30
    angle = np.array([float(r["angle_rad"]) for r in lower])
    velocity = np.array([float(r["velocity_rad_s"]) for r in lower])
    rig = report["rig"]
    assert np.abs(velocity).max() < rig["vel_max"]
    assert rig["angle_min"] <= angle.min() and angle.max() <= rig["angle_max"]

    # identify fits the complete runs, at the targets recorded, and names the one it left out.
    code = pamjax.cli.main(["identify", str(out / "rig.csv"), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    fit = json.loads(captured.out)
    assert fit["runs"] == 2 and fit["targets"] == [0.5, 1.5] and fit["samples"] == 60
    assert any("step 1, repeat 0" in w and "left out" in w for w in fit["warnings"])
    truth = {"F1": 400.0, "K0": pamjax.paper_scenario().K0}
    for name, value in truth.items():
        assert fit["params"][name]["fitted"] == pytest.approx(value, rel=1e-3), name


def test_without_back_off_the_limit_fault_ends_the_run(emulators, tmp_path, capsys):
    code, err, report, rows = _validate(emulators["strong"], tmp_path, capsys)
    assert code == 1 and report["status"] == "aborted"
    assert report["back_off"] is False and report["back_offs"] == []
    assert "ANGLE_LIMIT" in report["reason"] and "--back-off" in report["reason"]
    assert report["recorded_targets"] == [0.5]
    assert "validate: back-off" not in err and err.count("validate: run aborted") == 1
    assert len(_run_rows(rows, 0)) == 30 and 0 < len(_run_rows(rows, 1)) < 30


def test_a_failure_after_a_back_off_exits_1_with_the_data_and_the_back_off(
    emulators, tmp_path, capsys
):
    """The rig's sensor fails in the run recorded lower (sample 55 of the rig's life): no back-off
    from that (not a limit), exit 1, every sample and the back-off kept."""
    code, err, report, rows = _validate(emulators["strong-sensor"], tmp_path, capsys, "--back-off")
    assert code == 1 and report["status"] == "aborted" and "SENSOR" in report["reason"]
    assert [b["retry_xd"] for b in report["back_offs"]] == [1.5]
    assert err.count("validate: back-off:") == 1
    assert len(rows) == 55 and report["recorded_targets"] == [0.5]
    assert [r["complete"] for r in report["runs"]] == [True, False, False]


@pytest.mark.parametrize("bad", ["--back-off=2", "--back-off=yes"])
def test_back_off_takes_no_value(capsys, tmp_path, bad):
    code = validate.main(["--port", "/dev/null", *ARGS, "--out", str(tmp_path), bad])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("validate: error:"), err
    assert not any(tmp_path.iterdir())


def test_lower_target_is_half_way_from_the_highest_recorded_below():
    assert lower_target(2.5, [0.698, 1.047]) == 1.7735
    assert lower_target(2.5, []) == 1.25
    assert lower_target(1.0, [2.0, 0.5]) == 0.75  # a target above it is no floor


class _Rig:
    """A stand-in `Experiment`: `faults(xd, n)` gives the FAULT reason of the n-th run to `xd`
    (None: it completes); records each run's (step, repeat, xd)."""

    def __init__(self, faults):
        self.faults, self.runs, self.records, self.cleared = faults, [], [], 0

    def run(self, scenario, step, repeat):
        xd = float(scenario.xd)
        reason = self.faults(xd, sum(r[2] == xd for r in self.runs))
        self.runs.append((step, repeat, xd))
        self.records.append(type("R", (), {"rows": [()] * 3})())
        if reason is not None:
            raise RigFault(f"rig FAULT {reason.name}", reason, 41.0)

    def clear_fault(self):
        self.cleared += 1


def test_back_offs_are_bounded_and_every_one_is_kept():
    rig, out = _Rig(lambda xd, n: P.Fault.VELOCITY_LIMIT if xd > 0.85 else None), []
    scenario = pamjax.paper_scenario()
    with pytest.raises(RunFailed, match=f"after {MAX_BACK_OFFS} back-offs from xd = 2.5 rad"):
        run_steps(rig, scenario, [0.8, 2.5], 1, rig.run, True, out.append)
    tried = [0.8, 2.5, 1.65, 1.225, 1.0125, 0.90625]
    assert [r[2] for r in rig.runs] == pytest.approx(tried)
    assert [r[0] for r in rig.runs] == [0, 1, 2, 3, 4, 5] and rig.cleared == MAX_BACK_OFFS
    assert [b.retry_xd for b in out] == pytest.approx(tried[2:])


def test_other_faults_are_not_backed_off():
    rig, out = _Rig(lambda xd, n: P.Fault.WATCHDOG if xd > 1.0 else None), []
    with pytest.raises(RigFault, match="WATCHDOG"):
        run_steps(rig, pamjax.paper_scenario(), [0.8, 2.5], 1, rig.run, True, out.append)
    assert out == [] and len(rig.runs) == 2


def test_repeats_after_a_back_off_continue_at_the_lower_target():
    """Three repeats at 2.5 rad, the second faulting: the step ends with one run, the two left
    are a step of their own at 1.25 rad, each (step, repeat) once."""
    rig, out = _Rig(lambda xd, n: P.Fault.ANGLE_LIMIT if xd == 2.5 and n == 1 else None), []
    run_steps(rig, pamjax.paper_scenario(), [2.5], 3, rig.run, True, out.append)
    assert rig.runs == [(0, 0, 2.5), (0, 1, 2.5), (1, 0, 1.25), (1, 1, 1.25)]
    (b,) = out
    assert (b.step, b.repeat, b.xd, b.retry_xd, b.fault) == (0, 1, 2.5, 1.25, "ANGLE_LIMIT")


def test_the_progress_bar_counts_the_runs_a_back_off_adds(emulators, tmp_path, monkeypatch):
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    out = tmp_path / "rec"
    assert (
        validate.main(["--port", emulators["strong"], *ARGS, "--out", str(out), "--back-off"]) == 0
    )
    report = json.loads((out / "validate.json").read_text())
    logged = sum(r["samples"] for r in report["runs"])  # the planned runs and the faulted one
    (last,) = [d for d in terminal.getvalue().split("\r") if d.startswith("validate [")][-1:]
    assert f" {logged}/{logged} " in last, last
