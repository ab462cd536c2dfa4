"""The rig's microsecond clock is 32 bits (it wraps every 2^32 us, 71.6 min): the host's
sample intervals must unwrap it, wherever in the run the wrap falls."""

import numpy as np
import pytest

from pamjax.hardware import _protocol as P
from pamjax.hardware._log import Recording

PERIOD_US = 35000


@pytest.mark.parametrize("wrap_after", [0, 1, 5, 9])
def test_sample_intervals_unwrap_the_rig_clock(wrap_after):
    rec = Recording(step=0, xd=0.877, repeat=0, n_expected=10, T=0.035, rest=0.0)
    start = 2**32 - PERIOD_US * wrap_after - 1234  # the wrap falls after `wrap_after` samples
    for i in range(10):
        t_us = (start + i * PERIOD_US) % 2**32
        frame = P.Frame(1, int(P.Type.SAMPLE), i, t_us, b"", None)
        rec.add(frame, P.Sample(i, 0.1, 0.0, 5.0, 700, 0), now=i * 0.035)
    np.testing.assert_allclose(rec.log().rig_dt_ms, 35.0)
