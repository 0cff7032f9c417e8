"""Spec sections of the adaptive inverse controllers (``smaexp.control.inverse``).

Four kinds:

- ``inverse_kp`` -- displacement reference (mm) -> inverse KP model -> temperature command ->
  inner temperature PID -> voltage (Ch. V-D, VI-A..B).
- ``inverse_glomap`` -- the same with the GLO-MAP network (Ch. V-E..F, VI-B).
- ``identify_kp`` / ``identify_glomap`` -- identification runs: the reference is a
  *temperature* command (deg C) for the inner PID and the inverse model only adapts (the
  Ch. VI-A identification run; the model file it leaves in ``models/`` is then used by a
  fixed-model spec).

The model is adapted online from scratch (``theta_init``/``coef_init``), or loaded from
``model_file`` (a path relative to the spec's folder, a model file from
:mod:`smaexp.models.files`) and then kept fixed (``adapt: false``) or refined online
(``adapt: true``). With a model file, the model's hyperparameters (K, input range, ridge width;
elements, degree, ...) come from the file; giving a different value in the spec is an error.

``ambient_c`` (the lower clip of the temperature command) defaults to the plant's ambient
temperature when the plant reports one (the simulated wire does), else 20 C. The weights are
recorded every ``outputs.weights_every_s`` of run time.
"""

from __future__ import annotations

from typing import ClassVar, Literal, Optional

from pydantic import Field, model_validator

from ..control import inverse
from ..control.oracle import FastestCoolingBound, OracleInverseController, WireTruth
from ..control.pid import TemperaturePID
from ..errors import ModelFileError, SmaexpError
from ..models.files import load_model
from ..models.glomap import GloMapModel
from ..models.kp import KPModel
from .base import Section, param

__all__ = ["TempPIDSection", "InverseKPCtrl", "InverseGloMapCtrl", "IdentifyKPCtrl",
           "IdentifyGloMapCtrl", "OracleCtrl", "BoundCtrl"]


class TempPIDSection(Section):
    """The inner temperature loop (deg C -> V), :class:`~smaexp.control.pid.TemperaturePID`;
    its components are logged as ``temp_pid_p``, ``temp_pid_i``, ``temp_pid_d``."""
    kp: float = param(1.6, unit="V/degC", description="proportional gain of the temperature loop")
    ki: float = param(0.5, unit="V/(degC s)", description="integral gain of the temperature loop")
    kd: float = param(0.0, unit="V s/degC", description="derivative gain, on the measured temperature")
    v_min: float = param(0.0, ge=0, unit="V", description="lowest drive voltage")
    v_max: float = param(7.0, gt=0, unit="V", description="highest drive voltage")
    derivative_tau: float = param(0.0, ge=0, unit="s", description="derivative filter time constant")
    actuation: Literal["voltage", "power"] = Field("voltage", description="what the PID outputs: the "
                                                   "voltage, or the heating power (V = sqrt(P R), eq. 33)")
    resistance_ohm: Optional[float] = Field(None, gt=0, description="wire resistance for actuation: "
                                            "power (null: the output is V^2)")

    def make(self) -> TemperaturePID:
        return TemperaturePID(**self.kwargs(), prefix="temp_pid")


