"""`pamjax._limits`: seeds, counts, the work budget and its estimates; the rollout-length check of
`Scenario.validate`; the same answer from the Python API as from the CLI."""

import dataclasses

import numpy as np
import pytest

import pamjax
from pamjax import _limits as limits
from pamjax.cli._common import ArgumentError, positive_int, seed


@pytest.mark.parametrize(
    ("text", "value"),
    [("7", 7), ("1e6", 1_000_000), ("1E3", 1000), ("+5", 5), (" 12 ", 12), ("1_000", 1000),
     ("2.0", 2), ("9223372036854775807", 2**63 - 1)],
)  # fmt: skip
def test_counts_take_any_integral_notation(text, value):
    assert limits.parse_integer(text) == value
    assert positive_int(text) == value


@pytest.mark.parametrize(
    ("text", "reason"),
    [("1.5", "not an integer"), ("1e-3", "not an integer"), ("nan", "not an integer"),
     ("inf", "not an integer"), ("1e400", "not an integer"), ("abc", "not an integer"),
     ("", "not an integer"), ("\u0661\u0662", "ASCII"), ("\uff11", "ASCII"), ("\udcff", "ASCII"),
     ("0", "must be >= 1"), ("-3", "must be >= 1"), ("1e19", "at most 9223372036854775807"),
     ("9" * 5000, "not an integer")],
)  # fmt: skip
def test_bad_counts_say_why(text, reason):
    with pytest.raises(ArgumentError, match=reason):
        positive_int(text)


def test_seeds_are_32_bit_everywhere():
    assert seed("0") == 0 and seed("4294967295") == 2**32 - 1 and seed("1e3") == 1000
    for bad in ("-1", "4294967296", "99999999999999999999999"):
        with pytest.raises(ArgumentError):
            seed(bad)
    assert limits.check_seed(np.int64(5)) == 5
    for bad in (-1, 2**32, True, 1.0, "3"):
        with pytest.raises(pamjax.InputError, match="seed"):
            limits.check_seed(bad)


def test_budget_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv(limits.ENV_STEPS, "5e3")
    monkeypatch.setenv(limits.ENV_MEMORY, "1000")
    monkeypatch.delenv(limits.ENV_SERIAL, raising=False)
    assert limits.budget() == {"serial_steps": 1e7, "steps": 5e3, "memory": 1000.0}
    with pytest.raises(
        pamjax.InputError, match=r"asks for 1e\+04 Euler steps .*\(PAMJAX_MAX_STEPS"
    ):
        limits.check(limits.Work("x", 1e4, 1, "detail"))
    with pytest.raises(pamjax.InputError, match=r"about 2 kB .* the limit is 1 kB .*MAX_MEMORY"):
        limits.check(limits.Work("x", 1, 2000, "detail"))
    for bad in ("abc", "-1", "0", "nan", "inf"):
        monkeypatch.setenv(limits.ENV_STEPS, bad)
        with pytest.raises(pamjax.InputError, match="PAMJAX_MAX_STEPS must be a number > 0"):
            limits.budget()


def test_the_default_memory_budget_is_half_the_machine(monkeypatch):
    monkeypatch.delenv(limits.ENV_MEMORY, raising=False)
    assert limits.budget()["memory"] == pytest.approx(0.5 * limits._physical_memory())


def test_rollout_length_is_checked_by_validate(paper, monkeypatch):
    assert paper.n_steps == round(paper.horizon / paper.T)
    for changes in ({"horizon": 1e29}, {"T": 5e-324}, {"T": 1e-9}, {"horizon": 1e12}):
        with pytest.raises(pamjax.InputError, match=r"Euler steps per rollout.*SERIAL_STEPS"):
            paper.replace(**changes)
    monkeypatch.setenv(limits.ENV_SERIAL, "1e10")
    assert paper.replace(T=1e-9).n_steps == 5_000_000_000  # raised: allowed (not run here)
    # An unvalidated scenario (dataclasses.replace) is refused where its length is asked for.
    monkeypatch.delenv(limits.ENV_SERIAL)
    with pytest.raises(pamjax.InputError, match="inf Euler steps"):
        _ = dataclasses.replace(paper, T=5e-324).n_steps


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda s: pamjax.sweep(s, 10**12), "the sweep asks for 3.19e+16 Euler steps"),
        (lambda s: pamjax.sweep(s, 2 * 10**9, k=300.0, optimum=False), "needs about 48 GB"),
        (lambda s: pamjax.robust_optimum(s, 10**10), "robust design asks for"),
        (lambda s: pamjax.calibrate(s, samples=10**12), "the calibration asks for"),
        (lambda s: pamjax.grad_check(s, n=10**12), "grad-check asks for 1e+15"),
        (lambda s: pamjax.grad_check(s, n=200_000), "grad-check needs about"),
        (lambda s: pamjax.optimize.grid_search(s, n=10**12), "grid search asks for"),
        (lambda s: pamjax.optimize.gdm_multistart(s, [300.0], max_iter=10**10), "the GDM asks"),
        (lambda s: pamjax.optimize.optax_optimize(s, [300.0], steps=10**10), "optimiser asks"),
        (lambda s: pamjax.sweep(s, 10, seed=2**32), "seed must be in"),
        (lambda s: pamjax.optimize.gdm_multistart(s, [300.0], seed=-1), "seed must be in"),
        (lambda s: pamjax.simulate(300.0, s.replace(xd=0.0)), "xd = 0"),
    ],
)
def test_the_python_api_refuses_up_front(paper, monkeypatch, call, needle):
    monkeypatch.setenv(limits.ENV_MEMORY, str(8 * 2**30))  # the same on every machine
    with pytest.raises(pamjax.InputError) as info:
        call(paper)
    assert needle in str(info.value)


def test_estimates_match_the_measured_memory(paper):
    """The per-unit byte counts are upper bounds of what XLA reports for the compiled programs."""
    import jax
    import jax.numpy as jnp

    from pamjax.analysis._grad_check import _check_point

    def measured(f, *args):
        m = jax.jit(f).lower(*args).compile().memory_analysis()
        if m is None:  # a backend without the analysis
            pytest.skip("no memory analysis on this backend")
        return m.temp_size_in_bytes + m.output_size_in_bytes + m.argument_size_in_bytes

    n, steps = 64, paper.n_steps
    grads = measured(
        lambda ks: jax.vmap(_check_point, in_axes=(0, None, None))(ks, paper, 1e-6), jnp.ones(n)
    )
    assert grads <= limits.grad_check_work(n, steps).bytes
    costs = measured(lambda ks: pamjax.costs_at(ks, paper), jnp.ones(4096))
    assert costs <= limits.grid_work(4096, steps).bytes
    one = measured(lambda k: pamjax.rollout(k, paper), 1.0)
    assert one <= (steps + 1) * limits.STACKED_SAMPLE_BYTES
