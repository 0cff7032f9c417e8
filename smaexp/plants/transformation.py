"""Phase-transformation hysteresis of the SMA wire: martensite fraction and displacement.

This is the *plant's* hysteresis, deliberately not a Preisach/KP model (the controllers use KP,
eqs (13)-(21); the simulated wire must not be the controller's model in disguise).

Major branches (Liang-Rogers cosine kinetics), in the stress-shifted temperatures::

    heating (martensite -> austenite)  H(T) = 1                               T <= As
                                       H(T) = (1 + cos(pi (T - As)/(Af - As))) / 2   As < T < Af
                                       H(T) = 0                               T >= Af
    cooling (austenite -> martensite)  C(T) = 0                               T >= Ms
                                       C(T) = (1 + cos(pi (T - Mf)/(Ms - Mf))) / 2   Mf < T < Ms
                                       C(T) = 1                               T <= Mf

Minor loops with the wiping-out (return-point memory) property. The memory is a stack of
reversal points (T, xi) whose temperatures form alternating, nested maxima and minima. Its
bottom holds two virtual points, (-inf, 1) and (+inf, 0): the ends of the major loop. The
current curve starts at the top of the stack, S[-1], and heads for the point below it, S[-2]
(the previous reversal of the opposite direction). It is the major branch B of the direction of
travel (H heating, C cooling) rescaled vertically to join the two points::

    xi(T) = xi_p + (xi_s - xi_p) (B(T) - B(T_p)) / (B(T_s) - B(T_p))

On a reversal the current point is pushed and the new curve heads back to the old top. When T
passes the target T_p, the top two points are wiped out (popped) and the curve continues on the
outer curve it came from, which passes through the popped target by construction (it is the
curve on which that reversal happened). A closed minor loop therefore returns exactly to its
reversal point, and the state afterwards is the state before the excursion.

Flat regions: where B(T_s) == B(T_p) the branch is flat over the whole interval, and (by the
same construction, for As >= Mf and Af >= Ms) xi_s == xi_p, so xi stays constant: no division
by zero. Because B is monotone, (B(T) - B(T_p)) / (B(T_s) - B(T_p)) lies in [0, 1] whenever T
lies between T_s and T_p, so xi always stays between the two stored values, hence in [0, 1].

Stress: the hanging load's stress sigma = m g / A shifts the transformation temperatures by the
Clausius-Clapeyron slopes, As, Af += sigma / C_A and Ms, Mf += sigma / C_M (about 10 MPa per
deg C for Flexinol, DESIGN section 6). The memory is kept in the effective temperature
u = T - sigma / C_M, so a load change at constant temperature acts on the memory like a
temperature step: more load, lower u, stress-induced martensite. With C_A == C_M (the default)
that is exact; with C_A != C_M a load change also reshapes the heating curves between their
stored end points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smaexp.errors import SpecError

GRAVITY_M_S2 = 9.80665

_INF = math.inf
_PI = math.pi


@dataclass(frozen=True)
class TransformationParams:
    """Transformation temperatures at zero stress (deg C) and stress-rate slopes (MPa per deg C).

    Defaults: the 70 C Flexinol alloy, As/Af/Ms/Mf about 68/78/52/42 C, about 10 MPa per deg C
    (Dynalloy data, DESIGN section 6). Bounds: Mf < Ms, As < Af, As >= Mf, Af >= Ms (the usual
    order for NiTi; the flat-region argument of the module docstring needs the last two).
    """

    as_c: float = 68.0   # austenite start (Dynalloy 70 C Flexinol)
    af_c: float = 78.0   # austenite finish
    ms_c: float = 52.0   # martensite start
    mf_c: float = 42.0   # martensite finish
    c_a_mpa_per_c: float = 10.0  # stress rate of As/Af (DESIGN 6: roughly 10 MPa per C)
    c_m_mpa_per_c: float = 10.0  # stress rate of Ms/Mf

    def __post_init__(self):
        for name in ("as_c", "af_c", "ms_c", "mf_c", "c_a_mpa_per_c", "c_m_mpa_per_c"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SpecError(f"expected a finite number, got {v!r}", key=f"transformation.{name}")
        if not self.mf_c < self.ms_c:
            raise SpecError(f"expected mf_c < ms_c, got {self.mf_c} >= {self.ms_c}",
                            key="transformation.mf_c")
        if not self.as_c < self.af_c:
            raise SpecError(f"expected as_c < af_c, got {self.as_c} >= {self.af_c}",
                            key="transformation.as_c")
        if self.as_c < self.mf_c or self.af_c < self.ms_c:
            raise SpecError("expected as_c >= mf_c and af_c >= ms_c (heating range not below the "
                            "cooling range)", key="transformation.as_c")
        if self.c_a_mpa_per_c <= 0 or self.c_m_mpa_per_c <= 0:
            raise SpecError("expected positive stress rates (MPa per deg C)",
                            key="transformation.c_a_mpa_per_c")

    def shifted(self, stress_mpa: float) -> tuple[float, float, float, float]:
        """(As, Af, Ms, Mf) in deg C under ``stress_mpa`` (Clausius-Clapeyron shift)."""
        da = stress_mpa / self.c_a_mpa_per_c
        dm = stress_mpa / self.c_m_mpa_per_c
        return self.as_c + da, self.af_c + da, self.ms_c + dm, self.mf_c + dm


def heating_branch(t: float, as_c: float, af_c: float) -> float:
    """Major heating branch H(T): martensite fraction 1 below As, 0 above Af (cosine kinetics)."""
    if t <= as_c:
        return 1.0
    if t >= af_c:
        return 0.0
    return 0.5 + 0.5 * math.cos(_PI * (t - as_c) / (af_c - as_c))


def cooling_branch(t: float, ms_c: float, mf_c: float) -> float:
    """Major cooling branch C(T): martensite fraction 0 above Ms, 1 below Mf (cosine kinetics)."""
    if t >= ms_c:
        return 0.0
    if t <= mf_c:
        return 1.0
    return 0.5 + 0.5 * math.cos(_PI * (t - mf_c) / (ms_c - mf_c))


class MartensiteHysteresis:
    """Martensite fraction xi in [0, 1] of the wire as a function of its temperature history.

    ``update(T)`` advances the memory to temperature ``T`` (deg C) and returns xi. The initial
    state (``reset(T0)``) lies on the major heating branch, as if the wire had been fully
    cooled and then warmed to T0 (at room temperature: xi = 1, fully martensite).
    ``set_stress(sigma)`` changes the load stress (MPa). See the module docstring for the model.

    Attributes available after ``reset``: ``xi`` (martensite fraction), ``direction``
    (+1 heating, -1 cooling), ``depth`` (number of stored reversal points, without the two
    virtual end points), ``zone`` (lowest and highest effective temperature where any branch
    has non-zero slope).
    """

    def __init__(self, params: TransformationParams = TransformationParams(), stress_mpa: float = 0.0,
                 initial_c: float = 20.0):
        self.params = params
        self.stress_mpa = stress_mpa
        self.initial_c = initial_c
        self.reset(initial_c)

    # -- state -----------------------------------------------------------------------------

    def reset(self, temperature_c: float) -> float:
        """Forget the history: put the state on the major heating branch at ``temperature_c``."""
        self._set_thresholds(self.stress_mpa)
        self._ts = [_INF, -_INF]
        self._xs = [0.0, 1.0]
        u = temperature_c - self._shift
        self._u = u
        self._set_curve()
        self._xi = heating_branch(u, self._as, self._af)
        return self._xi

    def set_stress(self, stress_mpa: float) -> None:
        """Change the load stress (MPa); the next ``update`` moves the memory accordingly."""
        self.stress_mpa = stress_mpa
        self._set_thresholds(stress_mpa)
        self._set_curve()

    @property
    def xi(self) -> float:
        return self._xi

    @property
    def direction(self) -> int:
        return self._dir

    @property
    def depth(self) -> int:
        return len(self._ts) - 2

    @property
    def zone(self) -> tuple[float, float]:
        return self._zone_lo, self._zone_hi

    @property
    def shift_c(self) -> float:
        """Effective-temperature offset sigma / C_M (deg C): u = T - shift_c."""
        return self._shift

    def reversal_points(self) -> list[tuple[float, float]]:
        """Stored reversal points (T in deg C, xi), oldest first, without the virtual ends."""
        s = self._shift
        return [(t + s, x) for t, x in zip(self._ts[2:], self._xs[2:])]

    def thresholds(self) -> tuple[float, float, float, float]:
        """Current (As, Af, Ms, Mf) in deg C, shifted by the load stress."""
        s = self._shift
        return self._as + s, self._af + s, self._ms + s, self._mf + s

    @property
    def effective_c(self) -> float:
        """The present effective temperature u = T - shift_c (deg C) the memory is at."""
        return self._u

    def effective_thresholds(self) -> tuple[float, float, float, float]:
        """(As, Af, Ms, Mf) in effective temperature u (deg C)."""
        return self._as, self._af, self._ms, self._mf

    # -- internals ---------------------------------------------------------------------------

    def _set_thresholds(self, stress_mpa: float) -> None:
        p = self.params
        as_c, af_c, ms_c, mf_c = p.shifted(stress_mpa)
        self._shift = stress_mpa / p.c_m_mpa_per_c
        # thresholds in effective temperature u = T - shift
        self._as = as_c - self._shift
        self._af = af_c - self._shift
        self._ms = ms_c - self._shift
        self._mf = mf_c - self._shift
        self._ah = _PI / (self._af - self._as)
        self._am = _PI / (self._ms - self._mf)
        self._zone_lo = min(self._mf, self._as)
        self._zone_hi = max(self._ms, self._af)

    def _branch(self, heating: bool, u: float) -> float:
        if heating:
            if u <= self._as:
                return 1.0
            if u >= self._af:
                return 0.0
            return 0.5 + 0.5 * math.cos(self._ah * (u - self._as))
        if u >= self._ms:
            return 0.0
        if u <= self._mf:
            return 1.0
        return 0.5 + 0.5 * math.cos(self._am * (u - self._mf))

    def _branch_slope(self, heating: bool, u: float) -> float:
        """dB/du of the major branch (per deg C); zero in the flat regions."""
        if heating:
            if self._as < u < self._af:
                return -0.5 * self._ah * math.sin(self._ah * (u - self._as))
            return 0.0
        if self._mf < u < self._ms:
            return -0.5 * self._am * math.sin(self._am * (u - self._mf))
        return 0.0

    def _set_curve(self) -> None:
        """Cache the current curve: from S[-1] towards S[-2], major branch rescaled."""
        ts = self._ts[-1]
        xs = self._xs[-1]
        tp = self._ts[-2]
        xp = self._xs[-2]
        heating = tp > ts
        self._dir = 1 if heating else -1
        bs = self._branch(heating, ts)
        bp = self._branch(heating, tp)
        d = bs - bp
        self._k = (xs - xp) / d if d != 0.0 else 0.0
        self._bp = bp
        self._xp = xp
        self._tp = tp

    def _wipe(self, u: float) -> None:
        """Pop reversal pairs whose target the effective temperature ``u`` has passed."""
        ts = self._ts
        xs = self._xs
        if self._dir > 0:
            while u >= ts[-2]:
                del ts[-2:]
                del xs[-2:]
        else:
            while u <= ts[-2]:
                del ts[-2:]
                del xs[-2:]
        self._set_curve()

    # -- the step ---------------------------------------------------------------------------

    def update(self, temperature_c: float) -> float:
        """Advance the memory to ``temperature_c`` (deg C); return the martensite fraction."""
        u = temperature_c - self._shift
        du = u - self._u
        if du == 0.0:
            return self._xi
        if (du > 0.0) != (self._dir > 0):
            # reversal at the previous point: push it, head back to the old top
            self._ts.append(self._u)
            self._xs.append(self._xi)
            self._set_curve()
        if self._dir > 0:
            if u >= self._tp:
                self._wipe(u)
            if u <= self._as:
                b = 1.0
            elif u >= self._af:
                b = 0.0
            else:
                b = 0.5 + 0.5 * math.cos(self._ah * (u - self._as))
        else:
            if u <= self._tp:
                self._wipe(u)
            if u >= self._ms:
                b = 0.0
            elif u <= self._mf:
                b = 1.0
            else:
                b = 0.5 + 0.5 * math.cos(self._am * (u - self._mf))
        xi = self._xp + self._k * (b - self._bp)
        if xi < 0.0:
            xi = 0.0
        elif xi > 1.0:
            xi = 1.0
        self._u = u
        self._xi = xi
        return xi

    def probe_effective(self, u: float) -> tuple[float, float]:
        """(xi, d xi/du) that ``update`` would give at effective temperature ``u`` from the
        present state (a reversal here and wiping-out included); nothing changes.

        The same arithmetic as :meth:`update`, on a view of the stack: a reversal adds the
        present point as a virtual top, each passed target drops two points. Used by the
        spring load's implicit step (``smaexp.plants.loads``).
        """
        u0 = self._u
        du = u - u0
        if du == 0.0:
            return self._xi, 0.0
        ts = self._ts
        xs = self._xs
        heating = du > 0.0
        if heating != (self._dir > 0):  # a reversal: the present point on top
            top_t, top_x = u0, self._xi
            i = len(ts) - 1             # index of the curve's target
        else:
            top_t, top_x = ts[-1], xs[-1]
            i = len(ts) - 2
        if heating:
            while u >= ts[i]:
                i -= 2
                top_t, top_x = ts[i + 1], xs[i + 1]
        else:
            while u <= ts[i]:
                i -= 2
                top_t, top_x = ts[i + 1], xs[i + 1]
        tp = ts[i]
        xp = xs[i]
        bp = self._branch(heating, tp)
        d = self._branch(heating, top_t) - bp
        k = (top_x - xp) / d if d != 0.0 else 0.0
        xi = xp + k * (self._branch(heating, u) - bp)
        if xi < 0.0:
            return 0.0, 0.0
        if xi > 1.0:
            return 1.0, 0.0
        return xi, k * self._branch_slope(heating, u)

    def slope(self, direction: int) -> float:
        """|d xi / dT| (per deg C) for a small move from the current state in ``direction``.

        ``direction`` +1 (heating) or -1 (cooling). Used for the latent heat of transformation
        (apparent heat capacity). A move against the current direction is a reversal: the
        slope is that of the curve which would start here and head back to the stack top.
        """
        u = self._u
        heating = direction > 0
        if heating == (self._dir > 0):
            k = self._k
        else:
            ts = self._ts[-1]
            d = self._branch(heating, u) - self._branch(heating, ts)
            k = (self._xi - self._xs[-1]) / d if d != 0.0 else 0.0
        return abs(k * self._branch_slope(heating, u))

    # -- probes (non-mutating): what a move from the present state would do -----------------
    #
    # Both walk the curves a monotone move from the present state would follow (the current
    # curve, or after a reversal the curve from the present point back to the stack top; then,
    # each time a target is passed, the outer curve, exactly as ``update`` wipes the stack),
    # without touching the state. Used by the perfect-inverse controller and the error budget.

    def _segments(self, heating: bool):
        """Curves ``(u_top, xi_top, u_target, xi_target)`` of a monotone move in ``heating``
        direction from the present state, innermost first (effective temperatures)."""
        ts, xs = self._ts, self._xs
        if heating == (self._dir > 0):
            i = len(ts) - 1
            top = (ts[i], xs[i])
        else:  # a reversal: the new curve starts here and heads back to the stack top
            i = len(ts)
            top = (self._u, self._xi)
        while True:
            yield top[0], top[1], ts[i - 1], xs[i - 1]
            i -= 2
            top = (ts[i], xs[i])

    def probe(self, temperature_c: float) -> float:
        """The martensite fraction ``update(temperature_c)`` would return from the present
        state (bit for bit), without changing the state."""
        u = temperature_c - self._shift
        du = u - self._u
        if du == 0.0 or u != u:
            return self._xi
        heating = du > 0.0
        for us, xs, tp, xp in self._segments(heating):
            if (u >= tp) if heating else (u <= tp):
                continue  # this curve's target is passed: wiped out, continue outside
            bs = self._branch(heating, us)
            bp = self._branch(heating, tp)
            d = bs - bp
            k = (xs - xp) / d if d != 0.0 else 0.0
            xi = xp + k * (self._branch(heating, u) - bp)
            return 0.0 if xi < 0.0 else (1.0 if xi > 1.0 else xi)
        raise AssertionError("unreachable: the virtual end points are never passed")

    def temperature_for(self, xi_target: float) -> float:
        """The temperature (deg C) at which a monotone move from the present state first
        reaches martensite fraction ``xi_target`` (clipped to [0, 1]): the perfect inverse of
        the wire's hysteresis from its present state. Heating lowers xi, cooling raises it;
        ``xi_target`` equal to the present xi gives the present temperature. Where a curve is
        flat (a dead zone, e.g. just after a reversal) the answer is the nearest temperature,
        the end of the flat part. Fully austenite (0) is reached at Af, fully martensite (1)
        at Mf (or the present temperature if already there)."""
        x = min(max(float(xi_target), 0.0), 1.0)
        xi0 = self._xi
        if x == xi0 or x != x:
            return self._u + self._shift
        heating = x < xi0
        start = self._u
        for us, xs, tp, xp in self._segments(heating):
            if (x < xp) if heating else (x > xp):
                start = tp  # not reached on this curve: continue on the outer one
                continue
            bs = self._branch(heating, us)
            bp = self._branch(heating, tp)
            d = bs - bp
            if d == 0.0 or xs == xp:  # flat: reached where the curve starts
                return start + self._shift
            b = bp + (x - xp) * d / (xs - xp)
            c = min(max(2.0 * b - 1.0, -1.0), 1.0)
            if heating:
                u = self._as + math.acos(c) / self._ah
            else:
                u = self._mf + math.acos(c) / self._am
            u = max(u, start) if heating else min(u, start)
            return u + self._shift
        raise AssertionError("unreachable: xi_target in [0, 1] is reached on the major curve")


@dataclass(frozen=True)
class StrokeParams:
    """Displacement of the load from the martensite fraction.

    Displacement is positive up (thesis Fig. 17): the wire contracts as martensite turns to
    austenite, y = L strain_max (1 - xi), minus the wire's elastic stretch under the load,
    F L / (A E(xi)) with the Reuss mixture 1/E = xi/E_M + (1 - xi)/E_A. The LVDT zero is the
    cold (xi = 1) wire under the initial load, so y = 0 at reset; a later load change moves it.
    """

    strain_max: float = 0.055  # [1] recoverable strain: 16.8 mm on 1 ft: inside the thesis's KP range 0-1.8 cm
    e_martensite_gpa: float = 28.0  # Young's modulus of martensite; Dynalloy Flexinol: 4 Msi martensite
    e_austenite_gpa: float = 83.0   # Young's modulus of austenite; 12 Msi austenite
    elastic: bool = True       # include the load's elastic stretch of the wire

    def __post_init__(self):
        if not (isinstance(self.strain_max, (int, float)) and 0.0 < self.strain_max < 0.1):
            raise SpecError(f"expected a recoverable strain in (0, 0.1), got {self.strain_max!r}",
                            key="stroke.strain_max")
        if not (self.e_martensite_gpa > 0 and self.e_austenite_gpa > 0):
            raise SpecError("expected positive Young's moduli (GPa)", key="stroke.e_martensite_gpa")


def elastic_stretch_mm(force_n: float, length_mm: float, area_m2: float, xi: float,
                       stroke: StrokeParams) -> float:
    """Elastic stretch (mm) of the wire under ``force_n`` at martensite fraction ``xi``."""
    if not stroke.elastic:
        return 0.0
    compliance = xi / (stroke.e_martensite_gpa * 1e9) + (1.0 - xi) / (stroke.e_austenite_gpa * 1e9)
    return force_n * length_mm * compliance / area_m2


def displacement_coefficients(length_mm: float, area_m2: float, force_n: float,
                              zero_force_n: float, stroke: StrokeParams) -> tuple[float, float]:
    """(d0, d1) such that displacement_mm = d0 + d1 * xi (linear in xi).

    ``force_n`` is the present load, ``zero_force_n`` the load at which the LVDT was zeroed
    on the cold wire.
    """
    full = length_mm * stroke.strain_max
    el_m = elastic_stretch_mm(force_n, length_mm, area_m2, 1.0, stroke)
    el_a = elastic_stretch_mm(force_n, length_mm, area_m2, 0.0, stroke)
    el_zero = elastic_stretch_mm(zero_force_n, length_mm, area_m2, 1.0, stroke)
    d0 = full - el_a + el_zero
    d1 = -full - el_m + el_a
    return d0, d1
