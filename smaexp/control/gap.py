"""The hysteresis gap, anticipated: the supervisor of KP + PI's direct variant (``anticipate``).

Physics (thesis Ch. II-D, V-B and the simulated Flexinol wire): the wire's temperature ->
displacement loop is ~23 C wide. After the wire has risen on the heating branch it must cool
through the whole gap before it moves down, and cooling is passive (eq. (33) at 0 V, time
constant tau ~5.5 s: ~2.5 s for the gap); heating is fast (~100 C/s at full drive). An inverse
hysteresis model fed the wire's history knows where the far side of the gap is.

**Anticipation** (for smooth references): the reference's first and second derivatives
(first-order filtered differences of its past values: no preview) predict its next turn,
``t_turn = -r'/r''``. The time the wire needs to get across the gap is
``L = tau ln((T - T_amb) / (T_far - T_amb))`` for cooling at 0 V (no latent heat acts inside
the gap: nothing transforms there) or ``m c (T_far - T) / (P_max - loss)`` for heating at full
drive, with ``T_far = H^-1(d -/+ one grid step | the wire's history)`` from the inverse KP
model. When ``t_turn <= scale L / 2`` the supervisor starts the crossing (drive at its limit),
so that the wire stalls around the reference's extremum instead of after it; once the wire
has moved 0.05 mm the new way it holds it (the heat balance's drive for the present
temperature) until the reference comes to it, then hands back to the position loop (its PID
restarted: the feed-forward carries the new branch's drive). A turn that no longer comes (the
reference runs away without decelerating) or 10 s end a crossing. A jump (a staircase) gives
no warning: for 1 s after one nothing is anticipated.

(A second mode, resting a wire at a standing reference on the cooling side of the gap, was
tried on the staircase and never won the search: it was removed. See
experiments/thesis/README.md, KP + PI.)

The supervisor returns the drive (V) while it acts and NaN otherwise; ``released`` is True on
the step it hands back. Plain float arithmetic around KP kernel calls.
"""

from __future__ import annotations

import math

__all__ = ["GapSupervisor"]

_RATE_TAU_S = 0.1    # filter of the reference's derivatives, s
_JUMP_MM_S = 100.0   # a reference faster than this jumped (a staircase gives no warning)
_QUIET_S = 1.0       # no anticipation this long after a jump, s
_MOVED_MM = 0.05     # the wire has left the gap once it moved this far, mm
_LATCH_MAX_S = 10.0  # a crossing ends after this long in any case, s


class GapSupervisor:
    """See the module docstring. ``ctrl`` is the :class:`~smaexp.control.kp_pi.
    InverseKPPIController` it supervises (its memories, heat balance and drive range)."""

    def __init__(self, ctrl, *, scale: float):
        self.ctrl = ctrl
        self.scale = scale
        self.reset()

    def reset(self) -> None:
        self.released = False
        self._r_prev = math.nan
        self._rd = 0.0
        self._rdd = 0.0
        self._quiet_until = 0.0
        self._latch = 0          # -1/+1: crossing down/up; -2/+2: across, waiting
        self._latch_d = 0.0
        self._latch_end = 0.0

    # -- the reference -------------------------------------------------------------------------

    def _reference_rates(self, t: float, r: float, dt: float) -> None:
        prev = self._r_prev
        self._r_prev = r
        if prev != prev or r != r:
            return
        raw = (r - prev) / dt
        if abs(raw) > _JUMP_MM_S:
            self._rd = 0.0
            self._rdd = 0.0
            self._quiet_until = t + _QUIET_S
            return
        alpha = dt / (_RATE_TAU_S + dt)
        rd_old = self._rd
        self._rd += alpha * (raw - rd_old)
        self._rdd += alpha * ((self._rd - rd_old) / dt - self._rdd)

    # -- the gap -------------------------------------------------------------------------------

    def _far_side(self, d: float, direction: int) -> float:
        """The model's temperature one grid step away from d against the present motion, from
        the wire's history: where the wire moves again after a crossing."""
        c = self.ctrl
        cmd = c._cmd
        cmd.copy_from(c._id)
        return cmd.step(d + direction * c._grid_step)

    def _gap_time(self, d: float, T: float, direction: int) -> float:
        c = self.ctrl
        hb = c.heat_balance
        far = self._far_side(d, direction)
        amb = c._hb_amb
        if direction < 0:
            if not (far < T and far > amb):
                return 0.0
            return hb.tau_s * math.log((T - amb) / (far - amb))
        if not far > T:
            return 0.0
        gain = c.v_max * c.v_max / hb.resistance_ohm - hb.heat_capacity_j_k / hb.tau_s * (T - amb)
        return hb.heat_capacity_j_k * (far - T) / gain if gain > 0.0 else math.inf

    def _maybe_latch(self, t: float, d: float, T: float) -> None:
        rd, rdd = self._rd, self._rdd
        if rd * rdd >= 0.0 or t < self._quiet_until:
            return  # no turn ahead
        t_turn = -rd / rdd
        if t_turn > _LATCH_MAX_S:
            return
        direction = -1 if rd > 0.0 else 1  # the wire's next motion
        if t_turn <= 0.5 * self.scale * self._gap_time(d, T, direction):
            self._latch = direction
            self._latch_d = d
            self._latch_end = t + _LATCH_MAX_S

    def _crossing(self, t: float, r: float, d: float, T: float) -> float:
        c = self.ctrl
        latch = self._latch
        sign = 1 if latch > 0 else -1
        if latch == sign:
            v = c.v_min if sign < 0 else c.v_max
            if (d - self._latch_d) * sign > _MOVED_MM:
                self._latch = 2 * sign
        else:
            v = c._hold_drive(T)
        wrong = self._rd * sign < 0.0 and self._rd * self._rdd >= 0.0
        arrived = latch != sign and (r - d) * sign >= 0.0
        if arrived or wrong or t > self._latch_end:
            self._latch = 0
            self.released = True
        return v

    # -- the step ------------------------------------------------------------------------------

    def step(self, t: float, r: float, d: float, T: float, dt: float) -> float:
        """The drive (V) while the supervisor acts, NaN while the position loop does."""
        self.released = False
        self._reference_rates(t, r, dt)
        if self._latch == 0:
            self._maybe_latch(t, d, T)
        return self._crossing(t, r, d, T) if self._latch != 0 else math.nan
