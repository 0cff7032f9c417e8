"""The compiled executor (smaexp.compiled.executor) against the Python one (smaexp.loop.steps).

The oracle is the Python loop itself, the reference implementation: the same spec and seed run
through both executors must give every recorded channel bit for bit (np.array_equal with NaN
positions), the same end (status, reason, trip record, row count), the same weight records and
final weights, and the same identification log. Short runs (a few simulated seconds); the
compiled loop comes from numba's on-disk cache after its first compilation.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from smaexp.build import build
from smaexp.compiled.executor import CompiledSteps, choose, plan, unsupported
from smaexp.loop.runner import StopFlag, run_loop
from smaexp.run.session import execute
from smaexp.loop.steps import PythonSteps
from smaexp.spec import load_spec, loads_spec

ROOT = Path(__file__).resolve().parent.parent
THESIS = ROOT / "experiments" / "thesis"
RIG = ROOT / "experiments" / "thesis-rig"
#: what the compiled loop leaves to Python (smaexp.compiled.coverage)
FAULT = "controller.actuation=power"


class MemorySink:
    def __init__(self):
        self.blocks = []

    def write(self, block):
        self.blocks.append({k: np.array(v, copy=True) for k, v in block.items()})

    def columns(self):
        return {k: np.concatenate([b[k] for b in self.blocks]) for k in self.blocks[0]}


def _run(loaded, which, *, on_block=None, block_rows=1000, stop=None):
    b = build(loaded)
    stop = stop or StopFlag()
    cls = CompiledSteps if which == "compiled" else PythonSteps
    ex = cls(b.plant, b.controller, b.safety, stop, b.dt)
    sink = MemorySink()
    res = run_loop(reference=b.reference, n_steps=b.n_steps, dt=b.dt, plant=b.plant,
                   controller=b.controller, safety=b.safety, sinks=[sink], seed=loaded.spec.seed,
                   stop=stop, executor=ex, block_rows=block_rows,
                   on_block=(lambda k, n: on_block(stop, k)) if on_block else None)
    return res, sink.columns(), b


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


def _both(loaded_fn, **kw):
    rp, cp, bp = _run(loaded_fn(), "python", **kw)
    rc, cc, bc = _run(loaded_fn(), "compiled", **kw)
    assert (rp.status, rp.reason, rp.n_steps, rp.trip) == (rc.status, rc.reason, rc.n_steps, rc.trip)
    _same(cp, cc)
    return (rp, cp, bp), (rc, cc, bc)


def _spec(path, *sets):
    return lambda: load_spec(path, list(sets))


@pytest.mark.parametrize("path, sets", [
    (THESIS / "sine_pi.yaml", ["duration=3"]),
    (THESIS / "step_pi.yaml", ["duration=3"]),
    # a PWM drive (duty recorded with the command) and a bias spring beside the mass
    (THESIS / "sine_pi.yaml", ["duration=2", "plant.actuator={kind: pwm, supply_v: 12}",
                               "plant.spring={rate_n_per_mm: 0.2, preload_n: 1.0}"]),
])
def test_pid_displacement_bit_identical(path, sets):
    (rp, cp, _), _ = _both(_spec(path, *sets))
    assert rp.status == "completed" and np.ptp(cp["voltage"]) > 0.5  # the loop really worked


def test_pid_temperature_and_open_loop_bit_identical():
    text = """
