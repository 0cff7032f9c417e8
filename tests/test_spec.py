"""Spec loading: every problem reported once, one line each, with file:line and key path."""

import pytest

from smaexp.cli import main
from smaexp.errors import SpecError
from smaexp.spec import load_spec, loads_spec
from tests.conftest import SMALL_SPEC


def problems(text, overrides=None):
    with pytest.raises(SpecError) as ei:
        loads_spec(text, "s.yaml", overrides)
    return ei.value.lines()


def test_valid_spec_loads_with_defaults():
    ls = loads_spec(SMALL_SPEC)
    assert ls.spec.n_steps == 1000
    assert ls.spec.safety.max_temperature_c == 120.0
    assert ls.spec.plant.wire.length_mm == pytest.approx(304.8)
    assert "kind: simulated_wire" in ls.resolved_yaml()


def test_misspelt_key_names_line_and_suggests():
    text = SMALL_SPEC.replace("seed: 3", "sed: 3")
    (line,) = problems(text)
    assert line.startswith("s.yaml:2: sed: unknown key")
    assert "did you mean 'seed'" in line


def test_nested_misspelt_key_has_its_own_line():
    text = SMALL_SPEC.replace("plant: {kind: simulated_wire}",
                              "plant:\n  kind: simulated_wire\n  wire:\n    diamter_mm: 0.3")
    (line,) = problems(text)
    assert line.startswith("s.yaml:9: plant.wire.diamter_mm: unknown key")
    assert "diameter_mm" in line


def test_unknown_kind_suggests():
    (line,) = problems(SMALL_SPEC.replace("kind: sine", "kind: sinus"))
    assert "s.yaml:5: reference" in line
    assert "unknown kind 'sinus'" in line and "did you mean 'sine'" in line


def test_wrong_type_and_negative_dt_all_reported_at_once():
    text = SMALL_SPEC.replace("dt: 0.002", "dt: -1").replace("seed: 3", "seed: abc")
    lines = problems(text)
    assert len(lines) == 2
    assert any(l.startswith("s.yaml:2: seed:") for l in lines)
    assert any(l.startswith("s.yaml:4: dt:") and "greater than 0" in l for l in lines)


def test_missing_required_key():
    text = SMALL_SPEC.replace("duration: 2.0\n", "")
    (line,) = problems(text)
    assert "duration: required key is missing" in line


def test_component_argument_check_surfaces_as_spec_error():
    text = SMALL_SPEC.replace("{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}",
                              "{kind: staircase, levels: [1, 2], times: [1, 2, 3]}")
    (line,) = problems(text)
    assert line.startswith("s.yaml:5: reference")


def test_yaml_syntax_error_has_line_and_column():
    (line,) = problems(SMALL_SPEC.replace("seed: 3", "seed: [3"))
    assert line.startswith("s.yaml:") and "YAML syntax error, column" in line


def test_duplicate_key():
    (line,) = problems(SMALL_SPEC + "seed: 4\n")
    assert "duplicate key" in line and "seed" in line


def test_not_a_mapping():
    (line,) = problems("- a\n- b\n")
    assert "a spec is a mapping" in line


def test_overrides_apply_and_are_located():
    ls = loads_spec(SMALL_SPEC, overrides=["controller.kp=2.5", "plant.load_g=300", "outputs.rerun=save"])
    assert ls.spec.controller.kp == 2.5
    assert ls.spec.plant.load_g == 300
    assert ls.spec.outputs.rerun == ["save"]
    (line,) = problems(SMALL_SPEC, ["controller.kp=fast"])
    assert line.startswith("s.yaml (--set): controller.kp:")


def test_override_into_list():
    text = SMALL_SPEC.replace("{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}",
                              "{kind: staircase, levels: [1, 2], times: [1]}")
    ls = loads_spec(text, overrides=["reference.levels[1]=5"])
    assert ls.spec.reference.levels == [1.0, 5.0]


