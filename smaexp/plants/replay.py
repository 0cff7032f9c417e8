"""A recorded run as a plant: feeds measured signals to the runner (meets ``protocols.Plant``).

The applied voltage is **ignored**: the replay is open loop. Whatever the controller commands,
the plant reports the recorded ``displacement`` (mm) and ``temperature`` (deg C) at the
runner's times ``t_k = k dt``. That is what replay is for: identification over real data
(an adaptive model's identification memory is driven by measurements only), checking a
controller's internal signals and a pipeline on a recording, reproducing a dataset's metrics.
It is not a simulation of how the wire would have answered another command.

Channels (outputs of :meth:`ReplayPlant.step`):

=====================  ======  ==============================================================
channel                unit    what
=====================  ======  ==============================================================
displacement           mm      recorded displacement (required in the recording)
temperature            degC    recorded temperature (required; "C" is read as degC)
voltage_recorded       V       the voltage applied in the recording (if recorded); the
                               runner's own ``voltage`` column is the new controller's command
current_recorded       A       the recorded current (if recorded); kept apart from ``current``
                               so that the power interlock does not multiply a recorded
                               current by a command that never drove it
reference_recorded     (rec.)  the recording's reference (if recorded)
=====================  ======  ==============================================================

Resampling to the runner's ``dt`` (always explicit, never guessed):

- ``exact``: the recording's step must equal ``dt`` within 1e-9 relative (every step);
  sample k is recorded row k. Otherwise a :class:`ReplayError` naming the recording's step.
- ``linear``: linear interpolation at ``t_k`` (a NaN neighbour gives NaN).
- ``hold``: zero-order hold, the last recorded sample at or before ``t_k``.

Length: ``n_steps`` rows need ``(n_steps - 1) dt`` s of recording (rows at 0 .. (n-1) dt);
longer is a :class:`ReplayError` (key ``duration``). The runner asks for one measurement
after its last row (never recorded); the replay holds the last sample for it.

Safety interlocks see the recorded signals: a NaN sample trips the sensor-dropout interlock,
and the stuck-sensor interlock (``stuck_s``) may trip if the controller's command moves while a
recorded signal sits still; set ``safety: {stuck_s: null}`` in the spec for such recordings.

The plant does no file I/O: it gets arrays (the spec section reads the run or file).
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..protocols import Channel

__all__ = ["ReplayPlant", "ReplayError", "RESAMPLE", "EXACT_RTOL"]

RESAMPLE = ("exact", "linear", "hold")
#: relative tolerance of ``resample: exact`` on the recording's step
EXACT_RTOL = 1e-9

#: recording column -> (channel name, expected unit or None, description)
_OUTPUTS: dict[str, tuple[str, str | None, str]] = {
    "displacement": ("displacement", "mm", "recorded displacement (replayed)"),
    "temperature": ("temperature", "degC", "recorded temperature (replayed)"),
    "voltage": ("voltage_recorded", "V", "voltage applied in the recording (the replay ignores "
                                         "the command)"),
    "current": ("current_recorded", "A", "current in the recording"),
    "reference": ("reference_recorded", None, "reference of the recording"),
}
_REQUIRED = ("displacement", "temperature")
#: spellings of degrees Celsius in datasets (the simulated plants write "C", imports "degC")
_CELSIUS = ("C", "degC", "deg C", "°C")


class ReplayError(ValueError):
    """A recording that does not fit the run; ``key`` is the spec key it concerns
    (``resample``, ``duration`` or ``run``)."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


