"""`smaexp report`: outputs, numbers recomputed from the Parquet files, self-contained HTML
(rendered in headless Chromium when available), reuse of stored runs, adaptive-run artifacts."""

from __future__ import annotations

import base64
import csv
import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from smaexp.metrics import core as M
from smaexp.analysis import report as R
from smaexp.cli import main
from smaexp.errors import SpecError

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT / "experiments" / "thesis"
SHORT = ["--set", "duration=24", "--set", "dt=0.002"]
SKIP = 8.0

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _suite(folder: Path) -> Path:
    p = folder / "suite.yaml"
    p.write_text(f"name: small\nmetrics:\n  skip_s: {SKIP}\n  step_skip_s: 0.0\n  band: 0.05\nruns:\n"
                 f"  - {THESIS / 'sine_pi.yaml'}\n  - spec: {THESIS / 'step_pi.yaml'}\n    label: PI\n")
    return p


def _md_tables(text: str) -> dict[str, list[list[str]]]:
    """Markdown tables by their '## ' heading: list of rows (header first), cells stripped."""
    out, title, rows = {}, None, []
    for line in text.splitlines() + [""]:
        if line.startswith("## "):
            title, rows = line[3:].strip(), []
        elif line.startswith("|") and title:
            if not re.fullmatch(r"\|(---\|)+", line):
                rows.append([c.strip() for c in line.strip("|").split(" | ")])
        elif rows and title:
            out[title] = rows
            title, rows = None, []
    return out


def _cell(table, row_label, col_label):
    header = table[0]
    for row in table[1:]:
        if row[0] == row_label:
            return row[header.index(col_label)]
    raise KeyError(row_label)


def _run_signals(run_dir: Path) -> dict[str, np.ndarray]:
    t = pq.read_table(Path(run_dir) / "signals.parquet")
    return {n: t.column(n).to_numpy() for n in t.column_names}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    suite = _suite(base)
    data, out = base / "data", base / "out"
    rc = main(["report", str(suite), "--data", str(data), "--out", str(out)] + SHORT)
    assert rc == 0
    return {"base": base, "suite": suite, "data": data, "out": out}


def test_writes_the_four_kinds_of_output(small):
    out = small["out"]
    for name in ("report.md", "metrics.csv", "metrics.json", "report.html"):
        assert (out / name).stat().st_size > 0, name
    pngs = sorted(out.glob("*.png"))
    assert {"sinusoid_tracking.png", "step_tracking.png", "hysteresis.png"} <= {p.name for p in pngs}
    for p in pngs:
        assert p.read_bytes().startswith(PNG_MAGIC)
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries
    html = (out / "report.html").read_text()
    ids = re.findall(r'<figure id="([^"]+)"', html)
    assert len(ids) == len(set(ids)) == len(pngs)  # one file per figure, no name shared


def test_sinusoid_table_recomputed_from_parquet_with_thesis_values(small):
    out = small["out"]
    doc = json.loads((out / "metrics.json").read_text())
    sine = [r for r in doc["runs"] if r["test"] == "sinusoid"]
    assert len(sine) == 1 and sine[0]["controller"] == "PI"
    s = _run_signals(Path(sine[0]["path"]))
    # independent oracle: numpy on the Parquet columns, with the stated window
    m = s["t"] >= s["t"][0] + SKIP
    e = s["reference"][m] - s["displacement"][m]
    rms_mm, max_mm = float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e)))
    assert M.rms_error(s["t"], s["reference"], s["displacement"], skip=SKIP) == pytest.approx(rms_mm, rel=1e-12)

    md = (out / "report.md").read_text()
    tab = _md_tables(md)["Sinusoid response: tracking error (thesis Table 4)"]
    assert tab[0][1:] == ["PI", "KP model", "O.P. network"]
    assert _cell(tab, "RMS tracking error (cm), ours", "PI") == f"{rms_mm / 10:.4g}"
    assert _cell(tab, "Maximum tracking error (cm), ours", "PI") == f"{max_mm / 10:.4g}"
    assert _cell(tab, "RMS tracking error (mm), ours", "PI") == f"{rms_mm:.4g}"
    assert _cell(tab, "RMS tracking error: ours / thesis", "PI") == f"{rms_mm / 10 / 0.027:.3g}"
    thesis_rms = [_cell(tab, "RMS tracking error (cm), thesis", c) for c in ("PI", "KP model", "O.P. network")]
    thesis_max = [_cell(tab, "Maximum tracking error (cm), thesis", c) for c in ("PI", "KP model", "O.P. network")]
    assert thesis_rms == ["0.027", "0.0248", "0.0287"]
    assert thesis_max == ["0.1111", "0.1083", "0.1176"]
    assert _cell(tab, "RMS tracking error (cm), ours", "KP model") == "not run"
    assert f"the first {SKIP:g} s skipped" in md

    rows = list(csv.DictReader((out / "metrics.csv").open()))
    got = {r["metric"]: float(r["value"]) for r in rows if r["run_id"] == sine[0]["run_id"] and r["value"]}
    assert got["rms_error"] == pytest.approx(rms_mm, rel=1e-12)
    assert got["max_error"] == pytest.approx(max_mm, rel=1e-12)
    assert got["n_samples"] == int(m.sum())
    assert {r["unit"] for r in rows if r["metric"] == "rms_error"} == {"mm"}
    js = {r["metric"]: r["value"] for r in doc["rows"] if r["run_id"] == sine[0]["run_id"]}
    assert js["rms_error"] == got["rms_error"] and doc["window"]["skip_s"] == SKIP


