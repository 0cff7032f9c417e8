"""Tracking metrics: pure functions on numpy arrays.

Arrays: ``t`` time (s), ``r`` reference, ``y`` response, all 1-D and the same length, in the
units of the tracked quantity (mm for displacement; the thesis's Table 4 is in cm, the report
converts). Errors are ``r - y``.

Thesis use: Table 4 compares controllers by the RMS and the maximum tracking error of the
sinusoid response (:func:`rms_error`, :func:`max_error`); Fig. 32's step responses are judged
by rise time, overshoot and settling (:func:`step_metrics` over a staircase reference).

NaN handling. A sample whose ``r`` or ``y`` is not finite is ignored by every metric
(:func:`error_stats` and :func:`summary` report how many were: ``n_ignored``). A metric with
no finite samples left is ``nan``. Step metrics ignore non-finite samples of ``y`` the same way.

Link errors. A live rig's run has a ``link_ok`` column: false where a row's sample was lost or
garbled and the last good one is held (:mod:`smaexp.rig.link_health`). Such rows are no
measurement: :func:`without_held` turns their response into NaN before a metric sees it, so
they are ignored like any non-finite sample (and counted in ``n_ignored``).

Windows. The error metrics take ``window=(t0, t1)`` (inclusive, s) and/or ``skip`` (s: drop
samples before ``t[0] + skip``, e.g. the first period while an adaptive law converges); with
both, the samples must satisfy both.

Sums. Every mean here is a :class:`ChunkedSum`: the values are added ``SUM_CHUNK`` at a time
(:mod:`smaexp.metrics.sums`), so the result does not depend
on whether the data come as one array or a chunk at a time; :mod:`smaexp.metrics.chunks`
computes :func:`summary` from a dataset read a row group at a time with the same floats. Up to
``SUM_CHUNK`` values it is exactly ``np.mean``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .sums import SUM_CHUNK, ChunkedSum, chunked_mean as _chunked_mean

__all__ = [
    "error_stats", "rms_error", "max_error", "mean_error",
    "rise_time", "overshoot", "settling_time", "steady_state_error",
    "StepSegment", "StepMetrics", "step_segments", "step_metrics",
    "hysteresis_loop_area", "summary", "step_summary", "without_held", "ChunkedSum", "SUM_CHUNK",
]


def without_held(y, link_ok=None) -> np.ndarray:
    """``y`` as float64 with NaN where ``link_ok`` is false (a held sample; NaN counts as false),
    for the metrics to ignore; ``y`` itself when there is no ``link_ok``."""
    y = np.asarray(y, dtype=np.float64)
    if link_ok is None:
        return y
    return np.where(np.asarray(link_ok, dtype=np.float64) > 0.5, y, np.nan)

def _arrays(*arrays):
    out = [np.asarray(a, dtype=np.float64) for a in arrays]
    n = out[0].shape
    for a in out:
        if a.ndim != 1 or a.shape != n:
            raise ValueError(f"arrays must be one-dimensional and of equal length, got shapes "
                             f"{[b.shape for b in out]}")
    return out


def _check_window(window, skip) -> None:
    if window is not None:
        t0, t1 = window
        if not t1 >= t0:
            raise ValueError(f"window must be (t0, t1) with t1 >= t0, got {window!r}")
    if skip and not skip >= 0:
        raise ValueError(f"skip must be >= 0 s, got {skip!r}")


def _inside(t, window, skip, t_first=None):
    """Mask of the samples inside the window, or None when every sample is (no window, no
    skip). ``skip`` counts from ``t_first`` (default ``t[0]``: the data's first sample)."""
    inside = None
    if window is not None:
        t0, t1 = window
        inside = (t >= t0) & (t <= t1)
    if skip:
        if t_first is None and len(t):
            t_first = t[0]
        if t_first is not None:
            after = t >= t_first + skip
            inside = after if inside is None else inside & after
    return inside


def _select(t, r, y, window, skip, t_first=None):
    """Mask of the samples inside the window; and the finite ones among them (:func:`_inside`)."""
    _check_window(window, skip)
    inside = _inside(t, window, skip, t_first)
    if inside is None:
        inside = np.ones(t.shape, dtype=bool)
    finite = inside & np.isfinite(r) & np.isfinite(y)
    return inside, finite


def error_stats(t, r, y, window=None, skip: float = 0.0) -> dict[str, float]:
    """RMS, maximum |r - y|, mean r - y, and the sample counts, in one pass.

    Returns ``{"rms_error", "max_error", "mean_error", "n_samples", "n_ignored"}``:
    ``n_samples`` finite samples used, ``n_ignored`` samples in the window dropped as
    non-finite.
    """
    t, r, y = _arrays(t, r, y)
    inside, finite = _select(t, r, y, window, skip)
    e = r[finite] - y[finite]
    n = int(e.size)
    if n == 0:
        rms = mx = mean = float("nan")
    else:
        rms = float(np.sqrt(_chunked_mean(e * e)))
        mx = float(np.max(np.abs(e)))
        mean = _chunked_mean(e)
    return {"rms_error": rms, "max_error": mx, "mean_error": mean, "n_samples": n,
            "n_ignored": int(np.count_nonzero(inside)) - n}


def rms_error(t, r, y, window=None, skip: float = 0.0) -> float:
    """Root-mean-square tracking error ``sqrt(mean((r - y)^2))`` (Table 4), units of r."""
    return error_stats(t, r, y, window, skip)["rms_error"]


def max_error(t, r, y, window=None, skip: float = 0.0) -> float:
    """Maximum absolute tracking error ``max |r - y|`` (Table 4), units of r."""
    return error_stats(t, r, y, window, skip)["max_error"]


def mean_error(t, r, y, window=None, skip: float = 0.0) -> float:
    """Mean tracking error ``mean(r - y)`` (bias; > 0 means the response is below), units of r."""
    return error_stats(t, r, y, window, skip)["mean_error"]


# -- one step ------------------------------------------------------------------------------

def _segment(t, y, t0, t_end):
    t, y = _arrays(t, y)
    m = (t >= t0) & np.isfinite(y)
    if t_end is not None:
        m &= t <= t_end
    return t[m], y[m]


def _first_crossing(ts, p, level):
    """First time the progress ``p`` reaches ``level``, linearly interpolated; nan if never."""
    idx = np.flatnonzero(p >= level)
    if idx.size == 0:
        return float("nan")
    k = int(idx[0])
    if k == 0:
        return float(ts[0])
    p0, p1 = p[k - 1], p[k]
    return float(ts[k - 1] + (level - p0) / (p1 - p0) * (ts[k] - ts[k - 1]))


def _progress(y, y0, target):
    size = target - y0
    if size == 0:
        raise ValueError(f"step size is zero (initial value {y0!r} equals target {target!r})")
    return (y - y0) / size


def rise_time(t, y, t0: float, y0: float, target: float, t_end: float | None = None,
              low: float = 0.1, high: float = 0.9) -> float:
    """Time (s) for the response to go from ``low`` to ``high`` (default 10 % to 90 %) of the
    step from ``y0`` to ``target``, after the step time ``t0`` (and up to ``t_end``).

    Works for steps up (heating) and down (cooling). Crossing times are linearly
    interpolated between samples. ``nan`` if the response never reaches ``high``.
    For a first-order response it is ``ln(9) tau``.
    """
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"need 0 <= low < high <= 1, got low={low!r}, high={high!r}")
    ts, ys = _segment(t, y, t0, t_end)
    p = _progress(ys, y0, target)
    return _first_crossing(ts, p, high) - _first_crossing(ts, p, low)


