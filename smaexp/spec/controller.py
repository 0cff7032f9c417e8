"""Spec sections for controllers (``controller:``), one model per ``kind``."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, model_validator

from ..control import pid
from .base import Section, param
from .controller_duty import OpenLoopDutyCtrl
from .controller_inverse import (IdentifyGloMapCtrl, IdentifyKPCtrl, InverseGloMapCtrl, InverseKPCtrl,
                                 OracleCtrl, BoundCtrl)
from .controller_kp_pi import InverseKPPICtrl


class _Ctrl(Section):
    builds: ClassVar[type | None] = None
    #: what the reference means for this controller: the channel it tracks and its unit
    tracks: ClassVar[str] = "displacement"
    reference_unit: ClassVar[str] = "mm"

    @model_validator(mode="after")
    def _check_constructs(self):
        if type(self).builds is not None:
            self.make()
        return self

    def make(self):
        return type(self).builds(**self.kwargs())


class _PIDFields(_Ctrl):
    kp: float = param(unit="V/ref", description="proportional gain (V per unit of error; with "
                      "actuation: power, W or V^2 per unit)")
    ki: float = param(0.0, unit="V/(ref s)", description="integral gain (V per unit of error and second)")
    kd: float = param(0.0, unit="V s/ref", description="derivative gain, on the measurement (V s per unit)")
    v_min: float = param(0.0, ge=0, unit="V", description="lowest drive voltage")
    v_max: float = param(7.0, gt=0, unit="V", description="highest drive voltage")
    derivative_tau: float = param(0.0, ge=0, unit="s", description="derivative filter time constant")
    actuation: Literal["voltage", "power"] = Field("voltage", description="what the PID outputs: the "
                                                   "voltage, or the heating power (V = sqrt(P R), eq. 33)")
    resistance_ohm: float | None = Field(None, gt=0, description="wire resistance for actuation: power "
                                         "(null: the output is V^2)")


class DisplacementPIDCtrl(_PIDFields):
    """The thesis's PI position controller (eq. 34, Ch. VI-B): mm -> V."""
    kind: Literal["pid_displacement"]
    builds = pid.DisplacementPID


class TemperaturePIDCtrl(_PIDFields):
    """Temperature control (Ch. V-B..C): degC -> V."""
    kind: Literal["pid_temperature"]
    builds = pid.TemperaturePID
    tracks = "temperature"
    reference_unit = "degC"


class OpenLoopCtrl(_Ctrl):
    """The reference is the voltage (V); for identification runs."""
    kind: Literal["open_loop_voltage"]
    v_min: float = param(0.0, ge=0, unit="V", description="lowest drive voltage (the reference is clipped)")
    v_max: float = param(7.0, gt=0, unit="V", description="highest drive voltage (the reference is clipped)")
    builds = pid.OpenLoopVoltage
    tracks = "voltage"
    reference_unit = "V"


Controller = Annotated[Union[DisplacementPIDCtrl, TemperaturePIDCtrl, OpenLoopCtrl, InverseKPCtrl, InverseGloMapCtrl,
                             IdentifyKPCtrl, IdentifyGloMapCtrl, OpenLoopDutyCtrl, OracleCtrl, InverseKPPICtrl,
                             BoundCtrl],
                       Field(discriminator="kind")]
