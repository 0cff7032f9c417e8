"""Synthetic open-loop recordings of a simulated wire with known parameters (for tests, benchmarks
and trying the twin without a rig).

:func:`record` drives a :class:`~smaexp.plants.sma.SimulatedWire` (Python plant: the LVDT's
noise, quantization and offset included) with a duty or voltage sequence held over each
step, exactly as the runner does, and returns a :class:`~smaexp.ident.recordings.Recording`.
:func:`ramps`, :func:`steps` and :func:`loops` make the drive sequences a lab uses for
identification: triangles, staircases, and nested partial cycles (minor loops).
:func:`record_plant` does the same for any plant (a wire of another kind, e.g. ``KPWire``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..plants.sma import SimulatedWire
from .recordings import Recording


def ramps(duration_s: float, dt: float, peak: float, *, rest_s: float = 5.0) -> np.ndarray:
    """Rest, a ramp up to ``peak``, a hold, a ramp down, rest (a quarter each of the middle)."""
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    mid = duration_s - 2 * rest_s
    knots = [0.0, rest_s, rest_s + 0.4 * mid, rest_s + 0.6 * mid, duration_s - rest_s, duration_s]
    return np.interp(t, knots, [0.0, 0.0, peak, peak, 0.0, 0.0])


def steps(levels, hold_s: float, dt: float) -> np.ndarray:
    """A staircase: each level held ``hold_s`` seconds."""
    n = int(round(hold_s / dt))
    return np.concatenate([np.full(n, float(v)) for v in levels] + [[float(levels[-1])]])


def loops(duration_s: float, dt: float, peak: float) -> np.ndarray:
    """Nested partial cycles: up to peak, down to 30 %, up to 80 %, down to 50 %, up to peak,
    down to 0 (piecewise linear), then rest."""
    t = np.arange(int(round(duration_s / dt)) + 1) * dt
    fr = np.array([0.0, 0.02, 0.2, 0.32, 0.44, 0.52, 0.66, 0.85, 1.0])
    lv = np.array([0.0, 0.0, 1.0, 0.3, 0.8, 0.5, 1.0, 0.0, 0.0]) * peak
    return np.interp(t, fr * duration_s, lv)


def record_plant(plant, drive: np.ndarray, dt: float, *, supply_v: float | None = None,
                 name: str = "synthetic", substeps: int = 1, truth: tuple[str, ...] = ()) -> Recording:
    """Run any plant (``smaexp.protocols.Plant``, reset here) on ``drive``: a duty of a PWM
    supply of ``supply_v`` volts (the voltage of equal mean power is applied,
    ``supply_v sqrt(duty)``), or volts when ``supply_v`` is None; sample k held from t_k to
    t_(k+1), in ``substeps`` plant steps of ``dt / substeps``. The recorded position is the
    plant's measured displacement; the channels named in ``truth`` go to ``Recording.truth``."""
    drive = np.asarray(drive, dtype=np.float64)
    volts = drive if supply_v is None else supply_v * np.sqrt(np.clip(drive, 0.0, None))
    h = dt / substeps
    pos = np.empty(len(drive))
    extra = {ch: np.empty(len(drive)) for ch in truth}
    m = plant.reset()
    for k in range(len(drive)):
        pos[k] = m["displacement"]
        for ch, arr in extra.items():
            arr[k] = m[ch]
        if k + 1 < len(drive):
            v = float(volts[k])
            for _ in range(substeps):
                m = plant.step(v, h)
    return Recording(name=name, run_id=name, run_dir=Path(name), t=np.arange(len(drive)) * dt,
                     position=pos, drive=drive.copy(),
                     drive_kind="voltage" if supply_v is None else "duty", supply_v=supply_v,
                     truth=extra)


def record(plant: Mapping[str, Any], drive: np.ndarray, dt: float, *, seed: int = 0,
           name: str = "synthetic", duty: bool = True) -> Recording:
    """:func:`record_plant` of the simulated wire ``plant`` (a simulated_wire mapping): ``drive``
    a duty of its PWM supply, or volts with ``duty=False``; the position is its LVDT's reading
    (noise and offset of the plant's ``lvdt``)."""
    kw = {k: v for k, v in plant.items() if k != "kind"}
    if kw.get("supply_v") is not None:
        kw["supply_v"] = tuple(kw["supply_v"])
    wire = SimulatedWire(seed=seed, **kw)
    supply = wire.run_metadata().get("supply_v")
    if duty and supply is None:
        raise ValueError("a duty drive needs a plant with a pwm actuator")
    return record_plant(wire, drive, dt, supply_v=supply if duty else None, name=name)