def overshoot(t, y, t0: float, y0: float, target: float, t_end: float | None = None) -> float:
    """Overshoot in % of the step size ``|target - y0|``: how far the response goes past the
    target in the step's direction (above it for a heating/up step, below it for a
    cooling/down step). 0 if it never passes the target; ``nan`` with no samples.
    For an underdamped second-order response it is ``100 exp(-zeta pi / sqrt(1 - zeta^2))``.
    """
    ts, ys = _segment(t, y, t0, t_end)
    if ys.size == 0:
        return float("nan")
    p = _progress(ys, y0, target)
    return float(max(0.0, np.max(p) - 1.0) * 100.0)


def settling_time(t, y, t0: float, y0: float, target: float, t_end: float | None = None,
                  band: float = 0.02) -> float:
    """Time (s) after ``t0`` from which the response stays within ``band`` (fraction of the
    step size, default 2 %) of the target up to ``t_end`` (or the end of the data).

    The exit from the band is linearly interpolated. ``nan`` if the last sample is outside
    the band (not settled); 0 if it never leaves it. For a first-order response, with the
    2 % band, it is ``ln(50) tau``.
    """
    if not band > 0:
        raise ValueError(f"band must be > 0 (a fraction of the step size), got {band!r}")
    ts, ys = _segment(t, y, t0, t_end)
    if ys.size == 0:
        return float("nan")
    dev = np.abs(_progress(ys, y0, target) - 1.0)
    out = np.flatnonzero(dev > band)
    if out.size == 0:
        return 0.0
    k = int(out[-1])
    if k == ys.size - 1:
        return float("nan")
    d0, d1 = dev[k], dev[k + 1]
    t_in = ts[k] + (d0 - band) / (d0 - d1) * (ts[k + 1] - ts[k])
    return float(t_in - t0)


