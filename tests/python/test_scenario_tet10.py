"""Independent check of the `headmodel simulate` VTU series on a mixed tet4/tet10 mesh
(`--quadratic paper`): meshio reads the frames back with linear tetrahedra (VTK type 10)
then quadratic ones (type 24, VTK/C3D10 node order: corners, then the mid-edge nodes of
edges 01, 12, 20, 03, 13, 23), the cell data in that order, and the point data on every
node, mid-edge nodes included.

The head is a small synthetic layered ball (brain, CSF, skull, scalp) written with
nibabel; the case is the CLI's own blast configuration (`--print-config`) pointed at it.
Runs the CLI through $HEADMODEL_BIN, else target/debug/headmodel when built, else
`cargo run`.
"""
import json
import xml.etree.ElementTree as ET

import meshio
import nibabel as nib
import numpy as np

from test_scenario_outputs import ROOT, headmodel

# The structures of the ball (ids from the default structure table).
IDS = ["cerebrum_grey_matter", "csf", "skull_table", "soft_tissue"]


def ball(path, ids):
    n = 44
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    r = np.sqrt((i - 21.5) ** 2 + (j - 21.5) ** 2 + (k - 21.5) ** 2)
    v = np.zeros((n, n, n), dtype=np.uint8)
    for radius, key in [(20.0, "soft_tissue"), (16.5, "skull_table"), (13.0, "csf"),
                        (11.0, "cerebrum_grey_matter")]:
        v[r < radius] = ids[key]
    img = nib.Nifti1Image(v, np.eye(4))
    img.header.set_xyzt_units("mm")
    nib.save(img, str(path))


def structure_ids():
    table = json.loads((ROOT / "resources/structures.json").read_text())
    return {s["key"]: s["id"] for s in table["structures"] if s["key"] in IDS}


def test_mixed_series_reads_back(tmp_path):
    ids = structure_ids()
    assert set(ids) == set(IDS), ids
    labels = tmp_path / "ball.nii.gz"
    ball(labels, ids)
    cfg = json.loads(headmodel("simulate", "blast", "--element-size", "5mm", "--quadratic",
                               "paper", "--print-config"))
    c = 21.5e-3
    cfg.update({
        "name": "ball",
        "head": {"files": {"labels": str(labels), "compartments": None}},
        "end_time": 0.04e-3,
        "mass_scaling_dt": None,
        "sensors": [{"name": "centre", "position": [c, c, c]}],
        "brain": ["cerebrum_grey_matter"],
        "threads": 1,
    })
    cfg["loads"][0]["blast"]["peak"] = 100e3
    cfg["output"] = {"interval": 0.01e-3, "vtu_interval": 0.02e-3, "plots": False}
    path = tmp_path / "ball.json"
    path.write_text(json.dumps(cfg))
    out = tmp_path / "out"
    headmodel("simulate", "custom", "--config", str(path), "--quiet", "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] is None
    assert "tet10" in summary["mesh"]
    frames = [d.attrib for d in ET.parse(out / "ball.pvd").getroot().iter("DataSet")]
    # t = 0, then every 0.02 ms rounded to whole steps, and the end of the run (a frame of
    # its own when the end is not on a multiple of the VTU steps).
    times = [float(f["timestep"]) for f in frames]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])), times
    assert len(frames) in (3, 4), times
    assert abs(times[1] - 0.02e-3) < 0.2 * 0.02e-3, times
    assert abs(times[-1] - summary["time"]) < 1e-12, (times, summary["time"])
    first = meshio.read(out / frames[0]["file"])
    last = meshio.read(out / frames[-1]["file"])
    types = [b.type for b in last.cells]
    assert types == ["tetra", "tetra10"], types
    ntet, nq = (len(b.data) for b in last.cells)
    assert ntet > 0 and nq > 0
    assert ntet + nq == summary["elements"]
    # Mid-edge nodes at the midpoints of their edges in VTK order (reference frame, u = 0).
    q = first.cells[1].data
    x = first.points
    for m, (a, b) in enumerate([(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]):
        assert np.allclose(x[q[:, 4 + m]], 0.5 * (x[q[:, a]] + x[q[:, b]]), atol=1e-12)
    # Cell data per block, in the cell order: the brain (quadratic in "paper") is flagged
    # in the tetra10 block only; structure ids of the brain there.
    for name in ["structure", "brain", "pressure", "max_principal_strain", "von_mises"]:
        assert [len(a) for a in last.cell_data[name]] == [ntet, nq], name
    brain_lin, brain_q = last.cell_data["brain"]
    assert brain_lin.sum() == 0 and brain_q.sum() > 0
    assert set(last.cell_data["structure"][1][brain_q == 1]) == {ids["cerebrum_grey_matter"]}
    assert ids["skull_table"] in set(last.cell_data["structure"][0])
    # Point data on every node; points are the deformed configuration.
    u = last.point_data["displacement"]
    assert u.shape == (len(x), 3)
    assert np.allclose(last.points, first.points + u, atol=1e-12)
    assert np.abs(u).max() > 0.0
    assert np.abs(u[q[:, 4:].ravel()]).max() > 0.0  # the mid-edge nodes move too
