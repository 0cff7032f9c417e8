"""`smaexp identify-plant` and `smaexp twin` end to end on runs of the synthetic PWM rig
(experiments/twin, shortened): the JSON result, the fragment as a spec's plant, the twin run
beside the rig's closed-loop run, and bad input (one line, exit code 2, nothing written).

Oracles: the fragment validates as a plant and reproduces the fit's validation error when run
through `smaexp run` (the same model simulated by the Python plant instead of the kernel);
the twin of a closed-loop run on its own true plant reproduces its metrics.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from smaexp.cli import main
from smaexp.ident.recordings import load_open_loop
from smaexp.store import catalog as store
from smaexp.store.names import find_run
from smaexp.spec.plant_sim import SimulatedWirePlant

from conftest import REPO

TWIN = REPO / "experiments" / "twin"
SHORT = ["--set", "duration=36", "--set", "dt=0.02", "-q"]


def _new_run(data: Path, argv: list[str], code: int = 0) -> str:
    before = {r["run_id"] for r in store.list_runs(data)}
    assert main(argv) == code
    (new,) = {r["run_id"] for r in store.list_runs(data)} - before
    return new


def _run(spec: str, data: Path, *extra: str) -> str:
    return _new_run(data, ["run", str(TWIN / spec), "--data", str(data), *SHORT, *extra])


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    data = tmp_path_factory.mktemp("twin") / "data"
    ids = {name: _run(f"rig_{name}.yaml", data) for name in ("ramps", "steps", "loops")}
    ids["pid"] = _run("rig_pid.yaml", data)
    return data, ids


def test_a_simulated_pwm_run_stores_duty_and_supply(rig):
    data, ids = rig
    run_dir = find_run(data, ids["ramps"])
    meta = store.read_meta(run_dir)
    assert meta["supply_v"] == 24.0
    table = store.read_signals_table(run_dir)
    assert table.schema.metadata[b"smaexp.supply_v"] == b"24.0"
    duty = table.column("duty").to_numpy()
    volts = table.column("voltage").to_numpy()
    np.testing.assert_allclose(duty, (volts / 24.0) ** 2, rtol=1e-15)   # in the command's row
    np.testing.assert_allclose(duty, table.column("reference").to_numpy(), atol=1e-15)
    assert meta["metrics"] == {} and meta["metrics_note"].startswith("open-loop drive run")  # not duty - duty
    rec = load_open_loop(ids["ramps"], data)
    assert rec.drive_kind == "duty" and rec.supply_v == 24.0


def test_identify_plant_json_fragment_and_validation(rig, tmp_path, capsys):
    data, ids = rig
    out = tmp_path / "twin.yaml"
    code = main(["identify-plant", ids["ramps"], ids["steps"], "--validate", ids["loops"],
                 "--starts", "1", "-o", str(out), "--json", "--data", str(data)])
    assert code == 0
    text = capsys.readouterr().out
    res = json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert {"parameters", "train", "validate", "warnings", "plant_file"} <= set(res)
    af = res["parameters"]["transformation.af_c"]
    assert set(af) >= {"value", "stderr", "identifiable", "at_bound"}
    assert af["value"] > res["fixed"]["transformation.as_c"] and af["identifiable"] and af["stderr"] > 0
    val = res["validate"][0]
    assert val["run"] == "rig-loops" and val["rms_mm"] < 0.05 * res["stroke_mm"] and val["within_stroke"]
    assert 90.0 < val["fit_percent"] <= 100.0
    assert set(val["resid"]) == {"lags", "band", "autocorrelation", "cross_correlation"}
    assert "local estimates" in res["stderr_kind"]
    # predictions and plots beside the fragment; the predictions are the errors printed
    import pyarrow.parquet as pq
    diag = out.parent / "twin-diagnostics"
    assert {"predictions.parquet", "fit_validate_rig-loops.png", "resid_validate_rig-loops.png"} <= \
        {p.name for p in diag.iterdir()}
    pred = pq.read_table(diag / "predictions.parquet").to_pandas()
    e = pred[pred.role == "validate"].residual.to_numpy()
    assert float(np.sqrt(np.nanmean(e ** 2))) == pytest.approx(val["rms_mm"], rel=1e-9)
    plant = yaml.safe_load(out.read_text())
    assert plant["temperature_limit_c"] > af["value"]
    assert "# temperature_limit_c" in out.read_text() and "derived from the identified" in out.read_text()
    SimulatedWirePlant.model_validate(plant)
    assert plant["actuator"] == {"kind": "pwm", "supply_v": 24.0, "max_duty": 1.0}
    # the fragment as a spec's plant: replay the loops run's duty through `smaexp run`
    rec = load_open_loop(ids["loops"], data)
    spec = yaml.safe_load((TWIN / "rig_loops.yaml").read_text())
    spec["plant"] = plant
    spec["plant"]["lvdt"] = {**plant["lvdt"], "noise": 0.0, "offset": val["offset_mm"]}
    spec.update(duration=36, dt=0.02)
    spec["safety"]["stuck_s"] = None    # a noise-free LVDT sits still until the wire moves
    path = tmp_path / "replay.yaml"
    path.write_text(yaml.safe_dump(spec))
    replay = _new_run(data, ["run", str(path), "--data", str(data), "-q"])
    y = store.read_signals_table(find_run(data, replay)).column("displacement").to_numpy()
    rms = float(np.sqrt(np.mean((y[:rec.n] - rec.position) ** 2)))
    assert rms == pytest.approx(val["rms_mm"], rel=0.1, abs=2e-3)


def test_twin_on_the_true_plant_reproduces_the_rig(rig, tmp_path, capsys):
    data, ids = rig
    frag = tmp_path / "true.yaml"
    frag.write_text(yaml.safe_dump(yaml.safe_load((TWIN / "rig_pid.yaml").read_text())["plant"]))
    code = main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--set", "seed=11", "--json", "--data", str(data)])
    assert code == 0
    cmp = json.loads(capsys.readouterr().out)
    assert cmp["steps"] is True
    assert cmp["twin"]["rms_error"] == pytest.approx(cmp["rig"]["rms_error"], rel=0.02)
    assert cmp["trajectory"]["rms_mm"] < 0.05
    assert cmp["offset_mm"] == pytest.approx(-0.6, abs=0.02)
    assert cmp["drive"]["channel"] == "duty" and cmp["drive"]["rms"] < 0.02
    # a plant without temperature_limit_c (not identify-plant's): the default interlock, said
    assert any("no temperature_limit_c" in n and "120 C" in n for n in cmp["notes"])
    twin_meta = store.read_meta(find_run(data, cmp["twin_run"]))
    assert twin_meta["status"] == "completed" and twin_meta["name"].startswith("twin-rig-pid")
    assert main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--data", str(data)]) == 0
    text = capsys.readouterr().out
    assert "rms_error (mm)" in text and "position twin - rig, rms (mm)" in text
    assert "window    t = 10-" in text and "first 10 s skipped" in text and "rig (whole run)" in text


def test_twin_compares_over_the_window_runs_and_show_use(rig, tmp_path, capsys):
    """The rig's numbers in `twin` are those of its meta.json (what `runs` and `show` print):
    over the default window, and the whole run's beside; the trajectory error is windowed too
    (oracle: recomputed here from the two datasets)."""
    data, ids = rig
    frag = tmp_path / "true.yaml"
    frag.write_text(yaml.safe_dump(yaml.safe_load((TWIN / "rig_pid.yaml").read_text())["plant"]))
    assert main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--json", "--data", str(data)]) == 0
    cmp = json.loads(capsys.readouterr().out)
    rig_meta = store.read_meta(find_run(data, ids["pid"]))["metrics"]
    assert cmp["window"]["skip_s"] == 10.0 and cmp["window"]["from_s"] == pytest.approx(10.0)
    assert cmp["rig"]["rms_error"] == pytest.approx(rig_meta["rms_error"], rel=1e-12)
    assert cmp["whole_run"]["rig"]["rms_error"] == pytest.approx(rig_meta["whole_run"]["rms_error"], rel=1e-12)
    twin_dir = find_run(data, cmp["twin_run"])
    twin_meta = store.read_meta(twin_dir)
    assert cmp["twin"]["rms_error"] == pytest.approx(twin_meta["metrics"]["rms_error"], rel=1e-12)
    assert twin_meta["twin_of"]["run_id"] == ids["pid"]
    a = store.read_signals_table(find_run(data, ids["pid"]))
    b = store.read_signals_table(twin_dir)
    t = a.column("t").to_numpy()
    d = b.column("displacement").to_numpy() - a.column("displacement").to_numpy()
    w = t >= 10.0 - 1e-9
    assert cmp["trajectory"]["rms_mm"] == pytest.approx(float(np.sqrt(np.mean(d[w] ** 2))), rel=1e-9)
    assert cmp["whole_run"]["trajectory"]["max_mm"] == pytest.approx(float(np.max(np.abs(d))), rel=1e-9)
    png, html = Path(cmp["figures"]["png"]), Path(cmp["figures"]["html"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = html.read_text()
    assert "data:image/png;base64," in page and "rms_error (mm)" in page and "http" not in page


def test_a_twin_run_that_aborts_exits_non_zero_with_no_side_by_side(rig, tmp_path, capsys):
    data, ids = rig
    frag = tmp_path / "true.yaml"
    frag.write_text(yaml.safe_dump(yaml.safe_load((TWIN / "rig_pid.yaml").read_text())["plant"]))
    code = main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--set", "safety.max_temperature_c=40", "--data", str(data)])
    out, err = capsys.readouterr()
    assert code == 3
    assert "rms_error" not in out and "twin - rig" not in out
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert "ended aborted: safety trip" in line and "max_temperature_c" in line and "nothing compared" in line


def test_report_puts_the_rig_and_its_twin_in_one_table(rig, tmp_path, capsys):
    data, ids = rig
    frag = tmp_path / "true.yaml"
    frag.write_text(yaml.safe_dump(yaml.safe_load((TWIN / "rig_pid.yaml").read_text())["plant"]))
    assert main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--json", "--data", str(data)]) == 0
    twin_run = json.loads(capsys.readouterr().out)["twin_run"]
    out = tmp_path / "rep"
    assert main(["report", ids["pid"], twin_run, "--data", str(data), "--out", str(out),
                 "--no-figures"]) == 0
    md = (out / "report.md").read_text()
    header = [ln for ln in md.splitlines() if ln.startswith("|") and "twin (PI)" in ln]
    assert len(header) >= 1
    assert "| PI |" in header[0] or "| PI (" in header[0]
    assert "(table)" not in md


@pytest.mark.parametrize("args, words", [
    (["identify-plant", "nope"], "no run 'nope'"),
    (["identify-plant", "RAMPS", "--free", "wire.colour"], "cannot fit wire.colour"),
    (["identify-plant", "RAMPS", "--fix", "thermal.h_w_m2k=fast"], "expected a number"),
    (["identify-plant", "RAMPS", "--bound", "thermal.h_w_m2k=5"], "LO,HI"),
    (["identify-plant", "RAMPS", "--plant", "MISSING.yaml"], "not found"),
    (["twin", "RAMPS", "--plant", "MISSING.yaml", "--spec", "MISSING.yaml"], "not found"),
])
def test_bad_input_is_one_line_and_exit_2(rig, tmp_path, capsys, args, words):
    data, ids = rig
    args = [a.replace("RAMPS", ids["ramps"]).replace("MISSING.yaml", str(tmp_path / "missing.yaml"))
            for a in args]
    before = sorted(p.name for p in (data / "runs").iterdir())
    assert main(args + ["--data", str(data)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in err[0]
    assert sorted(p.name for p in (data / "runs").iterdir()) == before
    assert not list(find_run(data, ids["ramps"]).glob("models/*"))


def test_a_bad_fragment_is_named_by_file_line_and_key(rig, tmp_path, capsys):
    data, ids = rig
    frag = tmp_path / "bad.yaml"
    frag.write_text("kind: simulated_wire\nwire:\n  diameter_mm: -1\n")
    assert main(["identify-plant", ids["ramps"], "--plant", str(frag), "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert f"{frag}:3" in err and "wire.diameter_mm" in err
    frag.write_text("kind: kp_wire\n")
    assert main(["twin", ids["pid"], "--plant", str(frag), "--spec", str(TWIN / "rig_pid.yaml"),
                 "--data", str(data)]) == 2
    assert "expected kind: simulated_wire" in capsys.readouterr().err


def test_heating_only_training_is_flagged_and_its_cooling_parameters_unidentified(rig, tmp_path, capsys):
    """The issue's case: trained on a heating-only run, Ms and Mf have no standard error (not
    +- 0), the spring at 0 is flagged at its bound, and the warnings say the runs never cool."""
    data, ids = rig
    heat = _new_run(data, ["run", str(TWIN / "rig_ramps.yaml"), "--data", str(data), "--set", "duration=34",
                           "--set", "dt=0.02", "--set", "name=heat-only", "-q"])
    capsys.readouterr()
    assert main(["identify-plant", heat, "--starts", "1", "-o", str(tmp_path / "h.yaml"), "--span", "16.9",
                 "--json", "--data", str(data)]) == 0
    res = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    for k in ("transformation.ms_c", "transformation.mf_c"):
        assert res["parameters"][k]["identifiable"] is False and res["parameters"][k]["stderr"] is None
    w = " | ".join(res["warnings"])
    assert "never cool" in w and "transformation.ms_c is not identifiable" in w
    # the wire's minor loops have no free parameter: the runs cannot check them (not: they are
    # unidentified)
    assert "cannot check the twin's inner (minor) loops" in w and "not identified, which" not in w
    assert res["span_mm"] == 16.9 and res["train"][0]["of_span"] == pytest.approx(res["train"][0]["rms_mm"] / 16.9)
    m = res["correlations"]["matrix"]
    i = res["correlations"]["order"].index("transformation.ms_c")
    assert all(v is None for v in m[i])


@pytest.fixture(scope="module")
def closed_loop_run(rig, tmp_path_factory):
    """The rig's closed-loop run as a lab logs it: t, reference, position (no drive), imported."""
    data, ids = rig
    table = store.read_signals_table(find_run(data, ids["pid"])).to_pandas()
    f = tmp_path_factory.mktemp("cl") / "cl_pid.csv"
    table[["t", "reference", "displacement"]].to_csv(f, index=False)
    assert main(["import", str(f), "--name", "cl-pid", "--data", str(data)]) == 0
    return find_run(data, "cl-pid").name


