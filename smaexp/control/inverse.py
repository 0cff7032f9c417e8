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
  K = 10, a from eq. (43), input range 0-18 mm); the *command* memory is driven by the
  reference and gives T_cmd, eq. (17).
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
model (:mod:`smaexp.run.artifacts`, from :meth:`weights_history` and ``models()``).

Cost: one step is a handful of Python operations around one compiled kernel call per model
memory (``benchmarks/tune_suite.py bench`` prints it: 2.9 us for KP, K = 10, and 6.4 us for
GLO-MAP with the rate network).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from smaexp.control.pid import TemperaturePID
from smaexp.errors import SpecError
from smaexp.models.glomap import GloMapModel
from smaexp.models.kp import KPModel, kp_bounds
from smaexp.protocols import Channel

__all__ = ["InverseKPController", "InverseGloMapController", "MODES"]

MODES = ("track", "identify")

_COMMON_CHANNELS = (
    Channel("temperature_cmd", "degC", "command",
            "temperature command of the inverse model to the inner PID loop"),
    Channel("model_prediction", "degC", "internal",
            "inverse model's temperature for the measured displacement (a priori)"),
    Channel("model_error", "degC", "internal",
            "identification error: measured minus predicted temperature (a priori; NaN if skipped)"),
)


class _InverseBase:
    """What both inverse controllers share: the inner temperature loop, the command clip,
    the weight recording and the identification-error log."""

    kind = ""
    _extra_channels: tuple[Channel, ...] = ()

    def _init_common(self, temp_pid, adapt, mode, ambient_c, max_temperature_cmd_c,
                     weights_every_s, adapt_range, model_source) -> None:
        self.adapt_range = adapt_range
        if adapt_range is None:
            self._alo, self._ahi = -math.inf, math.inf
        else:
            try:
                self._alo, self._ahi = (float(v) for v in adapt_range)
            except (TypeError, ValueError):
                raise SpecError(f"adapt_range must be (d_min, d_max) in mm, got {adapt_range!r}",
                                key="adapt_range_mm") from None
            if not self._alo < self._ahi:
                raise SpecError(f"adapt_range must have d_min < d_max, got {adapt_range!r}",
                                key="adapt_range_mm")
        self.temp_pid = temp_pid
        self.adapt = adapt
        self.mode = mode
        self.ambient_c = ambient_c
        self.max_temperature_cmd_c = max_temperature_cmd_c
        self.weights_every_s = weights_every_s
        self.model_source = model_source
        if self.temp_pid is None:
            self.temp_pid = TemperaturePID(kp=1.6, ki=0.5, prefix="temp_pid")
        if not isinstance(self.temp_pid, TemperaturePID):
            raise SpecError(f"temp_pid must be a TemperaturePID, got {type(temp_pid).__name__}",
                            key="temp_pid")
        if mode not in MODES:
            raise SpecError(f"mode must be one of {', '.join(MODES)}, got {mode!r}", key="mode")
        lo, hi = float(ambient_c), float(max_temperature_cmd_c)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise SpecError(f"need a finite ambient_c < max_temperature_cmd_c, got {ambient_c!r}"
                            f" and {max_temperature_cmd_c!r}", key="max_temperature_cmd_c")
        every = float(weights_every_s)
        if not (math.isfinite(every) and every > 0):
            raise SpecError(f"weights_every_s must be > 0 s, got {weights_every_s!r}",
                            key="weights_every_s")
        self._t_lo, self._t_hi = lo, hi
        self._every = every
        self._viewer = None
        self.channels = (*_COMMON_CHANNELS, *self._extra_channels, *self.temp_pid.channels)
        pk = self.temp_pid._keys
        self._pk = pk

    # -- protocol hooks ------------------------------------------------------------------------

    def attach_viewer(self, sink) -> None:
        """Send the weights to ``sink.write_model(t, weights, prediction)`` as they are
        recorded (every ``weights_every_s``)."""
        self._viewer = sink if hasattr(sink, "write_model") else None

    def _reset_common(self) -> None:
        self.temp_pid.reset()
        self._tc_last = self._t_lo
        self._next_w = 0.0
        self._w_t: list[float] = []
        self._w_rows: list[np.ndarray] = []
        self._errors: list[float] = []
        self._inside: list[bool] = []
        self._t_last = 0.0

    def _gate(self, d: float) -> bool:
        """Whether this sample may adapt: the displacement is inside ``adapt_range``."""
        return self._alo <= d <= self._ahi

    def _clip_cmd(self, tc: float) -> float:
        if tc - tc != 0.0:  # NaN or inf: hold the last command
            return self._tc_last
        if tc < self._t_lo:
            tc = self._t_lo
        elif tc > self._t_hi:
            tc = self._t_hi
        self._tc_last = tc
        return tc

    def _record(self, t: float, prediction: float) -> None:
        self._w_t.append(t)
        self._w_rows.append(self.weight_vector())
        if self._viewer is not None:
            self._viewer.write_model(t, self.weight_matrix(),
                                     prediction if prediction == prediction else None)
        self._next_w += self._every
        while self._next_w <= t:
            self._next_w += self._every

    def _finish(self, t: float, tc: float, T: float, dt: float, pred: float, e: float) -> dict[str, float]:
        """The end of every step: clip the command, run the inner temperature PID, record the
        weights when due, and return the step's channels."""
        tc = self._clip_cmd(tc)
        v = self.temp_pid.voltage(tc, T, dt)
        self._t_last = t
        if t >= self._next_w - 1e-9:
            self._record(t, pred)
        pid = self.temp_pid.pid
        kp_, ki_, kd_ = self._pk
        return {"voltage": v, "temperature_cmd": tc, "model_prediction": pred,
                "model_error": e, kp_: pid.p, ki_: pid.i, kd_: pid.d}

    # -- results -------------------------------------------------------------------------------

    def weights_history(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """``(t, W, names)``: recording times (s), one row of weights per time, column names."""
        names = self.weight_names()
        if not self._w_t:
            return np.zeros(0), np.zeros((0, len(names))), names
        return np.asarray(self._w_t), np.vstack(self._w_rows), names

    def identification_errors(self) -> np.ndarray:
        """The a-priori identification errors of every step so far (deg C, NaN where skipped)."""
        return np.asarray(self._errors, dtype=float)

    def identification_rms(self, last_s: float | None = None, in_window: bool = False) -> float:
        """RMS of the finite a-priori identification errors (deg C), over the whole run or its
        last ``last_s`` seconds, and with ``in_window`` only where the measured displacement
        was inside ``adapt_range``; NaN if there are none."""
        e = self.identification_errors()
        if in_window:
            e = np.where(np.asarray(self._inside, dtype=bool), e, np.nan)
        if last_s is not None and e.size and self._t_last > 0:
            dt = self._t_last / max(e.size - 1, 1)
            n = int(round(last_s / dt)) if dt > 0 else e.size
            e = e[-max(n, 1):]
        e = e[np.isfinite(e)]
        return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


class InverseKPController(_InverseBase):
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
    """

    kind = "kp"

    def __init__(self, model: KPModel, *, gamma: float = 10.0, bounds="nonnegative",
                 adapt: bool = True, temp_pid: TemperaturePID | None = None,
                 mode: str = "track", ambient_c: float = 20.0,
                 max_temperature_cmd_c: float = 100.0, weights_every_s: float = 0.1,
                 adapt_range: tuple[float, float] | None = None,
                 model_source: dict | None = None):
        self.model = model
        self.gamma = gamma
        self.bounds = bounds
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
        self._theta0 = model.theta_.copy()
        self._iu = np.triu_indices(K)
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
        """The memory driven by the reference; gives the temperature command (shares the
        weights)."""
        return self._cmd

    def models(self) -> dict[str, KPModel]:
        """The model(s) to store, by file stem."""
        return {"inverse_kp": self.model}

    def weight_matrix(self) -> np.ndarray:
        return self.model.theta_.copy()

    def weight_vector(self) -> np.ndarray:
        return self.model.theta_[self._iu]

    def weight_names(self) -> list[str]:
        return [f"theta_{i}_{j}" for i, j in zip(*self._iu)]

    def reset(self) -> None:
        """Initial weights back, both memories and the inner loop reset."""
        self.model.theta_[...] = self._theta0
        self._id.reset()
        self._cmd.reset()
        self._reset_common()

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        d = meas["displacement"]
        T = meas["temperature"]
        if self.adapt and self._gate(d):
            e = self._id.adapt_step(d, T, dt, self._gamma, self._lo, self._hi)
            pred = T - e if e == e else self._id.output()
        else:
            pred = self._id.step(d)
            e = T - pred
        self._errors.append(e)
        self._inside.append(self._alo <= d <= self._ahi)
        return self._finish(t, self._cmd.step(reference) if self.mode == "track" else reference,
                            T, dt, pred, e)


class InverseGloMapController(_InverseBase):
    """Adaptive (or fixed) GLO-MAP inverse controller, Ch. V-E..F and VI-B.

    Parameters
    ----------
    model : GloMapModel
        g11 of eq. (41): displacement (mm) -> temperature (deg C). Thesis case:
        ``GloMapModel(n_elements=1, degree=3, input_range=(0, 15), thesis_form=True)``.
    rate_model : GloMapModel or None
        g12 of eq. (42): displacement rate (mm/s) -> temperature rate (deg C/s); None = no
        rate model. Thesis case: same network with ``input_range=(-100, 100)`` (see below).
    gain, rate_gain : float
        Gamma = gain I of eq. (40) for g11 and g12 (thesis: 10 and 0.15), >= 0.
    rate_lead_s : float
        Feed-forward lead (s, >= 0): ``T_cmd = g11(r) + rate_lead_s g12(dr/dt)``; 0 = the rate
        model identifies only (default).
    rate_tau_s : float
        Time constant (s, > 0) of the first-order filter on the sampled rates (measured
        displacement and temperature, and the reference).
    adapt, temp_pid, mode, ambient_c, max_temperature_cmd_c, weights_every_s, adapt_range,
    model_source :
        As for :class:`InverseKPController`.

    Rate scaling: the thesis divides the rate by 10 (cm/s), i.e. 100 mm/s, into its [0, 1)
    element; a rate is signed, so our default rate range is [-100, 100] mm/s (inputs outside
    are clipped by the network).
    """

    kind = "glomap"
    _extra_channels = (
        Channel("rate_model_error", "degC/s", "internal",
                "rate model (eq. 42) error: filtered temperature rate minus prediction (a priori)"),
    )

    def __init__(self, model: GloMapModel, *, rate_model: GloMapModel | None = None,
                 gain: float = 10.0, rate_gain: float = 0.15, rate_lead_s: float = 0.0,
                 rate_tau_s: float = 0.05, adapt: bool = True,
                 temp_pid: TemperaturePID | None = None, mode: str = "track",
                 ambient_c: float = 20.0, max_temperature_cmd_c: float = 100.0,
                 weights_every_s: float = 0.1, adapt_range: tuple[float, float] | None = None,
                 model_source: dict | None = None):
        self.model = model
        self.rate_model = rate_model
        self.gain = gain
        self.rate_gain = rate_gain
        self.rate_lead_s = rate_lead_s
        self.rate_tau_s = rate_tau_s
        for name, m in (("model", model), ("rate_model", rate_model)):
            if m is not None and not isinstance(m, GloMapModel):
                raise SpecError(f"{name} must be a GloMapModel, got {type(m).__name__}", key=name)
        if model is None:
            raise SpecError("model must be a GloMapModel, got None", key="model")
        for name, v, lo in (("gain", gain, 0.0), ("rate_gain", rate_gain, 0.0),
                            ("rate_lead_s", rate_lead_s, 0.0)):
            f = float(v)
            if not (math.isfinite(f) and f >= lo):
                raise SpecError(f"{name} must be a finite number >= {lo:g}, got {v!r}", key=name)
        tau = float(rate_tau_s)
        if not (math.isfinite(tau) and tau > 0):
            raise SpecError(f"rate_tau_s must be > 0 s, got {rate_tau_s!r}", key="rate_tau_s")
        if rate_lead_s and rate_model is None:
            raise SpecError("rate_lead_s > 0 needs a rate model", key="rate_lead_s")
        model._ready()
        self._c0 = model.coef_.copy()
        if rate_model is not None:
            rate_model._ready()
            self._rc0 = rate_model.coef_.copy()
        self._gain = float(gain)
        self._rgain = float(rate_gain)
        self._lead = float(rate_lead_s)
        self._tau = tau
        self._x1 = np.zeros(1)
        self._init_common(temp_pid, adapt, mode, ambient_c, max_temperature_cmd_c,
                          weights_every_s, adapt_range, model_source)
        self.reset()

    def weight_matrix(self) -> np.ndarray:
        return self.weight_vector()

    def weight_vector(self) -> np.ndarray:
        if self.rate_model is None:
            return self.model.coef_.copy()
        return np.concatenate([self.model.coef_, self.rate_model.coef_])

    def weight_names(self) -> list[str]:
        names = [f"c{k}" for k in range(self.model.n_coef)]
        if self.rate_model is not None:
            names += [f"rate_c{k}" for k in range(self.rate_model.n_coef)]
        return names

    def reset(self) -> None:
        """Initial coefficients back, rate filters and the inner loop reset."""
        self.model.coef_[...] = self._c0
        if self.rate_model is not None:
            self.rate_model.coef_[...] = self._rc0
        self._prev = None       # (d, T, r) of the last step, for the rates
        self._dd = 0.0          # filtered rates: displacement, temperature, reference
        self._dT = 0.0
        self._dr = 0.0
        self._reset_common()

    def _predict1(self, m: GloMapModel, x: float) -> float:
        xa = self._x1
        xa[0] = x
        return float(m.predict(xa)[0])

    def _rates(self, d: float, T: float, r: float, dt: float) -> None:
        prev = self._prev
        if prev is not None:
            alpha = dt / (self._tau + dt)
            for idx, (new, old) in enumerate(((d, prev[0]), (T, prev[1]), (r, prev[2]))):
                if new - new == 0.0 and old - old == 0.0:
                    raw = (new - old) / dt
                    if idx == 0:
                        self._dd += alpha * (raw - self._dd)
                    elif idx == 1:
                        self._dT += alpha * (raw - self._dT)
                    else:
                        self._dr += alpha * (raw - self._dr)
        self._prev = (d, T, r)

    def step(self, t: float, reference: float, meas: Mapping[str, float], dt: float) -> dict[str, float]:
        d = meas["displacement"]
        T = meas["temperature"]
        m = self.model
        inside = self._gate(d)
        if self.adapt and inside:
            m.partial_fit(d, T, dt, self._gain)
            e = m.last_error_
            pred = T - e if e == e else self._predict1(m, d)
        else:
            pred = self._predict1(m, d)
            e = T - pred
        self._errors.append(e)
        self._inside.append(self._alo <= d <= self._ahi)
        er = math.nan
        rm = self.rate_model
        if rm is not None:
            self._rates(d, T, reference, dt)
            finite = (d - d == 0.0) and (T - T == 0.0)
            if self.adapt and finite and inside:
                rm.partial_fit(self._dd, self._dT, dt, self._rgain)
                er = rm.last_error_
            elif finite:
                er = self._dT - self._predict1(rm, self._dd)
        if self.mode == "track":
            tc = self._predict1(m, reference)
            if self._lead:
                tc += self._lead * self._predict1(rm, self._dr)
        else:
            tc = reference
        out = self._finish(t, tc, T, dt, pred, e)
        out["rate_model_error"] = er
        return out

    def models(self) -> dict[str, GloMapModel]:
        """The model(s) to store, by file stem."""
        out = {"inverse_glomap": self.model}
        if self.rate_model is not None:
            out["inverse_glomap_rate"] = self.rate_model
        return out