class _InverseCtrl(Section):
    # what the reference means (read by smaexp.build): the tracked channel and its unit
    tracks: ClassVar[str] = "displacement"
    reference_unit: ClassVar[str] = "mm"
    model_kind: ClassVar[str] = ""
    mode: ClassVar[str] = "track"

    model_file: Optional[str] = Field(None, description="model file, relative to the spec's folder")
    adapt: bool = Field(True, description="adapt the weights online (false: fixed model)")
    ambient_c: Optional[float] = Field(None, description="lower clip of the command (deg C); "
                                                         "None = the plant's ambient")
    max_temperature_cmd_c: float = Field(100.0, description="upper clip of the command (deg C)")
    adapt_range_mm: Optional[tuple[float, float]] = Field(
        None, description="adapt only while the measured displacement is inside (mm); "
                          "None = always (thesis)")
    temp_pid: TempPIDSection = Field(default_factory=TempPIDSection)

    @model_validator(mode="after")
    def _check_constructs_inverse(self):
        # every parameter is checked at validation time, with a fresh model (the model file
        # itself is read when the controller is built, see make_for)
        self._controller(self._fresh_model(), ambient_c=(20.0 if self.ambient_c is None else self.ambient_c),
                         weights_every_s=0.1, source=None)
        return self

    # -- building -----------------------------------------------------------------------------

    def make(self):
        """Build without a plant or a spec file (ambient 20 C unless given; no model file)."""
        if self.model_file is not None:
            raise ValueError("a model_file needs the spec's folder: build through make_for")
        return self._controller(self._fresh_model(), ambient_c=(20.0 if self.ambient_c is None else self.ambient_c),
                                weights_every_s=0.1, source=None)

    def make_for(self, *, plant, loaded, path: tuple = ("controller",), **extra):
        ambient = self.ambient_c
        if ambient is None:
            ambient = float(getattr(plant, "ambient_c", 20.0))
        every = float(loaded.spec.outputs.weights_every_s)
        source = None
        if self.model_file is None:
            model = self._fresh_model()
        else:
            file = loaded.resolve(self.model_file)
            try:
                model, prov = load_model(file, expected_kind=self.model_kind)
            except ModelFileError as exc:
                raise loaded.error(str(exc), path + ("model_file",)) from None
            try:
                self._check_file_model(model)
            except ValueError as exc:
                raise loaded.error(f"{exc} (model file {file})", path + (exc.args[1],)
                                   if len(exc.args) > 1 else path + ("model_file",)) from None
            source = {"model_file": str(file), "source_runs": list(prov.get("source_runs", []))}
        try:
            return self._controller(model, ambient_c=ambient, weights_every_s=every,
                                    source=source, **extra)
        except SmaexpError as exc:
            key = getattr(exc, "key", None)
            raise loaded.error(exc.message, path + ((key,) if key else ())) from None

    def _mismatch(self, key: str, spec_value, file_value):
        if spec_value is not None and spec_value != file_value:
            raise ValueError(f"{key} is {spec_value!r} in the spec but {file_value!r} in the "
                             f"model file; leave it out or make them agree", key)


class _KPFields(_InverseCtrl):
    model_kind = "kp"
    K: Optional[int] = Field(None, ge=2, le=64, description="grid size (default 10, Ch. VI-A)")
    input_range_mm: Optional[tuple[float, float]] = Field(
        None, description="KP grid range (mm); default [0, 18] (Ch. VI-A)")
    a_mm: Optional[float] = Field(None, gt=0, description="ridge width (mm); None = eq. (43)")
    theta_init: Literal["zeros", "eq28"] = Field("zeros", description="initial weights without a "
                                                  "model file: zeros, or eq. (28)'s")
    gamma: float = param(10.0, ge=0, unit="1", description="adaptation gain, eq. (25) (Ch. VI-A: 10)")
    bounds: Literal["nonnegative", "eq29", "none"] = Field(
        "nonnegative", description="projection, eq. (26): nonnegative (Ch. VI-A), eq29, none")
    command_history: Literal["wire", "reference"] = Field(
        "wire", description="the command memory's history: wire = the measured displacement's "
                            "(T_cmd = H^-1(r | wire)), reference = the reference's (Fig. 20 "
                            "read literally)")

    def _fresh_model(self) -> KPModel:
        rng = tuple(self.input_range_mm) if self.input_range_mm is not None else (0.0, 18.0)
        return KPModel(K=self.K if self.K is not None else 10, input_range=rng, a=self.a_mm,
                       theta_init=self.theta_init)

    def _check_file_model(self, model: KPModel) -> None:
        self._mismatch("K", self.K, int(model.K))
        rng = None if self.input_range_mm is None else tuple(float(v) for v in self.input_range_mm)
        self._mismatch("input_range_mm", rng, tuple(float(v) for v in model.input_range))
        self._mismatch("a_mm", self.a_mm, model.a)

    def _controller(self, model, *, ambient_c, weights_every_s, source):
        return inverse.InverseKPController(
            model, gamma=self.gamma, bounds=self.bounds, adapt=self.adapt,
            temp_pid=self.temp_pid.make(), mode=type(self).mode, ambient_c=ambient_c,
            max_temperature_cmd_c=self.max_temperature_cmd_c, weights_every_s=weights_every_s,
            adapt_range=self.adapt_range_mm, model_source=source,
            command_history=self.command_history)