def test_the_closed_loop_kernel_is_the_runner_on_the_true_plant(rig, closed_loop_run, tmp_path):
    """Oracle: the compiled closed loop of the fit equals `smaexp run` of the same PID on the same
    (noise-free) plant with the same LVDT offset, sample for sample."""
    from smaexp.ident.closed_loop import ClosedLoopProblem, controller_of
    from smaexp.ident.plant_fit import make_wire
    from smaexp.ident.recordings import load_training
    from smaexp.plants import wire_sim

    data, ids = rig
    rec = load_training(closed_loop_run, data)
    assert rec.drive is None and rec.reference is not None
    pb = ClosedLoopProblem([rec], controller_of(TWIN / "rig_pid.yaml"), 0.5)
    truth = yaml.safe_load((TWIN / "rig_pid.yaml").read_text())["plant"]
    full = SimulatedWirePlant.model_validate(truth).model_dump(mode="json")
    sim = pb.simulate(np.array([wire_sim.pack(make_wire(full))]))[0]
    (off,) = pb.offsets(sim, "initial", 0.0)
    assert off == pytest.approx(-0.6, abs=0.02)
    run = _new_run(data, ["run", str(TWIN / "rig_pid.yaml"), "--data", str(data), *SHORT,
                          "--set", "plant.lvdt.noise=0", "--set", "plant.lvdt.quantization=0",
                          "--set", f"plant.lvdt.offset={off!r}", "--set", "safety.stuck_s=null"])
    y = store.read_signals_table(find_run(data, run)).column("displacement").to_numpy()
    np.testing.assert_allclose(sim[:y.size] + off, y, rtol=0, atol=1e-9)