def test_step_table_recomputed_from_parquet(small):
    out = small["out"]
    doc = json.loads((out / "metrics.json").read_text())
    step = [r for r in doc["runs"] if r["test"] == "step"][0]
    s = _run_signals(Path(step["path"]))
    rows = M.step_metrics(s["t"], s["reference"], s["displacement"], band=0.05, tail=0.2)
    assert rows, "the short staircase must still contain steps"
    tab = _md_tables((out / "report.md").read_text())["Step response (thesis Fig. 32)"]
    for d in ("heating", "cooling"):
        sel = [r for r in rows if r.direction == d]
        rise = [r.rise_time for r in sel if math.isfinite(r.rise_time)]
        ov = [r.overshoot_pct for r in sel if math.isfinite(r.overshoot_pct)]
        ss = [r.steady_state_error for r in sel if math.isfinite(r.steady_state_error)]
        exp_rise = f"{np.mean(rise):.4g}" if rise else "—"
        exp_ov = f"{max(ov):.4g}" if ov else "—"
        exp_ss = f"{np.mean(ss):.4g}" if ss else "—"
        assert _cell(tab, f"{d} steps: rise time (mean)", "PI") == exp_rise
        assert _cell(tab, f"{d} steps: overshoot (max)", "PI") == exp_ov
        assert _cell(tab, f"{d} steps: steady-state error (mean)", "PI") == exp_ss
    assert _cell(tab, "steps in the window", "PI") == str(len(rows))
    detail = _md_tables((out / "report.md").read_text())["Step response, step by step"]
    assert len(detail) - 1 == len(rows)
    for cells, st in zip(detail[1:], rows):
        assert cells[2] == f"{st.time:.4g}" and cells[4] == st.direction
        assert cells[5] == (f"{st.rise_time:.4g}" if math.isfinite(st.rise_time) else "—")
        assert cells[7] == (f"{st.settling_time:.4g}" if math.isfinite(st.settling_time) else "—")
    assert "within 1 s" in _cell(tab, "heating steps: rise time (mean)", "thesis (Ch. VI-B, Fig. 32)")


def test_provenance_names_every_run_seed_and_hash(small):
    out = small["out"]
    md = (out / "report.md").read_text()
    runs = _md_tables(md)["Runs behind the numbers"]
    doc = json.loads((out / "metrics.json").read_text())
    for r in doc["runs"]:
        meta = json.loads((Path(r["path"]) / "meta.json").read_text())
        assert r["spec_hash"] == meta["spec_hash"] and r["seed"] == meta["seed"] == 1
        row = [x for x in runs[1:] if x[0] == r["run_id"]][0]
        # the runs table's "seeds scored" column (issue 18) comes after the seed
        assert row[4] == "1" and row[5] == "1 (seed 1)" and row[6] == meta["spec_hash"][7:23] and row[7] == "ran"
    # the comparison paragraph is computed: it quotes our number and the thesis's
    sine_rms = [x for x in doc["rows"] if x["test"] == "sinusoid" and x["metric"] == "rms_error"][0]["value"]
    assert f"RMS {sine_rms / 10:.4g} cm vs 0.027 cm" in md