class _GloMapFields(_InverseCtrl):
    model_kind = "glomap"
    n_elements: Optional[int] = Field(None, ge=1, le=64, description="default 1 (thesis)")
    degree: Optional[int] = Field(None, ge=0, le=12, description="default 3 (thesis, Table 2)")
    input_range_mm: Optional[tuple[float, float]] = Field(
        None, description="default [0, 15] mm: the thesis's displacement / 1.5 cm")
    thesis_form: Optional[bool] = Field(None, description="eq. (37)'s same-x form; default true")
    gain: float = param(10.0, ge=0, unit="1", description="Gamma = gain I, eq. (40) (thesis: 10)")
    rate_model: bool = Field(True, description="identify the rate model g12, eq. (42)")
    rate_range_mm_s: tuple[float, float] = Field(
        (-100.0, 100.0), description="g12 input range (mm/s): the thesis's rate / 10 cm/s, signed")
    rate_gain: float = param(0.15, ge=0, unit="1", description="Gamma of g12 (thesis: 0.15)")
    rate_lead_s: float = Field(0.0, ge=0, description="T_cmd += rate_lead_s g12(dr/dt); 0 = "
                                                      "identification only")
    rate_tau_s: float = Field(0.05, gt=0, description="rate filter time constant (s)")
    cooling_model_file: Optional[str] = Field(
        None, description="a second g11 for the cooling branch (ours): the command follows the "
                          "branch the wire must take (relative to the spec's folder)")
    branch_band_mm: float = Field(0.5, gt=0, description="blend width between the branches (mm)")

    def make(self):
        if self.cooling_model_file is not None:
            raise ValueError("a cooling_model_file needs the spec's folder: build through make_for")
        return super().make()

    def make_for(self, *, plant, loaded, path: tuple = ("controller",)):
        cooling = None
        if self.cooling_model_file is not None:
            file = loaded.resolve(self.cooling_model_file)
            try:
                cooling, _ = load_model(file, expected_kind="glomap")
            except ModelFileError as exc:
                raise loaded.error(str(exc), path + ("cooling_model_file",)) from None
        return super().make_for(plant=plant, loaded=loaded, path=path, cooling=cooling)

    def _fresh_model(self) -> GloMapModel:
        rng = tuple(self.input_range_mm) if self.input_range_mm is not None else (0.0, 15.0)
        return GloMapModel(n_elements=self.n_elements or 1,
                           degree=self.degree if self.degree is not None else 3,
                           input_range=rng,
                           thesis_form=True if self.thesis_form is None else self.thesis_form)

    def _rate(self, model: GloMapModel) -> GloMapModel | None:
        if not self.rate_model:
            return None
        return GloMapModel(n_elements=model.n_elements, degree=model.degree,
                           input_range=tuple(self.rate_range_mm_s),
                           thesis_form=model.thesis_form)

    def _check_file_model(self, model: GloMapModel) -> None:
        self._mismatch("n_elements", self.n_elements, int(model.n_elements))
        self._mismatch("degree", self.degree, int(model.degree))
        rng = None if self.input_range_mm is None else tuple(float(v) for v in self.input_range_mm)
        self._mismatch("input_range_mm", rng, tuple(float(v) for v in model.input_range))
        self._mismatch("thesis_form", self.thesis_form, bool(model.thesis_form))

    def _controller(self, model, *, ambient_c, weights_every_s, source, cooling=None):
        return inverse.InverseGloMapController(
            model, rate_model=self._rate(model), gain=self.gain, rate_gain=self.rate_gain,
            rate_lead_s=self.rate_lead_s, rate_tau_s=self.rate_tau_s, adapt=self.adapt,
            temp_pid=self.temp_pid.make(), mode=type(self).mode, ambient_c=ambient_c,
            max_temperature_cmd_c=self.max_temperature_cmd_c, weights_every_s=weights_every_s,
            adapt_range=self.adapt_range_mm, model_source=source, cooling_model=cooling,
            branch_band_mm=self.branch_band_mm)


