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

Memory: the recording is read as the run goes, a chunk at a time (:meth:`ReplayPlant.streaming`
takes a function that returns a fresh iterator over column chunks, e.g. a stored run's row
groups), and resampled a block of ``BLOCK`` steps at a time; the plant holds one block and the
recorded samples it spans, whatever the recording's length. Built, it has read the whole
recording once (its time column), so a recording that does not fit the run is an error before
the run starts. Same values as resampling the whole recording at once: ``np.interp`` and the
hold's ``searchsorted`` use only the samples around each ``t_k``, and the plant keeps them.

The plant does no file I/O: it gets arrays, or chunks from a reader that the spec section
hands it (which reads the run or file).
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

from ..protocols import Channel

__all__ = ["ReplayPlant", "ReplayError", "RESAMPLE", "EXACT_RTOL", "BLOCK", "COLUMNS"]

RESAMPLE = ("exact", "linear", "hold")
#: relative tolerance of ``resample: exact`` on the recording's step
EXACT_RTOL = 1e-9
#: steps resampled at a time
BLOCK = 4096

#: a function returning a fresh iterator over chunks of the recording: dicts of equal-length
#: arrays by column name, ``t`` included, in time order
Chunks = Callable[[], Iterable[Mapping[str, np.ndarray]]]