def test_html_is_self_contained(small):
    html = (small["out"] / "report.html").read_text()
    assert not re.search(r"https?://", html)
    assert not re.search(r"<(script|link|iframe)\b", html)
    srcs = re.findall(r'src="([^"]*)"', html)
    pngs = list(small["out"].glob("*.png"))
    assert len(srcs) == len(pngs) > 0
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]).startswith(PNG_MAGIC)
    for v in ("0.027", "0.0248", "0.0287", "0.1111", "0.1083", "0.1176"):
        assert f"<td>{v}</td>" in html  # numbers: plain cells


CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


def test_html_renders_in_headless_chromium_with_figures(small, tmp_path):
    if CHROMIUM is None:  # CI installs it (.ci/run): there a missing browser is a failure
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("chromium not installed under CI=true: .ci/run installs it")
        pytest.skip("chromium not installed")
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1100,2400",
           f"--screenshot={shot}", (small["out"] / "report.html").as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120)
    assert shot.exists() and shot.read_bytes().startswith(PNG_MAGIC)
    import matplotlib.image as mpimg
    img = mpimg.imread(shot)[..., :3]
    # the tracking figures (the first on the page, beside their tables) draw the response in
    # matplotlib's C0 blue; the page's own styles are greys only, so such pixels exist only if
    # the embedded images were decoded and shown
    c0 = np.array([31, 119, 180]) / 255
    near = lambda c: np.count_nonzero(np.all(np.abs(img - c) < 0.08, axis=-1))  # noqa: E731
    assert near(c0) > 200


def test_second_report_runs_nothing_new(small, capsys, tmp_path):
    before = sorted(p.name for p in (small["data"] / "runs").iterdir())
    out2 = small["base"] / "out2"
    rc = main(["report", str(small["suite"]), "--data", str(small["data"]), "--out", str(out2)] + SHORT)
    assert rc == 0
    after = sorted(p.name for p in (small["data"] / "runs").iterdir())
    assert after == before
    doc = json.loads((out2 / "metrics.json").read_text())
    assert {r["source"] for r in doc["runs"]} == {"reused"}
    assert "0 new" in capsys.readouterr().out
    # the hash is of the spec's content, not of where the spec file lies
    from smaexp.store.provenance import spec_hash
    from smaexp.spec import load_spec, loads_spec
    spec_file = THESIS / "sine_pi.yaml"
    here = load_spec(spec_file)
    elsewhere = tmp_path / "elsewhere"  # the spec and the fragment it includes, moved together
    (elsewhere / "tuning").mkdir(parents=True)
    (elsewhere / "tuning" / "pi.yaml").write_text((THESIS / "tuning" / "pi.yaml").read_text())
    (elsewhere / "sine_pi.yaml").write_text(spec_file.read_text())
    moved = loads_spec(spec_file.read_text(), "elsewhere/sine_pi.yaml", path=elsewhere / "sine_pi.yaml")
    assert spec_hash(here) == spec_hash(moved)
    assert spec_hash(here) != spec_hash(load_spec(spec_file, ["seed=2"]))


def test_other_overrides_or_fresh_run_again(small, tmp_path):
    before = set((small["data"] / "runs").iterdir())
    rc = main(["report", str(THESIS / "sine_pi.yaml"), "--data", str(small["data"]), "--out",
               str(tmp_path / "o"), "--set", "duration=12", "--set", "dt=0.002", "--no-figures", "--skip", "2"])
    assert rc == 0
    new = set((small["data"] / "runs").iterdir()) - before
    assert len(new) == 1  # a different duration is a different spec: run, not reused
    rc = main(["report", str(THESIS / "sine_pi.yaml"), "--data", str(small["data"]), "--out",
               str(tmp_path / "o"), "--set", "duration=12", "--set", "dt=0.002", "--no-figures", "--fresh"])
    assert rc == 0
    assert len(set((small["data"] / "runs").iterdir()) - before) == 2


