"""Tracking metrics of a dataset read a chunk at a time (a Parquet row group, say): the same
numbers as :func:`smaexp.metrics.core.summary` on the whole arrays, in memory that does
not grow with the run.

:func:`summary_chunks` takes ``chunks``, a function returning a fresh iterator over
``(t, r, y)`` float64 arrays in time order, and the window parameters of ``summary``. It reads
the data once for the error metrics and, with ``steps=True``, twice more: once to find the
steps of the reference (their threshold depends on the largest reference value), once to judge
each step with the streaming form of ``rise_time``, ``overshoot``, ``settling_time``, the peak
and ``steady_state_error`` (each keeps O(1) values per step: the samples around a level
crossing or the band exit, running extremes, a :class:`~smaexp.metrics.sums.ChunkedSum`).
Same floats: every value is computed by the same float operations on the same samples as in
:mod:`smaexp.metrics.core` (means there and here are chunk-invariant sums);
``tests/test_memory.py`` checks equality with ``summary`` on data cut into random chunks.
Memory: one chunk, plus a few numbers per step of the reference.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Iterator

import numpy as np

from . import core as M

__all__ = ["summary_chunks"]

Chunks = Callable[[], Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]]]

_LOW, _HIGH = 0.1, 0.9  # rise_time's defaults, as summary uses them


def _inside_chunks(chunks: Chunks, window, skip) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The samples inside the window (not yet filtered for finiteness), chunk by chunk."""
    M._check_window(window, skip)
    t_first = None
    for t, r, y in chunks():
        t, r, y = M._arrays(t, r, y)
        if t_first is None and t.size:
            t_first = t[0]
        inside = M._inside(t, window, skip, t_first=t_first)
        if inside is None or inside.all():
            yield t, r, y
        elif inside.any():
            yield t[inside], r[inside], y[inside]


def summary_chunks(chunks: Chunks, window=None, skip: float = 0.0, steps: bool = False,
                   band: float = 0.02, tail: float = 0.2) -> dict[str, float]:
    """:func:`smaexp.metrics.core.summary` of the concatenated chunks (see the module
    docstring); the same keys and the same values."""
    M._check_window(window, skip)
    if steps and not band > 0:
        raise ValueError(f"band must be > 0 (a fraction of the step size), got {band!r}")
    if steps and not 0.0 < tail <= 1.0:
        raise ValueError(f"tail must be a fraction in (0, 1], got {tail!r}")
    e1, e2 = M.ChunkedSum(), M.ChunkedSum()
    mx = -math.inf
    n_inside = 0
    t_used = [None, None]  # first and last time of the finite samples used
    r_abs, n_r = 0.0, 0    # largest finite |r| (step threshold) and how many
    for t, r, y in _inside_chunks(chunks, window, skip):
        n_inside += t.size
        finite = np.isfinite(r) & np.isfinite(y)
        every = bool(finite.all())  # (the usual case: no copies of the chunk)
        e = r - y if every else r[finite] - y[finite]
        if e.size:
            e1.add(e)
            e2.add(e * e)
            mx = max(mx, float(np.max(e)), -float(np.min(e)))  # max |e|, exactly
            tt = t if every else t[finite]
            t_used[0] = tt[0] if t_used[0] is None else t_used[0]
            t_used[1] = tt[-1]
        if steps:
            rr = r[np.isfinite(r) & np.isfinite(t)]
            if rr.size:
                r_abs = max(r_abs, float(np.max(np.abs(rr))))
                n_r += rr.size
    n = e1.n
    nan = float("nan")
    out: dict[str, float] = {
        "rms_error": float(np.sqrt(e2.mean())) if n else nan,
        "max_error": mx if n else nan,
        "mean_error": e1.mean() if n else nan,
        "n_samples": n,
        "n_ignored": n_inside - n,
        "duration": float(t_used[1] - t_used[0]) if n else 0.0,
    }
    if steps:
        segs = _segments(chunks, window, skip, 1e-9 * max(1.0, r_abs)) if n_r >= 2 else []
        out.update(M.step_summary(_judge(chunks, window, skip, segs, band, tail)))
    return out


def _segments(chunks, window, skip, tol: float) -> list[M.StepSegment]:
    """:func:`smaexp.metrics.core.step_segments` of the inside samples, streamed."""
    jumps: list[tuple[float, float, float]] = []  # (time, from, to)
    prev_r = None
    last_t = None
    for t, r, _ in _inside_chunks(chunks, window, skip):
        m = np.isfinite(r) & np.isfinite(t)
        t, r = t[m], r[m]
        if not r.size:
            continue
        rr = r if prev_r is None else np.concatenate([[prev_r], r])
        tt = t if prev_r is None else np.concatenate([[last_t], t])
        for k in np.flatnonzero(np.abs(np.diff(rr)) > tol) + 1:
            jumps.append((float(tt[k]), float(rr[k - 1]), float(rr[k])))
        prev_r, last_t = r[-1], t[-1]
    out = []
    for i, (time, a, b) in enumerate(jumps):
        end = jumps[i + 1][0] if i + 1 < len(jumps) else float(last_t)
        out.append(M.StepSegment(time=time, end=end, from_level=a, to_level=b,
                                 direction="heating" if b > a else "cooling"))
    return out


