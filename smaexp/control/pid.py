"""PID control: the core law and the controllers built on it.

Thesis eq. (34): ``C(s) = Kp + Ki/s + s Kd``. The thesis tunes a PI position controller
(displacement -> voltage, Ch. VI-B) and a PID temperature controller as the inner loop of
the adaptive inverse controllers (Ch. V-B..C). Here:

- :class:`PID` -- the discrete law: forward-Euler integral with anti-windup, derivative on
  measurement with an optional first-order filter, output limits, bumpless start, the P, I,
  D components kept for logging, ``dt`` passed in (never the wall clock).
- :class:`DisplacementPID` -- reference in mm, reads ``meas["displacement"]``, outputs volts.
- :class:`TemperaturePID` -- reference in deg C, reads ``meas["temperature"]``, outputs volts;
  the reference may come from another object each step (the inner loop of an inverse
  controller calls :meth:`TemperaturePID.step` or the faster :meth:`TemperaturePID.voltage`).
- :class:`OpenLoopVoltage` -- the reference *is* the voltage (identification runs).

Actuation. Joule heating goes as ``V^2/R`` (eqs. 31-33: ``dT/dt = -a T + b u`` with
``u = V^2``) and cooling is passive, so the loop from voltage to temperature is nonlinear.
``actuation="voltage"`` makes the PID output the voltage (V) directly. ``actuation="power"``
makes the PID output the heating input and the applied voltage its square root: with
``resistance_ohm=R`` the output is electrical power in W and ``V = sqrt(P R)``; with
``resistance_ohm=None`` the output is ``u = V^2`` of eq. (33), in V^2, and ``V = sqrt(u)``.
In power mode the loop is linear in the PID output (eq. 33), at the cost of gains in W (or
V^2) per unit error. Output limits follow from ``v_min``/``v_max`` in either mode.

Hot path. The runner calls ``step`` at 1 kHz in a Python loop; everything in it is plain
Python floats and arithmetic (no numpy, no function calls inside the law), well under a
microsecond per step (``benchmarks/bench_pid.py``).

Non-finite input. A NaN or infinite reference or measurement (or a result that overflows)
leaves every state untouched and returns the last output again: no NaN ever leaves a
controller. The derivative after such a gap uses the whole elapsed time.
"""

from __future__ import annotations

import math
from typing import Mapping

from smaexp.protocols import Channel

__all__ = ["PID", "DisplacementPID", "TemperaturePID", "OpenLoopVoltage"]

_INF = math.inf


