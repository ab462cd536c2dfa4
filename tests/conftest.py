import os

# The CLI's compile cache stays off in the suite, so no test writes to the user's cache
# (tests/test_compile_cache.py gives its CLI runs their own directory).
os.environ["PAMJAX_COMPILE_CACHE"] = "0"

import jax
import pytest

jax.config.update("jax_enable_x64", True)

import pamjax  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    return pamjax.paper_scenario()
