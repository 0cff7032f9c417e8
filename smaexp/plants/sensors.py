"""Sensor models of the simulated rig: thermocouple (K type through an AD595) and LVDT.

A reading of the true value x is::

    y   = quantize((1 + gain_error) s + offset + sigma z)
    s   : the sensing element's own state, a first-order system (below)

**The sensing element.** A thermocouple junction on a 0.3 mm wire (Ch. V-A) is a small bead
with its own heat capacity C_j, fed by a thermal conductance G_w from the wire and losing heat
through G_a to the surroundings (convection from the bead, conduction along the two leads)::

    C_j ds/dt = G_w (x - s) - G_a (s - r)            r: the surroundings (ambient)

that is ``tau ds/dt = r + g (x - r) - s`` with the time constant and the coupling

    tau = C_j / (G_w + G_a)      (``lag_s``)
    g   = G_w / (G_w + G_a)      (``coupling``, in (0, 1])

so the junction reads *late* (tau) and *low* (in steady state s = r + g (x - r): a fraction g
of the wire's excess over ambient). ``coupling`` 1 is a junction with no loss (G_a = 0), the
plain first-order lag; ``lag_s`` 0 is a junction with no heat capacity (s follows its steady
state at once). The reference r is the ambient temperature, which the plant passes in (see
:meth:`NoisySensor.reset` and :meth:`NoisySensor.set_reference`); for a sensor without
surroundings (the LVDT) it is 0 and ``coupling`` is a plain scale.

**Discretisation, exact for a held input.** Over a step of length dt with x and r held
(zero-order hold, as the plant holds the voltage), the linear ODE has the solution

    s(t + dt) = s_inf + (s(t) - s_inf) exp(-dt / tau),     s_inf = r + g (x - r)

written as ``s += alpha (s_inf - s)`` with ``alpha = 1 - exp(-dt / tau)`` (cached per dt).
It is exact for any dt (no step-size error: a held input settles at s_inf with exactly tau),
and unconditionally stable. The plant feeds the wire temperature at the end of its step, so
over a step where the wire temperature moves the error is that of holding x (first order in
dt, bounded by the wire's change over one step: 0.13 C at full power and 1 ms).

**The amplifier.** The AD595 is a cold-junction-compensated instrumentation amplifier whose
output is 10 mV per deg C from the ice point, so an error of its gain scales the reading about
0 deg C, ``(1 + gain_error) s``, and its calibration error adds ``offset``. Analog Devices'
AD594/AD595 data sheet: "Laser Wafer Trimmed to 1 degC Calibration Accuracy"; "The C and the A
versions have calibration accuracies of +-1 degC and +-3 degC, respectively. Both are designed
to be used from 0 degC to +50 degC" (ambient). Its specification table also lists a gain error
(its figure could not be retrieved here; even 3 % would be 2 degC at 60 degC). So the AD595AC
of the thesis (Ch. V-A) can explain an offset of 1-3 degC and a gain error of a degree or two,
not a reading tens of degrees low: that needs the junction's coupling g < 1.

**Noise and quantization.** Gaussian noise sigma z is added to the amplifier output; the
result is rounded to the quantization step (the data acquisition's resolution). The noise z
comes from a ``numpy.random.Generator`` drawn in blocks of ``BLOCK`` standard normals and
converted to a Python list, so that a reading costs a list index and a few float operations
(the plant steps at 1 kHz in a Python loop). Same generator seed, same readings; the block
size does not change the sequence (numpy draws normals sequentially).

Defaults (``coupling`` 1, ``gain_error`` 0) take exactly the operations of the plain lag,
offset, noise and quantization: the readings are bit for bit those of the model without the
junction and amplifier terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smaexp.errors import SpecError

BLOCK = 4096


@dataclass(frozen=True)
class SensorParams:
    """Noise sigma, offset and quantization step in the channel's unit; lag in seconds;
    coupling and gain error dimensionless (see the module docstring for the model).

    - ``lag_s`` >= 0: time constant of the sensing element (0 = none);
    - ``coupling`` in (0, 1]: steady-state fraction of the departure from the reference
      (ambient for the thermocouple) that the element reaches; 1 = no loss;
    - ``gain_error`` > -1: relative gain error of the amplifier (reading scaled by 1 + it);
    - ``offset``: any finite value; ``noise``, ``quantization`` >= 0 (0 = none).
    """

    noise: float                # [sensor] sigma of the reading's Gaussian noise
    offset: float = 0.0         # [sensor] added to every reading
    quantization: float = 0.0   # [sensor] step the reading is rounded to; 0 = none
    lag_s: float = 0.0          # time constant of the sensing element (first-order lag); 0 = none
    coupling: float = 1.0       # [1] steady-state fraction of the departure from ambient the element reaches
    gain_error: float = 0.0     # [1] relative gain error of the amplifier (reading x (1 + it))

    def __post_init__(self):
        for name in ("noise", "offset", "quantization", "lag_s", "coupling", "gain_error"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SpecError(f"expected a finite number, got {v!r}", key=f"sensor.{name}")
            if name in ("noise", "quantization", "lag_s") and v < 0:
                raise SpecError(f"expected a number >= 0, got {v!r}", key=f"sensor.{name}")
        if not 0.0 < self.coupling <= 1.0:
            raise SpecError(f"expected a coupling in (0, 1], got {self.coupling!r}",
                            key="sensor.coupling")
        if not self.gain_error > -1.0:
            raise SpecError(f"expected a gain error > -1, got {self.gain_error!r}",
                            key="sensor.gain_error")

    def steady_state(self, x: float, reference: float = 0.0) -> float:
        """Noise-free steady reading of a held true value ``x`` (before quantization)."""
        s = x if self.coupling == 1.0 else reference + self.coupling * (x - reference)
        return s * (1.0 + self.gain_error) + self.offset


# K-type thermocouple through the AD595AC (Ch. V-A): about 0.2 C noise, 0.1 C resolution.
THERMOCOUPLE = SensorParams(noise=0.2, offset=0.0, quantization=0.1, lag_s=0.0)
# LVDT on the load (Ch. V-A): about 5 um noise, 1 um resolution.
LVDT = SensorParams(noise=0.005, offset=0.0, quantization=0.001, lag_s=0.0)


class NoisySensor:
    """One measured channel: element (lag, coupling), amplifier (gain, offset), noise,
    quantization (see the module docstring).

    ``reset(rng, value, reference)`` starts the element at its steady state for the true
    ``value`` and the ``reference`` (the ambient) and takes a fresh noise stream;
    ``set_reference(r)`` changes the reference (an ambient step); ``read(x, dt)`` returns the
    reading of the true value ``x`` after a step of ``dt`` s. ``set_extra_noise(sigma)`` adds
    independent noise of ``sigma`` (a noise burst): the total sigma is sqrt(sigma0^2 + sigma^2).
    """

    def __init__(self, params: SensorParams):
        self.params = params
        self._sigma = params.noise
        self._offset = params.offset
        self._q = params.quantization
        self._tau = params.lag_s
        self._g = params.coupling
        self._k = 1.0 + params.gain_error
        self._ref = 0.0
        self._alpha_dt = -1.0
        self._alpha = 1.0
        self._rng = np.random.default_rng(0)
        self._z: list[float] = []
        self._i = 0
        self._y = 0.0

    @property
    def element(self) -> float:
        """The sensing element's state s (before gain, offset, noise and quantization)."""
        return self._y

    def set_reference(self, reference: float) -> None:
        """The surroundings the element loses heat to (the ambient temperature)."""
        self._ref = float(reference)

    def reset(self, rng: np.random.Generator, value: float, reference: float | None = None) -> None:
        if reference is not None:
            self._ref = float(reference)
        self._rng = rng
        self._z = rng.standard_normal(BLOCK).tolist()
        self._i = 0
        g = self._g
        self._y = value if g == 1.0 else self._ref + g * (value - self._ref)
        self._sigma = self.params.noise

    def set_extra_noise(self, sigma: float) -> None:
        self._sigma = math.hypot(self.params.noise, sigma)

    def read(self, x: float, dt: float) -> float:
        g = self._g
        if g != 1.0:
            x = self._ref + g * (x - self._ref)
        if self._tau > 0.0:
            if dt != self._alpha_dt:
                self._alpha_dt = dt
                self._alpha = 1.0 - math.exp(-dt / self._tau)
            self._y += self._alpha * (x - self._y)
            x = self._y
        else:
            self._y = x
        i = self._i
        if i == BLOCK:
            self._z = self._rng.standard_normal(BLOCK).tolist()
            i = 0
        self._i = i + 1
        y = x * self._k + self._offset + self._sigma * self._z[i]
        q = self._q
        if q > 0.0:
            y = q * math.floor(y / q + 0.5)
        return y
