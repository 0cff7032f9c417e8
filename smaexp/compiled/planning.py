"""Which loop takes a run's steps (:func:`plan`), without importing numba.

The compiled executor (:mod:`smaexp.compiled.executor`) imports numba and the loop's kernels
(half a second of CPU before any kernel is loaded); a run that the plan gives to the Python
loop (a short run, an uncovered one) never needs them, so its choice is made here, from what
the compiled loop covers (:mod:`smaexp.compiled.coverage`, also free of numba), and the
session imports :mod:`smaexp.compiled.executor` only for a run that takes it. The executor
module re-exports these names, so ``from smaexp.compiled.executor import plan`` still works.
"""

from __future__ import annotations

import os
from typing import NamedTuple

from ..control.inverse import InverseKPController
from ..control.inverse_glomap import InverseGloMapController
from ..control.oracle import OracleInverseController
from ..errors import UsageError
from .coverage import unsupported

__all__ = ["EXECUTORS", "MIN_STEPS", "MIN_STEPS_MANY", "Plan", "plan", "runs_many", "wanted", "kind_of"]

EXECUTORS = ("auto", "python", "compiled")


def wanted(want: str | None) -> str:
    """The executor asked for: ``want``, or for None / ``auto`` the environment's
    ``SMAEXP_EXECUTOR`` (``auto`` if unset)."""
    if want in (None, "auto"):
        env = os.environ.get("SMAEXP_EXECUTOR", "").strip()
        if env and env not in EXECUTORS:  # a user's typo: one line, exit code 2 (UsageError)
            raise UsageError(f"SMAEXP_EXECUTOR={env!r}: must be one of {', '.join(EXECUTORS)} (or unset)")
        want = env or "auto"
    if want not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {want!r}")
    return want


#: ``auto`` takes the compiled loop from this many steps on: loading it (numba's cache, about
#: 0.3 s of CPU) costs about what it saves on a shorter run (a Python step of a PID controller
#: costs 5-30 us, of an inverse controller 20-60 us, depending on the machine). Measured for the
#: PI sine (whole ``smaexp run`` processes, cache warm, medians of 3, 2-core machine): 40k steps
#: 1.44 s compiled against 1.28 s Python, 61k 1.37 s against 1.41 s, 100k 1.40 s against 1.70 s
#: (on a slower day: 40k 2.53 s against 2.83 s). The PID threshold sits above that break-even
#: on purpose: a run of 100k steps or more on a fresh install waits for numba's first
#: compilation of the loop (about a minute, :mod:`smaexp.compiled.warmup`), and the README's first
#: command (the 60 s PI sine, 60k steps), which could gain at most a tenth of a second, should
#: not wait for it.
MIN_STEPS = {"pid": 100_000, "inverse": 20_000}
#: ... but a process that runs many points (a sweep's or a tune's worker, :func:`runs_many`)
#: loads the loop once for all of them: there ``auto`` takes it from this many steps on once
#: numba's cache holds it (a cold cache: the Python loop, and a warm-up compiling it in the
#: background for the points after, as for a short run). Measured: a 20 s PI point costs a
#: worker 0.39 s of CPU on the Python loop, 0.03 s on the compiled one once it is loaded.
MIN_STEPS_MANY = 1000
#: set by :func:`runs_many`: whether numba's cache holds the compiled loop, or None
_loop_cached = None


def runs_many(cached) -> None:
    """This process runs many runs, one after another (:data:`MIN_STEPS_MANY`); ``cached()``
    tells whether numba's cache holds the compiled loop
    (:func:`smaexp.compiled.warmup.cache_ready`: it imports numba, which a process that runs
    one short run never needs; None turns this off)."""
    global _loop_cached
    _loop_cached = cached


class Plan(NamedTuple):
    """Which loop takes a run's steps (:func:`plan`)."""
    name: str  # "compiled" or "python"
    why: str | None  # why the Python loop, or None
    short: bool  # auto, the compiled loop covers the run, but the run is below MIN_STEPS


def plan(plant, controller, safety, *, pacer=None, want: str | None = None,
         n_steps: int | None = None) -> Plan:
    """Which executor a run gets. ``want``: the spec's ``outputs.executor`` (None/``auto``: the
    environment's ``SMAEXP_EXECUTOR``, see :func:`wanted`). ``auto`` takes the compiled loop
    when it covers the run and the run has at least :data:`MIN_STEPS` steps (in a process that
    :func:`runs_many`, :data:`MIN_STEPS_MANY` once numba's cache holds the loop); ``compiled`` on
    a run it does not cover is a ValueError. Outside such a process the choice depends on the
    run alone (not on numba's cache: :mod:`smaexp.compiled.warmup`); either loop gives the
    same rows, bit for bit."""
    want = wanted(want)
    if want == "python":
        return Plan("python", "asked for the python executor", False)
    why = unsupported(plant, controller, safety, pacer)
    if why is not None:
        if want == "compiled":
            raise ValueError(f"the compiled executor cannot run this: {why}")
        return Plan("python", why, False)
    if want == "auto" and n_steps is not None:
        least = MIN_STEPS[kind_of(controller)]
        many = _loop_cached is not None and n_steps >= MIN_STEPS_MANY and bool(_loop_cached())
        if n_steps < least and not many:
            return Plan("python", f"a short run ({n_steps} steps < {least}): the compiled loop would gain little", True)
    return Plan("compiled", None, False)


def kind_of(controller) -> str:
    """``inverse`` or ``pid``: the key of :data:`MIN_STEPS` (the oracle's Python step, a walk
    of the wire's hysteresis curves, costs what an inverse controller's does)."""
    inverse = (InverseKPController, InverseGloMapController, OracleInverseController)
    return "inverse" if isinstance(controller, inverse) else "pid"
