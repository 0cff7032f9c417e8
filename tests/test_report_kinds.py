"""A report of a user's own runs: any test kind gets its table (grouped by label), the terminal
summary names its columns, the metric rows carry what they measure and their window, and the
key figures sit beside the tables they illustrate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from smaexp.cli import main
from test_report import _md_tables

SPEC = """\
name: {name}
seed: 1
duration: 24
dt: 0.01
reference: {{kind: {kind}, offset: 8.0, amplitude: 2.0, {extra}}}
plant: {{kind: simulated_wire}}
controller: {{kind: pid_displacement, kp: {kp}, ki: 10.0}}
"""


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    base = tmp_path_factory.mktemp("own")
    data = base / "data"
    specs = []
    for name, kind, extra, kp in (("tri_a", "triangle", "frequency_hz: 0.2", 4.0),
                                  ("tri_b", "triangle", "frequency_hz: 0.2", 8.0),
                                  ("chirp_a", "chirp", "f0_hz: 0.05, f1_hz: 0.5, duration: 24", 4.0),
                                  ("sine_a", "sine", "frequency_hz: 0.2", 4.0)):
        p = base / f"{name}.yaml"
        p.write_text(SPEC.format(name=name, kind=kind, extra=extra, kp=kp))
        assert main(["run", str(p), "--data", str(data), "-q"]) == 0
        specs.append(p)
    return base, data


def test_any_test_kind_gets_a_table_grouped_by_label(own, capsys):
    base, data = own
    out = base / "rep"
    # the user's labels: here the run names, given as run references
    assert main(["report", "tri_a", "tri_b", "chirp_a", "--data", str(data), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    md = (out / "report.md").read_text()
    tabs = _md_tables(md)
    assert "Sinusoid response: tracking error (thesis Table 4)" not in tabs  # no all-"not run" table
    tri = tabs["Triangle response: tracking error"]
    assert tri[0][1:] == ["PI (tri_a)", "PI (tri_b)"]  # one label, told apart by the runs' names
    # every cell recomputed from the Parquet files with numpy, in the stated window
    for col, name in zip(tri[0][1:], ("tri_a", "tri_b")):
        s = pq.read_table(data / "runs" / _id(data, name) / "signals.parquet").to_pydict()
        t, r, y = (np.asarray(s[c]) for c in ("t", "reference", "displacement"))
        m = t >= t[0] + 10.0
        rms = np.sqrt(np.mean((r[m] - y[m]) ** 2))
        row = next(x for x in tri if x[0] == "RMS tracking error (mm)")
        assert row[tri[0].index(col)] == f"{rms:.4g}"
    assert "Chirp response: tracking error" in tabs
    # the terminal summary: a header row naming each column above the numbers
    lines = stdout.splitlines()
    i = next(n for n, x in enumerate(lines) if x.strip().startswith("Triangle response: tracking error"))
    assert lines[i].split()[-4:] == ["PI", "(tri_a)", "PI", "(tri_b)"]
    assert lines[i + 1].strip().startswith("RMS tracking error (mm)")


def _id(data: Path, name: str) -> str:
    return next(p.name for p in (data / "runs").iterdir() if f"-{name}-" in p.name)


def test_rows_say_what_they_measure_and_their_window_and_figures_sit_by_their_tables(own, capsys):
    base, data = own
    out = base / "rep2"
    assert main(["report", "sine_a", "tri_a", "--data", str(data), "--out", str(out), "--skip", "4"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    rms = [r for r in doc["rows"] if r["metric"] == "rms_error"]
    assert rms and all(r["quantity"].startswith("tracking error: reference - displacement") for r in rms)
    assert all(r["skip_s"] == 4.0 and r["from_s"] == pytest.approx(4.0) and r["to_s"] == pytest.approx(23.99)
               for r in rms)
    md = (out / "report.md").read_text()
    # the sinusoid figure comes right after the sinusoid table, before the next section
    sine_at = md.index("## Sinusoid response")
    fig_at = md.index("(sinusoid_tracking.png)")
    next_at = md.index("## ", sine_at + 3)
    assert sine_at < fig_at < next_at
    assert md.index("(triangle_tracking.png)") < md.index("## Runs behind the numbers")
    html = (out / "report.html").read_text()
    assert html.index('id="sinusoid"') < html.index('id="sinusoid_tracking.png"') < html.index('id="steps"' if 'id="steps"' in html else 'id="step"')
    # the terminal: the Table 4 header row names the columns
    lines = capsys.readouterr().out.splitlines()
    head = next(x for x in lines if "Sinusoid response: tracking error (thesis Table 4)" in x)
    assert head.split("(thesis Table 4)")[1].split() == ["PI", "KP", "model", "O.P.", "network"]
