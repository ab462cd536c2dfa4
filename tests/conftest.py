import jax
import pytest

jax.config.update("jax_enable_x64", True)

import pamjax  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    return pamjax.paper_scenario()
