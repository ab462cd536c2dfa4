import os

# The CLI's compile cache stays off in the suite, so no test writes to the user's cache
# (tests/test_compile_cache.py gives its CLI runs their own directory).
os.environ["PAMJAX_COMPILE_CACHE"] = "0"

import jax
import pytest

jax.config.update("jax_enable_x64", True)

import pamjax  # noqa: E402

#: End-to-end modules (emulators, QEMU, the firmware build, notebooks, the report, fresh CLI
#: processes): marked `slow`, which `make test-fast` leaves out and `make test` runs.
SLOW_MODULES = {
    "test_cli_fuzz",
    "test_compile_cache",
    "test_firmware",
    "test_hardware_e2e",
    "test_identify_emulated",
    "test_identify_workflow",
    "test_notebooks",
    "test_qemu",
    "test_reproduce",
}
#: Modules whose module-scoped fixture starts an emulator, QEMU or a build, or writes the report:
#: under pytest-xdist (`--dist loadgroup`) each runs on one worker, so the fixture runs once.
SHARED_FIXTURE_MODULES = {"test_firmware", "test_hardware_e2e", "test_qemu", "test_reproduce"}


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