class ReplayPlant:
    """Recorded signals replayed at the runner's step (see the module docstring).

    Parameters
    ----------
    t : array
        Recorded times (s), finite and strictly increasing; shifted to start at 0.
    signals : mapping
        Recorded columns by canonical name (``displacement`` mm and ``temperature`` degC
        required; ``voltage``, ``current``, ``reference`` optional; others are ignored), each
        as long as ``t``.
    dt : float
        The runner's step (s), > 0.
    resample : ``"exact"`` | ``"linear"`` | ``"hold"``
    n_steps : int or None
        Rows the run will have; checked against the recording's length. None: as many as the
        recording holds at ``dt``.
    units : mapping or None
        Units of ``signals`` (``displacement`` must be mm and ``temperature`` degC when
        given; the reference's unit is passed on).
    source : str
        Where the recording came from (run id or file), for messages.
    """

    def __init__(self, t, signals: Mapping[str, Sequence[float]], *, dt: float, resample: str,
                 n_steps: int | None = None, units: Mapping[str, str] | None = None,
                 source: str = "recording"):
        self.dt = float(dt)
        self.resample = resample
        self.n_steps = n_steps
        self.source = source
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
        if resample not in RESAMPLE:
            raise ReplayError(f"resample must be one of {', '.join(RESAMPLE)}, got {resample!r}",
                              "resample")
        units = dict(units or {})
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if t.size == 0:
            raise ReplayError(f"{source} holds no samples", "run")
        if not np.all(np.isfinite(t)) or (t.size > 1 and not np.all(np.diff(t) > 0)):
            raise ReplayError(f"{source}: time must be finite and strictly increasing", "run")
        t = t - t[0]
        missing = [c for c in _REQUIRED if c not in signals]
        if missing:
            raise ReplayError(f"{source} has no {' or '.join(missing)} column (a replay needs "
                              "displacement and temperature)", "run")
        self.channels: list[Channel] = []
        cols: list[np.ndarray] = []
        for col, (name, unit, desc) in _OUTPUTS.items():
            if col not in signals:
                continue
            v = np.asarray(signals[col], dtype=np.float64).reshape(-1)
            if v.shape != t.shape:
                raise ReplayError(f"{source}: column {col} has {v.size} samples, time has {t.size}",
                                  "run")
            got = units.get(col)
            if unit is not None and got not in (None, "", unit) and not (unit == "degC" and got in _CELSIUS):
                raise ReplayError(f"{source}: {col} is in {got!r}, a replay needs {unit!r}", "run")
            self.channels.append(Channel(name, unit or units.get(col, ""), "measurement", desc))
            cols.append(v)
        values = np.column_stack(cols)

        step = np.diff(t)
        self.recorded_dt = float(np.median(step)) if step.size else math.nan
        t_last = float(t[-1])
        available = int(math.floor(t_last / self.dt * (1 + 1e-12) + 1e-9)) + 1
        if resample == "exact":
            if step.size and np.max(np.abs(step - self.dt)) > EXACT_RTOL * self.dt:
                lo, hi = float(step.min()), float(step.max())
                rng = f"{self.recorded_dt:.6g} s" if hi - lo <= EXACT_RTOL * hi else \
                    f"{self.recorded_dt:.6g} s (median; from {lo:.6g} to {hi:.6g} s)"
                raise ReplayError(f"resample: exact needs the recording's step to equal dt = "
                                  f"{self.dt:g} s (within {EXACT_RTOL:g} relative); the step of "
                                  f"{source} is {rng}; use resample: linear or hold, or set dt "
                                  f"to the recording's step", "resample")
            available = t.size
        n = available if n_steps is None else int(n_steps)
        if n < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        if n > available:
            raise ReplayError(f"the run needs {n} samples at dt = {self.dt:g} s (duration "
                              f"{n * self.dt:g} s) but {source} holds {t_last:g} s "
                              f"({available} samples at that step); the duration must be at most "
                              f"{available * self.dt:g} s", "duration")
        tk = np.arange(n, dtype=np.float64) * self.dt
        if resample == "exact":
            out = values[:n]
        elif resample == "linear":
            out = np.column_stack([np.interp(tk, t, values[:, j]) for j in range(values.shape[1])])
        else:
            idx = np.searchsorted(t, tk + EXACT_RTOL * self.dt, side="right") - 1
            out = values[np.clip(idx, 0, t.size - 1)]
        out = np.vstack([out, out[-1:]])  # the measurement after the last row: held
        self._names = [c.name for c in self.channels]
        self._rows = out.tolist()
        self.n_available = available
        self._k = 0

    def _row(self, k: int) -> dict[str, float]:
        return dict(zip(self._names, self._rows[k]))

    def reset(self, *, seed: int | None = None) -> dict[str, float]:
        """Back to the start of the recording; returns sample 0 (``seed`` is unused)."""
        self._k = 0
        return self._row(0)

    def step(self, voltage: float, dt: float) -> dict[str, float]:
        """Advance one step; ``voltage`` is ignored (see the module docstring). ``dt`` must be
        the step the plant was built for."""
        if abs(float(dt) - self.dt) > EXACT_RTOL * self.dt:
            raise ValueError(f"replay was resampled for dt = {self.dt:g} s, stepped with {dt!r} s")
        if self._k + 1 >= len(self._rows):
            raise RuntimeError(f"replay ran past the end of {self.source}")
        self._k += 1
        return self._row(self._k)
