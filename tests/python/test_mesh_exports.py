"""Independent check of the `headmodel mesh` Gmsh (.msh) and Abaqus (.inp) exports with meshio.

Runs the CLI (through $HEADMODEL_BIN, else target/debug/headmodel when built, else
`cargo run`), reads each export with meshio and checks exact cell counts per block, cell
kinds, and the physical-group / element-set / node-set names and sizes. meshio has no
LS-DYNA reader; the .k export is checked by tests/mesh_export.rs.

meshio 5.3 does not know the Abaqus membrane element M3D4R (its table lists S4R, CPS4 …):
the test registers it as a quad before reading, which changes nothing else in the reader.
"""
import os
import pathlib
import re
import subprocess

import meshio
import meshio.abaqus._abaqus as mabq
import nibabel as nib
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
EYES, SOFT, SCLERA = 18, 3, 33

mabq.abaqus_to_meshio_type.setdefault("M3D4R", "quad")


def headmodel(*args):
    exe = os.environ.get("HEADMODEL_BIN")
    if not exe and (ROOT / "target/debug/headmodel").exists():
        exe = str(ROOT / "target/debug/headmodel")
    cmd = [exe] if exe else ["cargo", "run", "--quiet", "--bin", "headmodel", "--"]
    r = subprocess.run(cmd + list(args), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def eye_in_a_box(tmp_path):
    data = np.full((5, 5, 5), SOFT, dtype=np.uint8)
    data[:3, :3, :3] = EYES
    aff = np.diag([1.0, 1.0, 1.0, 1.0])
    aff[:3, 3] = [10.0, -20.0, 30.0]
    nii = tmp_path / "eye.nii.gz"
    nib.save(nib.Nifti1Image(data, aff), str(nii))
    return nii


def block_summary(m):
    return [(b.type, len(b.data)) for b in m.cells]


def set_sizes(m):
    return {k: sum(len(a) for a in v) for k, v in m.cell_sets.items() if not k.startswith("gmsh:")}


def hex_volumes(m):
    p = m.points
    c = np.concatenate([b.data for b in m.cells if b.type == "hexahedron"])
    a, b, d = p[c[:, 1]] - p[c[:, 0]], p[c[:, 3]] - p[c[:, 0]], p[c[:, 4]] - p[c[:, 0]]
    return np.einsum("ij,ij->i", a, np.cross(b, d))


def test_gmsh_eye_in_a_box(tmp_path):
    out = tmp_path / "eye.msh"
    headmodel("mesh", "--labels", str(eye_in_a_box(tmp_path)), "--element-size", "1mm", "--out", str(out))
    m = meshio.read(str(out))
    assert m.points.shape == (216, 3)
    # One block per structure (ascending id), then the membrane.
    assert block_summary(m) == [("hexahedron", 98), ("hexahedron", 27), ("quad", 54)]
    fd = {k: [int(x) for x in v] for k, v in m.field_data.items()}
    assert fd == {"soft_tissue": [SOFT, 3], "eyes": [EYES, 3], "sclera": [SCLERA, 2]}
    assert set_sizes(m) == {"soft_tissue": 98, "eyes": 27, "sclera": 54}
    phys = [np.unique(a).tolist() for a in m.cell_data["gmsh:physical"]]
    assert phys == [[SOFT], [EYES], [SCLERA]]
    # Metres; 1 mm cubes, positively oriented (the Gmsh hexahedron order is VTK's).
    np.testing.assert_allclose(hex_volumes(m), 1e-9, rtol=1e-9)
    np.testing.assert_allclose(m.points.min(axis=0), [0.0095, -0.0205, 0.0295], atol=1e-12)
    np.testing.assert_allclose(m.points.max(axis=0), [0.0145, -0.0155, 0.0345], atol=1e-12)


def test_abaqus_eye_in_a_box(tmp_path):
    out = tmp_path / "eye.inp"
    headmodel("mesh", "--labels", str(eye_in_a_box(tmp_path)), "--element-size", "1mm", "--out", str(out))
    m = meshio.read(str(out))
    assert m.points.shape == (216, 3)
    assert block_summary(m) == [("hexahedron", 98), ("hexahedron", 27), ("quad", 54)]
    sizes = set_sizes(m)
    # Element sets: per structure and membrane (from *ELEMENT, ELSET=) and the exterior
    # face sets: 25 elements on each of the six sides of the 5³ box.
    assert sizes == {
        "soft_tissue": 98,
        "eyes": 27,
        "sclera": 54,
        **{f"exterior_S{i}": 25 for i in range(1, 7)},
        # The soft-tissue | eye interface on the soft-tissue side (lower id): the 9
        # elements against each of the eye's three inner faces, on their −z (S1), −y (S3)
        # and −x (S6) faces.
        **{f"if_soft_tissue__eyes_S{i}": 9 for i in (1, 3, 6)},
    }
    # Node sets: soft tissue touches all but the 3³ nodes inside the eye's corner, the
    # eye has 4³ nodes, the sclera the 4³ − 2³ on the eye's surface.
    assert {k: len(v) for k, v in m.point_sets.items()} == {"soft_tissue": 189, "eyes": 64, "sclera": 56}
    np.testing.assert_allclose(hex_volumes(m), 1e-9, rtol=1e-9)
    text = out.read_text()
    assert "*SURFACE, TYPE=ELEMENT, NAME=exterior" in text
    assert "*SURFACE, TYPE=ELEMENT, NAME=if_soft_tissue__eyes\nif_soft_tissue__eyes_S1, S1\n" in text
    assert "*MATERIAL, NAME=skin_soft_tissue" in text and "*MATERIAL, NAME=csf" in text
    assert "*MEMBRANE SECTION, ELSET=sclera, MATERIAL=optic\n8e-4\n" in text


def test_default_head_exports_match_the_report(tmp_path):
    report = None
    meshes = {}
    for ext in ["msh", "inp"]:
        out = tmp_path / f"head.{ext}"
        text = headmodel("mesh", "--element-size", "6mm", "--out", str(out), "--report")
        report = report or text
        meshes[ext] = meshio.read(str(out))
    count = lambda label: int(re.search(label + r"\s+(\d+)", report).group(1))
    rows = re.findall(r"^\s*(\d+)\s+([a-z_]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+[-+][\d.]+ %", report, re.M)
    assert len(rows) >= 25
    per_structure = {key: int(n) for _, key, n, _, _ in rows if int(n) > 0}
    for ext, m in meshes.items():
        assert len(m.points) == count("No. of nodes"), ext
        hexes = sum(len(b.data) for b in m.cells if b.type == "hexahedron")
        quads = sum(len(b.data) for b in m.cells if b.type == "quad")
        assert hexes == count("No. of elements"), ext
        assert quads == count("No. of shells"), ext
        sizes = set_sizes(m)
        for key, n in per_structure.items():
            assert sizes[key] == n, (ext, key)
        # Membrane sets are among the shells and sum to their count.
        mem = [k for k in sizes if k in {"falx_cerebri", "tentorium_cerebelli", "venous_sinus_walls", "dura_mater", "sclera"}]
        assert sum(sizes[k] for k in mem) == quads, ext
        # Head volume from the cells equals the sum of the report's mesh volumes.
        total = sum(float(v) for _, _, _, v, _ in rows)
        assert abs(hex_volumes(m).sum() * 1e6 - total) < 1e-2 * len(rows), ext
    assert set(meshes["inp"].point_sets) >= set(per_structure)


# --- Route 2: tetrahedra (--method tet) -------------------------------------------------

mabq.abaqus_to_meshio_type.setdefault("M3D3", "triangle")


def tet_volumes(m):
    p = m.points
    c = np.concatenate([b.data for b in m.cells if b.type == "tetra"])
    a, b, d = p[c[:, 1]] - p[c[:, 0]], p[c[:, 2]] - p[c[:, 0]], p[c[:, 3]] - p[c[:, 0]]
    return np.einsum("ij,ij->i", a, np.cross(b, d)) / 6.0


def report_counts(text):
    count = lambda label: int(re.search(label + r"\s+(\d+)", text).group(1))
    return count("No. of nodes"), count("No. of elements"), count("No. of shells")


def test_tet_eye_in_a_box_every_format(tmp_path):
    """5³ voxels of 1 mm meshed as BCC tetrahedra at h = 1 mm: 12 per voxel (1500; the eye's
    27 voxels give 324), the sclera as triangles, exact set names in each reader."""
    nii = eye_in_a_box(tmp_path)
    for ext in ["msh", "inp", "vtu"]:
        out = tmp_path / f"eye_tet.{ext}"
        text = headmodel("mesh", "--labels", str(nii), "--element-size", "1mm", "--method", "tet",
                         "--out", str(out), "--report")
        nodes, elements, shells = report_counts(text)
        assert elements == 1500
        m = meshio.read(str(out))
        assert len(m.points) == nodes, ext
        tets = sum(len(b.data) for b in m.cells if b.type == "tetra")
        tris = sum(len(b.data) for b in m.cells if b.type == "triangle")
        assert (tets, tris) == (1500, shells), ext
        assert shells > 0
        assert {b.type for b in m.cells} == {"tetra", "triangle"}, ext
        v = tet_volumes(m)
        assert (v > 0).all(), ext
        # The 5 mm box keeps its volume to 5 % (its exterior nodes snap onto the trilinear
        # zero level, which rounds the box's edges and corners).
        assert abs(v.sum() / 125e-9 - 1.0) < 0.05, (ext, v.sum())
        if ext == "msh":
            assert block_summary(m) == [("tetra", 1176), ("tetra", 324), ("triangle", shells)]
            fd = {k: [int(x) for x in v] for k, v in m.field_data.items()}
            assert fd == {"soft_tissue": [SOFT, 3], "eyes": [EYES, 3], "sclera": [SCLERA, 2]}
            assert set_sizes(m) == {"soft_tissue": 1176, "eyes": 324, "sclera": shells}
        if ext == "inp":
            sizes = set_sizes(m)
            assert {k: sizes[k] for k in ["soft_tissue", "eyes", "sclera"]} == {
                "soft_tissue": 1176, "eyes": 324, "sclera": shells}
            # The other element sets: the exterior and the soft-tissue | eye interface per
            # C3D4 face label S1…S4, nothing else.
            rest = set(sizes) - {"soft_tissue", "eyes", "sclera"}
            assert rest, sizes
            assert all(re.fullmatch(r"(exterior|if_soft_tissue__eyes)_S[1-4]", k) for k in rest), rest
            assert any(k.startswith("exterior_S") for k in rest)
            assert any(k.startswith("if_soft_tissue__eyes_S") for k in rest)
            assert set(m.point_sets) == {"soft_tissue", "eyes", "sclera"}
            text = out.read_text()
            assert "*ELEMENT, TYPE=C3D4, ELSET=eyes" in text
            assert "*ELEMENT, TYPE=M3D3, ELSET=sclera" in text
            assert "*SURFACE, TYPE=ELEMENT, NAME=exterior" in text
        if ext == "vtu":
            assert sorted(m.cell_data) == ["in_out_ratio", "kind", "material_axis", "min_dihedral", "structure"]
            r = np.concatenate(m.cell_data["in_out_ratio"])
            assert np.nanmin(r) >= 0.2 and np.isnan(r[1500:]).all()
            s = np.concatenate(m.cell_data["structure"])
            assert (s[:1500] == SOFT).sum() == 1176 and (s[1500:] == SCLERA).all()


def test_tet_default_head_exports_match_the_report(tmp_path):
    report = None
    meshes = {}
    for ext in ["msh", "inp"]:
        out = tmp_path / f"head_tet.{ext}"
        text = headmodel("mesh", "--element-size", "6mm", "--method", "tet", "--out", str(out), "--report")
        report = report or text
        meshes[ext] = meshio.read(str(out))
    nodes, elements, shells = report_counts(report)
    assert float(re.search(r"Min\. dihedral angle \(deg\)\s+([\d.]+)", report).group(1)) >= 10.0
    assert float(re.search(r"Min\. in-out aspect ratio\s+([\d.]+)", report).group(1)) >= 0.10
    rows = re.findall(r"^\s*(\d+)\s+([a-z_]+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+[-+][\d.]+ %", report, re.M)
    assert len(rows) >= 25
    per_structure = {key: int(n) for _, key, n, _, _ in rows if int(n) > 0}
    for ext, m in meshes.items():
        assert len(m.points) == nodes, ext
        tets = sum(len(b.data) for b in m.cells if b.type == "tetra")
        tris = sum(len(b.data) for b in m.cells if b.type == "triangle")
        assert (tets, tris) == (elements, shells), ext
        sizes = set_sizes(m)
        for key, n in per_structure.items():
            assert sizes[key] == n, (ext, key)
        mem = [k for k in sizes if k in {"falx_cerebri", "tentorium_cerebelli", "venous_sinus_walls", "dura_mater", "sclera"}]
        assert len(mem) == 5 and sum(sizes[k] for k in mem) == tris, ext
        v = tet_volumes(m)
        assert (v > 0).all(), ext
        total = sum(float(x) for _, _, _, x, _ in rows)
        assert abs(v.sum() * 1e6 - total) < 1e-2 * len(rows), ext
    assert set(meshes["inp"].point_sets) >= set(per_structure)
