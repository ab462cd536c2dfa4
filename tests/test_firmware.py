"""The C firmware (codec, SMC step, PWM map, state machine) against the shared vectors.

Builds hardware/firmware with gcc in a temporary directory and runs both test programs; also
checks that the vectors file is what the Python side generates now (so the two languages are
compared on the same, current numbers), and that the QEMU board's simulated plant closed through
the C SMC is pamjax's simulation and emulated rig. (The cross builds and QEMU: test_qemu.py.)
"""

import importlib.util
import shutil
import subprocess
from pathlib import Path

import jax
import numpy as np
import pytest

import pamjax
from pamjax.hardware import _qemu as qemu
from pamjax.hardware.emulator._physics import IDEAL, RIG_PRESETS, RigParams, rig_rollout
from pamjax.model._metrics import step_metrics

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


MODEL = ("F0", "F1", "K0", "K1", "B0", "B1", "m", "r", "FL", "M", "L", "g0", "C1", "C2", "C3")


def _plant_trace(build, k, scenario, rig=IDEAL, joint=None):
    """The QEMU board's plant under the C SMC (test/plant_trace.c): (angle, velocity, pressure);
    the controller's model is `scenario`, the simulated joint `joint` (default: the model)."""
    values = [float(getattr(scenario, n)) for n in MODEL]
    values += [k, float(scenario.xd), float(scenario.u_max), *map(float, rig)]
    if joint is not None:
        values += [float(getattr(joint, n)) for n in qemu.JOINT_FIELDS]
    proc = subprocess.run(
        [build / "plant_trace", str(scenario.n_steps + 1), *map(repr, values)],
        capture_output=True,
        text=True,
        check=True,
    )
    return np.array([[float(v) for v in line.split()] for line in proc.stdout.splitlines()])


@pytest.mark.parametrize("k", [60.0, 300.0, 2000.0, 8000.0])
@pytest.mark.parametrize("load_kg", [0.0, 0.05])
def test_qemu_plant_and_c_smc_are_the_simulation(build, paper, k, load_kg):
    # The joint the QEMU board simulates on the MCU, closed through the firmware's double-precision
    # SMC: pamjax.simulate to rounding, even at K = 8000 where the valve saturates and the
    # switching term chatters (there, float32 readings alone would drift by 1e-5 rad).
    scenario = paper.replace(M=load_kg)
    trace = _plant_trace(build, k, scenario)
    sim = pamjax.simulate(k, scenario).trajectory
    np.testing.assert_allclose(trace[:, 0], sim.angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace[:, 1], sim.velocity, rtol=0, atol=1e-10)
    np.testing.assert_allclose(trace[:, 2], sim.pressure, rtol=1e-9, atol=1e-9)


def test_qemu_plant_with_its_own_joint_is_the_mismatched_simulation(build, paper):
    # The launcher's --preset/--config/--set: the joint differs from the controller's model.
    joint = paper.replace(F0=-150.0, F1=170.0, K0=-20.0, K1=2.6, B0=5.0, B1=8.5)
    trace = _plant_trace(build, 300.0, paper, joint=joint)
    sim = pamjax.simulate(300.0, joint.replace(model=paper.plant_muscle())).trajectory
    assert np.max(np.abs(sim.angle - pamjax.simulate(300.0, paper).trajectory.angle)) > 1e-2
    np.testing.assert_allclose(trace[:, 0], sim.angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace[:, 2], sim.pressure, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("preset", ["paper-rig", "slow-valve"])
def test_qemu_plant_non_idealities_are_the_emulators(build, paper, preset):
    if preset == "slow-valve":
        rig = RigParams(dead_time=0.07, lag=0.05, dead_zone=3.0, friction=2.0, supply_deficit=30.0)
    else:  # without the sensor noise: the two generators differ, the rest must agree
        rig = RIG_PRESETS[preset]._replace(
            noise_angle=0.0, noise_velocity=0.0, quant_angle=0.0, quant_velocity=0.0
        )
    trace = _plant_trace(build, 300.0, paper, rig)
    angle, u = rig_rollout(300.0, paper, rig)
    ideal = pamjax.simulate(300.0, paper).trajectory.angle
    assert np.max(np.abs(np.asarray(angle) - ideal)) > 1e-3  # the rig is not the simulation
    np.testing.assert_allclose(trace[:, 0], angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace[:, 2], u, rtol=1e-9, atol=1e-9)


def test_qemu_paper_rig_scatter_is_the_noisy_loops_not_the_clocks(build, paper):
    # The QEMU board's paper-rig repeats scatter (K = 300, xd = 0.877: totals from 17.5 to 19.4
    # rad) because the sampled SMC with friction and sensor noise has two behaviours, a smooth
    # rise and a period-3 chatter, and the noise picks one. The plant has no clock in it: the C
    # plant under the C SMC (no QEMU, no wall time) and the emulator's JAX plant, each over 40
    # noise seeds, span the same range with a like share of chattering runs.
    rig = RIG_PRESETS["paper-rig"]
    s = paper.replace(xd=0.877)
    t = np.arange(s.n_steps + 1) * s.T
    alpha = float(s.alpha)

    def total(angle):
        return step_metrics(t, np.asarray(angle), 0.877, alpha)["total_error_rad"]

    values = [float(getattr(s, n)) for n in MODEL]
    values += [300.0, 0.877, float(s.u_max), *map(float, rig)]
    values += [float(getattr(s, n)) for n in qemu.JOINT_FIELDS]
    c_totals = []
    for seed in range(40):
        proc = subprocess.run(
            [build / "plant_trace", str(s.n_steps + 1), *map(repr, values), str(seed + 1)],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        c_totals.append(total([float(line.split()[0]) for line in proc.stdout.splitlines()]))
    keys = jax.random.split(jax.random.PRNGKey(0), 40)
    angles, _ = jax.jit(jax.vmap(lambda key: rig_rollout(300.0, s, rig, key)))(keys)
    jax_totals = [total(a) for a in angles]
    c_totals, jax_totals = np.array(c_totals), np.array(jax_totals)
    for totals in (c_totals, jax_totals):
        assert 17.3 < totals.min() < 17.8 and 18.5 < totals.max() < 19.6  # both modes occur
    # the share of chattering runs agrees within what 40 draws allow (binomial, ~3 sigma)
    share_c, share_jax = np.mean(c_totals > 18.3), np.mean(jax_totals > 18.3)
    assert abs(share_c - share_jax) < 3 * np.sqrt(0.25 / 40 * 2)


def test_the_core_survives_fuzzing_under_sanitizers(build):
    # AddressSanitizer and UBSan on the state machine, the codec and the CONFIG check, fed random
    # bytes, CONFIGs across and past their bounds (NaN, infinities, 1e308), every command and
    # random IMU readings; test/fuzz_rig.c checks the safety invariants after every step.
    subprocess.run(
        ["make", "-s", f"BUILD={build}", "CC=gcc", f"{build}/fuzz_rig"],
        cwd=FIRMWARE, check=True, capture_output=True,
    )  # fmt: skip
    proc = subprocess.run([build / "fuzz_rig", "100000", "7"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    words = proc.stdout.split()
    assert "0 failures" in proc.stdout and int(words[words.index("SAMPLEs,") - 1]) > 0
