"""Issue 9's two start-up defects of the inverse KP controller, fixed; and issue 12.1's bounded
memory of the inverse controllers.

Oracles: the projected weights (eq. (26) applied by hand), a fresh model fed the wire's history
then the reference (the command's definition), a hand-built clockwise inverse model of the
simulated wire (its branches and gap from the wire's transformation temperatures), and plain
numpy over the same errors for the identification log.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smaexp.control.inverse import InverseGloMapController, InverseKPController
from smaexp.control.inverse_base import IdentificationLog
from smaexp.control.pid import TemperaturePID
from smaexp.models.glomap import GloMapModel
from smaexp.models.kp import KPModel, eq28_weights
from smaexp.plants.sma import SimulatedWire

WIDE = dict(ambient_c=-1e9, max_temperature_cmd_c=1e9)


def tpid():
    return TemperaturePID(kp=1.6, ki=0.5, prefix="temp_pid")


# The simulated Flexinol wire by hand: 500 g on 0.0730 mm^2 is 67.2 MPa, which shifts the
# 68/78/52/42 C transformation temperatures by 6.72 C (10 MPa/C); the stroke (xi 1 -> 0) is
# 16.764 mm of strain less the elastic stretch change, 17.249 mm.
AS, AF, MS, MF, STROKE = 74.72, 84.72, 58.72, 48.72, 17.249


def heating_branch_c(d):
    """Temperature of the major heating branch at displacement d (cosine kinetics)."""
    xi = np.clip(1.0 - np.asarray(d) / STROKE, 0.0, 1.0)
    return AS + (AF - AS) / np.pi * np.arccos(2.0 * xi - 1.0)


def clockwise_model() -> KPModel:
    """A hand-built inverse of the simulated wire's major loop (K = 20 over -1..18 mm, a = 1
    mm, operator (0, 0) saturated from d = 0 on): the column sums follow the heating branch
    node by node and the first off-diagonal carries the gap, -(As - Mf) = -26 C, so the
    descending branch is the heating branch less 26 C, the wire's cooling branch (both cosine
    branches are 10 C wide). Row and column sums are >= 0: every monotone path is monotone."""
    K = 20
    nodes = heating_branch_c(np.arange(K))  # T_h at d = 0, 1, ..., 19 mm
    th = np.zeros((K, K))
    th[0, 0] = nodes[0]
    for k in range(1, K):
        th[k - 1, k] = -(AS - MF)
        th[k, k] = nodes[k] - nodes[k - 1] + (AS - MF)
    return KPModel(K=K, input_range=(-1.0, 18.0), theta_init=th)


# -- (a) the initial weights are projected when the controller is built ---------------------------

def test_initial_weights_projected_when_built():
    model = KPModel(K=10, input_range=(0.0, 18.0), theta_init="eq28")  # off-diagonals < 0
    ctrl = InverseKPController(model, bounds="nonnegative", adapt=True, adapt_range=(5.0, 16.0),
                               temp_pid=tpid(), **WIDE)
    projected = np.clip(np.triu(eq28_weights(10)), 0.0, None)
    np.testing.assert_array_equal(model.theta_, projected)
    # the first command (the wire outside the adaptation window: no update yet) already comes
    # from the projected weights; no jump when adaptation starts
    ref = KPModel(K=10, input_range=(0.0, 18.0), theta_init=projected)
    c0 = ctrl.step(0.0, 8.0, {"displacement": 0.0, "temperature": 20.0}, 1e-3)
    assert c0["temperature_cmd"] == ref.predict([0.0, 8.0])[-1]
    ctrl.reset()
    np.testing.assert_array_equal(model.theta_, projected)


def test_fixed_model_is_used_as_given():
    model = KPModel(K=10, input_range=(0.0, 18.0), theta_init="eq28")
    InverseKPController(model, bounds="nonnegative", adapt=False, temp_pid=tpid())
    np.testing.assert_array_equal(model.theta_, np.triu(eq28_weights(10)))


# -- (b) the command memory starts from, and stays with, the wire ---------------------------------

def test_after_an_overshoot_the_command_is_on_the_descending_path():
    """The wire has risen to 16 mm; the reference is 8 mm. The wire must come down: the command
    is the model's descending path from 16 to 8 (the cooling side of the gap), not the
    ascending value at 8 that a reference-driven memory gives."""
    dt = 1e-3
    d = np.linspace(0.0, 16.0, 200)
    model = clockwise_model()
    out = {}
    for hist in ("wire", "reference"):
        ctrl = InverseKPController(clockwise_model(), adapt=False, temp_pid=tpid(),
                                   command_history=hist, **WIDE)
        for k, x in enumerate(d):
            tc = ctrl.step(k * dt, 8.0, {"displacement": x, "temperature": 80.0}, dt)
        out[hist] = tc["temperature_cmd"]
    assert out["wire"] == model.predict(np.r_[d, 8.0])[-1]
    assert out["reference"] == model.predict(np.full(d.size, 8.0))[-1]
    assert out["wire"] == pytest.approx(heating_branch_c(8.0) - (AS - MF), abs=0.5)  # cooling
    assert out["reference"] == pytest.approx(heating_branch_c(8.0), abs=0.5)        # heating


def test_a_wire_at_full_stroke_comes_back_with_the_wire_history():
    """Closed loop on the simulated wire, started hot (fully austenite, ~17 mm) with a standing
    8 mm reference: from the wire's history the command cools it through the gap and it comes
    down; a memory driven by the reference alone keeps the command on the heating branch and
    the hysteresis holds the wire at full stroke (issue 9's runaway)."""
    dt = 0.002
    final = {}
    for hist in ("wire", "reference"):
        plant = SimulatedWire(initial_c=95.0, seed=1)
        meas = plant.reset()
        assert meas["displacement_true"] > 16.5
        ctrl = InverseKPController(clockwise_model(), adapt=False, temp_pid=tpid(),
                                   ambient_c=20.0, command_history=hist)
        for k in range(int(8.0 / dt)):
            meas = plant.step(ctrl.step(k * dt, 8.0, meas, dt)["voltage"], dt)
        final[hist] = meas["displacement_true"]
    assert abs(final["wire"] - 8.0) < 1.0
    assert final["reference"] > 16.5


def test_the_first_command_starts_from_the_measured_wire():
    """At t = 0 the wire reads ~0 mm (cold, at its lower stop): the command is the model
    advanced from that reading to r(0); a wire that starts hot is taken where it is."""
    model = clockwise_model()
    ctrl = InverseKPController(clockwise_model(), adapt=False, temp_pid=tpid(), **WIDE)
    c = ctrl.step(0.0, 4.0, {"displacement": 0.003, "temperature": 20.0}, 1e-3)
    assert c["temperature_cmd"] == model.predict([0.003, 4.0])[-1]
    ctrl.reset()
    c = ctrl.step(0.0, 4.0, {"displacement": 17.0, "temperature": 95.0}, 1e-3)
    assert c["temperature_cmd"] == model.predict([17.0, 4.0])[-1]
    assert c["temperature_cmd"] < 60.0


# -- issue 12.1: nothing grows with the run ------------------------------------------------------

def test_identification_log_matches_numpy_and_stays_bounded():
    rng = np.random.default_rng(3)
    dt = 0.01
    n = 30000  # 300 s: past 2048 bins of 0.1 s, so the bins merge (once)
    t = np.arange(n) * dt
    e = rng.normal(0.0, 1.0, n) * (1.0 + t / 100.0)
    e[rng.random(n) < 0.05] = np.nan
    inside = rng.random(n) < 0.7
    log = IdentificationLog(bin_s=0.1, max_bins=2048)
    for k in range(n):
        log.add(t[k], e[k], bool(inside[k]))
    assert len(log._s) == 2048 and log._w == pytest.approx(0.2)
    ok = np.isfinite(e)
    rms = lambda m: float(np.sqrt(np.mean(e[m] ** 2)))  # noqa: E731
    assert log.rms() == pytest.approx(rms(ok), rel=1e-12)
    assert log.rms(in_window=True) == pytest.approx(rms(ok & inside), rel=1e-12)
    # spans resolve to whole bins (0.2 s wide now): 75 s is an exact number of bins
    t_end = t[-1]
    assert log.rms(last_s=75.0) == pytest.approx(
        rms(ok & (t >= round((t_end - 75.0) / 0.2) * 0.2 - 1e-9)), rel=1e-12)
    assert log.rms(span=(20.0, 40.0)) == pytest.approx(rms(ok & (t >= 20.0 - 1e-9) & (t < 40.0 - 1e-9)),
                                                       rel=1e-12)
    # the same figures from a stored run's columns, block by block
    log2 = IdentificationLog(bin_s=0.1, max_bins=2048)
    for a in range(0, n, 4096):
        log2.add_block(t[a:a + 4096], e[a:a + 4096], inside[a:a + 4096])
    assert log2.rms(last_s=75.0, in_window=True) == pytest.approx(
        log.rms(last_s=75.0, in_window=True), rel=1e-12)


@pytest.mark.parametrize("make", ["kp", "glomap"])
def test_drain_weights_hands_over_every_record_once(make):
    def ctrl():
        if make == "kp":
            return InverseKPController(KPModel(K=6, input_range=(0.0, 18.0)), temp_pid=tpid(),
                                       weights_every_s=0.05)
        return InverseGloMapController(GloMapModel(1, 3, (0.0, 15.0), True), temp_pid=tpid(),
                                       weights_every_s=0.05)

    a, b = ctrl(), ctrl()
    dt = 1e-3
    drained_t, drained_w = [], []
    for k in range(3000):
        meas = {"displacement": 8 + 6 * math.sin(k * 2e-3), "temperature": 60 + 10 * math.cos(k * 1.7e-3)}
        a.step(k * dt, 8.0, meas, dt)
        b.step(k * dt, 8.0, meas, dt)
        if k % 700 == 699:
            t, W = b.drain_weights()
            drained_t.append(t)
            drained_w.append(W)
    rest_t, rest_w, names = b.weights_history()
    t_all, w_all, _ = a.weights_history()
    np.testing.assert_array_equal(np.concatenate(drained_t + [rest_t]), t_all)
    np.testing.assert_array_equal(np.vstack(drained_w + [rest_w]), w_all)
    assert t_all.size == 60 and w_all.shape[1] == len(names)
    t, W = b.drain_weights()
    assert t.size == rest_t.size and b.weights_history()[0].size == 0


# -- GLO-MAP with a cooling-branch network (the stall of issue 9's grid) -------------------------

def branch_networks():
    """g11 fitted to the hand heating branch and to the cooling branch (26 C lower)."""
    d = np.linspace(0.5, 16.5, 400)
    heat = GloMapModel(1, 3, (0.0, 15.0), True).fit(d, heating_branch_c(d))
    cool = GloMapModel(1, 3, (0.0, 15.0), True).fit(d, heating_branch_c(d) - (AS - MF))
    return heat, cool


def test_glomap_command_takes_the_branch_the_wire_must_take():
    heat, cool = branch_networks()
    c = InverseGloMapController(heat, cooling_model=cool, branch_band_mm=0.5, adapt=False,
                                temp_pid=tpid(), **WIDE)
    for d, w in ((4.0, 1.0), (12.0, 0.0), (8.0, 0.5), (8.2, 0.3)):
        c.reset()
        tc = c.step(0.0, 8.0, {"displacement": d, "temperature": 60.0}, 1e-3)["temperature_cmd"]
        want = w * heat.predict([8.0])[0] + (1 - w) * cool.predict([8.0])[0]
        assert tc == pytest.approx(want, abs=1e-9)


def test_glomap_branch_networks_adapt_on_their_own_branch_only():
    heat, cool = branch_networks()
    c = InverseGloMapController(heat, cooling_model=cool, gain=10.0, temp_pid=tpid())
    h0, c0 = heat.coef_.copy(), cool.coef_.copy()
    dt = 1e-3
    for k in range(2000):  # the wire rises at 2 mm/s, 20 C off the branch
        c.step(k * dt, 8.0, {"displacement": 2.0 + 2.0 * k * dt, "temperature": 99.0}, dt)
    assert not np.array_equal(heat.coef_, h0)
    np.testing.assert_array_equal(cool.coef_, c0)


def test_glomap_with_a_cooling_network_follows_the_descent():
    """A heating-branch network alone commands temperatures above the cooling branch for every
    displacement: once up, the wire never comes down (the stall of issue 9's grid)."""
    heat, cool = branch_networks()
    dt = 0.002
    t = np.arange(int(40 / dt)) * dt
    r = 8.0 - 4.0 * np.cos(2 * np.pi * 0.05 * t)
    span = {}
    for name, cm in (("heating only", None), ("both branches", cool)):
        plant = SimulatedWire(seed=1)
        meas = plant.reset()
        c = InverseGloMapController(GloMapModel(1, 3, (0.0, 15.0), True, coef_init=heat.coef_),
                                    cooling_model=cm, adapt=False, temp_pid=tpid(),
                                    ambient_c=20.0)
        d = []
        for k in range(t.size):
            meas = plant.step(c.step(t[k], r[k], meas, dt)["voltage"], dt)
            d.append(meas["displacement_true"])
        late = t > 20
        span[name] = float(np.ptp(np.asarray(d)[late]))
    assert span["heating only"] < 1.0
    assert span["both branches"] > 6.0
