"""The host's experiment runner against scripted bytes and an in-memory rig: deterministic races.

`RigPort` is a pyserial stand-in wired to the emulated firmware (no pty, no threads): each read
first runs a chosen number of rig periods, so one read can hold an ACK and several SAMPLEs, as it
does on a host that reads late. Nothing here depends on timing.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pamjax
from pamjax._errors import RunFailed
from pamjax.hardware import _experiment
from pamjax.hardware import _protocol as P
from pamjax.hardware._experiment import REST_PERIODS, Experiment, Interrupted, Timeouts
from pamjax.hardware._link import Link
from pamjax.hardware.emulator._firmware import EmulatedRig, Faults
from pamjax.hardware.emulator._physics import IDEAL, RigParams

FAST = Timeouts(handshake=1.0, ack=0.1, sample=0.1, rest=2.0)


class FakePort:
    """A pyserial stand-in that delivers prepared bytes, one burst per read."""

    def __init__(self, *bursts: bytes):
        self.bursts, self.data, self.timeout, self.written = list(bursts), bytearray(), 0.0, []

    @property
    def in_waiting(self):
        return len(self.data)

    def read(self, n):
        if not self.data and self.bursts:
            self.data += self.bursts.pop(0)
        out = bytes(self.data[:n])
        del self.data[:n]
        return out

    def write(self, data):
        self.written.append(bytes(data))

    def reset_input_buffer(self):
        self.data.clear()

    def close(self):
        pass


class RigPort(FakePort):
    """The emulated firmware behind a fake port: `ticks` periods pass before each read returns
    what the rig wrote; `on_tick(rig, n)` may act on the rig before period n; `damage(data)` may
    change the bytes on the way to the host."""

    def __init__(self, rig, ticks=1, on_tick=None, damage=None):
        super().__init__()
        self.rig, self.ticks, self.on_tick, self.damage, self.n = rig, ticks, on_tick, damage, 0

    def read(self, n):
        if not self.data:
            for _ in range(self.ticks):
                if self.on_tick is not None:
                    self.on_tick(self.rig, self.n)
                self.rig.tick()
                self.n += 1
            out = bytes(self.rig.outbox)
            self.rig.outbox.clear()
            self.data += self.damage(out) if self.damage else out
        return super().read(n)

    def write(self, data):
        super().write(data)
        self.rig.feed(bytes(data))


@pytest.fixture(scope="module")
def scenario():
    return pamjax.paper_scenario().replace(horizon=0.35)  # 11 samples


def _rig(scenario, **kw):
    rig = EmulatedRig(scenario, IDEAL, watchdog_periods=10_000, **kw)
    rig.warm_up()
    return rig


def _run(scenario, port, mode=P.Mode.RIG, **kw):
    """Handshake and one step; returns (Experiment, rows written, outcome: RunLog or error)."""
    exp = Experiment(Link(port, "fake"), FAST, **kw)
    rows = []
    exp.handshake()
    try:
        outcome = exp.run_step(scenario, 300.0, rows.append, 0, 0, mode)
    except RunFailed as exc:
        outcome = exc
    return exp, rows, outcome


def _sent(port) -> list[P.Frame]:
    return P.Decoder().feed(b"".join(port.written))


def test_start_ack_and_sample_0_in_one_read_keeps_sample_0():
    burst = P.encode_frame(P.Ack(int(P.Type.START), 0, 0), 0)
    burst += P.encode_frame(P.Sample(0, 0.0, 0.0, 10.0, 700, 0), 1)
    exp = Experiment(Link(FakePort(burst), "fake"))
    exp.command(P.Start())  # START goes out with sequence number 0, the ACK answers it
    assert [f.message.index for f in exp._frames(0.01)] == [0]


@pytest.mark.parametrize("ticks", [1, 2, 5, 17])
def test_ack_and_several_samples_in_one_read(scenario, ticks):
    # With `ticks` periods per read, START's ACK arrives with SAMPLEs 0..ticks-1 behind it.
    exp, rows, log = _run(scenario, RigPort(_rig(scenario), ticks))
    assert not isinstance(log, Exception), log
    assert [r[3] for r in rows] == list(range(scenario.n_steps + 1)) and log.complete
    assert exp.lost_samples == 0 and exp.link.crc_errors == 0
    # The ideal rig is the simulation, to the float32 of the SAMPLEs.
    np.testing.assert_allclose(log.angle, pamjax.rollout(300.0, scenario).angle, atol=1e-6)


@pytest.mark.parametrize("friction", [0.0, 15.9])
def test_a_run_starts_wherever_the_joint_rests(scenario, friction):
    # The joint starts at 0.3 rad. Without friction it swings back and settles near 0 (the rest
    # test must not take a turning point for rest); with the paper-rig's friction it sticks at
    # 0.3. Either way the run starts there, and from that start the ideal rig is the simulation.
    rig = EmulatedRig(scenario.replace(x1_0=0.3), RigParams(friction=friction))
    rig.watchdog_periods = 10_000
    _exp, rows, log = _run(scenario, RigPort(rig, ticks=2))
    x1_0, x2_0 = log.start
    assert (x1_0, x2_0) == (rows[0][6], rows[0][7])  # SAMPLE 0's reading
    if friction:
        assert x1_0 == pytest.approx(0.3, abs=1e-6) and x2_0 == 0.0
    else:
        assert abs(x1_0) < 0.01 and abs(x2_0) < 0.05
        np.testing.assert_allclose(
            log.angle,
            pamjax.rollout(300.0, scenario.replace(x1_0=x1_0, x2_0=x2_0)).angle,
            atol=1e-5,
        )
    assert log.rest_angle == pytest.approx(x1_0, abs=0.01)


def test_samples_before_a_fault_are_kept_and_the_fault_raised_next():
    burst = b"".join(P.encode_frame(P.Sample(i, 0.1 * i, 0.0, 10.0, 700, 0), i) for i in range(5))
    burst += P.encode_frame(P.FaultMsg(int(P.Fault.SENSOR), 0.0), 5)
    exp = Experiment(Link(FakePort(burst), "fake"))
    assert [f.message.index for f in exp._frames(0.01)] == list(range(5))
    with pytest.raises(RunFailed, match="SENSOR"):
        exp._frames(0.01)


def test_a_fault_whose_frame_is_rejected_is_learnt_from_the_heartbeat(scenario):
    # A FAULT that carries NaN (the C firmware reports a NaN pressure that way) is rejected by
    # the host's decoder; the rig's next HEARTBEAT says FAULTED, and the run ends on that.
    def trip(rig, n):
        if rig.state == P.RigState.RUNNING and rig.index == 4:
            rig._fault(P.Fault.PRESSURE_LIMIT, math.nan)

    _exp, rows, outcome = _run(scenario, RigPort(_rig(scenario), on_tick=trip))
    assert isinstance(outcome, RunFailed) and "PRESSURE_LIMIT" in str(outcome)
    assert "HEARTBEAT" in str(outcome) and "non-finite value in FAULT" in str(outcome)
    assert [r[3] for r in rows] == [0, 1, 2, 3]


def test_a_nan_sample_is_a_lost_sample_never_a_row(scenario):
    _exp, rows, outcome = _run(scenario, RigPort(_rig(scenario, faults=Faults(nan_at=3))))
    assert isinstance(outcome, RunFailed) and "lost sample(s) 3..3" in str(outcome)
    assert "non-finite angle in SAMPLE" in str(outcome)
    assert [r[3] for r in rows] == [0, 1, 2] and all(math.isfinite(r[6]) for r in rows)


@pytest.mark.parametrize("max_lost", [0, 1])
def test_a_lost_last_sample_is_noticed_at_once(scenario, max_lost):
    # SAMPLE 10 (LAST) damaged: the rig's next HEARTBEAT (ARMED again) says the run is over, so
    # the host does not wait for the sample timeout; --max-lost 1 accepts the loss.
    last = scenario.n_steps
    port = RigPort(_rig(scenario, faults=Faults(corrupt_at=last)))
    exp, rows, outcome = _run(scenario, port, max_lost=max_lost)
    assert [r[3] for r in rows] == list(range(last))
    if max_lost:
        assert outcome.complete and len(outcome.t) == last and exp.lost_samples == 1
    else:
        assert isinstance(outcome, RunFailed) and f"lost sample(s) {last}..{last}" in str(outcome)


class ScriptedRig(FakePort):
    """A rig that ACKs every command, rests after ARM and answers START with given SAMPLEs."""

    INFO = P.Info(P.PROTOCOL_VERSION, 2, 0, 0, 35000, 200.0, -0.2, 4.012, 40.0, 0.0, 1000, 1)

    def __init__(self, samples):
        super().__init__()
        self.samples, self.seq = samples, 0

    def _frame(self, message):
        self.seq += 1
        return P.encode_frame(message, self.seq)

    def write(self, data):
        super().write(data)
        for f in P.Decoder().feed(bytes(data)):
            if f.type == P.Type.HELLO:
                self.bursts.append(self._frame(self.INFO))
            elif f.type != P.Type.HEARTBEAT:
                burst = self._frame(P.Ack(f.type, f.seq, 0))
                if f.type == P.Type.ARM:
                    rest = P.Heartbeat(1, 0, 0.0, 0.0)
                    burst += b"".join(self._frame(rest) for _ in range(REST_PERIODS))
                if f.type == P.Type.START:
                    burst += b"".join(self._frame(P.Sample(i, 0.0, 0.0, 1.0, 700, flags))
                                      for i, flags in self.samples)  # fmt: skip
                self.bursts.append(burst)


@pytest.mark.parametrize(
    ("samples", "match"),
    [
        ([(0, 0), (1, 0), (1, 0)], "sample 1 of step 0 arrived again or out of order"),
        ([(0, 0), (1, P.FLAG_LAST)], "ended step 0 at sample 1"),
        ([(0, 0), (7, 0)], "sample 7 of step 0, past the 5 configured"),
    ],
)
def test_a_broken_sample_sequence_ends_the_run(scenario, samples, match):
    exp = Experiment(Link(ScriptedRig(samples), "fake"), FAST)
    exp.handshake()
    rows = []
    with pytest.raises(RunFailed, match=match):
        exp.run_step(scenario.replace(horizon=0.14), 300.0, rows.append, 0, 0)  # 5 samples
    assert [r[3] for r in rows] == [0, 1][: len(rows)] and rows


def test_host_mode_never_sends_a_non_finite_pressure(scenario, monkeypatch):
    calls = []

    def controller(*args):  # the compile call and sample 0 get 5 kPa, sample 1 a NaN
        calls.append(args)
        return jnp.asarray(5.0 if len(calls) <= 2 else math.nan)

    monkeypatch.setattr(_experiment, "_host_smc", controller)
    port = RigPort(_rig(scenario))
    _exp, rows, outcome = _run(scenario, port, mode=P.Mode.HOST)
    assert isinstance(outcome, RunFailed) and "non-finite pressure (nan) for sample 1" in str(
        outcome
    )
    sent = [f.message for f in _sent(port) if f.type == P.Type.PRESSURE]
    assert sent == [P.Pressure(0, 5.0)] and [r[3] for r in rows] == [0]


def test_the_link_refuses_to_send_non_finite_values():
    port = FakePort()
    with pytest.raises(RunFailed, match="non-finite pressure"):
        Link(port, "fake").send(P.Pressure(0, math.inf))
    assert port.written == []


def test_a_signal_stops_the_run_between_two_samples(scenario):
    rows = []
    stop = lambda: "SIGTERM" if len(rows) >= 4 else None  # noqa: E731
    exp = Experiment(Link(RigPort(_rig(scenario), ticks=3), "fake"), FAST, interrupted=stop)
    exp.handshake()
    with pytest.raises(Interrupted, match="SIGTERM"):
        exp.run_step(scenario, 300.0, rows.append, 0, 0)
    # Every row written is in the record and the other way round; the run is marked incomplete.
    (record,) = exp.records
    assert record.rows == rows and not record.log().complete and len(rows) >= 4


# Derandomized: a damaged frame passes CRC-16 with probability 2^-16, and CI must not flake on it.
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(
    st.lists(st.tuples(st.integers(0, 700), st.integers(1, 255)), max_size=4),
    st.integers(1, 4),
)
def test_bytes_fuzzed_on_the_line_lose_no_sample_silently(scenario, hits, ticks):
    # Bytes from the rig damaged at random places (XOR with a random byte): the run either ends
    # with every sample in order or fails with RunFailed; a row is never wrong or out of order.
    seen = [0]

    def damage(data):
        out = bytearray(data)
        for pos, xor in hits:
            if seen[0] <= pos < seen[0] + len(out):
                out[pos - seen[0]] ^= xor
        seen[0] += len(out)
        return bytes(out)

    rig = _rig(scenario)
    truth = pamjax.rollout(300.0, scenario).angle
    exp = Experiment(Link(RigPort(rig, ticks, damage=damage), "fake"), FAST)
    rows = []
    try:
        exp.handshake()
        log = exp.run_step(scenario, 300.0, rows.append, 0, 0)
    except RunFailed:
        log = None
    except pamjax.InputError as exc:  # INFO damaged beyond recognition: no rig answered
        assert "no pamjax rig answered" in str(exc) or "no answer" in str(exc)
        return
    assert [r[3] for r in rows] == list(range(len(rows)))
    np.testing.assert_allclose([r[6] for r in rows], truth[: len(rows)], atol=1e-6)
    if log is not None:
        assert log.complete and len(rows) == scenario.n_steps + 1
