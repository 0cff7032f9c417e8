"""Spec sections for reference signals (``reference:``), one model per ``kind``."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, model_validator

from .. import signals
from .base import Section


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
    kind: Literal["constant"]
    value: float = 0.0
    builds = signals.Constant


class StepRef(_Ref):
    """One step from ``initial`` to ``final`` at ``time`` (s)."""
    kind: Literal["step"]
    initial: float = 0.0
    final: float = 1.0
    time: float = 0.0
    builds = signals.Step


class StaircaseRef(_Ref):
    """``levels[0]`` before ``times[0]``, ``levels[k]`` from ``times[k-1]`` on."""
    kind: Literal["staircase"]
    levels: list[float]
    times: list[float] = []
    builds = signals.Staircase


class RampRef(_Ref):
    kind: Literal["ramp"]
    initial: float = 0.0
    final: float | None = None
    slope: float | None = None
    start: float = 0.0
    end: float | None = None
    builds = signals.Ramp


class SineRef(_Ref):
    kind: Literal["sine"]
    offset: float = 0.0
    amplitude: float = 1.0
    frequency_hz: float = 1.0
    phase_deg: float = 0.0
    start: float = 0.0
    builds = signals.Sine


class TriangleRef(SineRef):
    kind: Literal["triangle"]
    builds = signals.Triangle


class SquareRef(SineRef):
    kind: Literal["square"]
    duty: float = 0.5
    builds = signals.Square


class ChirpRef(_Ref):
    kind: Literal["chirp"]
    offset: float = 0.0
    amplitude: float = 1.0
    f0_hz: float = 0.1
    f1_hz: float = 1.0
    duration: float = 10.0
    phase_deg: float = 0.0
    start: float = 0.0
    builds = signals.Chirp


class SineProductRef(_Ref):
    """The thesis's eq. (27): ``offset + amplitude sin(w1 t) cos(w2 t)``."""
    kind: Literal["sine_product"]
    offset: float = 45.0
    amplitude: float = 25.0
    w1_rad_s: float = 1.5707963267948966
    w2_rad_s: float = 2.5132741228718345
    start: float = 0.0
    builds = signals.SineProduct


class TableRef(_Ref):
    """A table of (time, value) from a CSV or Parquet file, linearly interpolated.

    A relative ``file`` is taken relative to the spec file's folder.
    """
    kind: Literal["table"]
    file: str
    time_column: str = "t"
    value_column: str = "value"
    start: float = 0.0


class SumRef(_Ref):
    kind: Literal["sum"]
    components: list["Reference"] = Field(min_length=1)

    @model_validator(mode="after")
    def _check_constructs(self):
        return self  # components were checked one by one


Reference = Annotated[
    Union[ConstantRef, StepRef, StaircaseRef, RampRef, SineRef, TriangleRef, SquareRef, ChirpRef,
          SineProductRef, TableRef, SumRef],
    Field(discriminator="kind"),
]
SumRef.model_rebuild()
