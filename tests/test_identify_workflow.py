"""The README's "Your own muscle" workflow, as written there, against the emulator the README
names, started with the command line the README gives (through pyserial and a pty): the commands
are read from the README's block and run in order, in a fresh directory, with the emulator's port
for /dev/ttyUSB0 and the spring of the last line the pick that `optimize --springs` makes (the
README shows one such value). Then the pick is judged where the fit never looked (xd = 0.877 rad):
validate's simulation from the scenario's start is the pick's prediction, and a run from the stop
lies within the pick's band widened by half its width on each side (a run that starts where
friction left the joint is marked off start instead, scores below the prediction and lies within
one band width of its own simulation). Two busy processes run beside each recording (steps 1 and
4, in real time): a loaded host, as a user's desktop is, on which step 1 still records every
sample on time or flagged late (beside the fit and the optimisation they would only slow them).
"""

import csv
import gc
import json
from pathlib import Path

import pytest

import pamjax.cli
from benchmarks.rig_pick import readme_commands, readme_emulator, serving
from pamjax import validate
from pamjax.hardware import _protocol as P

from helpers import busy_processes


@pytest.fixture(scope="module")
def port():
    with serving(readme_emulator()) as port:
        yield port


def _values_after(argv: list[str], option: str) -> list[float]:
    """The numbers that follow `option` in a README line, up to the next option."""
    values = []
    for a in argv[argv.index(option) + 1 :]:
        if a.startswith("--"):
            break
        values.append(float(a))
    return values


def _run(argv: list[str], capsys) -> dict:
    """One README line, in process; its --json object (validate: its validate.json, recorded beside
    two busy processes)."""
    if argv[:3] == ["python", "-m", "pamjax.validate"]:
        with busy_processes():
            assert validate.main(argv[3:]) == 0
        out = Path(argv[argv.index("--out") + 1])
        return json.loads((out / "validate.json").read_text())
    assert argv[0] == "pamjax", argv
    assert pamjax.cli.main(argv[1:]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_readme_workflow_on_the_paper_rig(port, tmp_path, monkeypatch, capsys):
    commands = readme_commands()
    kinds = [c[3] if c[0] == "python" else c[1] for c in commands]
    assert kinds == ["--port", "identify", "optimize", "--port"], commands
    monkeypatch.chdir(tmp_path)
    results = []
    for step, argv in enumerate(commands):
        argv = [port if a == "/dev/ttyUSB0" else a for a in argv]
        if step == 3:  # install the pick of step 3
            pick = results[2]["pick"]
            argv[argv.index("--spring-k") + 1] = f"{pick['k']:g}"
        capsys.readouterr()
        results.append(_run(argv, capsys))
    record, fit, chosen, check = results

    recorded = commands[0]
    targets, k = _values_after(recorded, "--xd"), float(_values_after(recorded, "--spring-k")[0])
    assert len(targets) >= 2, recorded
    # The README's recording backs off a step the rig stops at its limits (--back-off); on the
    # paper-rig none is stopped: every target is recorded as asked.
    assert "--back-off" in recorded
    assert record["status"] == "ok" and record["back_offs"] == []
    assert record["targets"] == record["recorded_targets"] == targets
    assert [r["xd"] for r in record["summary"]] == targets
    # Recorded on time beside the busy processes, by the host itself: no full garbage collection
    # of the JAX heap mid-run (one used to stall the host 120-480 ms: the heap validate found is
    # frozen first), and a late PRESSURE held by the rig, flagged HOST_LATE, not a fault.
    assert gc.get_freeze_count() > 0
    assert record["mode"] == "host"
    assert record["watchdog_s"] == _values_after(recorded, "--watchdog")[0]
    n = round(record["scenario"]["horizon"] / record["scenario"]["T"]) + 1
    assert [(r["xd"], r["samples"], r["complete"]) for r in record["runs"]] == [
        (xd, n, True) for xd in targets
    ]
    # Every sample logged once, each late command flagged rather than lost.
    with open(Path(recorded[recorded.index("--out") + 1]) / "rig.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == n * len(targets)
    late = sum(int(r["flags"]) & P.FLAG_HOST_LATE != 0 for r in rows)
    assert late == record["timing"]["host_late_samples"]
    assert fit["k"] == k and fit["runs"] == len(targets) and fit["targets"] == targets
    # Each coefficient identified (with a standard error), on its bound, or fixed at its prior.
    statuses = {n: p["status"] for n, p in fit["params"].items()}
    assert set(statuses.values()) <= {"identified", "at bound", "not identifiable"}, statuses
    assert all(p["std"] > 0 for p in fit["params"].values() if p["status"] == "identified")
    assert "[fit]" in Path("mine.toml").read_text()
    catalogue = _values_after(commands[2], "--springs")
    assert [s["k"] for s in chosen["springs"]] == sorted(catalogue)
    assert chosen["pick"]["k"] in catalogue
    assert check["status"] == "ok" and check["k"] == pick["k"]
    assert check["scenario"]["xd"] == 0.877
    (row,) = check["summary"]
    (run,) = check["runs"]
    rig = row["rig"]["total_error_rad"]["mean"]
    sim = row["simulation"]["total_error_rad"]
    lo, hi = pick["band_rad"]
    print(
        f"pick K = {pick['k']:g} N/m, predicted {pick['predicted_total_rad']:.3f} rad, band "
        f"[{lo:.3f}, {hi:.3f}]; rig {rig:.3f}, validate's simulation {sim:.3f} rad from "
        f"{run['start']['angle_rad']:.3f} rad; {statuses}"
    )
    # The prediction is from the scenario's start. The joint rests where the recording left it
    # (on the paper-rig's friction, 0.1-0.3 rad up): then validate says so, its simulation from
    # x1_0 is the prediction and the run, with less to go, scores below it.
    assert row["simulation_from_x1_0"]["total_error_rad"] == pytest.approx(
        pick["predicted_total_rad"], abs=1e-6
    )
    # One run's total is a draw of what the band describes (the fit's covariance and the sensor's
    # noise in the loop); the band (5-95 %) widened by half its width on each side is the 99.9 %
    # range of a normal law of that spread.
    slack = (hi - lo) / 2
    if run["off_start"]:
        assert row["off_start_runs"] == 1 and run["start"]["angle_rad"] > 0.02
        assert sim < row["simulation_from_x1_0"]["total_error_rad"]
        # Against its own simulation (from its start, noise-free): the same spread, about it.
        assert abs(rig - sim) <= hi - lo, (rig, sim, pick)
    else:
        assert lo - slack <= rig <= hi + slack, (rig, pick)
