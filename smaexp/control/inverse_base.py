"""What every adaptive inverse controller shares (Figs. 19-20): the inner temperature loop, the
clip of the temperature command, the weights' record and the identification-error log.

Memory contract (flat in run length, issue 12.1): nothing here grows with the number of steps.

- :class:`IdentificationLog` keeps running sums of the squared a-priori identification errors
  in at most ``max_bins`` time bins (bins double in width when they run out), so the RMS over
  the whole run, over its last ``last_s`` seconds or a span, with or without the adaptation
  window, costs a few kilobytes whatever the duration. A span is resolved to whole bins (at
  most one bin, ``duration / max_bins`` at worst, too long). The same log can be fed from a
  stored dataset's ``model_error`` and ``displacement`` columns block by block
  (:meth:`IdentificationLog.add_block`), giving the same figures as the controller's own.
- :class:`WeightRecorder` keeps the weights recorded every ``weights_every_s`` until they are
  *drained*: ``drain()`` returns the records since the last drain (``t`` array, ``W`` matrix,
  one row per record) and forgets them; ``history()`` returns what has not been drained. A
  session that streams ``weights.parquet`` calls the controller's ``drain_weights()`` after
  each block it writes and once more after the loop; one that does not stream reads
  ``weights_history()`` once after the loop (everything, if it never drained).
"""

from __future__ import annotations

import math

import numpy as np

from smaexp.control.pid import TemperaturePID
from smaexp.errors import SpecError
from smaexp.protocols import Channel

__all__ = ["IdentificationLog", "WeightRecorder", "InverseBase", "MODES", "COMMON_CHANNELS"]

MODES = ("track", "identify")

COMMON_CHANNELS = (
    Channel("temperature_cmd", "degC", "command",
            "temperature command of the inverse model to the inner PID loop"),
    Channel("model_prediction", "degC", "internal",
            "inverse model's temperature for the measured displacement (a priori)"),
    Channel("model_error", "degC", "internal",
            "identification error: measured minus predicted temperature (a priori; NaN if skipped)"),
)


