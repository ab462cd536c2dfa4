"""The README's "Your own muscle" workflow, as written there, against the `paper-rig` emulator
(through pyserial and a pty): the commands are read from the README's block and run in order, in
a fresh directory, with the emulator's port for /dev/ttyUSB0 and the spring of step 4 the K* that
step 3 gives, rounded to 10 N/m (the README shows one such value). Then the held-out judgement of
step 5: |rig - simulation| of the total error at xd = 0.877 rad with the identified scenario is at
most half of that with the `paper` preset.
"""

import json
import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import pamjax.cli
from pamjax import validate

README = Path(__file__).resolve().parents[1] / "README.md"
#: Five times real time keeps the run short (the rig's clock still counts 35 ms periods).
EMULATOR = ["--rig", "paper-rig", "--time-scale", "5", "--watchdog-periods", "40"]


def readme_commands() -> list[list[str]]:
    """The command lines of the README's "Your own muscle" block, comments dropped."""
    text = README.read_text()
    section = text[text.index("## Your own muscle") :]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [shlex.split(line) for line in block.splitlines() if line and not line.startswith("#")]


@pytest.fixture(scope="module")
def port():
    cmd = [sys.executable, "-m", "pamjax.hardware.emulator", *EMULATOR]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("PORT "), line
    yield line.split()[1]
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=10)
    proc.stdout.close()


def _run(argv: list[str], capsys) -> dict:
    """One README line, in process; its --json object (validate: its validate.json)."""
    if argv[:3] == ["python", "-m", "pamjax.validate"]:
        assert validate.main(argv[3:]) == 0
        out = Path(argv[argv.index("--out") + 1])
        return json.loads((out / "validate.json").read_text())
    assert argv[0] == "pamjax", argv
    assert pamjax.cli.main(argv[1:]) == 0
    return json.loads(capsys.readouterr().out)


def _total_error_gap(report: dict) -> float:
    (row,) = report["summary"]
    return abs(row["rig"]["total_error_rad"]["mean"] - row["simulation"]["total_error_rad"])


def test_the_readme_workflow_on_the_paper_rig(port, tmp_path, monkeypatch, capsys):
    commands = readme_commands()
    kinds = [c[3] if c[0] == "python" else c[1] for c in commands]
    assert kinds == ["--port", "identify", "optimize", "--port", "--port", "--port"], commands
    monkeypatch.chdir(tmp_path)
    results = []
    for step, argv in enumerate(commands):
        argv = [port if a == "/dev/ttyUSB0" else a for a in argv]
        if step == 3:  # the nearest real spring: K* (of step 3) rounded to 10 N/m
            spring = max(10, round(results[2]["best"]["k_opt"] / 10) * 10)
            argv[argv.index("--spring-k") + 1] = str(spring)
        capsys.readouterr()
        results.append(_run(argv, capsys))
    record, fit, best, check, paper, mine = results

    assert record["status"] == "ok" and [r["xd"] for r in record["summary"]] == [0.698, 1.047]
    assert fit["k"] == 300 and fit["runs"] == 2 and fit["targets"] == [0.698, 1.047]
    # Each coefficient identified (with a standard error), on its bound, or fixed at its prior.
    statuses = {n: p["status"] for n, p in fit["params"].items()}
    assert set(statuses.values()) <= {"identified", "at bound", "not identifiable"}, statuses
    assert all(p["std"] > 0 for p in fit["params"].values() if p["status"] == "identified")
    assert Path("mine.toml").is_file() and best["best"]["k_opt"] > 0
    assert check["status"] == "ok" and check["k"] == spring and check["scenario"]["friction"] > 0
    assert paper["scenario"]["F0"] == 15.0 and mine["scenario"] == check["scenario"] | {"xd": 0.877}
    # Held out: a target the fit never saw. |rig - simulation| of the total error with the
    # identified scenario is at most half of that with the paper preset.
    gaps = _total_error_gap(paper), _total_error_gap(mine)
    print(
        f"K* {best['best']['k_opt']:.4g} N/m -> spring {spring}; held-out |rig - sim| total "
        f"error: paper {gaps[0]:.3f}, identified {gaps[1]:.3f} rad; {statuses}"
    )
    assert gaps[1] <= 0.5 * gaps[0], gaps
