"""The simulated wire's parameters as an identification problem: which are free, which fixed.

As MATLAB's ``greyest`` does for a grey-box model, a plant fit separates the physical
parameters it estimates (*free*) from those it takes as known (*fixed*). Parameters are named
by their key in the plant's spec section (``thermal.h_w_m2k``), so that what a user frees,
fixes or bounds on the command line is what the fitted spec fragment holds.

What open-loop recordings of drive and position (no temperature) can and cannot tell apart,
for the model of ``smaexp.plants.sma`` (eqs 30-33 and the transformation model):

- **Temperature scale.** Scaling every temperature difference to the ambient by the same factor
  (the steady-state rise per watt, i.e. the drive gain, and the transformation temperatures
  relative to the ambient, and the spring's shift per mm) leaves the displacement unchanged,
  exactly for constant convection without latent heat, nearly so with them. One temperature
  must therefore be fixed: by default the austenite start ``transformation.as_c`` (the
  alloy's datasheet value); the drive gain and the other three temperatures are fitted
  relative to it. (Fix the resistance instead and free ``as_c`` if the resistance is known.)
- **Ambient.** Only T - T_amb enters the heat balance: the ambient is fixed (give the lab's).
- **Geometry, density, specific heat.** They enter the thermal response only through the
  cooling time constant m c / (h A_s) and the drive gain; the convection coefficient and the
  resistance carry both, so geometry stays fixed. The stroke is the recoverable strain times
  the (fixed) length.
- **Hanging mass and spring preload.** A constant force shifts all four transformation
  temperatures alike (fitted instead) and stretches the wire elastically (absorbed in the
  stroke and the offset): fixed. The spring *rate* is not: it shears the transformation
  (the force grows with the contraction) and is fitted.
- **Convection slope and latent heat.** Free by default: they shape the response (the
  steady state bends with h(T) = h0 + h1 |T - T_amb|; the latent heat slows the wire down while
  it transforms) and the data tell them apart from the rest once the temperature scale is
  fixed. A wire that differs from the model in its kinetics (measured with a Preisach-type
  wire, ``tests/test_plant_fit.py``) is fitted far better with them free than fixed.
- **Sensor offset.** Per run, from the run's first samples (``offset: initial``), or one
  fitted LVDT offset (``offset: fitted``, key ``lvdt.offset``).

Internal coordinates: scale parameters (resistance, convection, strain) are optimised as
logarithms, the others as they are; ``x_scale`` gives each its typical step.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..errors import UsageError


@dataclass(frozen=True)
class Param:
    """One fittable parameter: spec key, log-coordinate or not, default bounds, typical step."""

    key: str
    log: bool
    lo: float | None          # absolute bounds in spec units (None: relative to the start)
    hi: float | None
    rel: float = 0.0          # for relative bounds: start / rel .. start * rel (log) or +- rel
    x_scale: float = 1.0      # typical step in internal coordinates
    meaning: str = ""

    def bounds(self, start: float) -> tuple[float, float]:
        """(lo, hi) in spec units around ``start``."""
        lo, hi = self.lo, self.hi
        if self.log and self.rel:
            lo = start / self.rel if lo is None else max(lo, start / self.rel)
            hi = start * self.rel if hi is None else min(hi, start * self.rel)
        elif self.rel:
            lo = start - self.rel if lo is None else max(lo, start - self.rel)
            hi = start + self.rel if hi is None else min(hi, start + self.rel)
        return float(lo), float(hi)

    def to_x(self, value: float) -> float:
        return math.log(value) if self.log else float(value)

    def from_x(self, x: float) -> float:
        return math.exp(x) if self.log else float(x)


PARAMS: dict[str, Param] = {p.key: p for p in (
    Param("wire.resistance_ohm_per_mm", True, 1e-6, 10.0, rel=30.0,
          meaning="drive gain: steady-state temperature rise per unit drive (with h)"),
    Param("thermal.h_w_m2k", True, 1.0, 5000.0, rel=30.0,
          meaning="convection: cooling time constant m c / (h A_s)"),
    Param("thermal.h_slope_w_m2k2", False, 0.0, 20.0, x_scale=0.5,
          meaning="convection growing with T - T_amb"),
    Param("thermal.ambient_c", False, -50.0, 100.0, x_scale=5.0, meaning="ambient temperature"),
    Param("thermal.latent_heat_j_kg", False, 0.0, 100000.0, x_scale=5000.0,
          meaning="latent heat of transformation (apparent heat capacity)"),
    Param("wire.austenite_resistance_ratio", False, 0.5, 2.0, x_scale=0.1,
          meaning="R_A / R_M"),
    Param("transformation.as_c", False, None, None, rel=50.0, x_scale=10.0, meaning="austenite start"),
    Param("transformation.af_c", False, None, None, rel=50.0, x_scale=10.0, meaning="austenite finish"),
    Param("transformation.ms_c", False, None, None, rel=50.0, x_scale=10.0, meaning="martensite start"),
    Param("transformation.mf_c", False, None, None, rel=50.0, x_scale=10.0, meaning="martensite finish"),
    Param("stroke.strain_max", True, 1e-4, 0.0999, meaning="recoverable strain (stroke / length)"),
    Param("spring.rate_n_per_mm", False, 0.0, 20.0, x_scale=0.2, meaning="bias spring rate"),
    Param("spring.preload_n", False, 0.0, 200.0, x_scale=2.0, meaning="spring force at the LVDT zero"),
    Param("load_g", False, 0.0, 20000.0, x_scale=100.0, meaning="hanging mass"),
    Param("lvdt.offset", False, -50.0, 50.0, x_scale=1.0, meaning="LVDT offset (mm)"),
)}

#: free by default (the spring rate when the start plant has a spring, the LVDT offset in
#: ``offset: fitted``); everything else is fixed at the start plant's value
DEFAULT_FREE = ("wire.resistance_ohm_per_mm", "thermal.h_w_m2k", "thermal.h_slope_w_m2k2",
                "thermal.latent_heat_j_kg", "transformation.af_c", "transformation.ms_c",
                "transformation.mf_c", "stroke.strain_max")

_TEMPS = ("transformation.as_c", "transformation.af_c", "transformation.ms_c", "transformation.mf_c")
#: margin (deg C) kept between transformation temperatures that must differ
TEMP_MARGIN = 0.2


def get(plant: Mapping[str, Any], key: str) -> float:
    """The value of dotted ``key`` in a plant mapping."""
    cur: Any = plant
    for part in key.split("."):
        cur = cur[part]
    return float(cur)


def put(plant: dict, key: str, value: float) -> None:
    """Set dotted ``key`` in a plant mapping (sections created as needed)."""
    parts = key.split(".")
    cur = plant
    for part in parts[:-1]:
        if cur.get(part) is None:
            cur[part] = {}
        cur = cur[part]
    cur[parts[-1]] = float(value)


def check_keys(keys: Sequence[str], option: str) -> None:
    unknown = [k for k in keys if k not in PARAMS]
    if unknown:
        raise UsageError(f"cannot fit {', '.join(unknown)}; fittable parameters: "
                         + ", ".join(PARAMS), key=option)


class Space:
    """The free parameters of one fit, their bounds and internal coordinates.

    ``start`` is the full plant mapping (spec keys, every section present); ``free`` the keys
    to estimate; ``bounds`` optional overrides ``{key: (lo, hi)}`` in spec units.
    """

    def __init__(self, start: Mapping[str, Any], free: Sequence[str],
                 bounds: Mapping[str, tuple[float, float]] | None = None):
        check_keys(free, "--free")
        self.start = copy.deepcopy(dict(start))
        self.free = list(dict.fromkeys(free))
        self.params = [PARAMS[k] for k in self.free]
        lo, hi = [], []
        for p in self.params:
            v0 = get(self.start, p.key)
            b = (bounds or {}).get(p.key) or p.bounds(v0)
            if p.log and not b[0] > 0:
                raise UsageError(f"{p.key} is positive: its lower bound must be > 0, got {b[0]}",
                                 key="--bound")
            if not b[0] < b[1]:
                raise UsageError(f"bounds of {p.key} must be low < high, got {b}", key="--bound")
            lo.append(p.to_x(b[0]))
            hi.append(p.to_x(b[1]))
        self.lo = lo
        self.hi = hi
        self.x_scale = [p.x_scale for p in self.params]

    def x0(self, plant: Mapping[str, Any] | None = None) -> list[float]:
        """Internal coordinates of ``plant`` (default the start), clipped into the bounds."""
        src = self.start if plant is None else plant
        out = []
        for p, lo, hi in zip(self.params, self.lo, self.hi):
            x = p.to_x(get(src, p.key))
            out.append(min(max(x, lo), hi))
        return out

    def plant(self, x: Sequence[float]) -> tuple[dict, float]:
        """The plant mapping at internal coordinates ``x``, made valid, and how far it had to
        move the transformation temperatures to be valid (deg C; 0 when it did not)."""
        plant = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.start.items()}
        for p, xi in zip(self.params, x):
            put(plant, p.key, p.from_x(xi))
        return plant, _order_temperatures(plant)

    def values(self, x: Sequence[float]) -> dict[str, float]:
        return {p.key: p.from_x(xi) for p, xi in zip(self.params, x)}


def _order_temperatures(plant: dict) -> float:
    """Move the transformation temperatures into the order the model needs
    (Mf < Ms <= Af, As < Af, Mf <= As); returns the total move (deg C)."""
    tr = plant["transformation"]
    a_s, a_f, m_s, m_f = tr["as_c"], tr["af_c"], tr["ms_c"], tr["mf_c"]
    moved = 0.0
    if m_f > a_s:
        moved += m_f - a_s
        m_f = a_s
    if m_s < m_f + TEMP_MARGIN:
        moved += m_f + TEMP_MARGIN - m_s
        m_s = m_f + TEMP_MARGIN
    need = max(a_s + TEMP_MARGIN, m_s)
    if a_f < need:
        moved += need - a_f
        a_f = need
    tr.update(as_c=a_s, af_c=a_f, ms_c=m_s, mf_c=m_f)
    return moved
