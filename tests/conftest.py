import atexit
import os
import shutil
import tempfile
from pathlib import Path

# The CLI's compile cache stays off in the suite, so no test writes to the user's cache
# (tests/test_compile_cache.py gives its CLI runs their own directory).
os.environ["PAMJAX_COMPILE_CACHE"] = "0"
# One JAX compilation cache for the suite, kept between runs in .jaxcache/tests at the checkout's
# root (git ignores it; `make clean` removes it): the xdist workers (which inherit the environment
# of the process that starts them, this one) and every process a test starts (CLI runs, emulators,
# notebook kernels) compile each program once between them, and a later run loads what an earlier
# one compiled. JAX's own persistent cache, file-locked (a maximum size turns the lock on, and
# evicts the least recently used entries beyond it), every program kept however fast it compiled.
# An entry's key is all that determines its executable (the program, the compile options, the jax
# and jaxlib versions, XLA_FLAGS), so a loaded executable runs the machine code XLA would compile:
# no number depends on an earlier run. PAMJAX_TEST_CACHE=fresh (or a checkout that cannot be
# written) starts from an empty temporary directory instead, as a clean checkout does.


def _kept_cache() -> Path | None:
    """The checkout's .jaxcache/tests (its real path: JAX's cache finds none of its entries
    through a symlink), or None when a fresh one is asked for or it cannot be written."""
    if os.environ.get("PAMJAX_TEST_CACHE", "").strip() == "fresh":
        return None
    path = Path(__file__).resolve().parent.parent / ".jaxcache" / "tests"
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return None
    return path.resolve()


if "PYTEST_XDIST_WORKER" not in os.environ:
    _cache = _kept_cache()
    if _cache is None:
        _cache = Path(tempfile.mkdtemp(prefix="pamjax-tests-jax-cache-"))
        atexit.register(shutil.rmtree, _cache, ignore_errors=True)
    os.environ.update(
        JAX_COMPILATION_CACHE_DIR=str(_cache),
        JAX_COMPILATION_CACHE_MAX_SIZE=str(1 << 30),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
    )

import jax  # noqa: E402 (JAX reads the cache settings above when it is imported)
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

import pamjax  # noqa: E402

#: End-to-end modules (emulators, QEMU, the rehost, firmware builds, notebooks, the report, fresh
#: CLI processes): marked `slow`, which `make test-fast` leaves out and `make test` runs.
SLOW_MODULES = {
    "test_cli_fuzz",
    "test_compile_cache",
    "test_firmware",
    "test_firmware_build",
    "test_hardware_e2e",
    "test_identify_emulated",
    "test_identify_workflow",
    "test_notebooks",
    "test_qemu",
    "test_rehost",
    "test_reproduce",
    "test_rig_pick",
}
#: Modules whose module-scoped fixture starts an emulator, QEMU or a build, writes the report,
#: runs the CLI into a cache or computes for tens of seconds (the implicit sensitivities, the
#: reference sweep): under pytest-xdist (`--dist loadgroup`) each runs on one worker, so the
#: fixture runs once (spread over both, each worker would run it).
SHARED_FIXTURE_MODULES = {
    "test_compile_cache",
    "test_firmware",
    "test_hardware_e2e",
    "test_qemu",
    "test_rehost",
    "test_reproduce",
    "test_sensitivity_implicit",
    "test_sweep",
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rpartition(".")[2]
        if module in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        if module in SHARED_FIXTURE_MODULES:
            item.add_marker(pytest.mark.xdist_group(module))


@pytest.fixture(scope="session")
def paper():
    return pamjax.paper_scenario()