class InverseKPCtrl(_KPFields):
    """Adaptive inverse KP controller (Ch. V-D, VI-A..B): displacement reference (mm)."""
    kind: Literal["inverse_kp"]


class InverseGloMapCtrl(_GloMapFields):
    """Adaptive inverse GLO-MAP controller (Ch. V-E..F, VI-B): displacement reference (mm)."""
    kind: Literal["inverse_glomap"]


class IdentifyKPCtrl(_KPFields):
    """Identification run of the inverse KP model (Ch. VI-A): the reference is the temperature
    command (deg C) of the inner PID; the model adapts from the measured pairs."""
    kind: Literal["identify_kp"]
    mode = "identify"
    tracks = "temperature"
    reference_unit = "degC"


class IdentifyGloMapCtrl(_GloMapFields):
    """Identification run of the GLO-MAP inverse model (Ch. V-F): the reference is the
    temperature command (deg C); the networks adapt from the measured pairs."""
    kind: Literal["identify_glomap"]
    mode = "identify"
    tracks = "temperature"
    reference_unit = "degC"


class OracleCtrl(Section):
    """Perfect-inverse oracle (simulation only, :mod:`smaexp.control.oracle`): the temperature
    command is the temperature at which the simulated wire's *true* hysteresis, from its
    present state, gives the reference; same inner temperature PID as the inverse
    controllers. Needs ``plant: {kind: simulated_wire}``: the error budget's floor."""
    kind: Literal["inverse_oracle"]
    tracks: ClassVar[str] = "displacement"
    reference_unit: ClassVar[str] = "mm"

    ambient_c: Optional[float] = Field(None, description="lower clip of the command (deg C); "
                                                         "None = the plant's ambient")
    max_temperature_cmd_c: float = Field(100.0, description="upper clip of the command (deg C)")
    temp_pid: TempPIDSection = Field(default_factory=TempPIDSection)

    @model_validator(mode="after")
    def _check_range(self):
        lo = 20.0 if self.ambient_c is None else self.ambient_c
        if not lo < self.max_temperature_cmd_c:
            raise ValueError(f"need ambient_c < max_temperature_cmd_c, got {lo} and "
                             f"{self.max_temperature_cmd_c}")
        return self

    def make(self):
        raise ValueError("inverse_oracle reads the simulated wire's true state: build it "
                         "with its plant (make_for)")

    def make_for(self, *, plant, loaded, path: tuple = ("controller",)):
        try:
            truth = WireTruth(plant)
        except SmaexpError as exc:
            raise loaded.error(f"inverse_oracle is simulation only: it {exc.message}",
                               path + ("kind",)) from None
        ambient = self.ambient_c
        if ambient is None:
            ambient = float(getattr(plant, "ambient_c", 20.0))
        return OracleInverseController(truth, temp_pid=self.temp_pid.make(), ambient_c=ambient,
                                       max_temperature_cmd_c=self.max_temperature_cmd_c)


class BoundCtrl(Section):
    """Fastest-cooling bound (simulation only, :class:`~smaexp.control.oracle.FastestCoolingBound`):
    full drive while the wire's true displacement is below the reference, 0 V above it. The
    report's sensitivity bound. Needs a plant with a ``displacement_true`` channel (the
    simulated wire)."""
    kind: Literal["bound_fastest_cooling"]
    tracks: ClassVar[str] = "displacement"
    reference_unit: ClassVar[str] = "mm"

    v_max: float = param(7.0, gt=0, unit="V", description="the drive while the wire is below the reference")

    def make(self):
        return FastestCoolingBound(v_max=self.v_max)

    def make_for(self, *, plant, loaded, path: tuple = ("controller",)):
        if "displacement_true" not in [c.name for c in plant.channels]:
            raise loaded.error("bound_fastest_cooling is simulation only: it reads the plant's "
                               "displacement_true channel, which this plant has not", path + ("kind",))
        return self.make()
