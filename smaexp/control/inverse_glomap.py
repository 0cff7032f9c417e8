"""The adaptive GLO-MAP inverse controller, thesis Ch. V-E..F and VI-B (eqs. (35)-(42)); the
structure, modes, adaptation window and recorded internals are those of
:mod:`smaexp.control.inverse` (its module docstring), which re-exports this class.

Ours beyond the thesis: an optional cooling-branch network (``cooling_model``), see the class
docstring: a memoryless heating-branch inverse can never bring the wire back down on a wire
whose loop is wider than its branches.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from smaexp.control.inverse_base import InverseBase
from smaexp.control.pid import TemperaturePID
from smaexp.errors import SpecError
from smaexp.models.glomap import GloMapModel
from smaexp.protocols import Channel

__all__ = ["InverseGloMapController"]

_BRANCH_RATE = 0.2  # mm/s: a GLO-MAP branch network adapts only while the wire moves faster


class InverseGloMapController(InverseBase):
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
    cooling_model : GloMapModel or None
        Ours, not the thesis's: a second g11 for the cooling branch (same input). A memoryless
        network holds one branch only, and on a wire whose loop is ~23 C wide a heating-branch
        inverse can never command the wire back down (its temperatures all lie above the
        cooling branch: the wire stalls at its highest point). With a cooling network the
        command is the branch the wire must take to reach r, from where the wire is::

            w = clip(1/2 + (r - d) / (2 branch_band_mm), 0, 1)
            T_cmd = w g11(r) + (1 - w) g11_cool(r)

        (above the wire: heating branch; below: cooling branch; at r: the middle of the gap,
        which holds the wire). Each network adapts only on its own branch's samples (the
        filtered displacement rate above +0.2 or below -0.2 mm/s: crossing the gap, where d
        says nothing about T, neither adapts). ``model_prediction`` is the prediction of the
        branch the wire moves on.
    branch_band_mm : float
        Width (mm, > 0) of the blend between the two branches.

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
                 model_source: dict | None = None, cooling_model: GloMapModel | None = None,
                 branch_band_mm: float = 0.5):
        self.model = model
        self.rate_model = rate_model
        self.cooling_model = cooling_model
        self.branch_band_mm = branch_band_mm
        self.gain = gain
        self.rate_gain = rate_gain
        self.rate_lead_s = rate_lead_s
        self.rate_tau_s = rate_tau_s
        for name, m in (("model", model), ("rate_model", rate_model),
                        ("cooling_model", cooling_model)):
            if m is not None and not isinstance(m, GloMapModel):
                raise SpecError(f"{name} must be a GloMapModel, got {type(m).__name__}", key=name)
        if model is None:
            raise SpecError("model must be a GloMapModel, got None", key="model")
        band = float(branch_band_mm)
        if not (math.isfinite(band) and band > 0):
            raise SpecError(f"branch_band_mm must be > 0 mm, got {branch_band_mm!r}",
                            key="branch_band_mm")
        self._half_inv_band = 0.5 / band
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
        if cooling_model is not None:
            cooling_model._ready()
            if tuple(cooling_model.input_range) != tuple(model.input_range):
                raise SpecError(f"the cooling network must map g11's displacement range "
                                f"{tuple(model.input_range)}, got {tuple(cooling_model.input_range)}",
                                key="cooling_model_file")
            self._cc0 = cooling_model.coef_.copy()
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
        parts = [self.model.coef_]
        if self.rate_model is not None:
            parts.append(self.rate_model.coef_)
        if self.cooling_model is not None:
            parts.append(self.cooling_model.coef_)
        return np.concatenate(parts) if len(parts) > 1 else parts[0].copy()

    def weight_names(self) -> list[str]:
        names = [f"c{k}" for k in range(self.model.n_coef)]
        if self.rate_model is not None:
            names += [f"rate_c{k}" for k in range(self.rate_model.n_coef)]
        if self.cooling_model is not None:
            names += [f"cool_c{k}" for k in range(self.cooling_model.n_coef)]
        return names

    def reset(self) -> None:
        """Initial coefficients back, rate filters and the inner loop reset."""
        self.model.coef_[...] = self._c0
        if self.rate_model is not None:
            self.rate_model.coef_[...] = self._rc0
        if self.cooling_model is not None:
            self.cooling_model.coef_[...] = self._cc0
        self._w_branch = 1.0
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
        rm = self.rate_model
        cm = self.cooling_model
        if rm is not None or cm is not None:
            self._rates(d, T, reference, dt)
        inside = self._gate(d)
        if cm is None:
            net, moving = self.model, True
        else:  # the branch the wire moves on; neither while it crosses the gap
            net = cm if self._dd < 0.0 else self.model
            moving = self._dd > _BRANCH_RATE or self._dd < -_BRANCH_RATE
        if self.adapt and inside and moving:
            net.partial_fit(d, T, dt, self._gain)
            e = net.last_error_
            pred = T - e if e == e else self._predict1(net, d)
        else:
            pred = self._predict1(net, d)
            e = T - pred
        self._log_error(t, e, d)
        er = math.nan
        if rm is not None:
            finite = (d - d == 0.0) and (T - T == 0.0)
            if self.adapt and finite and inside:
                rm.partial_fit(self._dd, self._dT, dt, self._rgain)
                er = rm.last_error_
            elif finite:
                er = self._dT - self._predict1(rm, self._dd)
        if self.mode == "track":
            tc = self._predict1(self.model, reference)
            if cm is not None:
                w = 0.5 + (reference - d) * self._half_inv_band
                if w != w:  # no displacement reading: keep the last blend
                    w = self._w_branch
                w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
                self._w_branch = w
                tc = w * tc + (1.0 - w) * self._predict1(cm, reference)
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
        if self.cooling_model is not None:
            out["inverse_glomap_cooling"] = self.cooling_model
        return out
