"""step_metrics on responses whose metrics are known in closed form."""

import numpy as np
import pytest

from pamjax import step_metrics


def first_order(tau=0.2, target=0.877, t_end=4.0, dt=0.001):
    t = np.arange(0.0, t_end + dt / 2, dt)
    return t, target * (1 - np.exp(-t / tau))


def test_first_order_response():
    tau, target = 0.2, 0.877
    t, y = first_order(tau, target)
    m = step_metrics(t, y, target)
    assert m["overshoot_rad"] == 0.0
    assert m["delay_time_s"] == pytest.approx(tau * np.log(2), abs=1e-6)
    assert m["rise_time_s"] == pytest.approx(tau * np.log(9), abs=1e-6)
    assert m["settling_time_s"] == pytest.approx(tau * np.log(50), abs=1e-6)
    assert m["steady_state_error_rad"] == pytest.approx(target * np.exp(-4.0 / tau))
    assert m["total_error_rad"] == pytest.approx(np.sum(target - y))


def test_overshoot_and_alpha():
    t = np.linspace(0, 1, 5)
    y = np.array([0.0, 0.5, 1.2, 1.0, 1.0])
    m = step_metrics(t, y, 1.0, alpha=3.0)
    assert m["overshoot_rad"] == pytest.approx(0.2)
    assert m["total_error_rad"] == pytest.approx(1.0 + 0.5 + 3.0 * 0.2)
    assert m["settling_time_s"] == pytest.approx(0.5 + 0.25 * (0.18 / 0.2))


def test_never_settles_or_reaches():
    t = np.linspace(0, 2, 41)
    y = 0.6 * (1 - np.exp(-t / 0.1))  # levels off 0.277 below a 0.877 target
    m = step_metrics(t, y, 0.877)
    assert m["settling_time_s"] is None
    assert m["rise_time_s"] is None  # never reaches 90 %
    assert m["delay_time_s"] is not None
    assert m["steady_state_error_rad"] == pytest.approx(0.877 - y[-1])


def test_negative_target_mirrors_positive():
    t, y = first_order(0.3, 0.5)
    pos, neg = step_metrics(t, y, 0.5), step_metrics(t, -y, -0.5)
    assert pos == pytest.approx(neg)


@pytest.mark.parametrize(
    "t, y, target",
    [
        ([0.0, 1.0], [0.0], 1.0),
        ([0.0], [0.0], 1.0),
        ([0, 1], [0, np.nan], 1.0),
        ([0, 1], [0, 1], 0),
    ],
)
def test_bad_input(t, y, target):
    with pytest.raises(ValueError):
        step_metrics(t, y, target)


def test_plain_floats():
    t, y = first_order()
    assert all(v is None or type(v) is float for v in step_metrics(t, y, 0.877).values())