def test_given_run_ids_and_skip_option(small, tmp_path):
    doc = json.loads((small["out"] / "metrics.json").read_text())
    ids = [r["run_id"] for r in doc["runs"]]
    out = tmp_path / "given"
    rc = main(["report", *ids, "--data", str(small["data"]), "--out", str(out), "--skip", "12", "--no-figures"])
    assert rc == 0
    d2 = json.loads((out / "metrics.json").read_text())
    assert {r["source"] for r in d2["runs"]} == {"given"} and d2["window"]["skip_s"] == 12
    sine = [r for r in d2["runs"] if r["test"] == "sinusoid"][0]
    s = _run_signals(Path(sine["path"]))
    v = [r["value"] for r in d2["rows"] if r["run_id"] == sine["run_id"] and r["metric"] == "rms_error"][0]
    assert v == pytest.approx(M.rms_error(s["t"], s["reference"], s["displacement"], skip=12), rel=1e-12)
    assert not list(out.glob("*.png"))
    assert main(["report", "no-such-run", "--data", str(small["data"]), "--out", str(out)]) == 2


# ---------------------------------------------------------------- adaptive runs' artifacts

def _fake_adaptive(src_run: Path, data: Path, kind: str) -> Path:
    """A copy of a PI run dressed as an adaptive run: a model_error column with a known value,
    weights.parquet and a model file, as smaexp.store.artifacts writes them."""
    from smaexp.models.files import save_model
    from smaexp.models.glomap import GloMapModel
    from smaexp.models.kp import KPModel

    dst = data / "runs" / (src_run.name.replace("sine_pi", f"sine_{kind}"))
    shutil.copytree(src_run, dst)
    meta = json.loads((dst / "meta.json").read_text())
    stem = "inverse_kp" if kind == "inverse_kp" else "inverse_glomap"
    meta.update(run_id=dst.name, name=f"sine_{kind}", controller=kind,
                artifacts={"weights": "weights.parquet", stem: f"models/{stem}.json"})
    (dst / "meta.json").write_text(json.dumps(meta))
    tab = pq.read_table(dst / "signals.parquet")
    n = tab.num_rows
    err = np.where(np.arange(n) % 2 == 0, 3.0, -3.0)  # RMS 3, max 3, hand-derived
    tab = tab.append_column(pa.field("model_error", pa.float64(), metadata={"unit": "C"}), pa.array(err))
    pq.write_table(tab, dst / "signals.parquet")
    (dst / "models").mkdir()
    tw = np.arange(0, 24.0, 0.5)
    if kind == "inverse_kp":
        K = 4
        theta = np.triu(np.arange(1.0, K * K + 1).reshape(K, K))
        cols = {"t": tw}
        for i in range(K):
            for j in range(i, K):
                cols[f"theta_{i}_{j}"] = np.full(tw.shape, theta[i, j])
        model = KPModel(K=K, input_range=(0.0, 18.0))
        model._setup()
        model.set_weights(theta)
        save_model(model, dst / "models" / "inverse_kp.json", provenance={"fit_rms": 0.5, "fit_rms_window_s": 6.0})
    else:
        model = GloMapModel(n_elements=1, degree=3, input_range=(0.0, 15.0), thesis_form=True)
        model._setup()
        model.set_weights(np.linspace(0, 1, model.n_coef))
        cols = {"t": tw, **{f"c{k}": np.sin(tw + k) for k in range(model.n_coef)},
                **{f"rate_c{k}": np.cos(tw + k) for k in range(model.n_coef)}}
        save_model(model, dst / "models" / "inverse_glomap.json")
    pq.write_table(pa.table(cols), dst / "weights.parquet")
    return dst


