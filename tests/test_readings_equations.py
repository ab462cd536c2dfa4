"""Each model reading's one-step equations, computed by hand (docs/readings.md)."""

import jax.numpy as jnp
import numpy as np
import pytest

from pamjax import InputError, State, euler_step, rollout, smc
from pamjax.model._config import parse_assignment
from pamjax.model._effects import Valve, sample_step

X1, X2, K = 0.5, 1.0, 300.0
T = 0.035
LOAD = 2 * 0.5 * 10 * 2 * np.sin(X1) / 375  # 2 M g L sin(x1) / (m r^2)
E = 0.877 - X1
DELTA = 2.0 * E - X2  # C1 e - x2 with C1 = 2: negative here (sgn = -1), while e > 0


@pytest.fixture
def s(paper):
    # Round numbers so every value below can be checked with a pocket calculator (as in
    # test_equations.py): C1 = 2, C2 = 1, C3 = 3, F0 - FL = 5, load M g L = 10.
    return paper.replace(C1=2.0, C2=1.0, C3=3.0, M=0.5, L=2.0, g0=10.0, FL=10.0)


def f_by_hand(kl=K, k0=40.0, b0=20.0, x1=X1, x2=X2):
    """Eq 8 with the given stiffness and damping terms (m = 15, r = 5)."""
    load = 2 * 0.5 * 10 * 2 * np.sin(x1) / 375
    return 2 * 5 / 75 - 2 * (k0 + kl) * x1 / 15 - 2 * b0 * x2 / 15 - load


def g_by_hand(k1=2.0, b1=9.0, x1=X1, x2=X2):
    """Eq 9 with the given pressure terms."""
    return 2 * (200 - k1 * x1 * 5 - b1 * x2 * 5) / 75


def u_by_hand(f, g, e_dot=-X2, sign=-1.0, e=E, delta=DELTA):
    return (e + 2.0 * e_dot - f + 1.0 * sign + 3.0 * delta) / g  # eq 14


def state(x1=X1, x2=X2):
    return State(jnp.asarray(x1), jnp.asarray(x2))


@pytest.mark.parametrize(
    "omits, f, g",
    [
        ("KL", f_by_hand(kl=0.0), g_by_hand()),
        ("K0", f_by_hand(k0=0.0), g_by_hand()),
        ("B0", f_by_hand(b0=0.0), g_by_hand()),
        ("K1", f_by_hand(), g_by_hand(k1=0.0)),
        ("B1", f_by_hand(), g_by_hand(b1=0.0)),
        ("K1,B1", f_by_hand(), 2 * 200 / 75),
        ("KL, K1, B1", f_by_hand(kl=0.0), 2 * 200 / 75),
    ],
)
def test_controller_model_omits_terms(s, omits, f, g):
    out = smc(state(), K, s.replace(model_omits=omits))
    assert float(out.u_raw) == pytest.approx(u_by_hand(f, g), rel=1e-13)


def test_omitted_terms_leave_the_plant_alone(s):
    # The plant keeps every term: one Euler step is eq 19 with the full f and g.
    u = 50.0
    nxt = euler_step(state(), u, K, s.replace(model_omits="KL,K1,B1,B0"))
    assert float(nxt.x2) == pytest.approx(X2 + T * (f_by_hand() + g_by_hand() * u), rel=1e-14)


def test_backward_difference_of_the_error(s):
    r = s.replace(e_dot="difference")
    e_dot = -(X1 - 0.45) / T  # (e(i) - e(i-1)) / T with x1(i-1) = 0.45
    out = smc(state(), K, r, x1_prev=jnp.asarray(0.45))
    assert float(out.u_raw) == pytest.approx(u_by_hand(f_by_hand(), g_by_hand(), e_dot), rel=1e-13)
    first = smc(state(), K, r)  # no previous sample: e' = 0
    assert float(first.u_raw) == pytest.approx(u_by_hand(f_by_hand(), g_by_hand(), 0.0), rel=1e-13)