class _Step:
    """One step judged as its samples stream by (``metrics.step_metrics`` with
    ``initial="reference"``): finite responses in ``[time, end]``."""

    def __init__(self, seg: M.StepSegment, band: float, tail: float):
        self.seg, self.band = seg, band
        self.y0, self.target = seg.from_level, seg.to_level
        self.size = self.target - self.y0
        self.n = 0
        self.cross = {_LOW: math.nan, _HIGH: math.nan}
        self.prev = None                 # (t, p) of the last sample seen
        self.p_max = -math.inf
        self.y_ext = None                # the peak: max (heating) or min (cooling) of y
        self.out = None                  # (t, dev) of the last sample outside the band
        self.after = None                # (t, dev) of the sample that follows it
        self.tail_from = seg.end - tail * (seg.end - seg.time)
        self.ss = M.ChunkedSum()

    def feed(self, ts: np.ndarray, ys: np.ndarray) -> None:
        if not ys.size:
            return
        first = self.n == 0
        self.n += ys.size
        tail = ts >= self.tail_from
        if tail.any():
            self.ss.add(self.target - ys[tail])
        if self.y0 == self.target:
            return
        p = (ys - self.y0) / self.size
        for level in (_LOW, _HIGH):
            if math.isnan(self.cross[level]):
                idx = np.flatnonzero(p >= level)
                if idx.size:
                    k = int(idx[0])
                    if k == 0 and first:
                        self.cross[level] = float(ts[0])
                    else:
                        t0, p0 = (ts[k - 1], p[k - 1]) if k else self.prev
                        self.cross[level] = float(t0 + (level - p0) / (p[k] - p0) * (ts[k] - t0))
        self.p_max = max(self.p_max, np.max(p))
        ext = np.max(ys) if self.target > self.y0 else np.min(ys)
        if self.y_ext is None:
            self.y_ext = ext
        else:
            self.y_ext = max(self.y_ext, ext) if self.target > self.y0 else min(self.y_ext, ext)
        dev = np.abs(p - 1.0)
        outside = np.flatnonzero(dev > self.band)
        if outside.size:
            k = int(outside[-1])
            self.out = (ts[k], dev[k])
            self.after = (ts[k + 1], dev[k + 1]) if k + 1 < ys.size else None
        elif self.out is not None and self.after is None:
            self.after = (ts[0], dev[0])
        self.prev = (ts[-1], p[-1])

    def row(self) -> M.StepMetrics:
        seg, nan = self.seg, float("nan")
        if self.y0 == self.target or self.n == 0:
            rt = ov = st = pk = nan
        else:
            rt = self.cross[_HIGH] - self.cross[_LOW]
            ov = float(max(0.0, self.p_max - 1.0) * 100.0)
            if self.out is None:
                st = 0.0
            elif self.after is None:
                st = nan
            else:
                (tk, d0), (tk1, d1) = self.out, self.after
                st = float(tk + (d0 - self.band) / (d0 - d1) * (tk1 - tk) - seg.time)
            pk = float(self.y_ext)
        ss = self.ss.mean() if self.ss.n else nan
        return M.StepMetrics(time=seg.time, end=seg.end, from_level=seg.from_level,
                             to_level=seg.to_level, direction=seg.direction, initial=self.y0,
                             rise_time=rt, overshoot_pct=ov, settling_time=st,
                             steady_state_error=ss, peak=pk)


def _judge(chunks, window, skip, segs: list[M.StepSegment], band: float, tail: float) -> list[M.StepMetrics]:
    """Every step's metrics in one more pass over the inside samples."""
    if not segs:
        return []
    judges = [_Step(s, band, tail) for s in segs]
    starts = np.array([s.time for s in segs])
    ends = np.array([s.end for s in segs])
    for t, _, y in _inside_chunks(chunks, window, skip):
        if not t.size:
            continue
        ordered = bool(np.all(np.diff(t) >= 0))  # time in order, no NaN: a step is a slice
        spans = (range(int(np.searchsorted(ends, t[0], side="left")),
                       int(np.searchsorted(starts, t[-1], side="right"))) if ordered
                 else range(len(segs)))
        for j in spans:
            s = segs[j]
            if ordered:
                a = int(np.searchsorted(t, s.time, side="left"))
                b = int(np.searchsorted(t, s.end, side="right"))
                ts, ys = t[a:b], y[a:b]
                keep = np.isfinite(ys)
            else:
                ts, ys = t, y
                keep = (t >= s.time) & (t <= s.end) & np.isfinite(y)
            if not keep.all():
                ts, ys = ts[keep], ys[keep]
            judges[j].feed(ts, ys)
    return [j.row() for j in judges]
