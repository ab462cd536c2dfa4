"""`pamjax._executables`: a compiled executable kept whole between processes, under a key of all
that determines it; a stale key compiles anew, a broken entry is dropped and replaced."""

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

import pamjax
from pamjax import _compile_cache, _executables
from pamjax.model._cost import costs_at


def _affine(x, scenario):
    return x * scenario.K0 + scenario.horizon


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(_compile_cache, "directory", tmp_path)
    return tmp_path / _executables.SUBDIR


@pytest.fixture
def compiles(monkeypatch):
    """How many times `call` compiled (as opposed to loading an executable)."""
    count = []
    jit = jax.jit
    monkeypatch.setattr(_executables.jax, "jit", lambda fn: count.append(fn) or jit(fn))
    return count


def _entries(cache):
    return sorted(cache.iterdir())


def test_without_the_cli_cache_it_is_jit(monkeypatch, paper):
    monkeypatch.setattr(_compile_cache, "directory", None)
    x = np.array([1.0, 2.0])
    assert np.array_equal(_executables.call(_affine, x, paper), jax.jit(_affine)(x, paper))


def test_the_second_call_loads_the_executable(cache, compiles, paper):
    x = np.array([1.0, 2.0, 3.0])
    first = np.asarray(_executables.call(_affine, x, paper))
    assert len(compiles) == 1 and len(_entries(cache)) == 1
    second = np.asarray(_executables.call(_affine, x, paper))
    assert len(compiles) == 1, "compiled again instead of loading the executable"
    assert np.array_equal(first, second) and np.array_equal(first, jax.jit(_affine)(x, paper))


def test_what_determines_the_program_is_in_the_key(paper):
    x = np.array([1.0, 2.0])
    base = _executables.key(_affine, (x, paper))
    assert _executables.key(_affine, (x, paper)) == base
    others = [
        _executables.key(_affine, (np.array([1.0, 2.0, 3.0]), paper)),  # a shape
        _executables.key(_affine, (x.astype(np.float32), paper)),  # a dtype
        _executables.key(_affine, (x, paper.replace(horizon=1.0))),  # a static field
        _executables.key(costs_at, (x, paper)),  # the function
    ]
    assert len({base, *others}) == 5


def test_a_stale_key_compiles_anew(cache, compiles, monkeypatch, paper):
    x = np.array([4.0])
    _executables.call(_affine, x, paper)
    monkeypatch.setattr(_executables, "source_digest", lambda: "edited source")
    assert float(_executables.call(_affine, x, paper)[0]) == 4.0 * paper.K0 + paper.horizon
    assert len(compiles) == 2 and len(_entries(cache)) == 2


@pytest.mark.parametrize("kind", ["one byte flipped", "truncated", "empty", "another key's"])
def test_a_broken_entry_is_dropped_and_replaced(cache, compiles, paper, kind):
    x, y = np.array([1.0, 5.0]), np.array([2.0])
    want = np.asarray(_executables.call(_affine, x, paper))
    _executables.call(_affine, y, paper)
    path = cache / _executables.key(_affine, (x, paper))
    other = next(p for p in _entries(cache) if p != path)
    entry = path.read_bytes()
    broken = {
        "one byte flipped": entry[:-100] + bytes([entry[-100] ^ 1]) + entry[-99:],
        "truncated": entry[: len(entry) // 2],
        "empty": b"",
        "another key's": other.read_bytes(),
    }[kind]
    path.write_bytes(broken)
    assert np.array_equal(_executables.call(_affine, x, paper), want)
    assert len(compiles) == 3
    assert _compile_cache.unseal(path.name, path.read_bytes()) is not None  # replaced, whole
    assert np.array_equal(_executables.call(_affine, x, paper), want) and len(compiles) == 3


def test_an_executable_that_loads_but_does_not_run_is_dropped(cache, compiles, monkeypatch, paper):
    x = np.array([3.0])
    want = np.asarray(_executables.call(_affine, x, paper))

    def fails(*args):
        raise jax.errors.JaxRuntimeError("NOT_FOUND: Function fusion not found")

    monkeypatch.setattr(_executables, "_load", lambda *a: fails)
    assert np.array_equal(_executables.call(_affine, x, paper), want) and len(compiles) == 2
    (entry,) = _entries(cache)  # dropped, then stored again
    assert _compile_cache.unseal(entry.name, entry.read_bytes()) is not None


def test_at_most_max_entries_are_kept(cache, monkeypatch, paper):
    monkeypatch.setattr(_executables, "MAX_ENTRIES", 2)
    for n in (1, 2, 3):
        _executables.call(_affine, np.ones(n), paper)
    assert len(_entries(cache)) == 2


def test_a_repeated_cost_command_prints_the_same_from_the_executable(tmp_path):
    env = {**os.environ, "PAMJAX_COMPILE_CACHE": str(tmp_path)}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "pamjax", "cost", "--k", "300", "--json", "--set", "horizon=1.0"]

    def run():
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0 and done.stderr == "", done.stderr
        return done.stdout

    first = run()
    (entry,) = (tmp_path / _executables.SUBDIR).iterdir()
    stamp = entry.stat().st_mtime_ns
    assert run() == first
    assert entry.stat().st_mtime_ns == stamp  # loaded, not written again
    # JAX's cache holds the program, the executable is gone: the one stored now still runs
    entry.unlink()
    assert run() == first and run() == first
    cost = json.loads(first)["costs"][0]["cost"]
    want = float(pamjax.total_cost(300.0, pamjax.paper_scenario().replace(horizon=1.0)))
    assert cost == pytest.approx(want, rel=1e-12)


_JIT_THEN_CALL = """
import pathlib, sys
import jax, numpy as np, pamjax
from pamjax import _compile_cache, _executables
jax.config.update("jax_enable_x64", True)

def affine(x, scenario):
    return x * scenario.K0 + scenario.horizon

x, scenario = np.array([1.0, 5.0]), pamjax.paper_scenario()
if "jit" in sys.argv[1]:
    jax.jit(affine)(x, scenario)
if "call" in sys.argv[1]:
    _compile_cache.directory = pathlib.Path(sys.argv[2])
    compiles = []
    compile_ = _executables._compile
    _executables._compile = lambda *a: compiles.append(1) or compile_(*a)
    assert float(_executables.call(affine, x, scenario)[1]) == 5 * scenario.K0 + scenario.horizon
    print(len(compiles))
"""


def test_a_program_jit_loaded_from_jax_s_cache_earlier_in_the_process_is_stored_whole(tmp_path):
    """`jax.jit` keeps each executable in memory: one loaded from JAX's persistent cache (which
    serializes without its object code) must not be the one `_compile` hands to `_store`."""
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "jax")}
    env.update(JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", PAMJAX_COMPILE_CACHE="0")

    def run(*argv):
        cmd = [sys.executable, "-c", _JIT_THEN_CALL, *argv, str(tmp_path / "executables")]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    run("jit")  # JAX's cache now holds the program
    assert run("jit+call") == "1"  # jit loads it from there; call compiles and stores
    assert run("call") == "0", "the stored executable did not load and run"
