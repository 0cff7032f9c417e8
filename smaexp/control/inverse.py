"""Adaptive inverse controllers, thesis Ch. V-D..F and VI-A..B (Figs. 19-20).

Both controllers have the structure of Fig. 19/20::

    displacement reference r (mm) --> inverse model H^-1 --> temperature command T_cmd (deg C)
        --> inner PID temperature loop (TemperaturePID) --> voltage (V) --> wire

and identify the inverse model online from the *measured* pairs (displacement d, temperature
T): the model's input is the displacement and its output the temperature (Ch. V-D: "the input
for the model is displacement of SMA and the output is temperature"), so no inversion of a
hysteresis model is ever needed.

- :class:`InverseKPController` -- the direct inverse KP model (Ch. IV-C..D, VI-A). Two operator
  memories share one weight matrix (DESIGN.md section 5, binding): the *identification* memory
  is driven by the measured displacement and its a-priori error against the measured
  temperature drives the normalized gradient law with projection, eqs. (25)-(26) (the
  projection is per-weight clipping to ``bounds``; Ch. VI-A uses theta >= 0, gamma = 10,
  K = 10, a from eq. (43), input range 0-18 mm); the *command* memory gives T_cmd, eq. (17).
- :class:`InverseGloMapController` -- the GLO-MAP inverse network (Ch. V-E..F, eqs. (35)-(42)):
  ``g11`` maps displacement to temperature (eq. (41), input scaled by 15 mm = the thesis's
  1.5 cm, Gamma = 10 I) and gives T_cmd = g11(r); ``g12`` maps the displacement rate to the
  temperature rate (eq. (42), Gamma = 0.15 I). **How the rate model is used:** it is always
  identified (its a-priori error is logged as ``rate_model_error``), and it enters the command
  only as an optional phase-lead feed-forward ``T_cmd = g11(r) + lead_s * g12(dr/dt)``;
  ``rate_lead_s = 0`` (the default) makes it identification only, as in the thesis, whose
  Fig. 24 notes that g12 follows the rate poorly and that "the main interest is the
  displacement". Rates are differentiated from samples and smoothed by a first-order filter
  (``rate_tau_s``) because a 1 kHz difference of the LVDT noise is hundreds of mm/s.

The command memory (KP). A KP model's output depends on its input's history, so the
temperature that gives a displacement r depends on the history the model is advanced from.
The thesis is silent on which history that is: Fig. 20 shows only the reference entering the
model, and Ch. V-D says "temperature prediction with respect to the input of a desired
displacement is obtained from the direct inverse model". Driving the command memory with the
reference alone (``command_history="reference"``, Fig. 20 read literally) makes the model
believe the wire has followed the reference: at t = 0 as if it had risen to r(0), and after
any tracking error, e.g. an overshoot to full stroke, it stays on the heating branch while the
wire needs the cooling branch to come back (the runaways of issue 9). Our default
(``command_history="wire"``) relies on what the model *is* (a map from the displacement
history to the temperature, eqs. (15)-(17)) and on the wiping-out property of Preisach-type
operators (Ch. III-IV: the state after a monotone move depends only on the history's dominant
extrema): every step the command memory takes the identification memory's state, i.e. the
history of the *measured* displacement from the wire's state at t = 0 (the cold wire at its
lower stop reads ~0 mm, so the first sample puts the memory where the wire is), and is advanced
from there to the reference::

    T_cmd = H^-1(r | the wire's history)      (a copy of the identification memory, stepped to r)

so the command is always consistent with the wire: below the wire's displacement it follows
the descending path from where the wire is, above it the ascending one. When the wire sits at
r, T_cmd is the model's own prediction of the present temperature (no correction needed).
The alternatives we measured (filtering the LVDT noise that drives the copy; keeping the
reference-driven memory and re-synchronising it only when it diverges from the wire) are in
experiments/thesis/README.md (tuning log). GLO-MAP is memoryless (eq. (41)): no such choice.

What theta >= 0 leaves of a least-squares start (issue 9). The first tuning started the KP
controller from an offline least-squares fit with the eq. (29) sign structure (diagonal >= 0,
off-diagonal <= 0: the clockwise loop this wire's inverse has) and adapted it with theta >= 0.
The projection sets every off-diagonal weight to 0 (the K = 19 fit's sum to about -190 C), and
a KP model with only diagonal weights is memoryless: kappa_ii = r(u - s_i) whatever the
history, so the output is a piecewise-linear function of the present input. That controller
was a memoryless map from r to T, not a hysteresis inverse; adaptation then grows positive
off-diagonals only (counter-clockwise loops, the wrong way round for this wire). The re-tuned
specs say which model they use and what the projection leaves of it (experiments/thesis/).

Modes. ``mode="track"`` (default): the reference is a displacement (mm) and the model gives
T_cmd. ``mode="identify"``: the reference *is* the temperature command (deg C) and the model
only identifies (the Ch. VI-A identification run: a temperature-PID excitation while the
inverse model adapts). ``adapt=False`` freezes the weights (a fixed model from a file, Fig. 29);
the identification memory then still runs, so ``model_error`` is the fixed model's prediction
error.

Adaptation window (our addition, off by default). ``adapt_range = (d_min, d_max)`` (mm) adapts
only while the measured displacement is inside it: where the wire is fully martensitic or
fully austenitic the displacement is saturated and says nothing about the temperature, and
the thesis's law would then drag every active weight towards whatever the temperature does.
Outside the window the identification memory still runs and ``model_error`` is still logged.

Safety of the command. Non-finite measurements never reach the weights (the models' adaptive
steps skip the update for a non-finite input or target); the temperature command is always
finite and clipped to ``[ambient_c, max_temperature_cmd_c]``; a non-finite reference holds the
last command.

Recorded internals (Parquet columns): ``temperature_cmd`` (deg C), ``model_prediction`` (deg C,
the identification output before this step's update), ``model_error`` (deg C, measured minus
predicted temperature, a priori; NaN when skipped), the inner loop's ``temp_pid_p/_i/_d`` (V),
and for GLO-MAP ``rate_model_error`` (deg C/s).

Weights' trajectory: every ``weights_every_s`` of run time the weights are copied (and sent to
an attached viewer's ``write_model``); after the run the session stores them and the final
model (:mod:`smaexp.store.artifacts`, from :meth:`weights_history` and ``models()``).

Cost: one step is a handful of Python operations around one compiled kernel call per model
memory (``benchmarks/tune_suite.py bench`` printed it: 2.9 us for KP, K = 10, and 6.4 us for
GLO-MAP with the rate network; the script is in the history, commit 5ccf6c1).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from smaexp.control.inverse_base import MODES, InverseBase
from smaexp.control.pid import TemperaturePID
from smaexp.errors import SpecError
from smaexp.models.kp import KPModel, kp_bounds

__all__ = ["InverseKPController", "InverseGloMapController", "MODES", "COMMAND_HISTORIES"]

#: where the KP command memory's history comes from (see the module docstring)
COMMAND_HISTORIES = ("wire", "reference")



class InverseKPController(InverseBase):
    """Adaptive (or fixed) direct inverse KP controller, Ch. V-D and VI-A (Figs. 19-20).

    Parameters
    ----------
    model : KPModel
        The inverse model, input displacement (mm), output temperature (deg C); its current
        ``theta_`` (or ``theta_init``) are the initial weights, restored by :meth:`reset`.
        Ch. VI-A: ``KPModel(K=10, input_range=(0, 18))`` (a from eq. (43) = 2 mm).
    gamma : float
        Adaptation gain of eq. (25), >= 0, 1/s (Ch. VI-A: 10).
    bounds : str or (lower, upper)
        Projection bounds of eq. (26): ``"nonnegative"`` (Ch. VI-A: theta >= 0), ``"eq29"``
        (diagonal >= 0, off-diagonal <= -0.01), ``"none"``, or a pair of K x K arrays/scalars.
        With ``adapt``, the initial weights are projected onto these bounds when the
        controller is built (DESIGN.md section 5), so the first command already comes from
        the weights the law will use; a fixed model (``adapt=False``) is used as given.
    adapt : bool
        True: adapt online; False: fixed weights (identification memory still predicts).
    temp_pid : TemperaturePID
        Inner temperature loop (deg C -> V), e.g. ``TemperaturePID(kp=.., ki=.., prefix=
        "temp_pid")``.
    mode : "track" or "identify"
        See the module docstring.
    ambient_c, max_temperature_cmd_c : float
        Clip range of the temperature command (deg C).
    weights_every_s : float
        Run time between recorded weights (s, > 0).
    adapt_range : (float, float) or None
        Adapt only while the measured displacement (mm) is inside; None = always (thesis).
    model_source : dict or None
        Where the initial model came from (e.g. ``{"model_file": path, "source_runs": [...]}``),
        copied into the saved model's provenance.
    command_history : "wire" or "reference"
        Where the command memory's history comes from (module docstring, "The command
        memory"): ``"wire"`` (default) copies the identification memory, driven by the
        measured displacement, and advances it to the reference, T_cmd = H^-1(r | the wire's
        history); ``"reference"`` drives it with the reference alone (Fig. 20 read literally).
    """

    kind = "kp"

    def __init__(self, model: KPModel, *, gamma: float = 10.0, bounds="nonnegative",
                 adapt: bool = True, temp_pid: TemperaturePID | None = None,
                 mode: str = "track", ambient_c: float = 20.0,
                 max_temperature_cmd_c: float = 100.0, weights_every_s: float = 0.1,
                 adapt_range: tuple[float, float] | None = None,
                 model_source: dict | None = None, command_history: str = "wire"):
        self.model = model
        self.gamma = gamma
        self.bounds = bounds
        self.command_history = command_history
        if command_history not in COMMAND_HISTORIES:
            raise SpecError(f"command_history must be one of {', '.join(COMMAND_HISTORIES)}, "
                            f"got {command_history!r}", key="command_history")
        if not isinstance(model, KPModel):
            raise SpecError(f"model must be a KPModel, got {type(model).__name__}", key="model")
        g = float(gamma)
        if not (math.isfinite(g) and g >= 0):
            raise SpecError(f"gamma must be a finite number >= 0, got {gamma!r}", key="gamma")
        model._ready()
        K = int(model.K)
        if isinstance(bounds, str):
            lo, hi = (None, None) if bounds == "none" else kp_bounds(K, bounds)
        else:
            lo, hi = bounds
        self._lo, self._hi = model._bounds(lo, hi)  # validated, cached arrays
        self._gamma = g
        if adapt:  # the law's a-priori bounds hold from the first command on (DESIGN 5)
            model.project(self._lo, self._hi)
        self._wire = command_history == "wire"
        self._theta0 = model.theta_.copy()
        self._iu = np.triu_indices(K)
        self._names = [f"theta_{i}_{j}" for i, j in zip(*self._iu)]  # (the session asks every block)
        self._id = model.new_memory()
        self._cmd = model.new_memory()
        self._init_common(temp_pid, adapt, mode, ambient_c, max_temperature_cmd_c,
                          weights_every_s, adapt_range, model_source)
        self.reset()

    @property
    def identification_memory(self):
        """The memory driven by the measured displacement (shares the weights)."""
        return self._id

    @property
    def command_memory(self):
        """The memory that gives the temperature command (shares the weights): the wire's
        history advanced to the reference, or (``command_history="reference"``) the
        reference's own history."""
        return self._cmd

    def models(self) -> dict[str, KPModel]:
        """The model(s) to store, by file stem."""
        return {"inverse_kp": self.model}

    def weight_matrix(self) -> np.ndarray:
        return self.model.theta_.copy()

    def weight_vector(self) -> np.ndarray:
        return self.model.theta_[self._iu]

    def weight_names(self) -> list[str]:
        return list(self._names)

    def reset(self) -> None:
        """Initial weights back, both memories and the inner loop reset."""
        self.model.theta_[...] = self._theta0
        self._id.reset()
        self._cmd.reset()
        self._reset_common()

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        T = meas["temperature"]
        tc, pred, e = self._model_step(t, reference, meas["displacement"], T, dt)
        return self._finish(t, tc, T, dt, pred, e)

    def _model_step(self, t: float, reference: float, d: float, T: float, dt: float):
        """Identification (eqs. (25)-(26)) from the measured pair, then the model's command
        (unclipped; in identify mode the reference). Returns ``(T_cmd, prediction, error)``."""
        if self.adapt and self._gate(d):
            e = self._id.adapt_step(d, T, dt, self._gamma, self._lo, self._hi)
            pred = T - e if e == e else self._id.output()
        else:
            pred = self._id.step(d)
            e = T - pred
        self._log_error(t, e, d)
        if self.mode != "track":
            return reference, pred, e
        cmd = self._cmd
        if self._wire:
            cmd.copy_from(self._id)
        return cmd.step(reference), pred, e


from smaexp.control.inverse_glomap import InverseGloMapController  # noqa: E402  (re-export)
