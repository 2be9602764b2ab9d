"""Independent check of the committed default head with nibabel (not our reader)."""
import json
import pathlib

import nibabel as nib
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
RES = ROOT / "resources"


def load(name):
    img = nib.load(str(RES / name))
    return img, np.asarray(img.dataobj)


def test_labels_shape_affine_and_label_set():
    img, data = load("default_head.nii.gz")
    assert data.ndim == 3
    assert data.dtype == np.uint8
    assert all(100 < n < 400 for n in data.shape)
    aff = img.affine
    # 1 mm, axis-aligned, RAS (positive diagonal), origin on whole millimetres.
    np.testing.assert_allclose(aff[:3, :3], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(aff[:3, 3], np.round(aff[:3, 3]), atol=1e-4)
    assert nib.aff2axcodes(aff) == ("R", "A", "S")
    # sform and qform agree.
    np.testing.assert_allclose(img.get_sform(), img.get_qform(), atol=1e-5)
    table = json.loads((RES / "structures.json").read_text())["structures"]
    solid = {s["id"] for s in table if "membrane" not in s}
    membranes = {s["id"] for s in table if "membrane" in s}
    present = set(np.unique(data).tolist()) - {0}
    assert present <= solid, f"labels not in the table or membranes: {present - solid}"
    assert not (present & membranes)
    assert len(present) >= 25
    # The MNI origin (anterior commissure region) is brain: cerebrum white or grey matter.
    ijk = np.round(np.linalg.inv(aff) @ np.array([0.0, 0.0, 0.0, 1.0]))[:3].astype(int)
    assert data[tuple(ijk)] in (12, 14, 26)


def test_compartments_share_the_grid():
    img, data = load("default_head_compartments.nii.gz")
    lab, labels = load("default_head.nii.gz")
    assert data.shape == labels.shape
    np.testing.assert_allclose(img.affine, lab.affine, atol=1e-6)
    assert set(np.unique(data).tolist()) == {0, 1, 2, 3}
    # Brain voxels are intracranial.
    assert np.all(data[np.isin(labels, [12, 13, 14, 15])] > 0)
    # Left compartment (1) at x < 0, right (2) at x > 0.
    i = np.arange(data.shape[0])
    x = lab.affine[0, 0] * i + lab.affine[0, 3]
    left = np.any(data == 1, axis=(1, 2))
    right = np.any(data == 2, axis=(1, 2))
    assert x[left].max() < 0.5 and x[right].min() > -0.5
