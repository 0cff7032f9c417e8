"""PID law and controllers against hand-derived sequences, a closed-loop oracle and
hypothesis invariants (finite output within limits, whatever the input)."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from smaexp.control.pid import PID, DisplacementPID, OpenLoopVoltage, TemperaturePID
from smaexp.protocols import Controller

DT = 1e-3


def test_proportional_only_and_output_clamp():
    pid = PID(kp=2.0, output_limits=(-1.0, 3.0))
    assert pid.update(1.0, 0.5, DT) == pytest.approx(1.0)
    assert pid.update(10.0, 0.0, DT) == 3.0
    assert pid.update(-10.0, 0.0, DT) == -1.0
    assert pid.p == pytest.approx(-20.0)


def test_integral_is_forward_euler():
    pid = PID(kp=0.0, ki=4.0)
    for n in range(1, 101):
        u = pid.update(1.5, 1.0, DT)
        assert u == pytest.approx(4.0 * 0.5 * DT * n, rel=1e-12)
    assert pid.i == pytest.approx(u)


def test_no_derivative_kick_on_setpoint_step():
    pid = PID(kp=0.0, ki=0.0, kd=10.0)
    for _ in range(5):
        pid.update(0.0, 1.0, DT)
    assert pid.update(100.0, 1.0, DT) == 0.0  # setpoint jumps, measurement still: no kick
    assert pid.d == 0.0


def test_derivative_of_a_ramp_measurement():
    c, kd = 2.0, 0.5  # y = c t
    pid = PID(kp=0.0, kd=kd)
    outs = [pid.update(0.0, c * k * DT, DT) for k in range(10)]
    assert outs[0] == 0.0  # no previous measurement after a reset
    for u in outs[1:]:
        assert u == pytest.approx(-kd * c, rel=1e-9)


def test_derivative_filter_first_order():
    c, kd, tau = 2.0, 0.5, 0.01
    pid = PID(kp=0.0, kd=kd, derivative_tau=tau)
    beta = tau / (tau + DT)
    for k in range(60):
        u = pid.update(0.0, c * k * DT, DT)
        # d_n = d_raw (1 - beta^n) for n = k updates after the first (backward-Euler filter)
        assert u == pytest.approx(-kd * c * (1.0 - beta ** k), rel=1e-9, abs=1e-15)


def test_anti_windup_leaves_saturation_at_once():
    pid = PID(kp=0.0, ki=1.0, output_limits=(0.0, 1.0))
    for _ in range(10_000):  # 10 s of error +1 against a limit of 1
        pid.update(1.0, 0.0, DT)
    assert pid.output == 1.0 and pid.i == 1.0  # the integral did not wind up past the limit
    u = pid.update(0.0, 0.1, DT)  # the error reverses
    assert u == pytest.approx(1.0 - 0.1 * DT)


def test_conditional_integration_when_p_saturates():
    pid = PID(kp=1.0, ki=1.0, output_limits=(0.0, 1.0))
    for _ in range(1000):
        pid.update(5.0, 0.0, DT)  # P alone saturates: the integral must not grow
    assert pid.i == 0.0
    u = pid.update(0.2, 0.0, DT)  # back in range: P = 0.2 plus a small integral step
    assert u == pytest.approx(0.2 + 0.2 * DT)


def test_integral_grows_until_the_output_reaches_the_limit():
    pid = PID(kp=0.5, ki=100.0, output_limits=(0.0, 1.0))
    for _ in range(200):
        pid.update(1.0, 0.0, DT)
    assert pid.i == pytest.approx(0.5)  # exactly hi - p
    assert pid.output == pytest.approx(1.0)


def test_bumpless_start():
    pid = PID(kp=3.0, ki=2.0, kd=0.1, output_limits=(0.0, 7.0))
    pid.reset(output=4.2)
    assert pid.output == 4.2
    assert pid.update(10.0, 1.0, DT) == pytest.approx(4.2)  # error 9 would give P = 27
    u2 = pid.update(10.0, 1.0, DT)  # then it integrates from there, no jump
    assert u2 == pytest.approx(4.2 + 2.0 * 9.0 * DT)
    pid.reset(output=99.0)
    assert pid.update(0.0, 0.0, DT) == 7.0  # clamped to the limits


def test_bumpless_integral_relaxes_smoothly():
    # the integral set by the bumpless start is outside the limits; it is not snapped back
    pid = PID(kp=10.0, ki=1.0, output_limits=(0.0, 5.0))
    pid.reset(output=1.0)
    pid.update(1.0, 0.0, DT)
    assert pid.i == pytest.approx(-9.0)
    outs = [pid.update(1.0, 0.0, DT) for _ in range(3)]
    for k, u in enumerate(outs, start=1):
        assert u == pytest.approx(1.0 + k * DT)


def test_reset_forgets():
    pid = PID(kp=1.0, ki=1.0, kd=1.0)
    for k in range(10):
        pid.update(1.0, k * 0.1, DT)
    pid.reset()
    assert (pid.p, pid.i, pid.d, pid.output) == (0.0, 0.0, 0.0, 0.0)
    assert pid.update(1.0, 5.0, DT) == pytest.approx(-4.0 - 4.0 * DT)  # P + one I step, no D


def test_non_finite_measurement_holds_and_derivative_spans_the_gap():
    c, kd = 1.0, 0.2
    pid = PID(kp=0.0, ki=1.0, kd=kd)
    for k in range(5):
        pid.update(c * k * DT + 1.0, c * k * DT, DT)  # error 1, measurement ramps
    i_before, out_before = pid.i, pid.output
    for bad in (math.nan, math.inf, -math.inf):
        assert pid.update(1.0, bad, DT) == out_before
        assert pid.i == i_before
    assert pid.update(math.nan, 0.0, DT) == out_before
    # 4 held steps, then the ramp resumes at k = 9: derivative over 5 dt, still -kd c
    pid.update(c * 9 * DT + 1.0, c * 9 * DT, DT)
    assert pid.d == pytest.approx(-kd * c, rel=1e-9)
    assert pid.i == pytest.approx(i_before + DT)


def test_overflow_is_held_not_returned():
    pid = PID(kp=1e308, kd=1e308, output_limits=(0.0, 1.0))
    assert pid.update(1e308, -1e308, DT) == 0.0  # e overflows to inf: held


def test_bad_dt_and_parameters():
    pid = PID()
    for dt in (0.0, -1e-3, math.nan):
        with pytest.raises(ValueError, match="dt"):
            pid.update(0.0, 0.0, dt)
    with pytest.raises(ValueError, match="lo < hi"):
        PID(output_limits=(1.0, 1.0))
    with pytest.raises(ValueError, match="kp"):
        PID(kp=math.nan)
    with pytest.raises(ValueError, match="derivative_tau"):
        PID(derivative_tau=-1.0)


def test_pi_closed_loop_on_first_order_plant_reaches_reference():
    """Eq. (33) plant dT/dt = -a T + b u, exact discretization; the PI's integral must settle
    at the input that holds T = r, u_ss = a r / b, and T at r."""
    a, b, r = 0.2, 0.5, 30.0
    pid = PID(kp=0.5, ki=0.4, output_limits=(0.0, 100.0))
    dt = 0.01
    phi = math.exp(-a * dt)
    temp = 0.0
    for _ in range(20_000):  # 200 s, many closed-loop time constants
        u = pid.update(r, temp, dt)
        temp = phi * temp + (1.0 - phi) * b / a * u
    assert temp == pytest.approx(r, abs=1e-6)
    assert pid.i == pytest.approx(a * r / b, rel=1e-6)


def test_controllers_meet_the_protocol_and_channels():
    for c in (DisplacementPID(kp=1.0, ki=1.0), TemperaturePID(kp=1.0, ki=1.0, prefix="temp_pid"),
              OpenLoopVoltage()):
        assert isinstance(c, Controller)
    c = TemperaturePID(kp=1.0, ki=1.0, prefix="temp_pid")
    out = c.step(0.0, 60.0, {"temperature": 20.0, "displacement": 0.0}, DT)
    assert set(out) == {"voltage"} | {ch.name for ch in c.channels}
    assert {ch.name for ch in c.channels} == {"temp_pid_p", "temp_pid_i", "temp_pid_d"}
    assert all(ch.unit == "V" and ch.role == "internal" for ch in c.channels)


def test_displacement_pid_reads_displacement_and_clamps_voltage():
    c = DisplacementPID(kp=2.0, ki=0.0, v_max=5.0)
    out = c.step(0.0, 1.5, {"displacement": 0.5, "temperature": 99.0}, DT)
    assert out["voltage"] == pytest.approx(2.0) and out["pid_p"] == pytest.approx(2.0)
    assert c.step(0.0, 10.0, {"displacement": 0.0, "temperature": 0.0}, DT)["voltage"] == 5.0
    assert c.step(0.0, -10.0, {"displacement": 0.0, "temperature": 0.0}, DT)["voltage"] == 0.0
    with pytest.raises(KeyError, match="displacement"):
        c.step(0.0, 1.0, {"temperature": 1.0}, DT)


def test_power_actuation_takes_the_square_root():
    r_ohm = 4.0
    c = TemperaturePID(kp=0.5, ki=0.0, v_max=6.0, actuation="power", resistance_ohm=r_ohm)
    assert c.output_unit == "W" and c.channels[0].unit == "W"
    out = c.step(0.0, 30.0, {"temperature": 22.0}, DT)  # P = 0.5 * 8 = 4 W -> V = sqrt(16) = 4
    assert out["voltage"] == pytest.approx(4.0)
    out = c.step(0.0, 300.0, {"temperature": 22.0}, DT)  # power limit v_max^2 / R = 9 W -> 6 V
    assert out["voltage"] == pytest.approx(6.0) and out["pid_p"] == pytest.approx(139.0)
    sq = TemperaturePID(kp=1.0, ki=0.0, actuation="power")  # u = V^2, eq. (33)
    assert sq.output_unit == "V^2"
    assert sq.step(0.0, 9.0, {"temperature": 0.0}, DT)["voltage"] == pytest.approx(3.0)
    assert sq.voltage(4.0, 0.0, DT) == pytest.approx(2.0)


def test_controller_bumpless_reset_in_volts():
    c = DisplacementPID(kp=5.0, ki=1.0, actuation="power", resistance_ohm=4.0)
    c.reset(voltage=3.0)
    assert c.step(0.0, 1.0, {"displacement": 0.0}, DT)["voltage"] == pytest.approx(3.0)
    c.reset(voltage=-3.0)  # clamped to v_min before squaring, not mirrored to +3 V
    assert c.step(0.0, 0.0, {"displacement": 0.0}, DT)["voltage"] == 0.0


def test_controller_validation():
    with pytest.raises(ValueError, match="actuation"):
        DisplacementPID(kp=1.0, ki=0.0, actuation="current")
    with pytest.raises(ValueError, match="v_max"):
        DisplacementPID(kp=1.0, ki=0.0, v_min=2.0, v_max=1.0)
    with pytest.raises(ValueError, match="v_min"):
        DisplacementPID(kp=1.0, ki=0.0, v_min=-1.0)
    with pytest.raises(ValueError, match="resistance_ohm"):
        DisplacementPID(kp=1.0, ki=0.0, resistance_ohm=4.0)
    with pytest.raises(ValueError, match="resistance_ohm"):
        DisplacementPID(kp=1.0, ki=0.0, actuation="power", resistance_ohm=0.0)
    with pytest.raises(ValueError, match="prefix"):
        TemperaturePID(kp=1.0, ki=0.0, prefix="a b")


def test_open_loop_voltage():
    c = OpenLoopVoltage(v_min=0.0, v_max=6.0)
    assert c.step(0.0, math.nan, {}, DT) == {"voltage": 0.0}
    assert c.step(0.0, 2.5, {}, DT) == {"voltage": 2.5}
    assert c.step(0.0, math.nan, {}, DT) == {"voltage": 2.5}
    assert c.step(0.0, 9.0, {}, DT) == {"voltage": 6.0}
    assert c.step(0.0, -1.0, {}, DT) == {"voltage": 0.0}
    c.reset()
    assert c.step(0.0, math.inf, {}, DT) == {"voltage": 0.0}


_values = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf]))


@settings(max_examples=200, deadline=None)
@given(
    gains=st.tuples(st.floats(0, 1e3), st.floats(0, 1e3), st.floats(0, 10.0)),
    tau=st.sampled_from([0.0, 1e-3, 0.05]),
    actuation=st.sampled_from(["voltage", "power"]),
    seq=st.lists(st.tuples(_values, _values, st.floats(1e-5, 0.1)), min_size=1, max_size=60),
    bump=st.one_of(st.none(), st.floats(-10, 10)),
)
def test_no_nan_ever_leaves_and_voltage_within_limits(gains, tau, actuation, seq, bump):
    kp, ki, kd = gains
    v_max = 7.0
    for cls, key in ((DisplacementPID, "displacement"), (TemperaturePID, "temperature")):
        c = cls(kp=kp, ki=ki, kd=kd, v_max=v_max, derivative_tau=tau, actuation=actuation)
        c.reset(voltage=bump)
        for k, (r, y, dt) in enumerate(seq):
            out = c.step(k * dt, r, {key: y}, dt)
            assert all(math.isfinite(v) for v in out.values()), out
            assert 0.0 <= out["voltage"] <= v_max
