"""Monte Carlo sweeps: sampling, statistics, chunking, and the same numbers on 1 and 4 devices."""

import dataclasses
import json
import os
import socket
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

import pamjax
from pamjax.analysis._distributions import (
    DEFAULT_SPEC,
    Dist,
    parse_dist,
    parse_spec,
    sample_scenario,
    structure,
)
from pamjax.cli import main

from helpers import FIXED, fixed_gain

SEED = 7
SMALL = {"grid_points": 41, "n_fine": 5}  # per-sample K* grid of these tests (cheap)


@pytest.fixture(scope="module")
def short(paper):
    return fixed_gain(paper)


@pytest.fixture(scope="module")
def reference(short):
    """300 samples with K* per sample, in chunks of 128: the numbers other tests re-derive."""
    return pamjax.sweep(short, 300, SEED, k=400.0, chunk=128, optimum=True, **SMALL)


def test_samples_are_what_the_sampler_draws(short, reference):
    base = short.with_mismatched_model()
    key = jax.random.key(SEED)
    for i in (0, 1, 127, 128, 299):
        s = sample_scenario(base, DEFAULT_SPEC, key, i)
        assert reference.costs[i] == pytest.approx(float(pamjax.total_cost(400.0, s)), rel=1e-12)
        # mismatch mode: the controller's model stays at the nominal muscle
        assert float(s.controller_muscle().B1) == float(short.B1)
        assert float(s.B1) != float(short.B1)


def test_sampler_ranges(short):
    spec = (Dist("B1", "uniform", 10.0), Dist("F0", "normal", 0.5, relative=False))
    key = jax.random.key(0)
    draws = jax.jit(jax.vmap(lambda i: sample_scenario(short, spec, key, i)))(np.arange(4000))
    b1, f0 = np.asarray(draws.B1), np.asarray(draws.F0)
    nominal = float(short.B1)
    assert np.all(np.abs(b1 - nominal) <= 0.1 * nominal)
    assert np.ptp(b1) > 0.19 * nominal  # fills the +-10 % band
    assert abs(np.mean(f0) - float(short.F0)) < 0.05 and abs(np.std(f0) - 0.5) < 0.03
    assert np.all(np.asarray(draws.K0) == float(short.K0))  # fields not in the spec stay put


def test_statistics_match_the_samples(reference):
    for name, values in (("cost", reference.costs), ("k_opt", reference.k_opts)):
        stats = getattr(reference, name)
        assert stats["mean"] == pytest.approx(np.mean(values), rel=1e-12)
        assert stats["std"] == pytest.approx(np.std(values, ddof=1), rel=1e-10)
        assert stats["min"] == np.min(values) and stats["max"] == np.max(values)
        hist = stats["histogram"]
        assert sum(hist["counts"]) + hist["underflow"] + hist["overflow"] == 300
        assert stats["quantiles"]["0.5"] == pytest.approx(np.median(values))
    assert np.all((reference.k_opts >= 10.0) & (reference.k_opts <= 10000.0))


def test_chunking_and_streaming_do_not_change_the_numbers(short, reference):
    other = pamjax.sweep(short, 300, SEED, k=400.0, chunk=300, optimum=True, **SMALL)
    assert np.array_equal(other.costs, reference.costs)
    assert np.array_equal(other.k_opts, reference.k_opts)
    streamed = pamjax.sweep(short, 300, SEED, k=400.0, chunk=128, keep_samples=False)
    assert streamed.costs is None and "quantiles" not in streamed.cost
    assert streamed.cost["mean"] == reference.cost["mean"]
    assert streamed.cost["std"] == reference.cost["std"]
    assert streamed.k_opt is None and streamed.to_dict()["k_opt_mean"] is None
    different = pamjax.sweep(short, 300, SEED + 1, k=400.0, chunk=128)
    assert not np.array_equal(different.costs, reference.costs)


_CHILD = textwrap.dedent(
    """
    import dataclasses, sys
    import numpy as np
    import jax
    {init}
    import pamjax
    s = dataclasses.replace(pamjax.paper_scenario(), **{fixed})
    r = pamjax.sweep(s, 300, {seed}, k=400.0, chunk=128, optimum=True,
                     grid_points=41, n_fine=5)
    if jax.process_index() == 0:
        np.save(sys.argv[1], np.stack([r.costs, r.k_opts]))
        print("DEVICES", r.devices)
    """
)


def _child(tmp_path, name, env_extra=None, init="", args=((),)):
    out = tmp_path / f"{name}.npy"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", **(env_extra or {})}
    code = _CHILD.format(seed=SEED, init=init, fixed=FIXED)
    cmd = [sys.executable, "-c", code, str(out)]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True}
    return out, [subprocess.Popen([*cmd, *a], env=env, **pipes) for a in args]


def _wait(procs):
    logs = []
    for p in procs:
        out, _ = p.communicate(timeout=240)
        assert p.returncode == 0, out
        logs.append(out)
    return logs


