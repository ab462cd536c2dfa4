"""The C firmware (codec, SMC step, PWM map, state machine) against the shared vectors.

Builds hardware/firmware with gcc in a temporary directory and runs both test programs; also
checks that the vectors file is what the Python side generates now (so the two languages are
compared on the same, current numbers).
"""

import importlib.util
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "hardware" / "firmware"
VECTORS = ROOT / "hardware" / "vectors" / "protocol_vectors.json"


def _generator():
    spec = importlib.util.spec_from_file_location(
        "generate", ROOT / "hardware" / "vectors" / "generate.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_vectors_file_is_current():
    # Bytes must match exactly; the SMC outputs to 1e-12 relative, so that a rounding-level
    # refactor of the core (e.g. multiplying by reciprocals) does not fail this while any real
    # change of the controller does. Regenerate with hardware/vectors/generate.py.
    import json

    stored, fresh = json.loads(VECTORS.read_text()), _generator().build()
    assert {k: v for k, v in stored.items() if k != "smc"} == {
        k: v for k, v in fresh.items() if k != "smc"
    }
    assert len(stored["smc"]) == len(fresh["smc"])
    for old, new in zip(stored["smc"], fresh["smc"], strict=True):
        assert (old["params"], old["x1"], old["x2"], old["singular"]) == (
            new["params"],
            new["x1"],
            new["x2"],
            new["singular"],
        )
        assert old["u"] == pytest.approx(new["u"], rel=1e-12, abs=1e-12)
        assert old["u_raw"] == pytest.approx(new["u_raw"], rel=1e-12, abs=1e-12)


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to build the firmware tests")
    out = tmp_path_factory.mktemp("fw")
    subprocess.run(
        ["make", "-s", f"BUILD={out}", "CC=gcc", "all"],
        cwd=FIRMWARE,
        check=True,
        capture_output=True,
    )
    return out


def test_c_codec_and_controller_pass_the_vectors(build):
    proc = subprocess.run([build / "run_vectors", VECTORS], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    checks = int(proc.stdout.split()[-4])
    assert checks > 150 and "0 failures" in proc.stdout


def test_c_runner_notices_a_wrong_vector(build, tmp_path):
    # The runner must be able to fail: change one SMC output and one CRC.
    import json

    vectors = json.loads(VECTORS.read_text())
    vectors["smc"][3]["u_raw"] += 1e-3
    vectors["crc"][1]["crc"] ^= 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(vectors))
    proc = subprocess.run([build / "run_vectors", bad], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "2 failures" in proc.stdout


def test_rig_state_machine_watchdog_and_limits(build):
    proc = subprocess.run([build / "test_rig"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout
    assert "0 failures" in proc.stdout
