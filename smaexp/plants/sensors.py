"""Sensor models of the simulated rig: thermocouple (K type through an AD595) and LVDT.

A reading is ``quantize(lag(x) + offset + sigma z)``: an optional first-order lag
(time constant ``lag_s``, discretized exactly: y += (1 - exp(-dt/tau)) (x - y)), a constant
offset, Gaussian noise and rounding to the quantization step. The noise z comes from a
``numpy.random.Generator`` drawn in blocks of ``BLOCK`` standard normals and converted to a
Python list, so that a reading costs a list index and a few float operations (the plant steps
at 1 kHz in a Python loop). Same generator seed, same readings; the block size does not change
the sequence (numpy draws normals sequentially).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smaexp.errors import SpecError

BLOCK = 4096


@dataclass(frozen=True)
class SensorParams:
    """Noise sigma, offset and quantization step in the channel's unit; lag in seconds.

    All >= 0 except the offset (any finite value); ``lag_s`` = 0 means no lag, and
    ``quantization`` = 0 no rounding.
    """

    noise: float                # [sensor] sigma of the reading's Gaussian noise
    offset: float = 0.0         # [sensor] added to every reading
    quantization: float = 0.0   # [sensor] step the reading is rounded to; 0 = none
    lag_s: float = 0.0          # first-order lag of the reading; 0 = none

    def __post_init__(self):
        for name in ("noise", "offset", "quantization", "lag_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SpecError(f"expected a finite number, got {v!r}", key=f"sensor.{name}")
            if name != "offset" and v < 0:
                raise SpecError(f"expected a number >= 0, got {v!r}", key=f"sensor.{name}")


# K-type thermocouple through the AD595AC (Ch. V-A): about 0.2 C noise, 0.1 C resolution.
THERMOCOUPLE = SensorParams(noise=0.2, offset=0.0, quantization=0.1, lag_s=0.0)
# LVDT on the load (Ch. V-A): about 5 um noise, 1 um resolution.
LVDT = SensorParams(noise=0.005, offset=0.0, quantization=0.001, lag_s=0.0)


class NoisySensor:
    """One measured channel: lag, offset, noise, quantization (see the module docstring).

    ``reset(rng, value)`` starts the lag at ``value`` and takes a fresh noise stream;
    ``read(x, dt)`` returns the reading of the true value ``x`` after a step of ``dt`` s.
    ``set_extra_noise(sigma)`` adds independent noise of ``sigma`` (a noise burst):
    the total sigma is sqrt(sigma0^2 + sigma^2).
    """

    def __init__(self, params: SensorParams):
        self.params = params
        self._sigma = params.noise
        self._offset = params.offset
        self._q = params.quantization
        self._tau = params.lag_s
        self._alpha_dt = -1.0
        self._alpha = 1.0
        self._rng = np.random.default_rng(0)
        self._z: list[float] = []
        self._i = 0
        self._y = 0.0

    def reset(self, rng: np.random.Generator, value: float) -> None:
        self._rng = rng
        self._z = rng.standard_normal(BLOCK).tolist()
        self._i = 0
        self._y = value
        self._sigma = self.params.noise

    def set_extra_noise(self, sigma: float) -> None:
        self._sigma = math.hypot(self.params.noise, sigma)

    def read(self, x: float, dt: float) -> float:
        if self._tau > 0.0:
            if dt != self._alpha_dt:
                self._alpha_dt = dt
                self._alpha = 1.0 - math.exp(-dt / self._tau)
            self._y += self._alpha * (x - self._y)
            x = self._y
        i = self._i
        if i == BLOCK:
            self._z = self._rng.standard_normal(BLOCK).tolist()
            i = 0
        self._i = i + 1
        y = x + self._offset + self._sigma * self._z[i]
        q = self._q
        if q > 0.0:
            y = q * math.floor(y / q + 0.5)
        return y