def test_four_devices_give_identical_numbers(tmp_path, reference):
    # XLA_FLAGS must be set before jax is imported: a fresh interpreter with 4 host devices.
    out, procs = _child(tmp_path, "four", {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"})
    (log,) = _wait(procs)
    assert "DEVICES 4" in log
    four = np.load(out)
    assert np.array_equal(four[0], reference.costs)  # bit for bit
    assert np.array_equal(four[1], reference.k_opts)


def test_two_processes_give_identical_numbers(tmp_path, reference):
    # jax.distributed on one machine: 2 CPU processes (1 device each), gloo collectives.
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    init = (
        'jax.config.update("jax_cpu_collectives_implementation", "gloo")\n'
        "jax.distributed.initialize(f'localhost:{sys.argv[2]}', num_processes=2,"
        " process_id=int(sys.argv[3]))"
    )
    out, procs = _child(tmp_path, "two", init=init, args=[(str(port), "0"), (str(port), "1")])
    logs = _wait(procs)
    assert "DEVICES 2" in logs[0]
    two = np.load(out)
    assert np.array_equal(two[0], reference.costs)
    assert np.array_equal(two[1], reference.k_opts)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("K0=uniform:10%", Dist("K0", "uniform", 10.0, True)),
        ("B1=normal:0.5", Dist("B1", "normal", 0.5, False)),
        (" M = Normal : 2 % ", Dist("M", "normal", 2.0, True)),
    ],
)
def test_parse_dist(text, expected):
    assert parse_dist(text) == expected


@pytest.mark.parametrize(
    "text", ["K0", "K0=uniform", "nope=uniform:1", "K0=cauchy:1", "K0=normal:x", "K0=normal:-1",
             "K0=normal:inf%", "=normal:1"]
)  # fmt: skip
def test_parse_dist_rejects(text):
    with pytest.raises(pamjax.InputError):
        parse_dist(text)


def test_parse_spec_default_and_duplicates():
    assert parse_spec([]) == DEFAULT_SPEC
    with pytest.raises(pamjax.InputError, match="twice"):
        parse_spec(["K0=uniform:1%", "K0=normal:1"])


@pytest.mark.parametrize("samples", [0, -3, 2.5, True])
def test_bad_samples(short, samples):
    with pytest.raises(pamjax.InputError):
        pamjax.sweep(short, samples, 0, k=400.0)


def test_cli_sweep_json_and_plot(tmp_path, capsys):
    plot = tmp_path / "hist.png"
    code = main(
        ["sweep", "--samples", "64", "--seed", "3", "--k", "400", "--json", "--set", "horizon=1.5",
         "--dist", "B0=uniform:5%", "--dist", "F1=normal:2", "--plot", str(plot)]
    )  # fmt: skip
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("samples", "devices", "cost_mean", "cost_std", "k_opt_mean", "k_opt_std"):
        assert key in data
    assert data["samples"] == 64 and data["devices"] == jax.device_count()
    assert data["k_opt_mean"] is None  # --k given: no per-sample optimum unless --optimum
    assert [d["name"] for d in data["spec"]] == ["B0", "F1"]
    assert plot.stat().st_size > 1000


def test_cli_sweep_bad_dist_exits_2(capsys):
    assert main(["sweep", "--samples", "4", "--dist", "K9=uniform:1"]) == 2
    assert "K9" in capsys.readouterr().err


def test_new_values_reuse_the_compiled_program(short):
    # The scenario, K, seed and widths are operands, not constants: a sweep of another muscle at
    # another K with another seed and wider tolerances runs the program already compiled for
    # these settings and chunk shape.
    from pamjax._sharding import _compiled, sample_mesh
    from pamjax.analysis._sweep import _one_sample

    pamjax.sweep(short, 64, 1, k=400.0, chunk=64)
    static = (("spec", structure(DEFAULT_SPEC)), ("optimum", False), ("n_fine", 21))
    program = _compiled(_one_sample, static, sample_mesh())
    compiled = program._cache_size()
    assert compiled >= 1
    wider = tuple(d._replace(width=2 * d.width) for d in DEFAULT_SPEC)
    pamjax.sweep(dataclasses.replace(short, B0=25.0), 64, 2, k=500.0, chunk=64, spec=wider)
    assert program._cache_size() == compiled


def test_matched_mode_redesigns_the_controller_per_sample(short):
    frozen = short.with_mismatched_model()  # even a frozen model is dropped in matched mode
    r = pamjax.sweep(frozen, 64, SEED, k=400.0, chunk=64, mode="matched")
    s = sample_scenario(
        dataclasses.replace(short, model=None), DEFAULT_SPEC, jax.random.key(SEED), 3
    )
    assert r.costs[3] == pytest.approx(float(pamjax.total_cost(400.0, s)), rel=1e-12)
    mismatch = pamjax.sweep(short, 64, SEED, k=400.0, chunk=64)
    assert not np.allclose(r.costs, mismatch.costs)