def test_adaptive_runs_identification_weights_and_coefficients(small, tmp_path):
    doc = json.loads((small["out"] / "metrics.json").read_text())
    sine_pi = Path([r for r in doc["runs"] if r["test"] == "sinusoid"][0]["path"])
    data = tmp_path / "data"
    (data / "runs").mkdir(parents=True)
    pi = shutil.copytree(sine_pi, data / "runs" / sine_pi.name)
    kp = _fake_adaptive(sine_pi, data, "inverse_kp")
    gm = _fake_adaptive(sine_pi, data, "inverse_glomap")
    out = tmp_path / "out"
    assert main(["report", pi.name, kp.name, gm.name, "--data", str(data), "--out", str(out),
                 "--skip", str(SKIP)]) == 0
    md = (out / "report.md").read_text()
    tabs = _md_tables(md)
    ident = tabs["Identification: the inverse models' error"]
    head = ident[0]
    rows = {r[head.index("run")]: dict(zip(head, r)) for r in ident[1:]}
    assert set(rows) == {kp.name, gm.name}
    assert rows[kp.name]["RMS"] == "3" and rows[kp.name]["max"] == "3" and rows[kp.name]["unit"] == "C"
    assert rows[kp.name]["model error (the quantity)"] == "a-priori model error while adapting"
    assert rows[kp.name]["window (s)"].startswith(f"{SKIP:g}-")
    assert "0.5 over the last 6 s" in rows[kp.name]["model file fit_rms"]
    # the rows carry the same number, labelled, with the window
    doc = json.loads((out / "metrics.json").read_text())
    row = next(r for r in doc["rows"] if r["run_id"] == kp.name and r["metric"] == "model_rms_error")
    assert row["value"] == 3.0 and row["quantity"].startswith("a-priori model error") and row["skip_s"] == SKIP
    sine = tabs["Sinusoid response: tracking error (thesis Table 4)"]
    assert sine[0][1:] == ["PI", "KP model", "O.P. network"]
    assert _cell(sine, "RMS tracking error (cm), ours", "KP model") != "not run"
    assert "Ranking by RMS error" in md
    names = {p.name for p in out.glob("*.png")}
    # figure files are named by the runs' labels (the table columns), never by run-id hashes
    assert "kp_weights_kp-model.png" in names
    assert {"glomap_c_o-p-network.png", "glomap_rate_c_o-p-network.png"} <= names
    assert "model_error.png" in names
    assert not any(run[-6:] in n for n in names for run in (pi.name, kp.name, gm.name))


def test_kp_theta_from_weights_columns_and_model_file():
    K = 3
    theta = np.triu(np.arange(1.0, 10.0).reshape(3, 3))
    w = {"t": np.array([0.0, 1.0])}
    for i in range(K):
        for j in range(i, K):
            w[f"theta_{i}_{j}"] = np.array([0.0, theta[i, j]])
    run = R.RunData(ref=R.RunRef("x", Path("."), "given"), meta={"controller": "inverse_kp"}, signals={},
                    units={}, spec={"controller": {"input_range_mm": [0, 18]}}, weights=w)
    got, rng, src = R.kp_theta(run)
    np.testing.assert_array_equal(got, theta)  # last row, upper triangle at (i, j)
    assert rng == (0.0, 18.0) and "weights.parquet" in src


def test_labels_and_tests():
    assert R.controller_label({"controller": "pid_displacement"}) == "PI"
    assert R.controller_label({"controller": "inverse_kp"}) == "KP model"
    assert R.controller_label({"controller": "inverse_glomap"}) == "O.P. network"
    assert R.controller_label({"controller": "identify_kp"}) == "KP identification"
    assert R.test_kind({"reference": "sine", "tracks": "displacement"}) == "sinusoid"
    assert R.test_kind({"reference": "staircase"}) == "step"
    assert R.test_kind({"reference": "sine", "controller": "identify_kp", "tracks": "temperature"}) == "identification"


