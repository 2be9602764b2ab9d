"""Independent check of the `headmodel simulate` outputs: the VTU series frames read by
meshio (cells, deformed points, cell data per element), the .pvd index, and the CSV
histories read by numpy, on a short coarse frontal blast.

Runs the CLI through $HEADMODEL_BIN, else target/debug/headmodel when built, else
`cargo run`.
"""
import json
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def headmodel(*args):
    exe = os.environ.get("HEADMODEL_BIN")
    if not exe and (ROOT / "target/debug/headmodel").exists():
        exe = str(ROOT / "target/debug/headmodel")
    cmd = [exe] if exe else ["cargo", "run", "--quiet", "--bin", "headmodel", "--"]
    r = subprocess.run(cmd + list(args), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_blast_series_and_histories(tmp_path):
    out = tmp_path / "blast"
    text = headmodel(
        "simulate", "blast", "--element-size", "12mm", "--end-time", "0.2ms",
        "--output-interval", "0.05ms", "--vtu-interval", "0.1ms", "--no-plots",
        "--quiet", "--out", str(out),
    )
    assert "results in" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] is None
    n = summary["elements"]
    pvd = ET.parse(out / "blast.pvd").getroot()
    frames = [d.attrib for d in pvd.iter("DataSet")]
    assert [float(f["timestep"]) for f in frames] == sorted(float(f["timestep"]) for f in frames)
    assert len(frames) == 3  # t = 0, 0.1, 0.2 ms
    first = meshio.read(out / frames[0]["file"])
    last = meshio.read(out / frames[-1]["file"])
    cells = sum(len(b.data) for b in last.cells)
    assert cells == n
    for name in ["structure", "brain", "pressure", "max_principal_strain", "von_mises",
                 "injured_pressure", "injured_strain", "injured_von_mises"]:
        assert name in last.cell_data, name
        assert sum(len(a) for a in last.cell_data[name]) == n
    # The points are the deformed configuration: reference + displacement.
    u = last.point_data["displacement"]
    assert np.allclose(last.points, first.points + u, atol=1e-12)
    assert np.abs(u).max() > 0.0
    # Histories: a row at t0, every 0.05 ms (rounded to whole steps) and at the end, time
    # strictly increasing.
    dt = summary["dt"]
    for csv in ["sensors", "injury", "kinematics", "loads", "energy"]:
        data = np.loadtxt(out / f"{csv}.csv", delimiter=",", skiprows=1, ndmin=2)
        assert data[0, 0] == 0.0, csv
        assert abs(data[-1, 0] - 2e-4) <= dt, csv
        assert data.shape[0] in (5, 6), csv
        assert np.all(np.diff(data[:, 0]) > 0)
        assert np.all(np.diff(data[1:-1, 0]) == pytest.approx(data[1, 0], rel=1e-9))
    header = (out / "sensors.csv").read_text().splitlines()[0].split(",")
    assert header == ["time [s]", "pressure frontal [Pa]", "pressure parietal [Pa]",
                      "pressure occipital [Pa]", "pressure posterior_fossa [Pa]"]
