"""The time constant of a thermal-state model (:mod:`smaexp.models.thermal_input`), searched.

For a given ``tau`` the model is linear in its weights (the KP regressors, or the GLO-MAP
features, of the state ``x`` computed from the drive), so the weights come from the stacked
least squares of :mod:`smaexp.ident.stacked` (or the adaptive law, for ``--online``). What is
left is a 1-D search over ``tau`` of the training RMS error ``J(tau)``:

1. ``J`` on a grid of :data:`N_GRID` time constants spaced evenly in ``log tau`` over the
   bounds (a time constant is a scale: 0.1 s to 1 s matters as much as 10 s to 100 s);
2. a bounded Brent search (``scipy.optimize.minimize_scalar``, ``method="bounded"``) in
   ``log tau`` between the grid neighbours of the best grid point, to :data:`XATOL` (0.2 % in
   ``tau``).

The grid guards the local search against a second dip. ``J`` is reported at every point
evaluated, and a minimum on a bound of the search is flagged (``at_bound``): a time constant
the data cannot pin down.

Default bounds: from twice the median sample step (a lag shorter than a sample is no lag) to
the longest training run's duration (a lag longer than the run is not identifiable from it).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

__all__ = ["N_GRID", "XATOL", "default_tau_range", "search_tau"]

N_GRID = 13
XATOL = 2e-3


def default_tau_range(dt: float, longest_s: float) -> tuple[float, float]:
    """``(2 dt, longest run)``, widened to at least a factor 10 apart."""
    lo = max(2.0 * dt, 1e-6)
    hi = max(longest_s, 10.0 * lo)
    return lo, hi


def search_tau(objective: Callable[[float], float], bounds: tuple[float, float],
               n_grid: int = N_GRID, xatol: float = XATOL) -> tuple[float, dict]:
    """Minimise ``objective(tau)`` over ``bounds`` (module docstring); returns ``(tau, info)``,
    ``info = {"range", "evaluations", "curve": [[tau, J], ...] sorted by tau, "at_bound"}``."""
    from scipy.optimize import minimize_scalar

    lo, hi = (math.log(float(b)) for b in bounds)
    seen: dict[float, float] = {}

    def J(log_tau: float) -> float:
        tau = math.exp(log_tau)
        if tau not in seen:
            v = float(objective(tau))
            seen[tau] = v if math.isfinite(v) else math.inf
        return seen[tau]

    grid = np.linspace(lo, hi, n_grid)
    vals = [J(g) for g in grid]
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, n_grid - 1)]
    res = minimize_scalar(J, bounds=(a, b), method="bounded", options={"xatol": xatol})
    best = min(seen, key=seen.get)
    at_bound = bool(abs(math.log(best) - lo) < 2 * xatol or abs(math.log(best) - hi) < 2 * xatol)
    curve = sorted([t, v] for t, v in seen.items())
    return best, {"range": [math.exp(lo), math.exp(hi)], "evaluations": len(seen),
                  "curve": curve, "at_bound": at_bound, "converged": bool(res.success)}
