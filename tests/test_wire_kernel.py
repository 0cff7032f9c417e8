"""The compiled wire kernel gives the Python SimulatedWire's truth bit for bit.

Oracle: the Python plant itself (``SimulatedWire.step``), over runs that exercise every branch
of the model: minor loops (reversals and wiping-out), latent heat, temperature-dependent
convection, phase-dependent resistance, a hot start, load changes, an ambient step, a wire
break, a spring, both drives, non-uniform steps; and random drives and wires (hypothesis).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smaexp.plants import _wire_kernel as K
from smaexp.plants import wire_sim as W
from smaexp.plants.sma import SimulatedWire

TRUTH = ("displacement_true", "temperature_true", "current", "martensite_fraction")
RIG = dict(wire={"diameter_mm": 0.381, "length_mm": 1200.0, "resistance_ohm_per_mm": 0.2 / 25.4},
           thermal={"h_w_m2k": 100.0, "ambient_c": 22.0},
           transformation={"as_c": 62.0, "af_c": 76.0, "ms_c": 55.0, "mf_c": 43.0},
           stroke={"strain_max": 0.0141}, load_g=150.0)
PWM = {"kind": "pwm", "supply_v": 24.0, "max_duty": 0.3}


def python_truth(plant, volts, dts, depth=None):
    """The truth channels, and (last column) the duty the drive records with each command
    (0 for the reset row and for a voltage drive), as the kernel's outputs are laid out."""
    rows = [{**plant.reset(), "duty": 0.0}]
    for v, dt in zip(volts, dts):
        duty = plant.drive(float(v)).get("duty", 0.0)
        rows.append({**plant.step(float(v), float(dt)), "duty": duty})
        if depth is not None:
            depth.append(plant.hysteresis.depth)
    return np.array([[r[k] for k in TRUTH + ("duty",)] for r in rows])


def sweep(n, dt, scale):
    """Two sines: full loops with nested minor loops (about 40 reversals)."""
    t = np.arange(n) * dt
    return scale * np.maximum(0.0, 0.45 + 0.45 * np.sin(2 * np.pi * 0.03 * t)
                              + 0.15 * np.sin(2 * np.pi * 0.31 * t))


CASES = {
    "thesis wire, voltage": (dict(), 6.9),
    "faults: load, ambient, break": (dict(faults=[
        {"kind": "load_change", "at": 12.0, "mass_g": 800.0},
        {"kind": "ambient_step", "at": 20.0, "ambient_c": 30.0},
        {"kind": "noise_burst", "at": 5.0, "channel": "displacement", "sigma": 0.1, "duration": 2.0},
        {"kind": "load_change", "at": 31.0, "mass_g": 300.0},
        {"kind": "wire_break", "at": 55.0}]), 6.9),
    "options and hot start": (dict(wire={"austenite_resistance_ratio": 1.15},
                                   thermal={"h_slope_w_m2k2": 0.5, "latent_heat_j_kg": 30000.0},
                                   transformation={"c_a_mpa_per_c": 7.0}, load_g=300.0,
                                   initial_c=70.0), 6.9),
    "no latent heat, no elasticity": (dict(thermal={"latent_heat": False},
                                           stroke={"elastic": False}), 6.9),
    "pwm": (dict(RIG, actuator=PWM), 14.0),
    "no minor loops (the thesis rig's memory)": (dict(transformation={"minor_loops": False}), 6.9),
    "no minor loops, pwm, spring": (dict(RIG, actuator=PWM, spring={"rate_n_per_mm": 0.35},
                                         transformation={**RIG["transformation"], "minor_loops": False}),
                                    14.0),
    "pwm, spring, load change": (dict(RIG, actuator=PWM, spring={"rate_n_per_mm": 0.35, "preload_n": 5.0},
                                      faults=[{"kind": "load_change", "at": 30.0, "mass_g": 400.0}]), 14.0),
    "pwm, spring, wire break": (dict(RIG, actuator=PWM, spring={"rate_n_per_mm": 0.35, "preload_n": 5.0},
                                     faults=[{"kind": "wire_break", "at": 50.0, "stop_mm": -3.0}]), 14.0),
    "voltage, stiff spring, hot start": (dict(spring={"rate_n_per_mm": 2.0, "preload_n": 2.0},
                                              thermal={"h_slope_w_m2k2": 0.3}, initial_c=80.0), 6.9),
}


@pytest.mark.parametrize("name", list(CASES))
def test_kernel_truth_is_bit_identical_to_the_python_step(name):
    kw, vmax = CASES[name]
    dt = 0.01
    volts = sweep(7000, dt, vmax)
    dts = np.full(len(volts), dt)
    dts[3000:3500] = 0.004          # a stretch of other (and uneven) steps
    dts[3500:3600] = 0.013
    depth = []
    ref = python_truth(SimulatedWire(**kw), volts, dts, depth)
    got = W.run(SimulatedWire(**kw), volts, dts)
    for j, key in enumerate(TRUTH + ("duty",)):
        assert np.array_equal(ref[:, j], got[:, j]), (name, key)
    # the run really went through the model's branches: the whole transformation, and minor
    # loops nested two deep (four reversal points in the memory) that were wiped out again
    xi = ref[:, 3]
    assert xi.min() < 0.05 and xi.max() == 1.0
    assert max(depth) >= 4 and min(depth[-2500:]) < max(depth)