def test_suite_errors_are_one_line_spec_errors(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("name: x\nrunz: []\n")
    with pytest.raises(SpecError, match="runs"):
        R.load_suite(bad)
    bad.write_text(f"runs:\n  - {THESIS / 'sine_pi.yaml'}\nmetrics:\n  band: 2\n")
    with pytest.raises(SpecError, match="metrics.band"):
        R.load_suite(bad)
    bad.write_text("runs:\n  - missing.yaml\n")
    with pytest.raises(SpecError, match=r"runs\[0\]\.spec"):
        R.load_suite(bad)
    one = R.load_suite(THESIS / "sine_pi.yaml")  # a spec is a one-entry suite
    assert len(one.entries) == 1 and one.window == R.MetricsWindow()


def test_thesis_suite_report_recomputes(tmp_path):
    """The real suite, shortened (2 of its 10 seeds): all three of Table 4's columns filled,
    each number the median of the seeds' values recomputed from their Parquet files."""
    suite = R.load_suite(THESIS / "suite.yaml")
    assert suite.entries and all(e.spec.is_file() for e in suite.entries)
    assert suite.test_sets.seeds == 10
    out = tmp_path / "out"
    assert main(["report", str(THESIS / "suite.yaml"), "--data", str(tmp_path / "data"), "--out", str(out),
                 "--set", "duration=24", "--set", "dt=0.002", "--skip", "4", "--seeds", "2", "--no-figures"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    tab = _md_tables((out / "report.md").read_text())["Sinusoid response: tracking error (thesis Table 4)"]
    for run in [r for r in doc["runs"] if r["test"] == "sinusoid"]:
        row = next(x for x in doc["rows"] if x["run_id"] == run["run_id"] and x["metric"] == "rms_error"
                   and x["statistic"] == "median")
        assert row["seeds"] == [1, 2] and row["run_ids"][0] == run["run_id"]
        rms, mx = [], []
        for rid in row["run_ids"]:
            s = _run_signals(tmp_path / "data" / "runs" / rid)
            m = s["t"] >= s["t"][0] + 4
            e = s["reference"][m] - s["displacement"][m]
            rms.append(np.sqrt(np.mean(e * e)))
            mx.append(np.max(np.abs(e)))
        col = run["controller"]
        assert _cell(tab, "RMS tracking error (cm), ours", col) == f"{np.median(rms) / 10:.4g}"
        assert _cell(tab, "Maximum tracking error (cm), ours", col) == f"{np.median(mx) / 10:.4g}"
    assert {r["controller"] for r in doc["runs"] if r["test"] == "sinusoid"} >= {"PI", "KP model", "O.P. network"}


def test_model_files_the_controller_did_not_make_are_not_reported(small, tmp_path):
    """`smaexp fit` on a PI run writes into its models/; the report must not draw those as
    the run's controller weights."""
    from smaexp.models.files import save_model
    from smaexp.models.kp import KPModel
    src = next(p for p in (small["data"] / "runs").iterdir() if "sine_pi" in p.name)
    dst = tmp_path / "runs" / src.name
    shutil.copytree(src, dst)
    (dst / "models").mkdir(exist_ok=True)
    m = KPModel(K=3, input_range=(0.0, 18.0))
    m._setup()
    m.set_weights(np.triu(np.ones((3, 3))))
    save_model(m, dst / "models" / "kp-displacement-to-temperature-offline.json")
    run = R.load_run(R.RunRef(dst.name, dst, "given"))
    assert run.models == {}


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_the_report_counts_the_runs_it_makes(tmp_path, capsys, jobs):
    """Issue 21 item 5: `running` / `ran` lines say n/N of the runs the report makes; the
    reused ones are not counted."""
    from tests.conftest import SMALL_SPEC
    for i in (1, 2, 3):
        (tmp_path / f"s{i}.yaml").write_text(SMALL_SPEC.replace("name: small", f"name: s{i}")
                                             .replace("duration: 2.0", "duration: 0.5"))
    suite = tmp_path / "suite.yaml"
    suite.write_text("name: counted\nruns:\n" + "".join(f"  - {tmp_path / f's{i}.yaml'}\n" for i in (1, 2, 3)))
    data = tmp_path / "data"
    assert main(["run", str(tmp_path / "s1.yaml"), "--data", str(data), "-q"]) == 0  # s1 is reused
    capsys.readouterr()
    assert main(["report", str(suite), "--data", str(data), "--out", str(tmp_path / "out"), "--no-figures",
                 "-j", jobs]) == 0
    err = capsys.readouterr().err.splitlines()
    ran = sorted(line.split()[1] for line in err if line.startswith("ran "))
    running = sorted(line.split()[1] for line in err if line.startswith("running "))
    assert ran == ["[1/2]", "[2/2]"] and running == ["[1/2]", "[2/2]"]
    assert [line.split()[0] for line in err].count("reused") == 1
    # again: all three are stored now, and they are told as one count, not a line each
    assert main(["report", str(suite), "--data", str(data), "--out", str(tmp_path / "out"), "--no-figures",
                 "-j", jobs]) == 0
    err = capsys.readouterr().err.splitlines()
    reused = [line for line in err if line.startswith("reused")]
    assert reused == ["reused   3 stored runs of the same spec hash and seed"]