@pytest.mark.parametrize("text, expect", [
    ("name: x\n", "duration: required key is missing"),
    (SMALL_SPEC.replace("kp: 4.0", "kp: 4.0, kpp: 1"), "did you mean 'kp'"),
    (SMALL_SPEC.replace("simulated_wire", "simulated_wir"), "did you mean 'simulated_wire'"),
    (SMALL_SPEC.replace("dt: 0.002", "dt: 5"), "dt"),
    (SMALL_SPEC.replace("duration: 2.0", "duration: 0.001"), "shorter than one step"),
    (SMALL_SPEC + "safety: {max_voltage_v: -1}\n", "safety.max_voltage_v"),
    (SMALL_SPEC + "outputs: {flush_interval_s: 0}\n", "outputs.flush_interval_s"),
    (SMALL_SPEC.replace("plant: {kind: simulated_wire}",
                        "plant: {kind: simulated_wire, faults: [{kind: meltdown, at: 1}]}"), "plant.faults[0].kind"),
    (SMALL_SPEC.replace("plant: {kind: simulated_wire}", "plant: {kind: simulated_wire, load_g: -5}"), "plant.load_g"),
    ("name: [unclosed\n", "YAML syntax error"),
    (SMALL_SPEC.replace("kp: 4.0", "kp: true"), "bad.yaml:7: controller.kp"),
    (SMALL_SPEC.replace("seed: 3", "seed: yes"), "seed"),
    (SMALL_SPEC.replace("plant: {kind: simulated_wire}", "plant: {kind: simulated_wire, thermal: 5}"),
     "plant.thermal: expected a mapping of keys"),
    (SMALL_SPEC + "safety: {displacement_min_mm: 30, displacement_max_mm: 10}\n", "must be below"),
    (SMALL_SPEC + "outputs: {rerun: maybe}\n", "outputs.rerun: unknown value 'maybe'"),
    (SMALL_SPEC.replace("plant: {kind: simulated_wire}",
                        "plant: {kind: simulated_wire, faults: [{kind: wire_break, at: 5}]}"), "would never happen"),
    (SMALL_SPEC.replace("plant: {kind: simulated_wire}",
                        "plant: {kind: simulated_wire, faults: [{kind: stuck, at: 1}]}"),
     "plant.faults[0]: fault 'stuck' needs 'channel'"),
    ("\tname: x\n", "YAML syntax error"),
])
def test_malformed_specs_exit_2_with_one_line(tmp_path, capsys, text, expect):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    code = main(["validate", str(p)])
    err = capsys.readouterr().err
    assert code == 2
    assert expect in err
    assert "Traceback" not in err
    assert all(line.startswith("error: ") for line in err.strip().splitlines())


def test_missing_spec_file(tmp_path, capsys):
    code = main(["run", str(tmp_path / "nope.yaml"), "--data", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert code == 2 and "nope.yaml: spec file not found" in err
    assert not (tmp_path / "d").exists()


def test_missing_reference_table_names_file_and_key(tmp_path, capsys):
    p = tmp_path / "t.yaml"
    p.write_text(SMALL_SPEC.replace("{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}",
                                    "{kind: table, file: missing.csv}"))
    code = main(["run", str(p), "--data", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert code == 2
    assert "t.yaml:5: reference.file" in err and "missing.csv" in err and "not found" in err
    assert not list((tmp_path / "d").glob("runs/*"))


def test_reference_table_from_csv(tmp_path):
    (tmp_path / "ref.csv").write_text("t,value\n0,2\n1,4\n2,4\n")
    p = tmp_path / "t.yaml"
    p.write_text(SMALL_SPEC.replace("{kind: sine, offset: 8.0, amplitude: 2.0, frequency_hz: 0.5}",
                                    "{kind: table, file: ref.csv}"))
    from smaexp.build import build
    b = build(load_spec(p))
    assert b.reference_values[0] == 2.0
    assert b.reference_values[250] == pytest.approx(3.0)  # t = 0.5 s
    assert b.reference_values[-1] == 4.0


def test_bad_override_syntax(capsys, small_spec):
    code = main(["validate", str(small_spec), "--set", "controller.kp"])
    assert code == 2 and "is not key.path=value" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [[], ["run"], ["run", "--bogus", "x.yaml"], ["frobnicate"],
                                  ["report", "--skip", "abc", "x"]])
def test_usage_errors_exit_2_without_traceback(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("smaexp ")


def test_component_check_points_at_its_key():
    text = SMALL_SPEC.replace("controller: {kind: pid_displacement, kp: 4.0, ki: 10.0}",
                              "controller:\n  kind: pid_displacement\n  kp: 4.0\n  v_min: 5\n  v_max: 2")
    (line,) = problems(text)
    assert line.startswith("s.yaml:11: controller.v_max:")


def test_a_sum_of_sums_validates_in_a_fresh_interpreter():
    # SumRef's components name the Reference union before it exists: the forward reference is
    # resolved when the first spec is validated (no schema is built at import, issue 20.3),
    # and a bad kind deep inside is still a spec error with its key path
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent('''
        from smaexp.errors import SpecError
        from smaexp.spec import loads_spec
        from tests.conftest import SMALL_SPEC
        import yaml
        data = yaml.safe_load(SMALL_SPEC)
        data["reference"] = {"kind": "sum", "components": [
            {"kind": "constant", "value": 1.0},
            {"kind": "sum", "components": [{"kind": "constant", "value": 2.0}]}]}
        ls = loads_spec(yaml.safe_dump(data))
        print(type(ls.spec.reference.components[1].components[0]).__name__)
        data["reference"]["components"][1]["components"][0]["kind"] = "konstant"
        try:
            loads_spec(yaml.safe_dump(data), "s.yaml")
        except SpecError as e:
            print(e.lines()[0])
    ''')
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parent.parent)).stdout
    first, second = out.splitlines()[:2]
    assert first == "ConstantRef"
    assert "reference.components[1].components[0]: unknown kind 'konstant'" in second