name: t
duration: 3
dt: 0.001
seed: 4
reference: {kind: step, initial: 30, final: 60, time: 1}
plant: {kind: simulated_wire}
controller: {kind: pid_temperature, kp: 1.6, ki: 0.5, kd: 0.05, derivative_tau: 0.01}
"""
    (rp, cp, _), _ = _both(lambda: loads_spec(text))
    assert cp["temperature"].max() > 50
    ol = text.replace("controller: {kind: pid_temperature, kp: 1.6, ki: 0.5, kd: 0.05, "
                      "derivative_tau: 0.01}", "controller: {kind: open_loop_voltage, v_max: 5}")
    ol = ol.replace("initial: 30, final: 60", "initial: 2, final: 9")
    (_, cp, _), _ = _both(lambda: loads_spec(ol))
    assert cp["voltage"].max() == 5.0


def _same_adaptive(p, c):
    (_, _, bp), (_, _, bc) = p, c
    tp, wp = bp.controller.drain_weights()
    tc, wc = bc.controller.drain_weights()
    assert np.array_equal(tp, tc) and np.array_equal(wp, wc) and len(tp) > 10
    assert np.array_equal(bp.controller.weight_vector(), bc.controller.weight_vector())
    if hasattr(bp.controller, "command_memory"):  # KP: both memories end where Python's do
        for m in ("identification_memory", "command_memory"):
            mp, mc = getattr(bp.controller, m), getattr(bc.controller, m)
            assert np.array_equal(mp.kappa, mc.kappa) and mp.last_input == mc.last_input
    for kw in ({}, {"in_window": True}, {"last_s": 1.0}):
        assert (np.isnan(bp.controller.identification_rms(**kw)) and np.isnan(bc.controller.identification_rms(**kw))) \
            or bp.controller.identification_rms(**kw) == bc.controller.identification_rms(**kw)


@pytest.mark.parametrize("path, sets", [
    (THESIS / "sine_kp.yaml", ["duration=3"]),
    # Fig. 20 read literally (the command memory driven by the reference); a fixed model
    (THESIS / "sine_kp.yaml", ["duration=2", "controller.command_history=reference"]),
    (THESIS / "fixed_kp.yaml", ["duration=2"]),
    (THESIS / "ident_kp.yaml", ["duration=2"]),   # identification: the reference is T_cmd
])
def test_inverse_kp_bit_identical(path, sets):
    p, c = _both(_spec(path, *sets))
    _same_adaptive(p, c)


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


@pytest.mark.parametrize("sets", [["duration=3"], ["duration=2", "controller.command_history=reference"]])
def test_adaptive_kp_skipping_zero_columns_is_bit_for_bit(sets):
    """The thesis rig's adaptive KP: its 0-18 mm grid's top columns stay zero (the wire moves
    to ~12 mm), which the compiled steps skip (smaexp.models._kp_columns.zero_columns): every
    column, weight and kappa bit for bit, signed zeros included."""
    p, c = _both(_spec(RIG / "sine_kp_thesis.yaml", *sets))
    _same_adaptive(p, c)
    (_, cp_, bp), (_, cc, bc) = p, c
    for k in cp_:
        assert np.array_equal(_bits(cp_[k]), _bits(cc[k])) or np.isnan(cp_[k]).any(), k
    assert np.array_equal(_bits(bp.controller.weight_vector()), _bits(bc.controller.weight_vector()))
    for m in ("identification_memory", "command_memory"):
        kp_, kc_ = getattr(bp.controller, m).kappa, getattr(bc.controller, m).kappa
        assert np.array_equal(_bits(kp_), _bits(kc_))
    kappa = bc.controller.identification_memory.kappa
    assert kappa[:, -3:].max() == 0.0 < kappa[0, 0]   # not vacuous: zero columns were there


def test_inverse_glomap_adaptive_bit_identical():
    # g11 adapting too (the spec's gain is 0), the rate model, and the cooling network
    p, c = _both(_spec(THESIS / "sine_glomap.yaml", "duration=3", "controller.gain=10",
                       f"controller.cooling_model_file={THESIS / 'models' / 'inverse_glomap_ls_cooling.json'}"))
    _same_adaptive(p, c)
    assert p[2].controller.cooling_model is not None


def test_thesis_rig_plant_bit_identical():
    # the junction thermocouple (coupling 0.5, lag 5 s) under the identification run
    p, c = _both(_spec(RIG / "ident_glomap.yaml", "duration=3"))
    _same_adaptive(p, c)
    assert p[2].plant._tc._tau == 5.0


def test_safety_trip_same_row_and_reason():
    (rp, cp, _), _ = _both(_spec(THESIS / "sine_pi.yaml", "duration=3",
                                 "safety.max_temperature_c=35"))
    assert rp.status == "aborted" and rp.trip["interlock"] == "above max_temperature_c"
    assert cp["voltage"][-1] == 0.0 and rp.n_steps < 3000


def test_a_twin_limit_and_no_temperature_limit_compiled_as_in_python():
    """A plant's temperature_limit_c trips at the same row in both executors; with
    max_temperature_c null neither trips on temperature (the compiled limit is NaN)."""
    (rp, _, _), _ = _both(_spec(THESIS / "sine_pi.yaml", "duration=3", "plant.temperature_limit_c=35"))
    assert rp.status == "aborted" and rp.trip["limit"] == 35.0
    (rp, _, bp), (rc, _, _) = _both(_spec(THESIS / "sine_pi.yaml", "duration=3", "plant.temperature_limit_c=35",
                                          "safety.max_temperature_c=null"))
    assert rp.status == rc.status == "completed" and bp.safety.max_temperature_c is None


def test_interrupt_between_blocks():
    def stop_after_first(stop, k):
        stop.set("SIGINT")
    (rp, cp, _), _ = _both(_spec(THESIS / "sine_kp.yaml", "duration=3"), on_block=stop_after_first,
                           block_rows=250)
    assert rp.reason == "interrupted by SIGINT" and rp.n_steps == 251 and cp["voltage"][-1] == 0.0


def test_interrupt_mid_block_at_the_next_call():
    """A stop flag set between two calls of ``run`` inside a block: the next call's first step
    commands 0 V and ends the run, in both executors."""
    out = {}
    for which, cls in (("python", PythonSteps), ("compiled", CompiledSteps)):
        b = build(load_spec(THESIS / "sine_kp.yaml", ["duration=1"]))
        stop = StopFlag()
        ex = cls(b.plant, b.controller, b.safety, stop, b.dt)
        ex.start(1)
        ref = b.reference_values
        assert ex.run(0, ref, 0, 137) == 137 and ex.end is None
        stop.set("SIGTERM")
        assert ex.run(137, ref, 137, 300) == 1 and ex.end == "interrupt"
        out[which] = ex.take()
    assert out["python"][0] == out["compiled"][0] == 138
    _same(out["python"][1], out["compiled"][1])
    assert out["compiled"][1]["voltage"][-1] == 0.0


def test_fallback_and_meta(tmp_path):
    faulty = load_spec(THESIS / "sine_pi.yaml", ["duration=0.2", FAULT])  # not covered
    b = build(faulty)
    ex, name, why = choose(b.plant, b.controller, b.safety, StopFlag(), b.dt)
    assert isinstance(ex, PythonSteps) and name == "python" and why == "power actuation of the PID is not compiled"
    assert unsupported(b.plant, b.controller, b.safety) == why
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=0.2", "outputs.executor=compiled"]), tmp_path)
    meta = json.loads((out.run_dir / "meta.json").read_text())
    assert meta["executor"] == "compiled" and "executor_reason" not in meta
    # auto: a short run stays in Python (the compiled loop would gain little)
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=0.2"]), tmp_path)
    meta = json.loads((out.run_dir / "meta.json").read_text())
    assert meta["executor"] == "python" and "short run" in meta["executor_reason"]
    ex, name, _ = choose(b.plant, b.controller, b.safety, StopFlag(), b.dt, n_steps=10**6)
    assert name == "python"  # an uncovered run stays in Python however long
    pi = build(load_spec(THESIS / "sine_pi.yaml", ["duration=0.2"]))
    assert choose(pi.plant, pi.controller, pi.safety, StopFlag(), pi.dt, n_steps=10**6)[1] == "compiled"
    # what the warm-up reads: only a covered run too short for auto is "short"
    assert plan(pi.plant, pi.controller, pi.safety, n_steps=1000).short
    assert not plan(pi.plant, pi.controller, pi.safety, n_steps=10**6).short
    assert not plan(pi.plant, pi.controller, pi.safety, want="python", n_steps=1000).short
    assert not plan(b.plant, b.controller, b.safety, n_steps=1000).short  # not covered
    out = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=0.2", "outputs.executor=python"]), tmp_path)
    meta = json.loads((out.run_dir / "meta.json").read_text())
    assert meta["executor"] == "python" and meta["executor_reason"] == "asked for the python executor"


def test_compiled_on_an_uncovered_run_is_a_spec_error(tmp_path):
    from smaexp.errors import SmaexpError
    with pytest.raises(SmaexpError, match="cannot run this"):
        execute(load_spec(THESIS / "sine_pi.yaml", ["duration=0.2", FAULT, "outputs.executor=compiled"]),
                tmp_path)
    assert not list((tmp_path / "runs").glob("*")) if (tmp_path / "runs").exists() else True


@pytest.mark.parametrize("command", [["run"], ["sweep", "--grid", "controller.kp=4,8"],
                                     ["tune", "--param", "controller.kp=4..8"]])
def test_a_bad_smaexp_executor_is_one_line_and_exit_code_2(tmp_path, command):
    # a typo in the environment variable: a usage error naming it, no traceback, no run folder
    import os
    import subprocess
    import sys
    env = dict(os.environ, SMAEXP_EXECUTOR="compield")
    out = subprocess.run([sys.executable, "-m", "smaexp", command[0], str(THESIS / "sine_pi.yaml"),
                          *command[1:], "--set", "duration=0.1", "--data", str(tmp_path)],
                         capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "SMAEXP_EXECUTOR='compield'" in lines[0] and "Traceback" not in out.stderr
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").iterdir())


def test_kp_output_sums_as_numpy():
    """KPMemory.output is ``np.sum(theta * kappa)`` (numpy's pairwise summation): the compiled
    copy must round the same way for every grid size, over several levels of halving."""
    from smaexp.compiled._loop_kernel import PAIRWISE_SCRATCH, kp_output
    rng = np.random.default_rng(0)
    for K in (2, 3, 8, 11, 12, 19, 23, 40, 64, 100):
        theta = rng.standard_normal((K, K)) * 10.0 ** rng.uniform(-3, 3, (K, K))
        kappa = rng.uniform(0, 1, (K, K))
        assert kp_output(theta, kappa, np.empty(K * K + PAIRWISE_SCRATCH)) == float(np.sum(theta * kappa))


def test_safety_kernel_trips_as_safety():
    """The compiled safety check against smaexp.safety.Safety on random readings that cross
    every interlock: same voltages, same trips (record made from the kernel's values)."""
    from smaexp.compiled import _loop_kernel as L
    from smaexp.compiled.executor import CompiledSteps
    from smaexp.safety import Safety
    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(300):
        kw = dict(max_current_a=None if trial % 7 == 0 else 2.5, stuck_s=0.01,
                  sensor_range_c=None if trial % 5 == 0 else (-40.0, 400.0))
        if trial % 4 == 2:  # no jump limits: the readings can leave the sensor's range
            kw.update(max_temperature_jump_c=None, max_displacement_jump_mm=None,
                      max_temperature_c=1000.0, max_power_w=None, max_current_a=None)
        held = trial % 6 == 1  # a stuck temperature reading
        held_d = trial % 6 == 3  # a stuck displacement reading
        drift = 0.6 if trial % 8 == 5 else 0.0  # towards displacement_max_mm
        py, cs = Safety(**kw), Safety(**kw)
        ex = CompiledSteps.__new__(CompiledSteps)
        ex.safety = cs
        ex._pack_safety(cs)
        temp, disp = 30.0, 5.0
        for k in range(60):
            t = k * 0.001
            r = rng.uniform()
            temp = temp if (r < 0.3 or held) else temp + rng.normal(0, 3 if r < 0.95 else 200)
            disp = disp if (r < 0.3 or held_d) else disp + drift + rng.normal(0, 0.5 if r < 0.97 else 8)
            if r > 0.995:
                temp = np.nan
            elif r > 0.99 and trial % 2:
                disp = np.nan
            v = rng.uniform(-1, 12) if rng.uniform() > 0.01 else np.nan
            cur = rng.uniform(0, 3)
            vp = py.check(t, {"temperature": temp, "displacement": disp, "current": cur}, v)
            vc = L.safety_check(ex.sf, ex.ss, ex.trip, t, temp, disp, cur, v)
            assert vp == vc or (vp != vp and vc != vc)
            if ex.trip[0]:
                ex._record_trip()
                assert cs.trip == py.trip
                seen.add(py.trip["interlock"] + py.trip["channel"])
                break
            assert py.trip is None
    assert len(seen) >= 12, " | ".join(sorted(seen))


def test_a_full_hysteresis_memory_fails_the_run_with_every_row_kept(tmp_path, monkeypatch):
    """The compiled wire's memory of reversal points is an array (CAPACITY); a run that fills it
    ends before the push that would raise inside the kernel (which lost the block's rows): it
    fails saying so, with the rows up to there, bit for bit the Python loop's."""
    import smaexp.compiled.executor as compiled
    from smaexp.store import catalog as store

    monkeypatch.setattr(compiled, "CAPACITY", 5)  # two end points and three reversals
    spec = ["duration=5", "outputs.executor=compiled"]
    out = execute(load_spec(THESIS / "sine_pi.yaml", spec), tmp_path / "c")
    assert out.meta["status"] == "failed" and "hysteresis memory is full (5 reversal points" in out.meta["reason"]
    got = store.read_signals_table(out.run_dir)
    assert 0 < got.num_rows == out.meta["n_samples"] < 5000
    monkeypatch.undo()
    ref = execute(load_spec(THESIS / "sine_pi.yaml", ["duration=5", "outputs.executor=python"]), tmp_path / "p")
    assert ref.meta["status"] == "completed"  # the Python wire's memory is a list: no such limit
    want = store.read_signals_table(ref.run_dir).slice(0, got.num_rows)
    for name in got.column_names:
        assert np.array_equal(got.column(name).to_numpy(), want.column(name).to_numpy(), equal_nan=True), name