def test_sign_of_the_error(s):
    assert np.sign(E) != np.sign(DELTA)  # the state tells the two readings apart
    out = smc(state(), K, s.replace(sign_of="error"))
    assert float(out.u_raw) == pytest.approx(
        u_by_hand(f_by_hand(), g_by_hand(), sign=1.0), rel=1e-13
    )


def test_sign_of_the_angle(s):
    # eq 14's "C2 sgn(x)" read literally, x the angle: negative angle, positive e and D.
    x1, x2 = -0.1, 0.0
    e, delta = 0.877 - x1, 2.0 * (0.877 - x1)
    f, g = f_by_hand(x1=x1, x2=x2), g_by_hand(x1=x1, x2=x2)
    out = smc(state(x1, x2), K, s.replace(sign_of="angle"))
    expected = u_by_hand(f, g, e_dot=0.0, sign=-1.0, e=e, delta=delta)
    assert float(out.u_raw) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("x2, b_a, b_b", [(1.0, 20.0, 9.0), (-1.0, 8.0, 3.0)])
def test_velocity_switched_damping(s, x2, b_a, b_b):
    # eq 3 (magnitude -(B2 + B3 P) = 8 + 3 P) while the angle falls, eq 2 otherwise; the
    # pressure-falling flag is ignored.
    u = 50.0
    r = s.replace(damping="velocity")
    for deflating in (False, True):
        nxt = euler_step(state(X1, x2), u, K, r, deflating)
        f = f_by_hand(b0=b_a, x2=x2)
        g = g_by_hand(b1=b_b, x2=x2)
        assert float(nxt.x2) == pytest.approx(x2 + T * (f + g * u), rel=1e-14)


def test_substeps_are_euler_steps_of_t_over_n(s):
    r = s.replace(substeps=2)
    u, h = 50.0, T / 2
    x1a = X1 + h * X2
    x2a = X2 + h * (f_by_hand() + g_by_hand() * u)
    x1b = x1a + h * x2a
    x2b = x2a + h * (f_by_hand(x1=x1a, x2=x2a) + g_by_hand(x1=x1a, x2=x2a) * u)
    nxt, _ = sample_step(state(), u, None, 0.0, K, r)
    assert (float(nxt.x1), float(nxt.x2)) == pytest.approx((x1b, x2b), rel=1e-14)


def test_valve_lag_by_hand(s):
    # The valve's pressure p relaxes towards the command u, and the muscle sees the new p.
    tau, u, p0 = 0.02, 80.0, 30.0
    r = s.replace(valve_tau=tau, damping="switching")
    a = 1 - np.exp(-T / tau)
    p1 = (1 - a) * p0 + a * u
    nxt, valve = sample_step(state(), u, Valve(None, jnp.asarray(p0)), 0.0, K, r)
    # u > p0: the pressure rises, so the switching law uses eq 2 (inflation).
    assert float(nxt.x2) == pytest.approx(X2 + T * (f_by_hand() + g_by_hand() * p1), rel=1e-14)
    assert float(valve.pressure) == pytest.approx(p1, rel=1e-14)
    down, _ = sample_step(state(), 10.0, Valve(None, jnp.asarray(p0)), 0.0, K, r)  # falling: eq 3
    f, g = f_by_hand(b0=8.0), g_by_hand(b1=3.0)
    p_down = (1 - a) * p0 + a * 10.0
    assert float(down.x2) == pytest.approx(X2 + T * (f + g * p_down), rel=1e-14)


def _first_samples(s, n=3):
    tr = rollout(K, s.replace(horizon=n * s.T))
    return np.asarray(tr.angle), np.asarray(tr.velocity), np.asarray(tr.pressure)


