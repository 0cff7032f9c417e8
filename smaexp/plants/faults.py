"""Faults injected into the simulated wire at given times (for the safety work).

A fault is pure data: ``kind``, ``at`` (s, run time) and the parameters of its kind. The
plant (``smaexp.plants.sma.SimulatedWire``) applies them inside its step: a fault takes effect
for every sample whose time t satisfies t >= at (the sample at t = at included; times compare
with a 1e-9 s tolerance), and one with a ``duration`` ends for samples with t >= at + duration.

Kinds and parameters:

==================  =========================  ==============================================
kind                parameters                 effect
==================  =========================  ==============================================
dropout             channel, duration          the channel reads NaN
stuck               channel, duration=None     the channel holds its last reading before ``at``
noise_burst         channel, sigma, duration   extra Gaussian noise of ``sigma`` (channel unit)
open_thermocouple   reading_c=1250             the temperature reads the AD595 rail from ``at``
wire_break          stop_mm=-10                no current flows; the load falls to ``stop_mm``
ambient_step        ambient_c                  the ambient temperature becomes ``ambient_c``
load_change         mass_g                     the hanging mass becomes ``mass_g`` (shifts the
                                               transformation temperatures, elastic stretch)
==================  =========================  ==============================================

``channel`` is ``temperature`` or ``displacement``. ``duration`` None means until the end of
the run. Precedence on one channel: dropout (NaN) over the open-thermocouple rail over stuck.
The open-thermocouple default of 1250 C stands for the AD595's output pinned at its supply rail
(10 mV/C, about 12.5 V on a 15 V supply), which is what an open junction produces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Iterable, Mapping

from smaexp.errors import SpecError

CHANNELS = ("temperature", "displacement")

# kind -> (required parameters, optional parameters); ``kind`` and ``at`` always required.
KINDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "dropout": (("channel", "duration"), ()),
    "stuck": (("channel",), ("duration",)),
    "noise_burst": (("channel", "sigma", "duration"), ()),
    "open_thermocouple": ((), ("reading_c",)),
    "wire_break": ((), ("stop_mm",)),
    "ambient_step": (("ambient_c",), ()),
    "load_change": (("mass_g",), ()),
}

DEFAULT_OPEN_READING_C = 1250.0
DEFAULT_STOP_MM = -10.0


@dataclass(frozen=True)
class Fault:
    """One fault event; see the module docstring for kinds and parameters.

    Units: ``at`` and ``duration`` s, ``sigma`` the channel's unit (deg C or mm), ``reading_c``
    and ``ambient_c`` deg C, ``stop_mm`` mm, ``mass_g`` g.
    """

    kind: str                      # what happens (see the table above)
    at: float                      # [s] run time it starts
    channel: str | None = None     # temperature or displacement
    duration: float | None = None  # [s] how long it lasts; None = to the end of the run
    sigma: float | None = None     # [sensor] sigma of the extra noise
    reading_c: float | None = None  # the reading of an open thermocouple (AD595 rail)
    stop_mm: float | None = None   # where the load falls to when the wire breaks
    ambient_c: float | None = None  # the new ambient temperature
    mass_g: float | None = None    # the new hanging mass

    def __post_init__(self):
        key = f"faults[{self.kind}@{self.at}]"
        if self.kind not in KINDS:
            raise SpecError(f"unknown fault kind {self.kind!r}; expected one of {', '.join(KINDS)}",
                            key="faults.kind")
        if not _finite(self.at) or self.at < 0:
            raise SpecError(f"expected a time >= 0 s, got {self.at!r}", key=f"{key}.at")
        required, optional = KINDS[self.kind]
        for f in fields(self):
            if f.name in ("kind", "at"):
                continue
            v = getattr(self, f.name)
            if f.name in required and v is None:
                raise SpecError(f"fault {self.kind!r} needs {f.name!r}", key=f"{key}.{f.name}")
            if v is not None and f.name not in required and f.name not in optional:
                raise SpecError(f"fault {self.kind!r} takes no {f.name!r}; it takes "
                                f"{', '.join(required + optional) or 'only kind and at'}",
                                key=f"{key}.{f.name}")
        if self.channel is not None and self.channel not in CHANNELS:
            raise SpecError(f"expected channel temperature or displacement, got {self.channel!r}",
                            key=f"{key}.channel")
        for name in ("duration", "sigma", "mass_g"):
            v = getattr(self, name)
            if v is not None and (not _finite(v) or v < 0 or (name == "duration" and v == 0)):
                raise SpecError(f"expected a finite number {'> 0' if name == 'duration' else '>= 0'}"
                                f", got {v!r}", key=f"{key}.{name}")
        for name in ("reading_c", "stop_mm", "ambient_c"):
            v = getattr(self, name)
            if v is not None and not _finite(v):
                raise SpecError(f"expected a finite number, got {v!r}", key=f"{key}.{name}")

    @property
    def end(self) -> float:
        """Time (s) the fault stops acting; inf when it lasts to the end of the run."""
        return math.inf if self.duration is None else self.at + self.duration

    @classmethod
    def from_mapping(cls, m: Mapping[str, object], key: str = "faults") -> "Fault":
        """Build from a spec mapping; unknown keys raise :class:`SpecError` naming ``key``."""
        if not isinstance(m, Mapping):
            raise SpecError(f"expected a mapping with kind and at, got {type(m).__name__}", key=key)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(m) - names)
        if unknown:
            raise SpecError(f"unknown fault parameter(s) {', '.join(map(str, unknown))}", key=key)
        if "kind" not in m or "at" not in m:
            raise SpecError("a fault needs kind and at (s)", key=key)
        try:
            return cls(**m)  # type: ignore[arg-type]
        except SpecError as err:
            raise SpecError(err.message, key=f"{key}.{(err.key or '').rsplit('.', 1)[-1]}") from None


def parse_faults(items: Iterable[Fault | Mapping[str, object]] | None, key: str = "faults") -> tuple[Fault, ...]:
    """A tuple of :class:`Fault` from faults or spec mappings (``key`` names the list)."""
    if items is None:
        return ()
    out = []
    for i, item in enumerate(items):
        out.append(item if isinstance(item, Fault) else Fault.from_mapping(item, key=f"{key}[{i}]"))
    return tuple(out)


def edges(faults: Iterable[Fault]) -> list[tuple[float, int, Fault, bool]]:
    """Start and end events, sorted by time: (time, order, fault, starting).

    At equal times ends come before starts, then the list order, so a fault that ends where
    another begins hands over cleanly.
    """
    out = []
    for i, f in enumerate(faults):
        out.append((f.at, 2 * i + 1, f, True))
        if f.duration is not None:
            out.append((f.end, 2 * i, f, False))
    out.sort(key=lambda e: (e[0], e[3], e[1]))
    return out


class ChannelFaults:
    """Sensor-side fault state of one measured channel, applied to its reading.

    ``active`` is False when nothing acts on the channel (the plant then skips ``apply``).
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.dropouts = 0
        self.stuck = 0
        self.hold: float | None = None
        self.rail: float | None = None
        self.bursts: list[float] = []
        self.active = False

    def _refresh(self) -> None:
        self.active = bool(self.dropouts or self.stuck or self.rail is not None)

    def start_dropout(self) -> None:
        self.dropouts += 1
        self._refresh()

    def end_dropout(self) -> None:
        self.dropouts -= 1
        self._refresh()

    def start_stuck(self, last_reading: float | None) -> None:
        if not self.stuck:
            self.hold = last_reading
        self.stuck += 1
        self._refresh()

    def end_stuck(self) -> None:
        self.stuck -= 1
        if not self.stuck:
            self.hold = None
        self._refresh()

    def start_rail(self, reading: float) -> None:
        self.rail = reading
        self._refresh()

    def start_burst(self, sigma: float) -> None:
        self.bursts.append(sigma)

    def end_burst(self, sigma: float) -> None:
        self.bursts.remove(sigma)

    def burst_sigma(self) -> float:
        """Extra noise sigma of the bursts acting now (independent, so variances add)."""
        return math.sqrt(sum(s * s for s in self.bursts))

    def apply(self, reading: float) -> float:
        """The reading the data acquisition sees, given the sensor's normal ``reading``."""
        if self.dropouts:
            return math.nan
        if self.rail is not None:
            return self.rail
        if self.stuck:
            if self.hold is None:
                self.hold = reading
            return self.hold
        return reading


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