def test_identify_plant_mixes_open_and_closed_loop_runs(rig, closed_loop_run, tmp_path, capsys):
    data, ids = rig
    out = tmp_path / "mixed.yaml"
    assert main(["identify-plant", ids["ramps"], closed_loop_run, "--spec", str(TWIN / "rig_pid.yaml"),
                 "--validate", ids["loops"], "--starts", "1", "-o", str(out), "--json", "--data", str(data)]) == 0
    res = json.loads(capsys.readouterr().out)
    cl = next(s for s in res["train"] if s["run"] == "cl-pid")
    assert cl["rms_mm"] < 0.05 and cl["offset_mm"] == pytest.approx(-0.6, abs=0.02)
    assert cl["resid"] and "cross_correlation" not in cl["resid"]   # no drive logged
    assert res["validate"][0]["rms_mm"] < 0.05 * res["stroke_mm"]
    assert "(closed loop)" in out.read_text()
    # without --spec a run without a drive is refused, naming it and what to do
    assert main(["identify-plant", closed_loop_run, "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert "cl-pid has no drive" in err and "--spec SPEC" in err


def test_validate_takes_several_runs(rig, tmp_path, capsys):
    """`--validate A B` validates on both (B used to become a training run silently)."""
    data, ids = rig
    assert main(["identify-plant", ids["ramps"], "--validate", ids["loops"], ids["steps"], "--starts", "1",
                 "-o", str(tmp_path / "v.yaml"), "--json", "--data", str(data)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert [s["run"] for s in res["train"]] == ["rig-ramps"]
    assert [s["run"] for s in res["validate"]] == ["rig-loops", "rig-steps"]


EXAMPLES = REPO / "examples" / "rig"


@pytest.fixture(scope="module")
def example_rig(tmp_path_factory):
    """examples/rig imported as the README's walk-through does: open-loop runs, and the rig's
    closed-loop runs (t, reference, position: no drive)."""
    data = tmp_path_factory.mktemp("example") / "data"
    assert main(["import", *(str(EXAMPLES / f"{n}.csv") for n in ("ramp_1", "step_1", "ramp_2")),
                 "--map", "t=time,duty=pwm,displacement=pos", "--supply-v", "24", "--zero", "displacement",
                 "--data", str(data)]) == 0
    assert main(["import", str(EXAMPLES / "cl_sine.csv"), str(EXAMPLES / "cl_triangle.csv"),
                 "--map", "t=time,reference=ref,displacement=pos", "--zero", "displacement",
                 "--controller", "rig PI", "--data", str(data)]) == 0
    return data


@pytest.mark.parametrize("run", ["cl_sine", "cl_triangle"])
def test_a_twin_from_open_loop_runs_reproduces_the_rigs_closed_loop(example_rig, tmp_path_factory, capsys, run):
    """Issue 19's done-when: a twin identified from open-loop runs only reproduces a closed-loop
    recording's windowed RMS tracking error within 30 % (the same window `import` printed)."""
    data = example_rig
    frag = data.parent / "rig-plant.yaml"
    if not frag.exists():
        assert main(["identify-plant", "ramp_1", "step_1", "--validate", "ramp_2", "--starts", "1",
                     "-o", str(frag), "--data", str(data)]) == 0
    capsys.readouterr()
    assert main(["twin", run, "--plant", str(frag), "--spec", str(EXAMPLES / "rig_pid.yaml"), "--json",
                 "--data", str(data)]) == 0
    cmp = json.loads(capsys.readouterr().out)
    rig_meta = store.read_meta(find_run(data, run))["metrics"]
    assert cmp["rig"]["rms_error"] == pytest.approx(rig_meta["rms_error"], rel=1e-12)
    assert cmp["window"]["from_s"] == pytest.approx(10.0)
    ratio = cmp["twin"]["rms_error"] / cmp["rig"]["rms_error"]
    print(f"{run}: rig {cmp['rig']['rms_error']:.4g} mm, twin {cmp['twin']['rms_error']:.4g} mm, ratio {ratio:.3f}")
    assert abs(ratio - 1.0) < 0.30


def test_a_live_rigs_held_rows_are_no_measurement_for_identification(rig, tmp_path):
    """Rows a live rig held (``link_ok`` false: the sample was lost or garbled and the last good
    one repeated) are left out of what identify-plant fits: their position reads NaN (the fit's
    residuals skip NaN), every other row as recorded."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq
    data, ids = rig
    src = find_run(data, ids["ramps"])
    copy_data = tmp_path / "data"
    dst = copy_data / "runs" / src.name
    shutil.copytree(src, dst)
    table = pq.read_table(dst / "signals.parquet")
    n = table.num_rows
    ok = np.ones(n, dtype=bool)
    ok[[5, 6, 40, n - 1]] = False
    pq.write_table(table.append_column("link_ok", pa.array(ok)), dst / "signals.parquet")
    rec = load_open_loop(src.name, copy_data)
    recorded = table.column("displacement").to_numpy()
    assert np.isnan(rec.position[~ok]).all()
    assert np.array_equal(rec.position[ok], recorded[ok])
    assert np.array_equal(rec.drive, load_open_loop(ids["ramps"], data).drive)  # the commands were sent
    # and `fit` (the models' training data from a stored run): the same rows, both measurements
    from smaexp.ident.datasets import load_dataset
    frame = load_dataset(src.name, copy_data).frame
    for name in ("displacement", "temperature"):
        col = frame[name].to_numpy()
        assert np.isnan(col[~ok]).all() and np.array_equal(col[ok], table.column(name).to_numpy()[ok])
