"""A bias spring beside the hanging mass: the wire's force, stress and displacement.

The thesis rig lifts a hanging mass (Ch. V-A): a constant force. Many rigs bias the wire with a
spring instead (or as well), so the force grows as the wire contracts and lifts the load::

    F(y) = m g + F0 + k y              m hanging mass, F0 spring preload at y = 0 (the LVDT zero,
                                       the cold wire at rest), k spring rate (N/mm)

Displacement. The wire contracts by L strain_max (1 - xi) and stretches elastically by
F b(xi), b(xi) = L (xi / E_M + (1 - xi) / E_A) / A (mm per N, Reuss mixture as in
``smaexp.plants.transformation.StrokeParams``). With the constant-force coefficients
(d0, d1) of ``displacement_coefficients`` at F_c = m g + F0, y = d0 + d1 xi - k y b(xi), so::

    y(xi) = (d0 + d1 xi) / (1 + k b(xi))                                  (exact, linear in F)

Stress. sigma = F / A. Its constant part F_c / A sets the hysteresis thresholds as a hanging
mass does (Clausius-Clapeyron shift). The spring part k y / A shifts the transformation by
K y, K = k / (A C_M) (deg C per mm), which the memory sees as a lower effective temperature:
u = T - F_c / (A C_M) - K y. (With C_A != C_M the spring part is taken with C_M for both
directions; the default alloy has C_A = C_M.)

Discretisation. The force depends on the displacement, which depends on the martensite
fraction, which depends on the force: an implicit equation at every step. Lagging it (the
force of the previous step) is unstable for stiff springs: the step-to-step map has gain
|d xi/du| K |dy/d xi| (about 1.8 for a 0.4 N/mm spring on a 0.38 mm wire), above 1. So each
step solves it: after the heat balance has given the new temperature T, find the effective
temperature u with::

    psi(u) = u - (T - F_c / (A C_M)) + K y(xi(u)) = 0

where xi(u) is what the hysteresis memory would give at u (``MartensiteHysteresis.probe_effective``,
reversals and wiping-out included). psi is strictly increasing (xi(u) is non-increasing in u and
y(xi) decreasing), the root is bracketed by the present u and the u of an unchanged xi, and a
safeguarded Newton iteration (bisection when a step leaves the bracket) converges in a few
iterations (it stops when the Newton step is below 1e-13 relative). The memory then moves
to that u (``update``). The latent heat's
apparent capacity uses the slope along this constrained path, d xi/dT = s / (1 + K |y'| s)
with s = |d xi/du|.

The compiled wire kernel (``smaexp.plants._wire_kernel``) repeats these operations one for one,
so that both give the same numbers bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smaexp.errors import SpecError

#: Newton iterations at most, and the relative step that ends them
MAX_ITER = 60
TOL = 1e-13
#: bisection steps at most for the initial state
RESET_ITER = 200


@dataclass(frozen=True)
class SpringParams:
    """A bias spring: ``rate_n_per_mm`` (k >= 0) and ``preload_n`` (its force at the LVDT zero,
    >= 0). The force on the wire is the hanging mass's weight + preload + k y."""

    rate_n_per_mm: float = 0.0  # spring rate k (force per mm of displacement)
    preload_n: float = 0.0      # the spring's force at the LVDT zero

    def __post_init__(self):
        for name in ("rate_n_per_mm", "preload_n"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise SpecError(f"expected a finite number >= 0, got {v!r}", key=f"spring.{name}")


def compliance_coefficients(length_mm: float, area_m2: float, e_martensite_gpa: float,
                            e_austenite_gpa: float, elastic: bool) -> tuple[float, float]:
    """(b0, b1) with b(xi) = b0 + b1 xi the wire's elastic compliance in mm per N."""
    if not elastic:
        return 0.0, 0.0
    b_m = length_mm / (e_martensite_gpa * 1e9) / area_m2
    b_a = length_mm / (e_austenite_gpa * 1e9) / area_m2
    return b_a, b_m - b_a


class SpringLoad:
    """Displacement, its slope and the per-step implicit solve of a spring-biased wire.

    ``d0, d1`` (the constant-force coefficients) are set by the plant whenever the hanging
    mass changes (:meth:`set_coefficients`)."""

    def __init__(self, spring: SpringParams, length_mm: float, area_m2: float,
                 e_martensite_gpa: float, e_austenite_gpa: float, elastic: bool, c_m_mpa_per_c: float):
        self.rate = float(spring.rate_n_per_mm)
        self.preload_n = float(spring.preload_n)
        self.b0, self.b1 = compliance_coefficients(length_mm, area_m2, e_martensite_gpa,
                                                   e_austenite_gpa, elastic)
        #: K, deg C of transformation shift per mm of displacement
        self.shift_per_mm = self.rate / area_m2 * 1e-6 / c_m_mpa_per_c
        self.d0 = 0.0
        self.d1 = 0.0

    def set_coefficients(self, d0: float, d1: float) -> None:
        self.d0 = d0
        self.d1 = d1

    def displacement(self, xi: float) -> float:
        """y(xi) = (d0 + d1 xi) / (1 + k b(xi)) in mm."""
        return (self.d0 + self.d1 * xi) / (1.0 + self.rate * (self.b0 + self.b1 * xi))

    def slope(self, xi: float) -> float:
        """dy/dxi (mm), negative: more martensite, a longer wire."""
        n = self.d0 + self.d1 * xi
        d = 1.0 + self.rate * (self.b0 + self.b1 * xi)
        return (self.d1 * d - n * self.rate * self.b1) / (d * d)

    def path_slope(self, s: float, xi: float) -> float:
        """|d xi/dT| along the spring-constrained path from |d xi/du| = ``s``."""
        return s / (1.0 - self.shift_per_mm * self.slope(xi) * s)

    def solve(self, hysteresis, target: float) -> float:
        """The effective temperature u with u = target - K y(xi(u)) (see the module docstring);
        ``target`` is T - F_c / (A C_M). The memory is not changed."""
        k_sh = self.shift_per_mm
        u0 = hysteresis.effective_c
        ut = target - k_sh * self.displacement(hysteresis.xi)
        if ut == u0:
            return u0
        if ut > u0:
            lo, hi = u0, ut
        else:
            lo, hi = ut, u0
        u = ut
        for _ in range(MAX_ITER):
            xi, s = hysteresis.probe_effective(u)
            f = u - target + k_sh * self.displacement(xi)
            if f == 0.0:
                return u
            if f > 0.0:
                hi = u
            else:
                lo = u
            step = f / (1.0 + k_sh * self.slope(xi) * s)
            if abs(step) <= TOL * (1.0 + abs(u)):
                return u
            un = u - step
            if not (lo < un < hi):
                un = 0.5 * (lo + hi)
            u = un
        return u

    def reset_effective(self, target: float, as_u: float, af_u: float) -> float:
        """The effective temperature of a fresh memory (major heating branch) at ``target``:
        u = target - K y(H(u)), by bisection (at a cold start, below As: exactly
        target - K y(1))."""
        k_sh = self.shift_per_mm
        lo = target - k_sh * self.displacement(0.0)
        hi = target - k_sh * self.displacement(1.0)
        if hi <= as_u:
            return hi
        for _ in range(RESET_ITER):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if mid <= as_u:
                xi = 1.0
            elif mid >= af_u:
                xi = 0.0
            else:
                xi = 0.5 + 0.5 * math.cos(math.pi * (mid - as_u) / (af_u - as_u))
            if mid - target + k_sh * self.displacement(xi) > 0.0:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)
