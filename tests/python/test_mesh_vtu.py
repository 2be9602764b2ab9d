"""Independent check of `headmodel mesh` VTU output with meshio (not our writer's reader).

Runs the CLI through $HEADMODEL_BIN, else target/debug/headmodel when built (by `cargo test`
in tools/test.sh, as the other CLI tests use it), else `cargo run`; reads the VTU with meshio
and checks exact cell counts, cell kinds and the cell-data arrays.
"""
import os
import pathlib
import re
import subprocess

import meshio
import nibabel as nib
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
EYES, SOFT, SCLERA = 18, 3, 33


def headmodel(*args):
    exe = os.environ.get("HEADMODEL_BIN")
    if not exe and (ROOT / "target/debug/headmodel").exists():
        exe = str(ROOT / "target/debug/headmodel")
    cmd = [exe] if exe else ["cargo", "run", "--quiet", "--bin", "headmodel", "--"]
    r = subprocess.run(cmd + list(args), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def hex_volumes(mesh):
    """Volumes of parallelepiped hexes (VTK order) from the points: |det[p1-p0, p3-p0, p4-p0]|."""
    c = mesh.cells_dict["hexahedron"]
    p = mesh.points
    a, b, d = p[c[:, 1]] - p[c[:, 0]], p[c[:, 3]] - p[c[:, 0]], p[c[:, 4]] - p[c[:, 0]]
    return np.einsum("ij,ij->i", a, np.cross(b, d))


def test_eye_in_a_box_exact_counts(tmp_path):
    data = np.full((5, 5, 5), SOFT, dtype=np.uint8)
    data[:3, :3, :3] = EYES
    aff = np.diag([1.0, 1.0, 1.0, 1.0])
    aff[:3, 3] = [10.0, -20.0, 30.0]
    nii = tmp_path / "eye.nii.gz"
    nib.save(nib.Nifti1Image(data, aff), str(nii))
    out = tmp_path / "eye.vtu"
    headmodel("mesh", "--labels", str(nii), "--element-size", "1mm", "--out", str(out))
    m = meshio.read(str(out))
    assert m.points.shape == (216, 3)
    assert sorted(m.cells_dict) == ["hexahedron", "quad"]
    assert len(m.cells_dict["hexahedron"]) == 125
    # Sclera: the eye's 54 faces (27 on the grid boundary, 27 against soft tissue); the
    # other membranes have no interface here, the compartment ones need compartments.
    assert len(m.cells_dict["quad"]) == 54
    assert set(m.cell_data) == {"kind", "structure", "scaled_jacobian", "material_axis"}
    kind = m.cell_data_dict["kind"]
    assert (kind["hexahedron"] == 0).all() and (kind["quad"] == 1).all()
    st = m.cell_data_dict["structure"]
    assert (st["hexahedron"] == EYES).sum() == 27 and (st["hexahedron"] == SOFT).sum() == 98
    assert (st["quad"] == SCLERA).all()
    sj = m.cell_data_dict["scaled_jacobian"]
    np.testing.assert_allclose(sj["hexahedron"], 1.0, atol=1e-12)
    assert np.isnan(sj["quad"]).all()
    assert st["hexahedron"].shape == (125,)
    assert m.cell_data_dict["material_axis"]["hexahedron"].shape == (125, 3)
    # Metres: 1 mm cubes, positively oriented; node 0 at the corner of voxel 0.
    np.testing.assert_allclose(hex_volumes(m), 1e-9, rtol=1e-9)
    np.testing.assert_allclose(m.points.min(axis=0), [0.0095, -0.0205, 0.0295], atol=1e-12)


def test_default_head_counts_match_the_report(tmp_path):
    out = tmp_path / "head.vtu"
    text = headmodel("mesh", "--element-size", "6mm", "--out", str(out), "--report")
    count = lambda label: int(re.search(label + r"\s+(\d+)", text).group(1))
    m = meshio.read(str(out))
    assert len(m.cells_dict["hexahedron"]) == count("No. of elements")
    assert len(m.cells_dict["quad"]) == count("No. of shells")
    assert len(m.points) == count("No. of nodes")
    assert "compartment" in m.cell_data
    comp = m.cell_data_dict["compartment"]["hexahedron"]
    assert set(np.unique(comp)) <= {0, 1, 2, 3} and (comp > 0).any()
    # Per-structure mesh volumes of the report equal the volumes of the cells read back.
    vol = hex_volumes(m)
    st = m.cell_data_dict["structure"]["hexahedron"]
    rows = re.findall(r"^\s*(\d+)\s+([a-z_]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+[-+][\d.]+ %", text, re.M)
    assert len(rows) >= 25
    for sid, key, n, mesh_cm3, _ in rows:
        sel = st == int(sid)
        assert sel.sum() == int(n), key
        assert abs(vol[sel].sum() * 1e6 - float(mesh_cm3)) < 1e-3, key
    # Membrane quads carry membrane ids 16, 17, 31, 32, 33.
    assert set(np.unique(m.cell_data_dict["structure"]["quad"])) <= {16, 17, 31, 32, 33}
    # Transversely isotropic parts carry unit axes, the others zero.
    ax = m.cell_data_dict["material_axis"]["hexahedron"]
    ti = np.isin(st, [4, 5, 6, 7])
    np.testing.assert_allclose(np.linalg.norm(ax[ti], axis=1), 1.0, atol=1e-9)
    assert (ax[~ti] == 0).all()
