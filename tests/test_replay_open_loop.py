"""A replay is open loop by nature: feedback controllers are refused at validation, open-loop
and identification controllers run, a drive-only recording is pointed to `smaexp fit`."""

from __future__ import annotations

import numpy as np
import pytest

from smaexp.cli import main
from smaexp.spec import controller as ctrl_spec
from smaexp.spec.plant_replay import feedback_controller

SPEC = """\
name: rp
duration: 0.5
dt: 0.01
reference: {{kind: constant, value: {value}}}
plant: {{kind: replay, run: {run}, resample: exact}}
controller: {controller}
safety: {{stuck_s: null}}
"""


@pytest.fixture
def recorded(tmp_path, capsys):
    data = tmp_path / "data"
    t = np.arange(100) * 0.01
    f = tmp_path / "rec.csv"
    f.write_text("t,displacement,temperature,voltage\n" +
                 "".join(f"{a:.2f},{1 + a:.4f},{30 + 5 * a:.3f},2\n" for a in t))
    g = tmp_path / "pwm.csv"
    g.write_text("t,duty,displacement\n" + "".join(f"{a:.2f},0.1,{a:.4f}\n" for a in t))
    assert main(["import", str(f), "--data", str(data)]) == 0
    assert main(["import", str(g), "--supply-v", "24", "--data", str(data)]) == 0
    capsys.readouterr()
    return data


@pytest.mark.parametrize("controller", ["{kind: pid_displacement, kp: 2.0}", "{kind: pid_temperature, kp: 1.0}",
                                        "{kind: inverse_kp}", "{kind: inverse_glomap}"])
def test_a_feedback_controller_on_a_replay_is_a_spec_error(tmp_path, capsys, recorded, controller):
    spec = tmp_path / "rp.yaml"
    spec.write_text(SPEC.format(value=1.0, run="rec", controller=controller))
    assert main(["validate", str(spec), "--data", str(recorded)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{spec}:6: controller.kind:" in err[0]
    assert "feedback controller" in err[0] and "open loop by nature" in err[0]
    assert not (recorded / "runs").is_dir() or len(list((recorded / "runs").iterdir())) == 2  # nothing new


@pytest.mark.parametrize("controller, value", [("{kind: open_loop_voltage}", 0.0), ("{kind: identify_kp}", 30.0),
                                               ("{kind: identify_glomap}", 30.0)])
def test_open_loop_and_identification_controllers_run_on_a_replay(tmp_path, capsys, recorded, controller, value):
    spec = tmp_path / "rp.yaml"
    spec.write_text(SPEC.format(value=value, run="rec", controller=controller))
    assert main(["run", str(spec), "--data", str(recorded), "-q"]) == 0, capsys.readouterr().err


def test_a_drive_only_recording_cannot_be_replayed(tmp_path, capsys, recorded):
    spec = tmp_path / "rp.yaml"
    spec.write_text(SPEC.format(value=0.0, run="pwm", controller="{kind: open_loop_voltage}"))
    assert main(["validate", str(spec), "--data", str(recorded)]) == 2
    err = capsys.readouterr().err
    assert "plant.run" in err and "has no temperature column" in err and "smaexp fit --thermal" in err


def test_feedback_is_judged_by_what_the_controller_tracks():
    assert not feedback_controller(ctrl_spec.OpenLoopCtrl(kind="open_loop_voltage"))
    assert feedback_controller(ctrl_spec.DisplacementPIDCtrl(kind="pid_displacement", kp=1.0))
    assert feedback_controller(ctrl_spec.TemperaturePIDCtrl(kind="pid_temperature", kp=1.0))