class IdentificationLog:
    """Running sums of squared errors in time bins (see the module docstring).

    ``add(t, e, inside)`` per step (``e`` NaN = skipped, not counted); ``rms(...)`` reads them.
    Bins start ``bin_s`` wide; when a sample falls beyond ``max_bins`` bins, neighbouring bins
    are merged in pairs and the width doubles.
    """

    def __init__(self, bin_s: float = 0.1, max_bins: int = 2048):
        if not (bin_s > 0 and max_bins >= 2 and max_bins % 2 == 0):
            raise ValueError("need bin_s > 0 and an even max_bins >= 2")
        self.bin_s = float(bin_s)
        self.max_bins = int(max_bins)
        self.reset()

    def reset(self) -> None:
        n = self.max_bins
        self._w = self.bin_s
        self._inv_w = 1.0 / self._w
        self._s = [0.0] * n      # sum e^2, all finite samples
        self._n = [0] * n
        self._sw = [0.0] * n     # inside the adaptation window only
        self._nw = [0] * n
        self.t_last = -math.inf

    def _merge(self) -> None:
        for lst in (self._s, self._n, self._sw, self._nw):
            half = [lst[2 * i] + lst[2 * i + 1] for i in range(self.max_bins // 2)]
            lst[:] = half + [type(lst[0])(0)] * (self.max_bins // 2)
        self._w *= 2.0
        self._inv_w = 1.0 / self._w

    def add(self, t: float, e: float, inside: bool) -> None:
        if t > self.t_last:
            self.t_last = t
        if e - e != 0.0:  # NaN or inf: a skipped sample
            return
        k = int(t * self._inv_w) if t > 0.0 else 0
        while k >= self.max_bins:
            self._merge()
            k = int(t * self._inv_w)
        q = e * e
        self._s[k] += q
        self._n[k] += 1
        if inside:
            self._sw[k] += q
            self._nw[k] += 1

    def add_block(self, t, e, inside) -> None:
        """Feed a block of samples (arrays, e.g. a row group of a stored run's ``t``,
        ``model_error`` and the adaptation-window mask of its ``displacement``)."""
        t = np.asarray(t, dtype=float)
        e = np.asarray(e, dtype=float)
        inside = np.broadcast_to(np.asarray(inside, dtype=bool), t.shape)
        for tk, ek, ik in zip(t.tolist(), e.tolist(), inside.tolist()):
            self.add(tk, ek, ik)

    def rms(self, last_s: float | None = None, in_window: bool = False,
            span: tuple[float, float] | None = None) -> float:
        """RMS of the finite errors over the run, its last ``last_s`` seconds, or ``span``
        ``(t0, t1)`` (s; whole bins, rounded to the nearest bin edge), with ``in_window``
        only inside the adaptation window; NaN if there are none."""
        s, n = (self._sw, self._nw) if in_window else (self._s, self._n)
        lo, hi = 0, self.max_bins
        if last_s is not None and math.isfinite(self.t_last):
            lo = max(int(round((self.t_last - float(last_s)) * self._inv_w)), 0)
        if span is not None:
            lo = max(lo, int(round(float(span[0]) * self._inv_w)))
            hi = min(hi, int(round(float(span[1]) * self._inv_w)))
        num = sum(s[lo:hi])
        cnt = sum(n[lo:hi])
        return math.sqrt(num / cnt) if cnt else math.nan


class WeightRecorder:
    """Weight vectors recorded at given times, kept until drained (module docstring)."""

    def __init__(self, n_weights: int):
        self.n_weights = int(n_weights)
        self.clear()

    def clear(self) -> None:
        self._t: list[np.ndarray] = []
        self._rows: list[np.ndarray] = []

    def append(self, t: float, w: np.ndarray) -> None:
        self._t.append(np.array([t], dtype=float))
        self._rows.append(np.array(w, dtype=float, copy=True).reshape(1, -1))

    def extend(self, t: np.ndarray, W: np.ndarray) -> None:
        """Many records at once: times ``t`` and one row of ``W`` per time (copied)."""
        if len(t):
            self._t.append(np.array(t, dtype=float, copy=True).reshape(-1))
            self._rows.append(np.array(W, dtype=float, copy=True).reshape(len(self._t[-1]), -1))

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._t:
            return np.zeros(0), np.zeros((0, self.n_weights))
        return np.concatenate(self._t), np.concatenate(self._rows)

    def drain(self) -> tuple[np.ndarray, np.ndarray]:
        out = self.history()
        self.clear()
        return out


class InverseBase:
    """The shared part of the inverse controllers: validation of the common parameters, the
    command clip, the inner temperature PID, the weight record and the identification log.
    Subclasses implement ``weight_vector``, ``weight_matrix``, ``weight_names``, ``models``,
    ``reset`` (calling :meth:`_reset_common`) and ``step`` (ending in :meth:`_finish`)."""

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
        self.channels = (*COMMON_CHANNELS, *self._extra_channels, *self.temp_pid.channels)
        self._pk = self.temp_pid._keys
        self._log = IdentificationLog()
        self._weights = WeightRecorder(len(self.weight_names()))

    # -- protocol hooks ------------------------------------------------------------------------

    def attach_viewer(self, sink) -> None:
        """Send the weights to ``sink.write_model(t, weights, prediction)`` as they are
        recorded (every ``weights_every_s``)."""
        self._viewer = sink if hasattr(sink, "write_model") else None

    def _reset_common(self) -> None:
        self.temp_pid.reset()
        self._tc_last = self._t_lo
        self._next_w = 0.0
        self._weights.clear()
        self._log.reset()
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
        self._weights.append(t, self.weight_vector())
        if self._viewer is not None:
            self._viewer.write_model(t, self.weight_matrix(),
                                     prediction if prediction == prediction else None)
        self._next_w += self._every
        while self._next_w <= t:
            self._next_w += self._every

    def _log_error(self, t: float, e: float, d: float) -> None:
        self._log.add(t, e, self._alo <= d <= self._ahi)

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
        """``(t, W, names)``: the weights recorded and not yet drained (recording times in s,
        one row of weights per time, column names)."""
        t, W = self._weights.history()
        return t, W, self.weight_names()

    def drain_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, W)``: the weights recorded since the last drain (or the reset), forgotten
        here once returned; see the module docstring for the session's contract."""
        return self._weights.drain()

    @property
    def identification_log(self) -> IdentificationLog:
        """The running sums of the a-priori identification errors."""
        return self._log

    def identification_rms(self, last_s: float | None = None, in_window: bool = False,
                           span: tuple[float, float] | None = None) -> float:
        """RMS of the finite a-priori identification errors (deg C), over the whole run, its
        last ``last_s`` seconds or ``span`` (s, to whole bins, see :class:`IdentificationLog`),
        and with ``in_window`` only where the measured displacement was inside
        ``adapt_range``; NaN if there are none."""
        return self._log.rms(last_s, in_window, span)
