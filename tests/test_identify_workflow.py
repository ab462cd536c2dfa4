"""The README's "Your own muscle" workflow end to end against the emulator, through pyserial and a
pty: record two targets with K = 300, identify, optimise, validate with the nearest spring rounded
to 10 N/m; and the held-out check of the identified scenario (`validate --xd 0.877` with the
`paper` preset and with `--config mine.toml`).

STAGE 2: the paper-rig's friction (15.9 rad/s^2) stops the joint short of its start after a step,
which the current rest logic of `validate` waits for in vain (issue 14 part 1). Until that fix is
merged this runs the paper-rig with its friction off; then set RIG = ["--rig", "paper-rig"].
"""

import json
import signal
import subprocess
import sys

import pytest

import pamjax.cli
from pamjax import validate

RIG = ["--rig", "paper-rig", "--friction", "0"]  # STAGE 2: ["--rig", "paper-rig"]
SCALE = "5"


@pytest.fixture(scope="module")
def port():
    cmd = [sys.executable, "-m", "pamjax.hardware.emulator", *RIG, "--time-scale", SCALE]
    proc = subprocess.Popen([*cmd, "--watchdog-periods", "40"], stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("PORT "), line
    yield line.split()[1]
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=10)
    proc.stdout.close()


def _validate(port, out, k, *extra):
    argv = ["--port", port, "--spring-k", str(k), "--out", str(out), "--json", *extra]
    assert validate.main(argv) == 0
    return json.loads((out / "validate.json").read_text())


def _total_error_gap(report) -> float:
    (row,) = report["summary"]
    return abs(row["rig"]["total_error_rad"]["mean"] - row["simulation"]["total_error_rad"])


def test_record_identify_optimise_validate(port, tmp_path, capsys):
    _validate(port, tmp_path / "run1", 300, "--xd", "0.698", "1.047")
    mine = tmp_path / "mine.toml"
    log = str(tmp_path / "run1" / "rig.csv")
    capsys.readouterr()
    assert pamjax.cli.main(["identify", log, "--toml", str(mine), "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert fit["k"] == 300 and fit["runs"] == 2
    assert pamjax.cli.main(["optimize", "--config", str(mine), "--method", "grid", "--json"]) == 0
    k_opt = json.loads(capsys.readouterr().out)["best"]["k_opt"]
    spring = max(10, round(k_opt / 10) * 10)
    report = _validate(port, tmp_path / "run2", spring, "--config", str(mine))
    assert report["status"] == "ok" and report["k"] == spring

    # Held out: a target the fit never saw. |rig - simulation| of the total error with the
    # identified scenario is at most half of that with the paper preset.
    paper = _validate(port, tmp_path / "paper", 300, "--xd", "0.877")
    ours = _validate(port, tmp_path / "mine", 300, "--xd", "0.877", "--config", str(mine))
    gaps = _total_error_gap(paper), _total_error_gap(ours)
    print(f"held-out |rig - sim| total error: paper {gaps[0]:.3f}, identified {gaps[1]:.3f}")
    assert gaps[1] <= 0.5 * gaps[0], gaps