def steady_state_error(t, y, target: float, t0: float, t_end: float,
                       tail: float = 0.2) -> float:
    """Mean of ``target - y`` (the reference minus the response) over the last ``tail``
    fraction (0 < tail <= 1) of the step's interval ``[t0, t_end]``; units of y.
    Positive when the response stays short of the target of a heating step."""
    if not 0.0 < tail <= 1.0:
        raise ValueError(f"tail must be a fraction in (0, 1], got {tail!r}")
    ts, ys = _segment(t, y, t_end - tail * (t_end - t0), t_end)
    if ys.size == 0:
        return float("nan")
    return _chunked_mean(target - ys)


# -- staircase references ------------------------------------------------------------------

@dataclass(frozen=True)
class StepSegment:
    """One step of a staircase reference: at ``time`` (s) from ``from_level`` to
    ``to_level``, lasting until ``end`` (s, the next step or the end of the data).
    ``direction`` is ``"heating"`` (up) or ``"cooling"`` (down)."""

    time: float
    end: float
    from_level: float
    to_level: float
    direction: str


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step (one row of the thesis-style step table).

    ``initial`` is the value the step is measured from (see :func:`step_metrics`);
    ``rise_time`` and ``settling_time`` in s, ``overshoot_pct`` in % of the step size,
    ``steady_state_error`` (reference minus response, units of y), ``peak`` the extreme
    response in the step's direction.
    """

    time: float
    end: float
    from_level: float
    to_level: float
    direction: str
    initial: float
    rise_time: float
    overshoot_pct: float
    settling_time: float
    steady_state_error: float
    peak: float

    def as_dict(self) -> dict:
        return asdict(self)


def step_segments(t, r, tol: float | None = None) -> list[StepSegment]:
    """The steps of a piecewise-constant reference: every sample where ``r`` jumps by more
    than ``tol`` (default ``1e-9 * max(1, max|r|)``) from the previous finite sample.

    Meant for staircase references; a continuously varying reference gives a "step" per
    sample. Non-finite samples of ``r`` are skipped.
    """
    t, r = _arrays(t, r)
    m = np.isfinite(r) & np.isfinite(t)
    t, r = t[m], r[m]
    if r.size < 2:
        return []
    if tol is None:
        tol = 1e-9 * max(1.0, float(np.max(np.abs(r))))
    jumps = np.flatnonzero(np.abs(np.diff(r)) > tol) + 1
    out = []
    for n, k in enumerate(jumps):
        end = t[jumps[n + 1]] if n + 1 < len(jumps) else t[-1]
        a, b = float(r[k - 1]), float(r[k])
        out.append(StepSegment(time=float(t[k]), end=float(end), from_level=a, to_level=b,
                               direction="heating" if b > a else "cooling"))
    return out


def step_metrics(t, r, y, band: float = 0.02, tail: float = 0.2, initial: str = "reference",
                 tol: float | None = None) -> list[StepMetrics]:
    """One :class:`StepMetrics` per step of the staircase reference ``r``.

    Each step is judged on its own interval ``[time, end]``. ``initial`` chooses what the
    step is measured from: ``"reference"`` (the previous reference level: the step size is
    the commanded one) or ``"measured"`` (the response at the step time: robust when the
    previous step had not settled). ``band``: settling band (fraction of the step size);
    ``tail``: fraction of the interval averaged for the steady-state error.
    """
    if initial not in ("reference", "measured"):
        raise ValueError(f"initial must be 'reference' or 'measured', got {initial!r}")
    t, r, y = _arrays(t, r, y)
    rows = []
    for seg in step_segments(t, r, tol=tol):
        if initial == "reference":
            y0 = seg.from_level
        else:
            ok = np.isfinite(y) & (t <= seg.time)
            y0 = float(y[ok][-1]) if np.any(ok) else float("nan")
        ts, ys = _segment(t, y, seg.time, seg.end)
        if not np.isfinite(y0) or y0 == seg.to_level or ys.size == 0:
            nan = float("nan")
            rt = ov = st = pk = nan
        else:
            rt = rise_time(ts, ys, seg.time, y0, seg.to_level)
            ov = overshoot(ts, ys, seg.time, y0, seg.to_level)
            st = settling_time(ts, ys, seg.time, y0, seg.to_level, band=band)
            pk = float(np.max(ys) if seg.to_level > y0 else np.min(ys))
        ss = steady_state_error(ts, ys, seg.to_level, seg.time, seg.end, tail=tail)
        rows.append(StepMetrics(time=seg.time, end=seg.end, from_level=seg.from_level,
                                to_level=seg.to_level, direction=seg.direction, initial=y0,
                                rise_time=rt, overshoot_pct=ov, settling_time=st,
                                steady_state_error=ss, peak=pk))
    return rows


# -- hysteresis ----------------------------------------------------------------------------

def hysteresis_loop_area(x, y, signed: bool = False) -> float:
    """Area enclosed by the loop ``(x, y)`` (units of x times units of y), by the shoelace
    formula ``1/2 sum (x_k y_{k+1} - x_{k+1} y_k)`` with the loop closed from the last point
    back to the first (so a nearly closed loop is closed by a straight chord).

    ``signed=True`` keeps the sign: positive for a counter-clockwise loop. A loop that
    crosses itself gives the net (signed) area. Non-finite points are dropped.
    """
    x, y = _arrays(x, y)
    m = np.isfinite(x) & np.isfinite(y)
    x, y = x[m], y[m]
    if x.size < 3:
        return 0.0
    # centre first: the same area, far less cancellation for loops away from the origin
    x = x - x.mean()
    y = y - y.mean()
    a = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return a if signed else abs(a)


# -- summary -------------------------------------------------------------------------------

def _mean(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    return float(v.mean()) if v.size else float("nan")


def _max(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    return float(v.max()) if v.size else float("nan")


def summary(t, r, y, window=None, skip: float = 0.0, steps: bool = False,
            band: float = 0.02, tail: float = 0.2) -> dict[str, float]:
    """A flat dict of the main metrics, for the runner to print and store.

    Always: ``rms_error``, ``max_error``, ``mean_error`` (units of r), ``n_samples``,
    ``n_ignored`` (see :func:`error_stats`), ``duration`` (s, of the samples used).
    With ``steps=True`` (staircase references), also, over the steps inside the window,
    ``n_steps`` and for each direction
    ``d`` in heating, cooling: ``{d}_rise_time`` (mean, s), ``{d}_overshoot_pct`` (max, %),
    ``{d}_settling_time`` (mean, s), ``{d}_steady_state_error`` (mean, units of r);
    ``nan`` where no step of that direction has a value.
    """
    out = error_stats(t, r, y, window, skip)
    t_, r_, y_ = _arrays(t, r, y)
    _, finite = _select(t_, r_, y_, window, skip)
    tt = t_[finite]
    out["duration"] = float(tt[-1] - tt[0]) if tt.size else 0.0
    if steps:
        inside, _ = _select(t_, r_, y_, window, skip)  # steps that start inside the window
        rows = step_metrics(t_[inside], r_[inside], y_[inside], band=band, tail=tail)
        out.update(step_summary(rows))
    return out


def step_summary(rows) -> dict[str, float]:
    """:func:`summary`'s step entries from the rows of :func:`step_metrics`."""
    out: dict[str, float] = {"n_steps": len(rows)}
    for d in ("heating", "cooling"):
        sel = [row for row in rows if row.direction == d]
        out[f"{d}_rise_time"] = _mean(row.rise_time for row in sel)
        out[f"{d}_overshoot_pct"] = _max(row.overshoot_pct for row in sel)
        out[f"{d}_settling_time"] = _mean(row.settling_time for row in sel)
        out[f"{d}_steady_state_error"] = _mean(row.steady_state_error for row in sel)
    return out