def _num(name: str, value, *, lo: float = -_INF, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or (not allow_inf and math.isinf(v)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if v < lo:
        raise ValueError(f"{name} must be >= {lo:g}, got {value!r}")
    return v


class PID:
    """Discrete PID law, eq. (34) ``C(s) = Kp + Ki/s + s Kd``, in positional form.

    Parameters
    ----------
    kp, ki, kd : float
        Gains (output units per unit error; ``ki`` per second of integrated error, ``kd``
        times seconds). Any finite values, usually >= 0.
    output_limits : (lo, hi)
        Output bounds; ``None`` for an open side. ``lo < hi``.
    derivative_tau : float
        Time constant (s, >= 0) of the first-order filter on the derivative term;
        0 means no filter.

    The law, for each ``update(setpoint, measurement, dt)`` with ``e = setpoint - measurement``:

    - ``p = kp e``
    - ``d``: derivative *on measurement*, ``-kd (y - y_prev)/dt`` (no kick when the setpoint
      steps), passed through ``d += dt/(tau + dt) (d_raw - d)`` (backward-Euler first-order
      filter). Zero on the first update after a reset.
    - ``i``: the integral term in output units, ``i += ki e dt`` (forward Euler), with
      anti-windup: the integral moves towards a limit only until the output reaches it
      (conditional integration: at saturation it stops growing into the limit) and never
      beyond the output limits itself. It is never pushed back by the clamp, only by
      integration, so after a bumpless start it relaxes without a jump.
    - ``output = clamp(p + i + d, lo, hi)``.

    Bumpless start: ``reset(output=u0)`` makes the first output after the reset equal
    ``u0`` (clamped to the limits): the integral is set on that first update to
    ``u0 - p - d``. ``reset()`` alone starts from a zero integral.

    The components of the last update are ``p``, ``i``, ``d`` and the result ``output``.
    """

    __slots__ = ("kp", "ki", "kd", "output_limits", "derivative_tau", "_lo", "_hi",
                 "p", "i", "d", "output", "_y_prev", "_gap", "_bump_to")

    def __init__(self, kp: float = 1.0, ki: float = 0.0, kd: float = 0.0,
                 output_limits: tuple[float | None, float | None] = (None, None),
                 derivative_tau: float = 0.0):
        self.kp = _num("kp", kp)
        self.ki = _num("ki", ki)
        self.kd = _num("kd", kd)
        self.derivative_tau = _num("derivative_tau", derivative_tau, lo=0.0)
        try:
            lo, hi = output_limits
        except (TypeError, ValueError):
            raise ValueError(f"output_limits must be a pair (lo, hi), got {output_limits!r}") from None
        self.output_limits = output_limits
        self._lo = -_INF if lo is None else _num("output_limits[0]", lo, allow_inf=True)
        self._hi = _INF if hi is None else _num("output_limits[1]", hi, allow_inf=True)
        if not self._lo < self._hi:
            raise ValueError(f"output_limits must have lo < hi, got {output_limits!r}")
        self.reset()

    def reset(self, output: float | None = None) -> None:
        """Forget the past. With ``output``, the first update after this returns ``output``
        (clamped to the limits) whatever the error: a bumpless start or switch-over."""
        lo, hi = self._lo, self._hi
        self.p = 0.0
        self.d = 0.0
        self.i = 0.0
        self._y_prev = None
        self._gap = 0.0
        if output is None:
            self._bump_to = None
            self.output = min(max(0.0, lo), hi)
        else:
            u0 = min(max(_num("output", output), lo), hi)
            self._bump_to = u0
            self.output = u0

    def set_limits(self, lo: float, hi: float) -> None:
        """Move the output limits (fast path, no checks; ``lo < hi``), e.g. to the headroom a
        feed-forward term leaves, so that the anti-windup sees the limits that really bind."""
        self._lo = lo
        self._hi = hi

    def update(self, setpoint: float, measurement: float, dt: float) -> float:
        """Advance by ``dt`` seconds (> 0) and return the new output (finite, within limits)."""
        e = setpoint - measurement
        # e - e is 0.0 exactly when e is finite: a NaN or inf in either input fails it.
        if e - e != 0.0 or not dt > 0.0:
            if not dt > 0.0:
                raise ValueError(f"dt must be > 0 s, got {dt!r}")
            self._gap += dt
            return self.output
        lo, hi = self._lo, self._hi
        p = self.kp * e
        y_prev = self._y_prev
        if y_prev is None:
            d = 0.0
            h = dt
        else:
            h = dt + self._gap
            d_raw = self.kd * (y_prev - measurement) / h
            tau = self.derivative_tau
            d = d_raw if tau == 0.0 else self.d + h / (tau + h) * (d_raw - self.d)
        if self._bump_to is not None:
            i = self._bump_to - p - d
        else:
            i_old = self.i
            i = i_old + self.ki * e * dt
            # anti-windup: the integral moves towards a limit only until the output reaches
            # it (conditional integration) and never beyond the limit itself; it is never
            # pushed back, so a bumpless start's integral relaxes smoothly
            if i > i_old:
                cap = hi - p - d
                if cap > hi:
                    cap = hi
                if i > cap:
                    i = cap if cap > i_old else i_old
            elif i < i_old:
                cap = lo - p - d
                if cap < lo:
                    cap = lo
                if i < cap:
                    i = cap if cap < i_old else i_old
        u = p + i + d
        if u - u != 0.0:  # overflow: hold, as for a non-finite input
            self._gap += dt
            return self.output
        if u > hi:
            u = hi
        elif u < lo:
            u = lo
        self.p = p
        self.i = i
        self.d = d
        self.output = u
        self._y_prev = measurement
        self._gap = 0.0
        self._bump_to = None
        return u


_ACTUATIONS = ("voltage", "power")


class _FeedbackPID:
    """A :class:`PID` from a reference and one measured channel to a voltage."""

    measurement_key = ""
    reference_unit = ""
    _what = ""

    def __init__(self, *, kp: float, ki: float, kd: float = 0.0, v_min: float = 0.0,
                 v_max: float = 7.0, derivative_tau: float = 0.0, actuation: str = "voltage",
                 resistance_ohm: float | None = None, prefix: str = "pid"):
        self.kp, self.ki, self.kd = kp, ki, kd
        self.v_min, self.v_max = v_min, v_max
        self.derivative_tau = derivative_tau
        self.actuation = actuation
        self.resistance_ohm = resistance_ohm
        self.prefix = prefix
        vmin = _num("v_min", v_min, lo=0.0)
        vmax = _num("v_max", v_max)
        if not vmax > vmin:
            raise ValueError(f"v_max ({v_max!r}) must be greater than v_min ({v_min!r})")
        if actuation not in _ACTUATIONS:
            raise ValueError(f"actuation must be one of {', '.join(_ACTUATIONS)}, got {actuation!r}")
        if not isinstance(prefix, str) or not prefix.isidentifier():
            raise ValueError(f"prefix must be a short identifier like 'pid', got {prefix!r}")
        if actuation == "voltage":
            if resistance_ohm is not None:
                raise ValueError("resistance_ohm only applies to actuation 'power'")
            self._r = None
            limits = (vmin, vmax)
            unit = "V"
        else:
            r = 1.0 if resistance_ohm is None else _num("resistance_ohm", resistance_ohm)
            if r <= 0.0:
                raise ValueError(f"resistance_ohm must be > 0, got {resistance_ohm!r}")
            self._r = r
            limits = (vmin * vmin / r, vmax * vmax / r)
            unit = "V^2" if resistance_ohm is None else "W"
        self.output_unit = unit
        self.pid = PID(kp=kp, ki=ki, kd=kd, output_limits=limits, derivative_tau=derivative_tau)
        self._keys = (f"{prefix}_p", f"{prefix}_i", f"{prefix}_d")
        self.channels = tuple(
            Channel(k, unit, "internal", f"{self._what} PID {name} term ({unit})")
            for k, name in zip(self._keys, ("proportional", "integral", "derivative")))
        self._v_last = vmin

    def reset(self, voltage: float | None = None) -> None:
        """Forget the past; with ``voltage`` (V, clamped to ``[v_min, v_max]``) the first
        output is that voltage (bumpless)."""
        if voltage is None:
            self.pid.reset()
        else:
            v = min(max(_num("voltage", voltage), float(self.v_min)), float(self.v_max))
            self.pid.reset(output=v if self._r is None else v * v / self._r)
        self._v_last = self._to_voltage(self.pid.output)

    def _to_voltage(self, u: float) -> float:
        if self._r is None:
            return u
        return (u * self._r) ** 0.5 if u > 0.0 else 0.0

    def voltage(self, reference: float, measurement: float, dt: float) -> float:
        """The fast path: one update from plain floats to the voltage (V)."""
        u = self.pid.update(reference, measurement, dt)
        r = self._r
        if r is None:
            return u
        return (u * r) ** 0.5 if u > 0.0 else 0.0

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        """One control step: ``{"voltage": V, "<prefix>_p": .., "<prefix>_i": .., "<prefix>_d": ..}``."""
        try:
            y = meas[self.measurement_key]
        except KeyError:
            raise KeyError(f"{type(self).__name__} needs the measurement '{self.measurement_key}', "
                           f"got channels {sorted(meas)}") from None
        pid = self.pid
        u = pid.update(reference, y, dt)
        r = self._r
        if r is not None:
            u = (u * r) ** 0.5 if u > 0.0 else 0.0
        kp_, ki_, kd_ = self._keys
        return {"voltage": u, kp_: pid.p, ki_: pid.i, kd_: pid.d}


class DisplacementPID(_FeedbackPID):
    """The thesis's PI(D) position controller (Ch. VI-B, Fig. 18): displacement reference
    (mm) to voltage (V), reading ``meas["displacement"]`` (mm).

    Gains are V/mm (``kp``), V/(mm s) (``ki``), V s/mm (``kd``) with ``actuation="voltage"``;
    W or V^2 in place of V with ``actuation="power"`` (see the module notes). ``v_min``,
    ``v_max`` (V, 0 <= v_min < v_max) bound the voltage; the default 7 V is about Table 1's
    1.75 A through the 4.0 ohm of a 1 ft, 0.012 in wire. ``prefix`` names the logged PID
    components (``pid_p``, ``pid_i``, ``pid_d``).
    """

    measurement_key = "displacement"
    reference_unit = "mm"
    _what = "displacement"


class TemperaturePID(_FeedbackPID):
    """PID temperature control (Ch. V-B..C): temperature reference (deg C) to voltage (V),
    reading ``meas["temperature"]`` (deg C).

    The inner loop of the adaptive inverse controllers: the outer object computes the
    temperature command each step and calls ``step(t, temperature_cmd, meas, dt)`` (or
    ``voltage(temperature_cmd, measured_temperature, dt)`` for the bare voltage); use a
    ``prefix`` such as ``"temp_pid"`` to keep its logged channels apart. Gains are V/degC,
    V/(degC s), V s/degC (or W, V^2 in power mode); limits as for :class:`DisplacementPID`.
    """

    measurement_key = "temperature"
    reference_unit = "degC"
    _what = "temperature"


class OpenLoopVoltage:
    """No feedback: the reference is the voltage (V), clipped to ``[v_min, v_max]``.

    For identification runs (for example eq. (27)'s excitation applied as a voltage). A
    non-finite reference repeats the last voltage (``v_min`` before the first).
    """

    channels: tuple[Channel, ...] = ()

    def __init__(self, v_min: float = 0.0, v_max: float = 7.0):
        self.v_min, self.v_max = v_min, v_max
        self._lo = _num("v_min", v_min, lo=0.0)
        self._hi = _num("v_max", v_max)
        if not self._hi > self._lo:
            raise ValueError(f"v_max ({v_max!r}) must be greater than v_min ({v_min!r})")
        self._v = self._lo

    def reset(self) -> None:
        self._v = self._lo

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        v = reference
        if v - v == 0.0:  # finite
            v = self._lo if v < self._lo else (self._hi if v > self._hi else v)
            self._v = v
        return {"voltage": self._v}