#: recording column -> (channel name, expected unit or None, description)
_OUTPUTS: dict[str, tuple[str, str | None, str]] = {
    "displacement": ("displacement", "mm", "recorded displacement (replayed)"),
    "temperature": ("temperature", "degC", "recorded temperature (replayed)"),
    "voltage": ("voltage_recorded", "V", "voltage applied in the recording (the replay ignores "
                                         "the command)"),
    "current": ("current_recorded", "A", "current in the recording"),
    "reference": ("reference_recorded", None, "reference of the recording"),
}
#: the recording's columns a replay reads (the others are ignored)
COLUMNS = tuple(_OUTPUTS)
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

    :meth:`streaming` builds the same plant from a recording read in chunks.
    """

    def __init__(self, t, signals: Mapping[str, Sequence[float]], *, dt: float, resample: str,
                 n_steps: int | None = None, units: Mapping[str, str] | None = None,
                 source: str = "recording"):
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        cols = {"t": t}
        for col in _OUTPUTS:
            if col in signals:
                v = np.asarray(signals[col], dtype=np.float64).reshape(-1)
                if v.shape != t.shape:
                    raise ReplayError(f"{source}: column {col} has {v.size} samples, time has "
                                      f"{t.size}", "run")
                cols[col] = v
        self._setup(lambda: iter([cols]), list(signals), dt=dt, resample=resample,
                    n_steps=n_steps, units=units, source=source)

    @classmethod
    def streaming(cls, chunks: Chunks, columns: Sequence[str], *, dt: float, resample: str,
                  n_steps: int | None = None, units: Mapping[str, str] | None = None,
                  source: str = "recording") -> "ReplayPlant":
        """The plant of a recording read in chunks: ``chunks()`` returns a fresh iterator
        over dicts of arrays (``t`` and the recording's ``columns``), in time order; it is
        read once here (checks) and again from the start at every :meth:`reset`."""
        self = cls.__new__(cls)
        self._setup(chunks, list(columns), dt=dt, resample=resample, n_steps=n_steps,
                    units=units, source=source)
        return self

    def _setup(self, chunks: Chunks, columns: list[str], *, dt, resample, n_steps, units, source) -> None:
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
        missing = [c for c in _REQUIRED if c not in columns]
        self.channels: list[Channel] = []
        self._cols: list[str] = []
        for col, (name, unit, desc) in _OUTPUTS.items():
            if col not in columns:
                continue
            got = units.get(col)
            if unit is not None and got not in (None, "", unit) and not (unit == "degC" and got in _CELSIUS):
                raise ReplayError(f"{source}: {col} is in {got!r}, a replay needs {unit!r}", "run")
            self.channels.append(Channel(name, unit or units.get(col, ""), "measurement", desc))
            self._cols.append(col)
        self._chunks = chunks
        count, t_last, lo, hi, worst = self._scan(missing)
        self.recorded_dt = t_last / (count - 1) if count > 1 else math.nan  # the mean step
        available = int(math.floor(t_last / self.dt * (1 + 1e-12) + 1e-9)) + 1
        if resample == "exact":
            if count > 1 and worst > EXACT_RTOL * self.dt:
                rng = f"{self.recorded_dt:.6g} s" if hi - lo <= EXACT_RTOL * hi else \
                    f"{self.recorded_dt:.6g} s (mean; from {lo:.6g} to {hi:.6g} s)"
                raise ReplayError(f"resample: exact needs the recording's step to equal dt = "
                                  f"{self.dt:g} s (within {EXACT_RTOL:g} relative); the step of "
                                  f"{source} is {rng}; use resample: linear or hold, or set dt "
                                  f"to the recording's step", "resample")
            available = count
        n = available if n_steps is None else int(n_steps)
        if n < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        if n > available:
            raise ReplayError(f"the run needs {n} samples at dt = {self.dt:g} s (duration "
                              f"{n * self.dt:g} s) but {source} holds {t_last:g} s "
                              f"({available} samples at that step); the duration must be at most "
                              f"{available * self.dt:g} s", "duration")
        self._n = n
        self._names = [c.name for c in self.channels]
        self.n_available = available
        self.reset()

    def _scan(self, missing: list[str]) -> tuple[int, float, float, float, float]:
        """One pass over the recording's time: its checks, and (samples, last time, smallest,
        largest step, largest |step - dt|), times shifted to start at 0."""
        count, t0, prev = 0, None, None
        lo, hi, worst = math.inf, -math.inf, 0.0
        for chunk in self._chunks():
            t = np.asarray(chunk["t"], dtype=np.float64).reshape(-1)
            if not t.size:
                continue
            if t0 is None:
                t0 = t[0]
                if missing:  # after the first sample: an empty recording says so first
                    break
            if not np.all(np.isfinite(t)):
                raise ReplayError(f"{self.source}: time must be finite and strictly increasing", "run")
            ts = t - t0
            step = np.diff(ts) if prev is None else np.diff(np.concatenate([[prev], ts]))
            if step.size:
                if not np.all(step > 0):
                    raise ReplayError(f"{self.source}: time must be finite and strictly increasing", "run")
                lo, hi = min(lo, float(step.min())), max(hi, float(step.max()))
                worst = max(worst, float(np.max(np.abs(step - self.dt))))
            count += t.size
            prev = ts[-1]
        if t0 is None:
            raise ReplayError(f"{self.source} holds no samples", "run")
        if missing:
            raise ReplayError(f"{self.source} has no {' or '.join(missing)} column (a replay needs "
                              "displacement and temperature)", "run")
        return count, float(prev), lo, hi, worst

    # -- the recording, a window at a time ------------------------------------------------------

    def _pull(self) -> bool:
        """Append the next chunk of the recording to the window; False at its end."""
        for chunk in self._it:
            t = np.asarray(chunk["t"], dtype=np.float64).reshape(-1)
            if not t.size:
                continue
            if self._t0 is None:
                self._t0 = t[0]
            v = np.column_stack([np.asarray(chunk[c], dtype=np.float64).reshape(-1) for c in self._cols])
            self._wt = np.concatenate([self._wt, t - self._t0])
            self._wv = np.concatenate([self._wv, v])
            return True
        self._done = True
        return False

    def _drop(self, keep_from: int) -> None:
        """Forget the window's rows before ``keep_from`` (an index into the window)."""
        if keep_from > 0:
            self._wt, self._wv = self._wt[keep_from:], self._wv[keep_from:]
            self._w0 += keep_from

    def _block(self, k0: int, k1: int) -> np.ndarray:
        """The resampled measurements at steps ``k0 .. k1-1`` (``k1 <= n``)."""
        if self.resample == "exact":
            while self._w0 + self._wt.size < k1 and self._pull():
                pass
            self._drop(k0 - self._w0)
            return self._wv[:k1 - k0]
        tk = np.arange(k0, k1, dtype=np.float64) * self.dt
        eps = EXACT_RTOL * self.dt if self.resample == "hold" else 0.0
        # the window must run past the block's last time (or to the recording's end) ...
        while not self._done and (not self._wt.size or self._wt[-1] <= tk[-1] + eps) and self._pull():
            pass
        # ... and start at the last sample at or before its first time
        self._drop(max(int(np.searchsorted(self._wt, tk[0] + eps, side="right")) - 1, 0))
        if self.resample == "linear":
            return np.column_stack([np.interp(tk, self._wt, self._wv[:, j]) for j in range(self._wv.shape[1])])
        idx = np.searchsorted(self._wt, tk + eps, side="right") - 1
        return self._wv[np.clip(idx, 0, self._wt.size - 1)]

    def _rows_from(self, k0: int) -> None:
        k1 = min(k0 + BLOCK, self._n)
        self._rows = self._block(k0, k1).tolist()
        self._rk = k0

    def _row(self, k: int) -> dict[str, float]:
        if k >= self._n:  # the measurement after the last row: held
            k = self._n - 1
        i = k - self._rk
        if i >= len(self._rows):
            self._rows_from(k)
            i = 0
        return dict(zip(self._names, self._rows[i]))

    def reset(self, *, seed: int | None = None) -> dict[str, float]:
        """Back to the start of the recording; returns sample 0 (``seed`` is unused)."""
        self._it: Iterator = iter(self._chunks())
        self._t0 = None
        self._wt = np.zeros(0)
        self._wv = np.zeros((0, len(self._cols)))
        self._w0 = 0          # recording row of the window's first sample
        self._done = False
        self._rows: list[list[float]] = []
        self._rk = 0
        self._k = 0
        return self._row(0)

    def step(self, voltage: float, dt: float) -> dict[str, float]:
        """Advance one step; ``voltage`` is ignored (see the module docstring). ``dt`` must be
        the step the plant was built for."""
        if abs(float(dt) - self.dt) > EXACT_RTOL * self.dt:
            raise ValueError(f"replay was resampled for dt = {self.dt:g} s, stepped with {dt!r} s")
        if self._k + 1 > self._n:
            raise RuntimeError(f"replay ran past the end of {self.source}")
        self._k += 1
        return self._row(self._k)