def test_one_sample_delay_in_the_rollout(s):
    angle, velocity, u = _first_samples(s.replace(ctrl_delay=1))
    # x(1): the valve still holds the initial 0 (the command of sample -1); x(2) uses u(0).
    x0 = State(jnp.asarray(0.0), jnp.asarray(0.0))
    x1 = euler_step(x0, 0.0, K, s)
    x2 = euler_step(x1, float(u[0]), K, s)
    assert angle[1] == pytest.approx(float(x1.x1), abs=1e-15)
    assert velocity[1] == pytest.approx(float(x1.x2), rel=1e-14)
    assert velocity[2] == pytest.approx(float(x2.x2), rel=1e-14)
    assert u[0] == pytest.approx(float(smc(x0, K, s).u), rel=1e-14)


def test_lag_in_the_rollout(s):
    tau = 0.05
    _, velocity, u = _first_samples(s.replace(valve_tau=tau))
    a = 1 - np.exp(-T / tau)
    x0 = State(jnp.asarray(0.0), jnp.asarray(0.0))
    p1 = a * float(u[0])  # the valve starts empty and relaxes towards u(0) over the first sample
    x1 = euler_step(x0, p1, K, s)
    x2 = euler_step(x1, (1 - a) * p1 + a * float(u[1]), K, s)
    assert velocity[1] == pytest.approx(float(x1.x2), rel=1e-14)
    assert velocity[2] == pytest.approx(float(x2.x2), rel=1e-14)


def test_difference_in_the_rollout(s):
    r = s.replace(e_dot="difference", x1_0=0.2)
    angle, _, u = _first_samples(r)
    x0 = State(jnp.asarray(0.2), jnp.asarray(0.0))
    assert u[0] == pytest.approx(float(smc(x0, K, r).u), rel=1e-14)  # e' = 0 at first
    x1 = State(jnp.asarray(angle[1]), jnp.asarray(_first_samples(r)[1][1]))
    assert u[1] == pytest.approx(float(smc(x1, K, r, x1_prev=jnp.asarray(0.2)).u), rel=1e-13)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"model_omits": "K2"}, "model_omits must be"),
        ({"model_omits": "K1,K1"}, "model_omits must be"),
        ({"model_omits": 3}, "model_omits must be a string"),
        ({"ctrl_delay": -1}, "ctrl_delay must be 0"),
        ({"ctrl_delay": 1.0}, "ctrl_delay must be an integer"),
        ({"ctrl_delay": True}, "ctrl_delay must be an integer"),
        ({"substeps": 0}, "substeps must be 1"),
        ({"substeps": 2.5}, "substeps must be an integer"),
        ({"e_dot": "forward"}, "e_dot must be one of"),
        ({"sign_of": "x"}, "sign_of must be one of"),
        ({"valve_tau": -0.01}, "valve_tau must be"),
        ({"valve_tau": float("nan")}, "valve_tau must be"),
        ({"valve_tau": 10**400}, "valve_tau must be finite, got an integer of 400 digits"),
        ({"valve_tau": "20ms"}, "valve_tau must be a real number"),
        ({"damping": "both"}, "damping must be one of"),
    ],
)
def test_bad_reading_fields_are_named(paper, changes, message):
    with pytest.raises(InputError, match=message):
        paper.replace(**changes)


def test_reading_fields_from_the_command_line():
    assert parse_assignment("substeps=10") == ("substeps", 10)
    assert parse_assignment("ctrl_delay=1") == ("ctrl_delay", 1)
    assert parse_assignment("model_omits=K1,B1") == ("model_omits", "K1,B1")
    with pytest.raises(InputError, match="substeps must be an integer"):
        parse_assignment("substeps=4.5")


def test_reading_fields_round_trip_through_toml(paper, tmp_path):
    import pamjax

    r = paper.replace(model_omits="K1,B1", ctrl_delay=2, e_dot="difference", sign_of="error",
                      valve_tau=0.02, substeps=4, damping="velocity")  # fmt: skip
    path = tmp_path / "r.toml"
    pamjax.save_toml(r, path)
    assert pamjax.load_toml(path) == r
