"""Reference signals, vectorized over time.

Every signal is a small class with plain keyword parameters (stored unchanged) and
``__call__(t) -> ndarray``: ``t`` is time in seconds (any shape), the result is float64 of the
same shape, in the unit of the quantity it drives (mm for a displacement reference, deg C for
a temperature reference, V for an open-loop voltage). No file I/O; a table's arrays are given
as arrays.

Conventions shared by all periodic signals (:class:`Sine`, :class:`Triangle`,
:class:`Square`, :class:`Chirp`, :class:`SineProduct`):

- ``start`` (s) delays the signal: the waveform's own time is ``tau = t - start``; for
  ``t < start`` the signal holds its value at ``tau = 0``.
- phases are in degrees (``phase_deg``), frequencies in hertz (``frequency_hz``), except the
  thesis's product form, eq. (27), whose angular frequencies are in rad/s (``w1_rad_s``).

Invalid parameters raise :class:`ValueError` with a message naming the parameter; the spec
layer wraps it with the file and key path.

``KINDS`` maps the spec's ``kind:`` names to the classes.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = [
    "Signal", "Constant", "Staircase", "Step", "Ramp", "Sine", "Triangle", "Square", "Chirp",
    "SineProduct", "Table", "Sum", "KINDS",
]


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _vector(name: str, values: Sequence[float], *, min_len: int = 0) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of numbers, got {values!r}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be a one-dimensional list of numbers, got shape {a.shape}")
    if len(a) < min_len:
        raise ValueError(f"{name} needs at least {min_len} value(s), got {len(a)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must contain only finite numbers, got {values!r}")
    return a


def _strictly_increasing(name: str, a: np.ndarray) -> None:
    if len(a) > 1 and not np.all(np.diff(a) > 0):
        k = int(np.flatnonzero(np.diff(a) <= 0)[0])
        raise ValueError(
            f"{name} must be strictly increasing; {name}[{k + 1}] = {a[k + 1]:g} "
            f"does not exceed {name}[{k}] = {a[k]:g}")


class Signal:
    """Base of all reference signals: ``signal(t)`` evaluates it at times ``t`` (s).

    Signals add: ``a + b`` is ``Sum([a, b])`` and ``a + 2.0`` adds a constant.
    """

    def __call__(self, t) -> np.ndarray:
        tt = np.asarray(t, dtype=np.float64)
        return np.asarray(self._eval(tt), dtype=np.float64).reshape(tt.shape)

    def _eval(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - every subclass overrides
        raise TypeError(f"{type(self).__name__} does not define _eval")

    def __add__(self, other) -> "Sum":
        if isinstance(other, (int, float)):
            other = Constant(value=float(other))
        if not isinstance(other, Signal):
            return NotImplemented
        return Sum(components=[self, other])

    __radd__ = __add__

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self._params().items())
        return f"{type(self).__name__}({params})"

    def _params(self) -> dict:
        return {k: v for k, v in vars(self).items() if not k.startswith("_")}


class Constant(Signal):
    """A constant ``value`` for all time."""

    def __init__(self, value: float = 0.0):
        self.value = value
        self._v = _finite("value", value)

    def _eval(self, t):
        return np.full(t.shape, self._v)


class Staircase(Signal):
    """Piecewise-constant levels: ``levels[0]`` before ``times[0]``, ``levels[k]`` from
    ``times[k-1]`` on (right-continuous: at exactly ``times[k-1]`` the new level holds).

    ``levels``: at least one value; ``times`` (s): strictly increasing, exactly
    ``len(levels) - 1`` of them.
    """

    def __init__(self, levels: Sequence[float] = (0.0,), times: Sequence[float] = ()):
        self.levels = levels
        self.times = times
        self._levels = _vector("levels", levels, min_len=1)
        self._times = _vector("times", times)
        if len(self._times) != len(self._levels) - 1:
            raise ValueError(
                f"times must have len(levels) - 1 = {len(self._levels) - 1} switch time(s) "
                f"(level l0 holds before times[0]), got {len(self._times)}")
        _strictly_increasing("times", self._times)

    def _eval(self, t):
        return self._levels[np.searchsorted(self._times, t, side="right")]


class Step(Staircase):
    """One step from ``initial`` to ``final`` at ``time`` (s); a two-level :class:`Staircase`."""

    def __init__(self, initial: float = 0.0, final: float = 1.0, time: float = 0.0):
        super().__init__(levels=[initial, final], times=[time])
        self.levels, self.times = [initial, final], [time]
        self.initial, self.final, self.time = initial, final, time

    def _params(self):
        return {"initial": self.initial, "final": self.final, "time": self.time}


class Ramp(Signal):
    """A linear ramp from ``initial`` at ``start`` (s), holding ``initial`` before and the end
    value after ``end``.

    Give two of ``final``, ``slope`` (units/s) and ``end`` (s), or ``slope`` alone for a ramp
    that never ends. ``final`` with ``end`` gives ``slope = (final - initial)/(end - start)``;
    ``slope`` with ``final`` gives ``end = start + (final - initial)/slope``.
    """

    def __init__(self, initial: float = 0.0, final: float | None = None,
                 slope: float | None = None, start: float = 0.0, end: float | None = None):
        self.initial, self.final, self.slope, self.start, self.end = initial, final, slope, start, end
        y0 = _finite("initial", initial)
        t0 = _finite("start", start)
        given = [n for n, v in (("final", final), ("slope", slope), ("end", end)) if v is not None]
        if len(given) == 3:
            raise ValueError("ramp is over-determined: give two of final, slope and end, not all three")
        if given == ["final"] or given == ["end"] or not given:
            raise ValueError("ramp needs slope, or two of final, slope and end; "
                             f"got only {given or 'none'}")
        if slope is not None:
            k = _finite("slope", slope)
            if final is not None:
                y1 = _finite("final", final)
                if k == 0.0 or (y1 - y0) * k < 0:
                    raise ValueError(f"slope {slope!r} does not lead from initial {initial!r} "
                                     f"to final {final!r}")
                t1 = t0 + (y1 - y0) / k
            elif end is not None:
                t1 = _finite("end", end)
                if t1 <= t0:
                    raise ValueError(f"end ({end!r}) must be after start ({start!r})")
            else:
                t1 = math.inf
        else:
            y1 = _finite("final", final)
            t1 = _finite("end", end)
            if t1 <= t0:
                raise ValueError(f"end ({end!r}) must be after start ({start!r})")
            k = (y1 - y0) / (t1 - t0)
        self._y0, self._t0, self._t1, self._k = y0, t0, t1, k

    def _eval(self, t):
        tau = np.clip(t, self._t0, self._t1) - self._t0
        return self._y0 + self._k * tau


class _Periodic(Signal):
    """Shared parameters of the periodic waveforms: ``value = offset + amplitude * w(s)`` with
    the cycle fraction ``s = frac(frequency_hz * (t - start) + phase_deg / 360)``."""

    def __init__(self, offset: float = 0.0, amplitude: float = 1.0, frequency_hz: float = 1.0,
                 phase_deg: float = 0.0, start: float = 0.0):
        self.offset, self.amplitude, self.frequency_hz = offset, amplitude, frequency_hz
        self.phase_deg, self.start = phase_deg, start
        self._c = _finite("offset", offset)
        self._a = _finite("amplitude", amplitude)
        self._f = _positive("frequency_hz", frequency_hz)
        self._ph = _finite("phase_deg", phase_deg) / 360.0
        self._t0 = _finite("start", start)

    def _cycles(self, t):
        """Cycles elapsed since the start (phase included), ``f max(t - start, 0) + phase``:
        held at the start before it. A new array, computed in place (a block's reference is
        evaluated per block of the loop: one array instead of four)."""
        c = np.empty(t.shape)
        np.subtract(t, self._t0, out=c)
        np.maximum(c, 0.0, out=c)
        np.multiply(c, self._f, out=c)
        np.add(c, self._ph, out=c)
        return c

    def _fraction(self, t):
        """The cycle fraction ``s = cycles mod 1``, as ``cycles - floor(cycles)``: the same
        bits as ``np.mod(cycles, 1.0)`` for every double (fmod by 1 is exact, and where numpy
        adds 1 to a negative remainder the one rounding is that of ``x - floor(x)``; both are
        NaN at +-inf; tests/test_signals.py checks it bit for bit), at a tenth of the cost."""
        c = self._cycles(t)
        np.subtract(c, np.floor(c), out=c)
        return c

    def _eval(self, t):
        # offset + amplitude * w(s), on the wave's own array (a new one: _wave may reuse s)
        w = self._wave(self._fraction(t))
        np.multiply(w, self._a, out=w)
        np.add(w, self._c, out=w)
        return w


class Sine(_Periodic):
    """``offset + amplitude * sin(2 pi frequency_hz (t - start) + phase)``, phase in degrees."""

    def _wave(self, s):  # sin(2 pi s), in s's own array
        np.multiply(s, 2.0 * np.pi, out=s)
        return np.sin(s, out=s)


class Triangle(_Periodic):
    """A symmetric triangle wave in phase with :class:`Sine`: ``offset`` at the cycle start,
    peak ``offset + amplitude`` a quarter period later, trough at three quarters."""

    def _wave(self, s):
        return np.where(s < 0.25, 4.0 * s, np.where(s < 0.75, 2.0 - 4.0 * s, 4.0 * s - 4.0))


class Square(_Periodic):
    """A square wave: ``offset + amplitude`` for the first ``duty`` fraction of each cycle
    (0 < duty < 1), ``offset - amplitude`` for the rest. For a 0..V voltage square wave use
    ``offset = amplitude = V/2``."""

    def __init__(self, offset: float = 0.0, amplitude: float = 1.0, frequency_hz: float = 1.0,
                 duty: float = 0.5, phase_deg: float = 0.0, start: float = 0.0):
        super().__init__(offset=offset, amplitude=amplitude, frequency_hz=frequency_hz,
                         phase_deg=phase_deg, start=start)
        self.duty = duty
        self._duty = _finite("duty", duty)
        if not 0.0 < self._duty < 1.0:
            raise ValueError(f"duty must be strictly between 0 and 1, got {duty!r}")

    def _wave(self, s):
        return np.where(s < self._duty, 1.0, -1.0)


class Chirp(Signal):
    """A linear frequency sweep ``offset + amplitude * sin(phi(tau))``, ``tau = t - start``.

    The instantaneous frequency goes linearly from ``f0_hz`` to ``f1_hz`` over ``duration``
    (s), ``phi(tau) = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 duration)) + phase``, and stays at
    ``f1_hz`` after that (phase continuous). Before ``start`` it holds its start value.
    """

    def __init__(self, offset: float = 0.0, amplitude: float = 1.0, f0_hz: float = 0.1,
                 f1_hz: float = 1.0, duration: float = 10.0, phase_deg: float = 0.0,
                 start: float = 0.0):
        self.offset, self.amplitude, self.f0_hz, self.f1_hz = offset, amplitude, f0_hz, f1_hz
        self.duration, self.phase_deg, self.start = duration, phase_deg, start
        self._c = _finite("offset", offset)
        self._a = _finite("amplitude", amplitude)
        self._f0 = _finite("f0_hz", f0_hz)
        self._f1 = _finite("f1_hz", f1_hz)
        if self._f0 < 0 or self._f1 < 0:
            raise ValueError(f"f0_hz and f1_hz must be >= 0, got {f0_hz!r} and {f1_hz!r}")
        self._d = _positive("duration", duration)
        self._ph = math.radians(_finite("phase_deg", phase_deg))
        self._t0 = _finite("start", start)

    def _eval(self, t):
        tau = np.maximum(t - self._t0, 0.0)
        tin = np.minimum(tau, self._d)
        cycles = self._f0 * tin + (self._f1 - self._f0) * tin * tin / (2.0 * self._d)
        cycles = cycles + self._f1 * (tau - tin)
        return self._c + self._a * np.sin(2.0 * np.pi * cycles + self._ph)


class SineProduct(Signal):
    """The thesis's persistently exciting input, eq. (27):
    ``offset + amplitude * sin(w1 tau) cos(w2 tau)``, ``tau = t - start``, w in rad/s.

    Defaults are eq. (27) itself: ``u(t) = 45 + 25 sin(0.5 pi t) cos(0.8 pi t)`` (deg C).
    """

    def __init__(self, offset: float = 45.0, amplitude: float = 25.0,
                 w1_rad_s: float = 0.5 * math.pi, w2_rad_s: float = 0.8 * math.pi,
                 start: float = 0.0):
        self.offset, self.amplitude, self.w1_rad_s, self.w2_rad_s = offset, amplitude, w1_rad_s, w2_rad_s
        self.start = start
        self._c = _finite("offset", offset)
        self._a = _finite("amplitude", amplitude)
        self._w1 = _finite("w1_rad_s", w1_rad_s)
        self._w2 = _finite("w2_rad_s", w2_rad_s)
        self._t0 = _finite("start", start)

    def _eval(self, t):
        tau = np.maximum(t - self._t0, 0.0)
        return self._c + self._a * np.sin(self._w1 * tau) * np.cos(self._w2 * tau)


class Table(Signal):
    """Linear interpolation in a table of ``time`` (s, strictly increasing) and ``value``,
    holding the first and last values outside it. ``start`` (s) shifts the table in time."""

    def __init__(self, time: Sequence[float], value: Sequence[float], start: float = 0.0):
        self.time, self.value, self.start = time, value, start
        self._t = _vector("time", time, min_len=1)
        self._v = _vector("value", value, min_len=1)
        if len(self._t) != len(self._v):
            raise ValueError(f"time and value must have the same length, got {len(self._t)} "
                             f"and {len(self._v)}")
        _strictly_increasing("time", self._t)
        self._t0 = _finite("start", start)

    def _eval(self, t):
        return np.interp(t - self._t0, self._t, self._v)

    def _params(self):
        return {"time": f"<{len(self._t)} points>", "value": f"<{len(self._v)} points>",
                "start": self.start}


class Sum(Signal):
    """The sum of ``components`` (signals); an empty sum is zero."""

    def __init__(self, components: Sequence[Signal] = ()):
        self.components = components
        for k, c in enumerate(components):
            if not isinstance(c, Signal):
                raise ValueError(f"components[{k}] must be a signal, got {type(c).__name__}")
        self._components = tuple(components)

    def _eval(self, t):
        out = np.zeros(t.shape)
        for c in self._components:
            out = out + c(t)
        return out


KINDS: dict[str, type[Signal]] = {
    "constant": Constant,
    "step": Step,
    "staircase": Staircase,
    "ramp": Ramp,
    "sine": Sine,
    "triangle": Triangle,
    "square": Square,
    "chirp": Chirp,
    "sine_product": SineProduct,
    "table": Table,
    "sum": Sum,
}