def test_kernel_duty_input_matches_the_voltage_command():
    """duty d given as such vs the voltage supply sqrt(d): equal to rounding."""
    dt = 0.01
    duty = np.clip(sweep(4000, dt, 0.3), 0.0, 0.3)
    kw = dict(RIG, actuator=PWM, spring={"rate_n_per_mm": 0.35})
    a = W.run(SimulatedWire(**kw), duty, dt, duty_input=True)
    b = W.run(SimulatedWire(**kw), 24.0 * np.sqrt(duty), dt)
    np.testing.assert_allclose(a[:, W.O_DUTY], duty_row := np.concatenate([[0.0], duty]), rtol=0, atol=0)
    assert duty_row.max() == pytest.approx(0.3)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="pwm"):
        W.run(SimulatedWire(), duty, dt, duty_input=True)


def test_batch_driver_equals_single_runs():
    dt = 0.02
    drives = [sweep(1500, dt, 10.0), np.concatenate([np.full(400, 9.0), np.zeros(800)])]
    kws = [dict(RIG, actuator=PWM), dict(RIG, actuator=PWM, spring={"rate_n_per_mm": 0.5}),
           dict(RIG, actuator=PWM, thermal={"h_w_m2k": 150.0})]
    pars = np.array([W.pack(SimulatedWire(**kw)) for kw in kws])
    cmd = np.concatenate(drives)
    starts = np.array([0, len(drives[0]), len(cmd)], dtype=np.int64)
    out = np.empty((len(kws), len(cmd) + 2))
    W.simulate_displacement(pars, cmd, np.full(len(cmd), dt), starts, False, 256, out)
    for b, kw in enumerate(kws):
        expect = np.concatenate([W.run(SimulatedWire(**kw), d, dt)[:, W.O_DISP] for d in drives])
        assert np.array_equal(out[b], expect)


def test_full_memory_is_an_error_not_a_wrong_answer():
    p = SimulatedWire()
    volts = sweep(6000, 0.01, 6.9)
    with pytest.raises(IndexError, match="memory full"):
        W.run(p, volts, 0.01, capacity=3)


def test_state_layout_reset_matches_the_plant():
    p = SimulatedWire(spring={"rate_n_per_mm": 0.3}, load_g=250.0)
    st_, mem = np.zeros(K.NSTATE), np.empty((16, 2))
    K.wire_reset(W.pack(p), st_, mem)
    m = p.reset()
    assert st_[K.S_DISP] == m["displacement_true"] and st_[K.S_T] == m["temperature_true"]
    assert st_[K.S_XI] == m["martensite_fraction"] and st_[K.S_SHIFT] == p.hysteresis.shift_c
    assert int(st_[K.S_N]) == 2 and mem[0, 0] == math.inf and mem[1, 0] == -math.inf


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(levels=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=8),
       hold=st.integers(20, 300), spring=st.sampled_from([None, 0.1, 1.5]),
       pwm=st.booleans(), h1=st.sampled_from([0.0, 0.4]), dt=st.sampled_from([0.001, 0.01, 0.05]))
def test_random_drives_and_wires_are_bit_identical(levels, hold, spring, pwm, h1, dt):
    kw = dict(RIG, thermal={"h_w_m2k": 100.0, "h_slope_w_m2k2": h1})
    if pwm:
        kw["actuator"] = {"kind": "pwm", "supply_v": 24.0}
    if spring is not None:
        kw["spring"] = {"rate_n_per_mm": spring, "preload_n": 1.0}
    vmax = 12.0 if pwm else 6.9
    volts = np.repeat(np.array(levels) * vmax, hold)
    dts = np.full(len(volts), dt)
    ref = python_truth(SimulatedWire(**kw), volts, dts)
    got = W.run(SimulatedWire(**kw), volts, dts)
    assert np.array_equal(ref, got)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(levels=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=8), hold=st.integers(20, 300),
       spring=st.sampled_from([None, 0.3]), minor=st.booleans())
def test_the_current_curves_sine_is_kept_with_the_curve(levels, hold, spring, minor):
    # S_SH is sin(pi/2 S_ZS) of the current curve, set wherever the curve is (a reversal, a
    # wiping-out, a reset, a load or ambient event): the fraction and slope divide by it every
    # step, so one stale value would bend the curve without failing anything else
    p = SimulatedWire(spring=None if spring is None else {"rate_n_per_mm": spring},
                      transformation={"minor_loops": minor})
    par = W.pack(p)
    st_, mem = np.zeros(K.NSTATE), np.empty((256, 2))
    K.wire_reset(par, st_, mem)
    volts = np.repeat(np.asarray(levels) * 6.9, hold)
    for i, v in enumerate(volts):
        if i == len(volts) // 2:
            K.wire_event(par, st_, mem, K.EV_AMBIENT, 30.0)
        K.wire_step(par, st_, mem, float(v), 0.01)
        assert st_[K.S_SH] == math.sin(0.5 * math.pi * st_[K.S_ZS]), i
