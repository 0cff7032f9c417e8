"""Spec sections for reference signals (``reference:``), one model per ``kind``."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, model_validator

from .. import signals
from .base import Section, param


class _Ref(Section):
    """A reference section; validating it also constructs the signal, so the signal's own
    argument checks surface as spec errors with the section's line."""

    builds: ClassVar[type] = signals.Signal

    @model_validator(mode="after")
    def _check_constructs(self):
        if type(self).builds is not signals.Signal:
            self.make()
        return self

    def make(self) -> signals.Signal:
        return type(self).builds(**self.kwargs())


class ConstantRef(_Ref):
    """A constant reference."""
    kind: Literal["constant"]
    value: float = param(unit="ref", description="the reference's value")
    builds = signals.Constant


class StepRef(_Ref):
    """One step from ``initial`` to ``final`` at ``time`` (s)."""
    kind: Literal["step"]
    initial: float = param(0.0, unit="ref", description="value before the step")
    final: float = param(unit="ref", description="value from the step on")
    time: float = param(0.0, unit="s", description="time of the step")
    builds = signals.Step


class StaircaseRef(_Ref):
    """``levels[0]`` before ``times[0]``, ``levels[k]`` from ``times[k-1]`` on."""
    kind: Literal["staircase"]
    levels: list[float] = param(unit="ref", description="the levels, in order")
    times: list[float] = param([], unit="s", description="when each level after the first begins "
                               "(one fewer than levels, increasing)")
    builds = signals.Staircase


class RampRef(_Ref):
    """A ramp from ``initial`` at ``start``: give two of ``final``, ``slope``, ``end`` (or
    ``slope`` alone for a ramp that never ends); it holds ``initial`` before ``start`` and
    ``final`` after ``end``."""
    kind: Literal["ramp"]
    initial: float = param(0.0, unit="ref", description="value at and before start")
    final: float | None = param(None, unit="ref", description="value at and after end")
    slope: float | None = param(None, unit="ref/s", description="rate of change")
    start: float = param(0.0, unit="s", description="when the ramp begins")
    end: float | None = param(None, unit="s", description="when the ramp ends")
    builds = signals.Ramp


class SineRef(_Ref):
    """``offset + amplitude sin(2 pi frequency_hz (t - start) + phase)``; holds its start value
    before ``start``."""
    kind: Literal["sine"]
    offset: float = param(0.0, unit="ref", description="mean value")
    amplitude: float = param(unit="ref", description="half the peak-to-peak swing")
    frequency_hz: float = param(description="frequency")
    phase_deg: float = param(0.0, description="phase at start (-90: start at the bottom)")
    start: float = param(0.0, unit="s", description="when the oscillation begins")
    builds = signals.Sine


class TriangleRef(SineRef):
    """A triangle wave with the sine's parameters (same peaks, period and phase)."""
    kind: Literal["triangle"]
    builds = signals.Triangle


class SquareRef(SineRef):
    """A square wave with the sine's parameters: ``offset + amplitude`` for the first ``duty``
    of each period, ``offset - amplitude`` for the rest."""
    kind: Literal["square"]
    duty: float = param(0.5, unit="1", description="fraction of each period at the high level")
    builds = signals.Square


class ChirpRef(_Ref):
    """A linear frequency sweep from ``f0_hz`` to ``f1_hz`` over ``duration`` s (then at
    ``f1_hz``, phase continuous). No default for the sweep: its band and length are the test."""
    kind: Literal["chirp"]
    offset: float = param(0.0, unit="ref", description="mean value")
    amplitude: float = param(unit="ref", description="half the peak-to-peak swing")
    f0_hz: float = param(description="frequency at start")
    f1_hz: float = param(description="frequency at start + duration")
    duration: float = param(unit="s", description="length of the sweep (not of the run)")
    phase_deg: float = param(0.0, description="phase at start")
    start: float = param(0.0, unit="s", description="when the sweep begins")
    builds = signals.Chirp


class SineProductRef(_Ref):
    """The thesis's eq. (27): ``offset + amplitude sin(w1 t) cos(w2 t)``."""
    kind: Literal["sine_product"]
    offset: float = param(45.0, unit="ref", description="mean value (eq. 27: 45 C)")
    amplitude: float = param(25.0, unit="ref", description="amplitude (eq. 27: 25 C)")
    w1_rad_s: float = param(1.5707963267948966, description="first angular frequency (eq. 27: 0.5 pi)")
    w2_rad_s: float = param(2.5132741228718345, description="second angular frequency (eq. 27: 0.8 pi)")
    start: float = param(0.0, unit="s", description="when the signal begins")
    builds = signals.SineProduct


class TableRef(_Ref):
    """A table of (time, value) from a CSV or Parquet file, linearly interpolated.

    A relative ``file`` is taken relative to the spec file's folder.
    """
    kind: Literal["table"]
    file: str = param(description="CSV or Parquet file, relative to the spec's folder")
    time_column: str = param("t", description="column of the times (s)")
    value_column: str = param("value", description="column of the values (the reference's unit)")
    start: float = param(0.0, unit="s", description="run time of the table's first row")


class SumRef(_Ref):
    """The sum of other references (e.g. a sine on a ramp)."""
    kind: Literal["sum"]
    components: list["Reference"] = Field(min_length=1, description="the references to add, each with its kind")

    @model_validator(mode="after")
    def _check_constructs(self):
        return self  # components were checked one by one


Reference = Annotated[
    Union[ConstantRef, StepRef, StaircaseRef, RampRef, SineRef, TriangleRef, SquareRef, ChirpRef,
          SineProductRef, TableRef, SumRef],
    Field(discriminator="kind"),
]
# SumRef's components name Reference, defined only now: pydantic resolves it when the spec's
# validator is first built (no model_rebuild here, which built a second validator of the whole
# union at import; describe.parameters completes the model for the kinds listing)
